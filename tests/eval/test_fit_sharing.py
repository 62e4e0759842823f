"""Candidates that differ only in a decode-time parameter share one fit (protocol._FitCache).

On a real take: fitting with heading_tau = 0.5 s must give exactly what a fit
made with 2 s gives after ``set_params(heading_tau=0.5)``, for ours and the
baselines; and the two values must really differ (else the check is empty).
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


@pytest.mark.parametrize("name,params", [
    ("ours", {"n_clusters": 4, "emission": "feature", "start": "uniform", "threshold": 0.5}),
    ("knn", {"k": 3}),
    ("polynomial", {"degree": 1, "ridge": 1.0}),
])
def test_fit_then_set_heading_tau_equals_fitting_with_it(takes, name, params):
    train, test = takes
    direct = protocol._fit(name, {**params, "heading_tau": 0.5}, train)
    cache = protocol._FitCache()
    other = cache.get(name, {**params, "heading_tau": 2.0}, train, 0)
    shared = cache.get(name, {**params, "heading_tau": 0.5}, train, 0)
    assert len(cache._store) == 1 and shared.heading_tau == 0.5 and other.heading_tau == 2.0
    rot_d, root_d = direct.reconstruct(test.sensors)
    rot_s, root_s = shared.reconstruct(test.sensors)
    np.testing.assert_array_equal(rot_s, rot_d)
    np.testing.assert_array_equal(root_s, root_d)
    rot_o, _ = other.reconstruct(test.sensors)
    assert not np.array_equal(rot_o, rot_d)  # the leak changes the played heading: the comparison means something


@pytest.mark.parametrize("name,params", [
    ("ours", {"n_clusters": 4, "emission": "feature", "start": "uniform", "threshold": 0.5}),
    ("knn", {"k": 3}),
])
def test_fit_then_set_the_gyro_heading_source_equals_fitting_with_it(takes, name, params):
    train, test = takes
    gyro = {**params, "heading_tau": 1.0, "heading_source": "gyro"}
    direct = protocol._fit(name, gyro, train)
    cache = protocol._FitCache()
    start = cache.get(name, {**params, "heading_tau": 1.0}, train, 0)
    shared = cache.get(name, gyro, train, 0)
    assert len(cache._store) == 1 and shared.heading_source == "gyro" and start.heading_source == "start"
    for a, b in zip(shared.reconstruct(test.sensors), direct.reconstruct(test.sensors)):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(start.reconstruct(test.sensors)[0], direct.reconstruct(test.sensors)[0])


@pytest.mark.parametrize("name,params", [
    ("ours", {"n_clusters": 4, "emission": "feature", "start": "uniform", "threshold": 0.5}),
    ("knn", {"k": 1}),
])
def test_fit_then_set_the_playback_equals_fitting_with_it(takes, name, params):
    train, test = takes
    direct = protocol._fit(name, {**params, "playback": "aligned"}, train)
    cache = protocol._FitCache()
    clip = cache.get(name, {**params, "playback": "clip"}, train, 0)
    shared = cache.get(name, {**params, "playback": "aligned"}, train, 0)
    assert len(cache._store) == 1 and shared.playback == "aligned" and clip.playback == "clip"
    for a, b in zip(shared.reconstruct(test.sensors), direct.reconstruct(test.sensors)):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(clip.reconstruct(test.sensors)[0], direct.reconstruct(test.sensors)[0])


@pytest.mark.parametrize("name,params", [
    ("ours", {"n_clusters": 4, "emission": "feature", "start": "uniform", "threshold": 0.5, "playback": "aligned"}),
    ("knn", {"k": 1, "playback": "aligned"}),
    ("polynomial", {"degree": 1, "ridge": 1.0}),
])
def test_fit_then_set_the_transition_length_equals_fitting_with_it(takes, name, params):
    train, test = takes
    direct = protocol._fit(name, {**params, "transition_frames": 8}, train)
    cache = protocol._FitCache()
    short = cache.get(name, {**params, "transition_frames": 4}, train, 0)
    shared = cache.get(name, {**params, "transition_frames": 8}, train, 0)
    assert len(cache._store) == 1 and shared.transition_frames == 8 and short.transition_frames == 4
    for a, b in zip(shared.reconstruct(test.sensors), direct.reconstruct(test.sensors)):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(short.reconstruct(test.sensors)[0], direct.reconstruct(test.sensors)[0])


def test_a_bad_decode_time_value_is_still_refused(takes):
    train, _ = takes
    cache = protocol._FitCache()
    cache.get("knn", {"k": 1, "heading_tau": 1.0}, train, 0)
    with pytest.raises(ValueError, match="The 'heading_tau' parameter of KNNBaseline must be"):
        cache.get("knn", {"k": 1, "heading_tau": -1.0}, train, 0)
