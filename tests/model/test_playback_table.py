"""The precomputed candidate table of aligned playback (WindowFeatures) against the direct computation.

Expected features are computed here from each take's own per-frame signal (not from
TakeFrames), window by window; offsets against the per-step ``phase_offsets`` and
hand-worked linear motions.
"""

import numpy as np
import pytest
from synth import make_take

from sparsemocap.model import KNNBaseline, PCABaseline, ReconstructionModel
from sparsemocap.model.blend import (TakeFrames, WindowFeatures, fractional_nearest, nearest_on_polylines,
                                    phase_offsets)
from sparsemocap.model.reduce import SensorPCA

D, W = 10, 2


def _takes(rng, lengths, hops):
    """Per-frame sensor signals of each take, and their clips (n, D, W, 6) with take and start.

    A take's signal is cut to the frames its clips cover (up to the last clip's end), as a model stores it.
    """
    signals, clips, take, start = [], [], [], []
    for t, (L, hop) in enumerate(zip(lengths, hops)):
        S = rng.standard_normal((L, W, 6))
        signals.append(S[: (L - D) // hop * hop + D])
        for s in range(0, L - D + 1, hop):
            clips.append(S[s : s + D])
            take.append(t)
            start.append(s)
    return signals, np.stack(clips), np.array(take), np.array(start)


@pytest.mark.parametrize("chunk", [1, 7, 1024])
def test_table_row_is_the_affine_transform_of_the_window_starting_at_that_frame(chunk):
    rng = np.random.default_rng(1)
    signals, clips, take, start = _takes(rng, [37, 10, 23], [5, 3, 4])
    A, b = rng.standard_normal((D * W * 6, 4)), rng.standard_normal(4)
    wf = WindowFeatures(TakeFrames(clips, take, start), lambda w: w.reshape(len(w), -1) @ A + b, chunk=chunk)
    # clips end at frames 35, 10, 22 (hops 5, 3, 4): 26, 1 and 13 windows of D = 10 frames
    np.testing.assert_array_equal(wf.count, [26, 1, 13])
    assert wf.table.shape == (40, 4)
    for t, S in enumerate(signals):
        for s in range(len(S) - D + 1):
            want = S[s : s + D].reshape(-1) @ A + b
            np.testing.assert_allclose(wf.table[wf.base[t] + s], want, rtol=1e-12, atol=1e-12)


def test_table_of_a_fitted_pca_equals_each_window_transformed_on_its_own():
    rng = np.random.default_rng(2)
    signals, clips, take, start = _takes(rng, [40, 25], [5, 5])
    pca = SensorPCA(variance=0.9, accel_weight=1.0, gyro_weight=0.5).fit(clips)
    wf = WindowFeatures(TakeFrames(clips, take, start), pca.transform)
    # the weighted PCA features by hand: [w_a·P_a(a − ā), w_g·P_g(g − ḡ)] of the flattened channels
    for t, S in enumerate(signals):
        for s in range(len(S) - D + 1):
            a, g = S[s : s + D, :, :3].reshape(-1), S[s : s + D, :, 3:].reshape(-1)
            want = np.r_[pca.accel_weight * pca.accel_components_ @ (a - pca.accel_mean_),
                         pca.gyro_weight * pca.gyro_components_ @ (g - pca.gyro_mean_)]
            np.testing.assert_allclose(wf.table[wf.base[t] + s], want, atol=1e-10)


def test_raw_lookup_gathers_the_flattened_windows_without_a_table():
    rng = np.random.default_rng(3)
    signals, clips, take, start = _takes(rng, [30, 18], [5, 4])
    wf = WindowFeatures(TakeFrames(clips, take, start), None)
    assert wf.table is None
    feats, inside = wf.candidates(np.array([1, 0]), np.array([4, 0]), 2)
    # take 1 has windows 0..8: starts 2..6 all inside; take 0 from start 0: −2, −1 outside
    np.testing.assert_array_equal(inside, [[True] * 5, [False, False, True, True, True]])
    for p, (t, s0) in enumerate([(1, 4), (0, 0)]):
        for i, d in enumerate(range(-2, 3)):
            if inside[p, i]:
                np.testing.assert_array_equal(feats[p, i], signals[t][s0 + d : s0 + d + D].reshape(-1))
            else:
                assert np.isnan(feats[p, i]).all()


@pytest.mark.parametrize("raw", [False, True])
def test_table_offsets_equal_the_per_step_phase_offsets(raw):
    rng = np.random.default_rng(4)
    _, clips, take, start = _takes(rng, [60, 12, 31], [5, 2, 3])
    tf = TakeFrames(clips, take, start)
    A = rng.standard_normal((D * W * 6, 6))
    transform = (lambda w: w.reshape(len(w), -1)) if raw else (lambda w: w.reshape(len(w), -1) @ A)
    wf = WindowFeatures(tf, None if raw else transform)
    # every clip of every take as a path (edges included), each observation a mix of two training windows
    for k in range(5):
        window = 0.6 * clips[rng.integers(len(clips))] + 0.4 * clips[rng.integers(len(clips))]
        want = phase_offsets(transform, tf, window, take, start, search=5)
        got = wf.phase_offsets(transform(window[None])[0], take, start, 5)
        np.testing.assert_allclose(got, want, atol=1e-9)


def test_offset_is_zero_where_fewer_than_two_windows_lie_inside_the_take():
    # channels linear in time (see test_playback): the window at fractional start x is exact, so offsets are known
    slope, icpt = np.linspace(0.1, 1.2, 12).reshape(W, 6), np.ones((W, 6))
    line = lambda L, x0=0.0: icpt + (x0 + np.arange(float(L)))[:, None, None] * slope  # noqa: E731
    short, pair = line(D), line(D + 1)             # take 0: one window only; take 1: windows at 0 and 1
    clips = np.stack([short, pair[:D], pair[1:]])
    tf = TakeFrames(clips, np.array([0, 1, 1]), np.array([0, 0, 1]))
    wf = WindowFeatures(tf, lambda w: w.reshape(len(w), -1))
    obs = line(D, 0.3).reshape(-1)                 # the window starting 0.3 frames into either take
    got = wf.phase_offsets(obs, np.array([0, 1, 1]), np.array([0, 0, 1]), search=3)
    # take 0: one candidate (δ = 0), so no alignment; take 1: 0.3 after clip 1's start, 0.7 before clip 2's
    np.testing.assert_allclose(got, [0.0, 0.3, -0.7], atol=1e-12)
    # a take whose windows all lie outside the searched range: start beyond the last window
    np.testing.assert_array_equal(wf.phase_offsets(obs, np.array([1]), np.array([9]), search=3), [0.0])


def test_vectorised_polyline_nearest_matches_the_scalar_one_row_by_row():
    rng = np.random.default_rng(5)
    c = rng.standard_normal((40, 9, 3))
    c[rng.random((40, 9)) < 0.25] = np.nan          # missing windows, including rows' ends
    c[0, :] = np.arange(9.0)[:, None] * np.array([1.0, 2.0, 0.0])  # exact match and projection cases
    x = rng.standard_normal(3) * 0.5
    c[1, 4] = x                                     # an exact match stays whole
    got = nearest_on_polylines(c, x)
    for p in range(len(c)):
        if np.isfinite(c[p]).all(axis=1).any():
            assert got[p] == pytest.approx(fractional_nearest(c[p], x), abs=1e-12), p
        else:
            assert np.isnan(got[p])
    assert got[1] == 4.0


@pytest.fixture(scope="module")
def walk():
    return make_take("w", "walk", 240, 0.7)


@pytest.mark.parametrize("method", ["ours", "pca", "knn"])
def test_decoders_play_the_same_as_with_per_step_offsets(walk, method, monkeypatch):
    # a slower performance of the training take: offsets are fractional, so the candidates matter
    if method == "ours":
        m = ReconstructionModel(start="uniform", emission="feature", playback="aligned").fit([walk])
    else:
        m = (PCABaseline if method == "pca" else KNNBaseline)(playback="aligned", length=10).fit([walk])
    t = np.linspace(0, len(walk.sensors) - 1, 200)
    i0 = np.floor(t).astype(int)
    w = (t - i0)[:, None, None]
    slow = (1 - w) * walk.sensors[i0] + w * walk.sensors[np.minimum(i0 + 1, len(walk.sensors) - 1)]
    rot, root = m.reconstruct(slow)
    # the same decode with every step's offsets computed directly (transforming the candidate windows)
    transform = (lambda w: w.reshape(len(w), -1)) if method == "knn" else m.pca_.transform  # noqa: E731
    calls = []

    def direct(self, observed, take, start, search):
        calls.append(len(take))
        return phase_offsets(transform, self.sensors, None, take, start, search, observed=observed)

    monkeypatch.setattr(WindowFeatures, "phase_offsets", direct)
    rot2, root2 = m.reconstruct(slow)
    assert len(calls) > 10
    np.testing.assert_allclose(rot, rot2, atol=1e-9)
    np.testing.assert_allclose(root, root2, atol=1e-9)
