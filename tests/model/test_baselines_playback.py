"""Aligned (tempo-adaptive) playback offered to the clip-retrieving baselines (KNN, PCA, LDA), and the
live graph's stages playing it (the bit-for-bit parity with the offline decoder: tests/pipeline/test_stream.py).

Expected values come from the take's layout: the observed windows are the training
take's own windows, one every 6 frames against the output's 5 (a 1.2x performance),
so each aligns exactly and output frame j >= 9 shows take frame 9 + 1.2 (j - 9).
"""

import numpy as np
import pytest
from synth import make_take

from sparsemocap.model import ReconstructionModel, load_model, save_model
from sparsemocap.model.baselines import KNNBaseline, LDABaseline, PCABaseline, PolynomialBaseline
from sparsemocap.motion import quat

RATE = 1.2
N_WINDOWS = 40


@pytest.fixture(scope="module")
def slow():
    # one slow swing (0.15 Hz over 6 s): no two phases of the take look alike, so retrieval finds the phase
    return make_take("slow", "walk", 360, 0.15)


def _retimed(decoder, take):
    """Push the take's windows starting every 6 frames; the played rotations (5·N_WINDOWS + 5, J, 4)."""
    decoder.reset()
    out = [decoder.push(take.sensors[0:10], prefix=True)[0]]
    out += [decoder.push(take.sensors[6 * i : 6 * i + 10])[0] for i in range(1, N_WINDOWS)]
    return np.concatenate(out)


def _expected(take, n):
    """Take rotations at the analytic positions: frame j for j < 9, then 9 + 1.2 (j - 9)."""
    j = np.arange(n)
    x = np.where(j < 9, j, 9 + RATE * (j - 9))
    i0 = np.floor(x).astype(int)
    return quat.slerp(take.rotations[i0], take.rotations[i0 + 1],
                      np.broadcast_to((x - i0)[:, None], (n, take.rotations.shape[1])))


METHODS = {
    "knn": lambda **kw: KNNBaseline(k=1, **kw),
    "pca": lambda **kw: PCABaseline(**kw),
    "lda": lambda **kw: LDABaseline(n_clusters=4, **kw),
}


@pytest.mark.parametrize("name", sorted(METHODS))
def test_aligned_baseline_plays_a_1_2x_performance_at_the_analytic_take_frames(slow, name):
    method = METHODS[name](playback="aligned").fit([slow])
    rot = _retimed(method.decoder(), slow)
    want = _expected(slow, len(rot))
    np.testing.assert_allclose(quat.angle_between(rot[:, 1:], want[:, 1:]), 0.0, atol=1e-6)
    # the thesis's playback at the clips' own speed falls behind within each hop
    clip = METHODS[name]().fit([slow])
    played = _retimed(clip.decoder(), slow)
    assert quat.angle_between(played[:, 1:], want[:, 1:]).max() > 1e-3


def test_aligned_baseline_on_its_own_take_at_tempo_one_reproduces_it(slow):
    # every window a training window one hop apart: the clips align at offset 0 and play at rate 1
    m = PCABaseline(playback="aligned").fit([slow])
    rot, root = m.reconstruct(slow.sensors[30:150])
    np.testing.assert_allclose(rot, slow.rotations[30:150], atol=1e-9)
    np.testing.assert_allclose(root - root[0], slow.root_translation[30:150] - slow.root_translation[30], atol=1e-9)


def test_knn_aligns_each_of_its_k_windows_to_the_observation(slow, monkeypatch):
    m = KNNBaseline(k=2, playback="aligned").fit([slow])
    dec = m.decoder()
    calls = []
    step_at = dec.blender.step_at

    def spy(states, weights, frames, **kw):
        calls.append((np.array(states), np.array(frames)))
        return step_at(states, weights, frames, **kw)

    monkeypatch.setattr(dec.blender, "step_at", spy)
    _retimed(dec, slow)
    checked = 0
    for i, (states, frames) in enumerate(calls[1:], start=1):
        starts = m.clips_.start[states]
        assert len(states) == 2
        # window i starts at take frame 6i: each clip found within one hop of it lands on it exactly, so
        # both paths end on take frame 6i + 9 (not on their own clips' last frames, 5 apart)
        near = np.abs(6 * i - starts) <= m.hop_
        ends = starts + frames[:, -1]
        np.testing.assert_allclose(ends[near], 6 * i + 9, atol=1e-9)
        # and play the same frame steps (the nearest window's playhead)
        np.testing.assert_allclose(np.diff(frames, axis=1), np.diff(frames[:1], axis=1).repeat(2, 0), atol=1e-12)
        checked += int(near.sum() == 2)
    assert checked > N_WINDOWS // 2  # most steps test both paths


def test_playback_is_checked_saved_and_absent_from_the_polynomial(tmp_path, slow):
    with pytest.raises(ValueError, match="The 'playback' parameter of KNNBaseline must be"):
        KNNBaseline(playback="fast").fit([slow])
    m = LDABaseline(n_clusters=4, playback="aligned").fit([slow])
    back = load_model(save_model(tmp_path / "lda.smc", m))
    assert back.playback == "aligned"
    s = slow.sensors[:90]
    for a, b in zip(m.reconstruct(s), back.reconstruct(s)):
        np.testing.assert_array_equal(a, b)
    assert "playback" not in PolynomialBaseline().get_params()


def test_an_artifact_from_before_the_option_plays_clips(slow):
    aligned = PCABaseline(playback="aligned").fit([slow])
    clip = PCABaseline().fit([slow])
    del aligned.playback  # as loaded from an artifact written before the parameter existed
    s = np.concatenate([slow.sensors[6 * i : 6 * i + 5] for i in range(15)])  # a 1.2x performance
    for a, b in zip(aligned.reconstruct(s), clip.reconstruct(s)):
        np.testing.assert_array_equal(a, b)


def test_live_decoder_refuses_an_aligned_model_without_feature_observations(slow):
    from sparsemocap.pipeline.stages import PathDecoder

    m = ReconstructionModel(start="uniform", playback="aligned").fit([slow])  # emission="hard"
    with pytest.raises(ValueError, match="playback='aligned' in the live graph needs emission='feature'.*'hard'"):
        PathDecoder(m)


def test_live_blender_without_offsets_plays_clip_timing_and_a_stop_restarts_the_playhead(slow):
    from sparsemocap.pipeline.stages import PoseBlender

    aligned = ReconstructionModel(start="uniform", emission="feature", playback="aligned").fit([slow])
    clip = ReconstructionModel(start="uniform", emission="feature").fit([slow])
    a, c = PoseBlender(aligned), PoseBlender(clip)
    # paths from an old recording (no end_offsets): the clips at their own speed, exactly as clip playback
    for i, empty in enumerate([None, np.zeros(0), np.zeros(0)]):
        ra, ta, _ = a.step([i, i + 1], [0.7, 0.3], False, end_offsets=empty)
        rc, tc, _ = c.step([i, i + 1], [0.7, 0.3], False)
        np.testing.assert_array_equal(ra, rc)
        np.testing.assert_array_equal(ta, tc)
    # with offsets the playhead runs: the playhead ends where the best path's offset puts it in the take
    start = aligned.clips_.start[aligned.graph_.nodes_]
    assert start[4] - start[3] == aligned.hop_  # consecutive clips of the one take
    a.step([3], [1.0], False, end_offsets=np.array([0.0]))
    a.step([4], [1.0], False, end_offsets=np.array([1.0]))  # one frame past clip 4's end: rate 6/5, followed
    np.testing.assert_allclose(a.clock._pos, start[4] + aligned.length - 1 + 1.0)
    a.step([5], [1.0], True, end_offsets=np.array([0.0]))
    assert a.clock._pos is None
