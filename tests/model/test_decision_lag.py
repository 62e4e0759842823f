"""A decision one or more observations late (fixed-lag smoothing, ``ReconstructionModel(decision_lag=L)``)."""

import itertools

import numpy as np
import pytest
from synth import random_hmm

from sparsemocap.model import ReconstructionModel
from sparsemocap.model.blend import Blender
from sparsemocap.model.clips import sensor_windows
from sparsemocap.model.decode import DecodedPaths, FixedLagDecision, WindowedViterbi, lagged_paths


def _paths(rows, weights, scores=None):
    rows = np.asarray(rows)
    w = np.asarray(weights, float)
    return DecodedPaths(rows, w.copy(), w, np.zeros(len(w)) if scores is None else np.asarray(scores, float))


def test_lagged_paths_by_hand():
    p = _paths([[1, 2, 3], [1, 4, 3], [5, 2, 6]], [0.5, 0.3, 0.2], [0.0, -0.5, -0.9])
    one = lagged_paths(p, 1)  # states one step back: 2, 4, 2 -> paths 0 and 2 are one choice
    np.testing.assert_array_equal(one.states, [2, 4])
    np.testing.assert_allclose(one.weights, [0.7, 0.3])
    np.testing.assert_allclose(one.probabilities, [0.7, 0.3])
    np.testing.assert_array_equal(one.path_states, [[1, 2], [1, 4]])
    np.testing.assert_array_equal(one.log_scores, [0.0, -0.5])  # the best row of each choice keeps its score
    two = lagged_paths(p, 2)  # 1, 1, 5
    np.testing.assert_array_equal(two.states, [1, 5])
    np.testing.assert_allclose(two.weights, [0.8, 0.2])
    assert lagged_paths(p, 0) is p
    # order of first appearance, not of state number: the best path's state leads
    q = lagged_paths(_paths([[9, 3], [9, 7], [2, 3]], [0.6, 0.3, 0.1]), 1)
    np.testing.assert_array_equal(q.states, [9, 2])
    np.testing.assert_allclose(q.weights, [0.9, 0.1])


def test_a_path_shorter_than_the_lag_gives_its_oldest_state():
    p = _paths([[4], [6]], [0.75, 0.25])  # the stream's first observation
    np.testing.assert_array_equal(lagged_paths(p, 2).states, [4, 6])
    with pytest.raises(ValueError, match="lag must be >= 0"):
        lagged_paths(p, -1)


def test_fixed_lag_decision_delays_by_lag_and_flushes_the_rest_in_order():
    ps = [_paths([[s]] if t == 0 else [[s - 1, s]], [1.0]) for t, s in enumerate([10, 11, 12, 13])]
    ps[3] = _paths([[11, 12, 13]], [1.0])
    dec = FixedLagDecision(2)
    out = [dec.push(p, c) for p, c in zip(ps, "abcd")]
    assert out[0] == [] and out[1] == []
    assert [c for _, c in out[2]] == ["a"] and [c for _, c in out[3]] == ["b"]
    assert out[3][0][0].states[0] == 11  # two back on observation 3's path
    rest = dec.flush()
    assert [c for _, c in rest] == ["c", "d"]
    assert [int(p.states[0]) for p, _ in rest] == [12, 13]
    assert dec.flush() == []
    zero = FixedLagDecision(0)
    assert zero.push(ps[0], "x") == [(ps[0], "x")] and zero.flush() == []
    for bad in (-1, 1.5):
        with pytest.raises(ValueError, match="whole number of observations"):
            FixedLagDecision(bad)


def test_the_lagged_best_state_is_that_of_the_most_likely_sequence_by_brute_force():
    """State at t − 1 of the single most likely state sequence given observations 0..t, by enumerating them all."""
    hmm = random_hmm(n=4, seed=3, density=0.6)
    n = len(hmm.log_start_)
    log_a = np.full((n, n), -np.inf)
    coo = hmm.log_trans_.tocoo()
    log_a[coo.row, coo.col] = coo.data
    obs = np.random.default_rng(4).integers(0, 3, 6)
    dec = WindowedViterbi(hmm, window=3, n_paths=n, p_threshold=0.0)
    for t, o in enumerate(obs):
        paths = dec.push(int(o))
        if t == 0:
            continue
        log_b = np.stack([hmm.log_likelihood(int(x)) for x in obs[: t + 1]])
        best, best_seq = -np.inf, None
        for seq in itertools.product(range(n), repeat=t + 1):
            lp = hmm.log_start_[seq[0]] + sum(log_b[k, s] for k, s in enumerate(seq)) \
                + sum(log_a[a, b] for a, b in zip(seq, seq[1:]))
            if lp > best:
                best, best_seq = lp, seq
        assert lagged_paths(paths, 1).states[0] == best_seq[t - 1], t


@pytest.fixture(scope="module")
def lag_model(takes):
    return ReconstructionModel(start="uniform", emission="feature", feature_scale=0.5, decision_lag=1).fit(takes)


@pytest.mark.parametrize("name", ["a", "b"])
def test_a_late_decision_reproduces_a_window_of_the_training_data_frame_aligned(lag_model, takes, name):
    take = {t.name: t for t in takes}[name]
    rot, root = lag_model.reconstruct(take.sensors[40:140])
    assert rot.shape == (100, 5, 4) and root.shape == (100, 3)  # the last observation played at the end, not held
    np.testing.assert_allclose(rot, take.rotations[40:140], atol=1e-9)
    np.testing.assert_allclose(root - root[0], take.root_translation[40:140] - take.root_translation[40], atol=1e-9)


def test_a_late_decision_plays_the_state_one_step_back_on_the_next_best_path(takes):
    """One path, clip playback: the lagged output is a plain Blender fed, per observation, the state one step back
    on the next observation's best path (the last observation: its own), read off a lag-0 decoder."""
    params = dict(start="uniform", emission="feature", feature_scale=2.0, n_paths=1, stop_ratio=0.0)
    now = ReconstructionModel(**params).fit(takes)
    late = ReconstructionModel(**params, decision_lag=1).fit(takes)
    sensors = takes[2].sensors[:150]
    dec, best = now.decoder(), []
    for i, w in enumerate(sensor_windows(sensors, now.length, now.hop_)):
        dec.push(w, prefix=(i == 0))
        best.append(dec.last_paths.path_states[0])
    played = [b[-2] for b in best[1:]] + [best[-1][-1]]
    assert any(p != b[-1] for p, b in zip(played, best)), "the lag changed no decision: the test means nothing"
    c, nodes = now.clips_, now.graph_.nodes_
    blender = Blender(c.rotations[nodes], c.root_translation[nodes], now.hop_, now.transition_frames, None)
    want = [blender.step(np.array([s]), np.ones(1), prefix=(i == 0))[0] for i, s in enumerate(played)]
    want = np.concatenate(want)
    rot, _ = late.reconstruct(sensors)
    np.testing.assert_array_equal(rot[:len(want)], want)


def test_a_lag_the_window_cannot_reach_is_refused(takes):
    with pytest.raises(ValueError, match=r"decision_lag=3 must be smaller than window=3"):
        ReconstructionModel(decision_lag=3).fit(takes)
    m = ReconstructionModel(window=2).fit(takes)
    m.set_params(decision_lag=2)  # as the evaluation's shared fits set decode-time values
    with pytest.raises(ValueError, match=r"decision_lag=2 must be smaller than window=2"):
        m.decoder()
