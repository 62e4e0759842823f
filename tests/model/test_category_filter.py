"""The forward filter over motion categories: its maths, its switch bound, and the decoder following a real switch."""

from __future__ import annotations

import numpy as np
import pytest

from sparsemocap.model.category import (CategoryFilter, FeatureCategoryVote, category_filter_step,
                                        nearest_category_distances, switch_delay, switch_probability)
from sparsemocap.model.pipeline import ReconstructionModel


def _forward_linear(evidence: np.ndarray, eps: float) -> np.ndarray:
    """Textbook forward algorithm in linear space with the explicit C×C transition matrix (independent of the code)."""
    T, C = evidence.shape
    A = np.full((C, C), eps / (C - 1))
    np.fill_diagonal(A, 1.0 - eps)
    out = np.empty((T, C))
    alpha = np.full(C, 1.0 / C) * np.exp(evidence[0])
    out[0] = alpha / alpha.sum()
    for t in range(1, T):
        alpha = (out[t - 1] @ A) * np.exp(evidence[t])
        out[t] = alpha / alpha.sum()
    return out


def test_switch_probability_is_one_hop_over_the_mean_dwell():
    # hop 5 frames at 60 fps = 1/12 s per observation; a 2 s mean dwell: leave with probability 1/24
    assert switch_probability(2.0, 5, 60.0) == pytest.approx(1 / 24)
    with pytest.raises(ValueError, match="longer than one observation"):
        switch_probability(5 / 60, 5, 60.0)


def test_filter_step_equals_the_forward_algorithm():
    rng = np.random.default_rng(4)
    ev = rng.normal(scale=2.0, size=(30, 4))
    want = _forward_linear(ev, 0.1)
    b = None
    for t in range(len(ev)):
        b = category_filter_step(b, ev[t], 0.1)
        np.testing.assert_allclose(np.exp(b), want[t], rtol=1e-10, atol=1e-12)
    # evidence ruling everything out leaves the prediction
    p = category_filter_step(np.log([0.7, 0.1, 0.1, 0.1]), np.full(4, -np.inf), 0.1)
    np.testing.assert_allclose(np.exp(p), [0.7 * 0.9 + 0.3 * 0.1 / 3] + [0.1 * 0.9 + 0.9 * 0.1 / 3] * 3)


@pytest.mark.parametrize("eps, margin, C, conf", [(1 / 24, 1.0, 5, 0.5), (1 / 24, 0.6, 5, 0.9), (0.01, 2.0, 3, 0.99),
                                                  (0.2, 0.5, 2, 0.5)])
def test_switch_delay_is_the_exact_worst_case(eps, margin, C, conf):
    """Hold category 0 with overwhelming evidence, then favour category 1 by exactly `margin` over every other."""
    n = switch_delay(eps, margin, C, conf)
    before = np.tile(np.r_[0.0, np.full(C - 1, -60.0)], (50, 1))
    after = np.tile(np.r_[-margin, 0.0, np.full(C - 2, -margin)], (n + 20, 1))
    p = _forward_linear(np.concatenate([before, after]), eps)[50:, 1]
    assert p[n - 1] >= conf > p[n - 2] if n >= 2 else p[0] >= conf
    assert np.all(p[n - 1:] >= conf)  # and it stays there while the evidence does
    # any evidence that favours the new category by more does it at least as fast
    rng = np.random.default_rng(0)
    strong = after - rng.uniform(0, 3, after.shape) * (np.arange(C) != 1)
    q = _forward_linear(np.concatenate([before, strong]), eps)[50:, 1]
    assert np.all(q[n - 1:] >= conf)


def test_switch_delay_none_when_the_evidence_never_gets_that_sure():
    # two categories, ε = 0.2, margin 0.1: the fixed point q = g(0.6 q + 0.2) is ~0.55 < 0.9
    assert switch_delay(0.2, 0.1, 2, 0.9) is None
    p = _forward_linear(np.tile([-0.1, 0.0], (2000, 1)), 0.2)[:, 1]
    assert p.max() < 0.9
    with pytest.raises(ValueError, match="margin > 0"):
        switch_delay(0.1, 0.0, 3)


def test_category_filter_evidence_and_decision():
    # category 0 clips at x = 0, 1; category 1 at 10; category 2 has no clip
    X = np.array([[0.0], [1.0], [10.0]])
    vote = FeatureCategoryVote().fit(X, np.array([0, 0, 1]), 3)
    np.testing.assert_allclose(nearest_category_distances(np.array([[4.0]]), X, np.array([0, 0, 1]), 3),
                               [[9.0, 36.0, np.inf]])
    f = CategoryFilter(vote, sigma=3.0, switch=0.1, confidence=0.9)
    # x = 4: nearest of 0 at distance 3, of 1 at 6: ℓ = −9/18, −36/18, −inf
    np.testing.assert_allclose(f.evidence(np.array([4.0])), [-0.5, -2.0, -np.inf])
    # first step: posterior ∝ e^−0.5 : e^−2 = 0.818 : 0.182, below 0.9: no decision
    assert f.update(np.array([4.0])) is None
    np.testing.assert_allclose(np.exp(f.log_belief), [1 / (1 + np.exp(-1.5)), 1 / (1 + np.exp(1.5)), 0.0])
    assert f.update(np.array([0.5])) == 0      # now sure of category 0
    for _ in range(3):
        got = f.update(np.array([10.0]))       # right on category 1's clip: ℓ(0) = −81/18
    assert got == 1
    f.reset()
    assert f.log_belief is None
    with pytest.raises(ValueError, match="0 < switch < 1"):
        CategoryFilter(vote, 1.0, 1.0, 0.5)


def test_category_filter_evidence_with_interleaved_categories_is_the_nearest_row_of_each():
    # rows of the categories mixed in any order (as the training clips of several takes are)
    rng = np.random.default_rng(3)
    X = rng.normal(size=(40, 6))
    cats = rng.permutation(np.arange(40) % 3)
    f = CategoryFilter(FeatureCategoryVote().fit(X, cats, 4), sigma=0.7, switch=0.1, confidence=0.9)
    for x in rng.normal(size=(5, 6)):
        brute = [min((float(np.sum((x - X[i]) ** 2)) for i in range(40) if cats[i] == c), default=np.inf)
                 for c in range(4)]
        np.testing.assert_allclose(f.evidence(x), -np.array(brute) / (2 * 0.7**2), rtol=1e-12)


def test_model_parameters_and_errors(takes):
    with pytest.raises(ValueError, match="category_source='filter'.*emission='feature'"):
        ReconstructionModel(category_source="filter").fit(takes)
    with pytest.raises(ValueError, match="longer than one observation"):
        ReconstructionModel(emission="feature", category_source="filter", category_dwell=0.05).fit(takes)
    from synth import make_take
    # frequencies whose period is no whole number of hops: no two clips alike, the neighbour distance is not 0
    odd = [make_take("a", "walk", 240, 0.93), make_take("c", "sword", 240, 0.71, arms=True, speed=0.1)]
    m = ReconstructionModel(emission="feature", start="uniform", category_source="filter", category_dwell=3.0,
                            category_scale=1.5, category_confidence=0.8, category_bonus=10.0).fit(odd)
    f = m.viterbi().category_filter
    assert f.switch == pytest.approx(5 / (60 * 3.0)) and f.confidence == 0.8
    # σ = category_scale × the median nearest-neighbour distance between the states' features
    F = m.features_[m.graph_.nodes_]
    d = np.sqrt(((F[:, None] - F[None]) ** 2).sum(-1))
    np.fill_diagonal(d, np.inf)
    assert f.sigma == pytest.approx(1.5 * np.median(d.min(1)))
    # the default is the earlier behaviour: no filter
    assert getattr(ReconstructionModel(emission="feature").fit(takes).viterbi(), "category_filter", None) is None


def test_decoder_follows_a_real_switch_within_the_computed_delay(shared_data):
    """Walking then sword playing (other trials than the training ones): the category changes within the bound."""
    from sparsemocap.model.clips import sensor_windows
    from sparsemocap.eval.takes import load_trial, make_take

    ref = load_trial("02_01", shared_data).skeleton
    train = [make_take(t, category=c, seed=1 + i, skeleton=ref, data_root=shared_data).take
             for i, (t, c) in enumerate([("02_01", "walking"), ("02_08", "sword playing")])]
    walk_t = make_take("02_02", category="walking", seed=11, skeleton=ref, data_root=shared_data)
    sword_t = make_take("02_09", category="sword playing", seed=12, skeleton=ref, data_root=shared_data, frames=300)
    m = ReconstructionModel(emission="feature", start="uniform", threshold=0.6, feature_scale=0.5,
                            category_source="filter", category_bonus=30.0).fit(train)
    walk, sword = m.clips_.categories.index("walking"), m.clips_.categories.index("sword playing")
    assert {walk, sword} <= set(m.state_category_)       # both can be played
    junction = walk_t.n_frames
    windows = sensor_windows(np.concatenate([walk_t.sensors, sword_t.sensors]), m.length, m.hop_)
    d = m.decoder()
    f = d.viterbi.category_filter
    best, margin = [], []
    for i, w in enumerate(windows):
        d.push(w, prefix=i == 0)
        best.append(int(m.state_category_[d.last_paths.states[0]]))
        ev = f.evidence(m._observe_one(w))
        margin.append(ev[sword] - np.delete(ev, sword).max())
    best, margin = np.array(best), np.array(margin)
    last_walk = (junction - m.length) // m.hop_            # last window wholly in the walk
    first_sword = -(-junction // m.hop_)                   # first window wholly in the sword play
    assert np.all(best[: last_walk + 1] == walk)
    # the bound: from the first wholly-sword window on, every window favours sword by at least lam
    lam = margin[first_sword:].min()
    assert lam > 0
    n = switch_delay(f.switch, lam, len(m.clips_.categories), m.category_confidence)
    assert n is not None and n <= 12                       # within a second (12 observations of 83 ms)
    assert np.all(best[first_sword + n - 1:] == sword)


def test_a_filter_model_survives_its_artifact(tmp_path, takes):
    from sparsemocap.model import load_model, save_model
    m = ReconstructionModel(emission="feature", start="uniform", category_source="filter", category_dwell=1.0,
                            category_bonus=30.0).fit(takes)
    back = load_model(save_model(tmp_path / "f.smc", m))
    assert back.get_params()["category_dwell"] == 1.0 and back.category_source == "filter"
    s = np.concatenate([takes[0].sensors[:120], takes[2].sensors[:120]])
    for a, b in zip(m.reconstruct(s), back.reconstruct(s)):
        np.testing.assert_array_equal(a, b)
