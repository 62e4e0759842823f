"""Candidates that differ only in a decode-time parameter share one fit (protocol._FitCache).

On a real take, for each decode-only parameter (``protocol.DECODE_ONLY``): fitting
with one value (heading_tau = 0.5 s, say) must give exactly what a fit made with
another value gives after ``set_params`` to the first, for ours and the baselines;
and the two values must really decode differently (else the check is empty).
"""

import numpy as np
import pytest

from sparsemocap.eval import protocol
from sparsemocap.eval.takes import make_take


@pytest.fixture(scope="module")
def takes(shared_data):
    train = make_take("02_01", category="walking", seed=1, data_root=shared_data, frames=300)
    test = make_take("02_02", category="walking", seed=2, data_root=shared_data, frames=240)
    return [train], test


def _shares_one_fit(takes, name, params, key, value, other):
    """Fit-then-set ``key`` = value equals fitting with it; the cache holds one fit; ``other`` decodes differently."""
    train, test = takes
    direct = protocol._fit(name, {**params, key: value}, train)
    cache = protocol._FitCache()
    first = cache.get(name, {**params, key: other}, train, 0)
    shared = cache.get(name, {**params, key: value}, train, 0)
    assert len(cache._store) == 1 and getattr(shared, key) == value and getattr(first, key) == other
    for a, b in zip(shared.reconstruct(test.sensors), direct.reconstruct(test.sensors)):  # rotations, root
        np.testing.assert_array_equal(a, b)
    # the other value changes what is played: the comparison means something
    assert not np.array_equal(first.reconstruct(test.sensors)[0], direct.reconstruct(test.sensors)[0])


OURS = {"n_clusters": 4, "emission": "feature", "start": "uniform", "threshold": 0.5}


@pytest.mark.parametrize("name,params", [("ours", OURS), ("knn", {"k": 3}), ("polynomial", {"degree": 1, "ridge": 1.0})])
def test_fit_then_set_heading_tau_equals_fitting_with_it(takes, name, params):
    _shares_one_fit(takes, name, params, "heading_tau", 0.5, 2.0)


@pytest.mark.parametrize("name,params", [("ours", OURS), ("knn", {"k": 3})])
def test_fit_then_set_the_gyro_heading_source_equals_fitting_with_it(takes, name, params):
    _shares_one_fit(takes, name, {**params, "heading_tau": 1.0}, "heading_source", "gyro", "start")


@pytest.mark.parametrize("name,params", [("ours", OURS), ("knn", {"k": 1})])
def test_fit_then_set_the_playback_equals_fitting_with_it(takes, name, params):
    _shares_one_fit(takes, name, params, "playback", "aligned", "clip")


@pytest.mark.parametrize("name,params", [
    ("ours", {**OURS, "playback": "aligned"}),
    ("knn", {"k": 1, "playback": "aligned"}),
    ("polynomial", {"degree": 1, "ridge": 1.0}),
])
def test_fit_then_set_the_transition_length_equals_fitting_with_it(takes, name, params):
    _shares_one_fit(takes, name, params, "transition_frames", 8, 4)


@pytest.mark.parametrize("name,params", [
    ("ours", {**OURS, "playback": "aligned"}),
    ("knn", {"k": 1, "playback": "aligned"}),
    ("polynomial", {"degree": 1, "ridge": 1.0}),
])
def test_fit_then_set_the_spring_junction_equals_fitting_with_it(takes, name, params):
    _shares_one_fit(takes, name, params, "junction_tau", 0.06, None)


def test_a_bad_decode_time_value_is_still_refused(takes):
    train, _ = takes
    cache = protocol._FitCache()
    cache.get("knn", {"k": 1, "heading_tau": 1.0}, train, 0)
    with pytest.raises(ValueError, match="The 'heading_tau' parameter of KNNBaseline must be"):
        cache.get("knn", {"k": 1, "heading_tau": -1.0}, train, 0)


def test_fit_then_set_the_decision_lag_equals_fitting_with_it(takes):
    _shares_one_fit(takes, "ours", OURS, "decision_lag", 1, 0)


@pytest.mark.parametrize("name,params,first", [
    ("knn", {"k": 1}, {"playback": "aligned", "transition_frames": 8, "heading_tau": 0.1, "heading_source": "gyro"}),
    ("ours", OURS, {"playback": "aligned", "transition_frames": 8, "decision_lag": 1}),
])
def test_a_candidate_leaving_a_decode_only_parameter_out_gets_its_default(takes, name, params, first):
    # the cache's fit was made by a candidate with other values; a candidate without those keys must decode as
    # a fit made without them (the estimator's defaults), not inherit the first candidate's values
    train, test = takes
    cache = protocol._FitCache()
    cache.get(name, {**params, **first}, train, 0)
    plain = cache.get(name, params, train, 0)
    assert len(cache._store) == 1
    direct = protocol._fit(name, params, train)
    for k in first:
        assert getattr(plain, k) == getattr(direct, k)
    for a, b in zip(plain.reconstruct(test.sensors), direct.reconstruct(test.sensors)):
        np.testing.assert_array_equal(a, b)
