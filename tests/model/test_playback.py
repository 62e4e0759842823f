"""Playback timing: tempo-adaptive ("aligned") playback of the decoded clips.

Expected values are worked out by hand from the clip layout (clip c of a take starts
at frame c·hop) and from motions that are linear in time.
"""

import numpy as np
import pytest
from synth import make_take

from sparsemocap.model import ReconstructionModel, load_model, save_model
from sparsemocap.model.blend import (AlignedBlender, Blender, PlaybackClock, TakeFrames, fractional_nearest,
                                    phase_offsets)
from sparsemocap.motion import quat

X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])


def _clips_of(values, D, hop):
    """Clips (n, D, ...) cut from per-frame ``values`` of one take, and their starts."""
    starts = np.arange(0, len(values) - D + 1, hop)
    return np.stack([values[s : s + D] for s in starts]), starts


def test_take_frames_rebuild_each_take_from_its_overlapping_clips():
    a, sa = _clips_of(np.arange(20.0), 10, 5)         # take 0: frames 0..19, clips at 0, 5, 10
    b, sb = _clips_of(100 + np.arange(14.0), 10, 4)   # take 1: frames 0..13, clips at 0, 4
    tf = TakeFrames(np.concatenate([a, b]), np.r_[[0] * len(sa), [1] * len(sb)], np.r_[sa, sb])
    np.testing.assert_array_equal(tf.length, [20, 14])
    np.testing.assert_array_equal(tf.frames, np.r_[np.arange(20.0), 100 + np.arange(14.0)])
    i0, i1, w = tf.index(np.array([0, 1]), np.array([[3.25, 19.0, 25.0], [0.5, -2.0, 13.0]]))
    # values are the frame numbers, so interpolating them gives the (clamped) positions back
    got = (1 - w) * tf.frames[i0] + w * tf.frames[i1]
    np.testing.assert_allclose(got, [[3.25, 19.0, 19.0], [100.5, 100.0, 113.0]])
    wins, inside = tf.windows(0, np.array([-1, 0, 10, 11]), 10)
    np.testing.assert_array_equal(inside, [False, True, True, False])
    np.testing.assert_array_equal(wins[:, 0], [0.0, 10.0])


def test_fractional_nearest_projects_onto_the_segments_beside_the_best_point():
    line = np.arange(6.0)[:, None] * np.array([[1.0, 2.0, 0.0]])           # points k·v
    off = np.array([0.0, 0.0, 0.7])                                         # perpendicular to v
    assert fractional_nearest(line, 2.3 * line[1] + off) == pytest.approx(2.3)
    assert fractional_nearest(line, 2.8 * line[1]) == pytest.approx(2.8)    # nearest row 3, refined backwards
    assert fractional_nearest(line, line[4]) == 4.0                         # an exact match stays whole
    assert fractional_nearest(line, -1.0 * line[1]) == 0.0                  # beyond the end: the end
    line[2] = np.nan
    # row 2 ignored: the nearest is row 3, with no segment back toward 2 (and x lies behind 3 on the way to 4)
    assert fractional_nearest(line, 2.2 * line[1]) == pytest.approx(3.0)


def test_clock_at_the_exemplar_tempo_plays_consecutive_frames():
    c = PlaybackClock(length=10, hop=5)
    np.testing.assert_allclose(c.advance(0, 0, 0.0, n_frames=10), np.arange(10.0))  # first window: a whole clip
    # the natural successor (start 5) ends at take frame 14: its clip frames 4..9 follow on
    np.testing.assert_allclose(c.advance(0, 5, 0.0), np.arange(4.0, 10.0))


def test_clock_at_tempo_1_2_plays_the_analytic_positions():
    c = PlaybackClock(length=10, hop=5)
    c.advance(0, 0, 0.0)  # ends at take frame 9
    # the next window ends one frame past the successor clip's end (take frame 15): 6 take frames in 5
    # output frames, a rate of 1.2, so take frames 9 + 1.2·k, k = 0..5, i.e. clip frames 4 + 1.2·k
    np.testing.assert_allclose(c.advance(0, 5, 1.0), 4.0 + 1.2 * np.arange(6))
    # and at 0.8 from there (take frame 15 + 4 = 19 = clip 10's frame 9): 15 + 0.8·k
    np.testing.assert_allclose(c.advance(0, 10, 0.0), 5.0 + 0.8 * np.arange(6))


def test_clock_restarts_at_rate_one_on_another_take_or_a_jump():
    c = PlaybackClock(length=10, hop=5, rate_range=(0.5, 2.0))
    c.advance(0, 0, 0.0)
    np.testing.assert_allclose(c.advance(1, 20, 0.5), np.arange(4.0, 10.0) + 0.5)  # another take
    np.testing.assert_allclose(c.advance(1, 50, 0.0), np.arange(4.0, 10.0))        # 30.5 frames ahead in 5
    np.testing.assert_allclose(c.advance(1, 40, 0.0), np.arange(4.0, 10.0))        # backwards


def _linear_take(n, rate_angle=0.01, speed=1.2, heading=0.4, fps=60.0):
    """Joint 1 turns by ``rate_angle`` rad per frame about X; the root walks straight at ``speed`` m/s."""
    rot = quat.identity((n, 3))
    rot[:, 0] = quat.from_axis_angle(Y, np.full(n, heading))
    rot[:, 1] = quat.from_axis_angle(X, rate_angle * np.arange(n))
    fwd = quat.rotate(rot[0, 0], np.array([0.0, 0.0, 1.0]))
    root = np.array([1.0, 0.9, -2.0]) + np.arange(n)[:, None] * speed / fps * fwd
    return rot, root


def _aligned_blender(rot, root, D=10, hop=5):
    R, starts = _clips_of(rot, D, hop)
    T, _ = _clips_of(root, D, hop)
    take = np.zeros(len(starts), dtype=int)
    b = AlignedBlender(R, T, hop, take=take, start=starts, take_rotations=TakeFrames(R, take, starts),
                       take_root=TakeFrames(T, take, starts))
    return b, R, T


def test_natural_successors_played_at_whole_frames_reproduce_the_training_frames():
    rot, root = _linear_take(40)
    b, R, T = _aligned_blender(rot, root)
    native = Blender(R, T, 5)
    out, ref = [], []
    for c in range(len(R)):  # clips 0..6 cover frames 0..39
        first = c == 0
        frames = np.arange(10.0)[None] if first else np.arange(4.0, 10.0)[None]
        out.append(b.step_at([c], [1.0], frames, prefix=first))
        ref.append(native.step([c], [1.0], prefix=first))
    got_rot = np.concatenate([o[0] for o in out])
    got_root = np.concatenate([o[1] for o in out])
    np.testing.assert_allclose(got_rot, rot, atol=1e-12)
    np.testing.assert_allclose(got_root, root, atol=1e-12)  # the first clip's own position and heading
    np.testing.assert_allclose(got_rot, np.concatenate([o[0] for o in ref]), atol=1e-12)


def test_a_tempo_of_1_2_plays_the_interpolated_training_frames():
    rate_angle, speed, fps = 0.01, 1.2, 60.0
    rot, root = _linear_take(40, rate_angle, speed, fps=fps)
    b, _, _ = _aligned_blender(rot, root)
    b.step_at([0], [1.0], np.arange(10.0)[None], prefix=True)
    r, t = b.step_at([1], [1.0], (4.0 + 1.2 * np.arange(6))[None])  # clip 1 = take frames 5..14
    # played frame k is take frame 9 + 1.2·k: joint 1 at 0.01·(9 + 1.2 k) rad, the root 1.2× as fast
    np.testing.assert_allclose(quat.angle(r[:, 1]), rate_angle * (9.0 + 1.2 * np.arange(1, 6)), atol=1e-12)
    steps = np.linalg.norm(np.diff(np.vstack([root[9], t]), axis=0), axis=1)
    np.testing.assert_allclose(steps, 1.2 * speed / fps, atol=1e-12)
    np.testing.assert_allclose(quat.yaw(r[:, 0]), 0.4, atol=1e-12)


def test_phase_offsets_find_a_fractional_shift_of_the_window():
    # sensor channels linear in time: a window shifted by δ − δ0 differs by a constant per channel,
    # so the squared distance is exactly quadratic in δ and the parabola's vertex is δ0
    rng = np.random.default_rng(0)
    slope, icpt = rng.standard_normal((2, 6)), rng.standard_normal((2, 6))
    S = icpt + np.arange(40.0)[:, None, None] * slope
    clips, starts = _clips_of(S, 10, 5)
    tf = TakeFrames(clips, np.zeros(len(starts), dtype=int), starts)
    flat = lambda w: w.reshape(len(w), -1)  # noqa: E731 - features = the raw window
    # the observed window starts at take frame 17.4: 2.4 after clip 3 (start 15), 2.6 before clip 4 (start 20)
    obs = icpt + (17.4 + np.arange(10.0))[:, None, None] * slope
    got = phase_offsets(flat, tf, obs, np.array([0, 0]), np.array([15, 20]), search=5)
    np.testing.assert_allclose(got, [2.4, -2.6], atol=1e-9)


@pytest.fixture(scope="module")
def walk():
    return make_take("w", "walk", 360, 1.0)


def test_aligned_model_reproduces_its_own_training_take(walk):
    m = ReconstructionModel(start="uniform", emission="feature", playback="aligned").fit([walk])
    rot, root = m.reconstruct(walk.sensors[30:150])
    # on its own training sensors every window aligns at offset 0: playback is the training frames
    np.testing.assert_allclose(rot, walk.rotations[30:150], atol=1e-9)
    np.testing.assert_allclose(root - root[0], walk.root_translation[30:150] - walk.root_translation[30], atol=1e-9)


def test_windows_every_6_frames_are_played_at_1_2_training_frames_per_frame():
    # one slow swing (0.15 Hz over 6 s): no two phases of the take look alike, so the decoder follows it
    ex = make_take("slow", "walk", 360, 0.15)
    m = ReconstructionModel(start="uniform", emission="feature", playback="aligned", n_paths=1).fit([ex])
    dec = m.decoder()
    # the training take's own windows, but one every 6 frames against the output's 5: a 1.2× performance.
    # Each window then aligns exactly (it is a training window), so output frame j ≥ 9 shows take frame
    # 9 + 1.2·(j − 9) (window i ends at output frame 5i + 9 and take frame 6i + 9)
    out = [dec.push(ex.sensors[0:10], prefix=True)[0]]
    out += [dec.push(ex.sensors[6 * i : 6 * i + 10])[0] for i in range(1, 40)]
    rot = np.concatenate(out)
    j = np.arange(len(rot))
    x = np.where(j < 9, j, 9 + 1.2 * (j - 9))
    i0 = np.floor(x).astype(int)
    want = quat.slerp(ex.rotations[i0], ex.rotations[i0 + 1], np.broadcast_to((x - i0)[:, None], (len(x), 5)))
    np.testing.assert_allclose(quat.angle_between(rot[:, 1:], want[:, 1:]), 0.0, atol=1e-6)
    clip = ReconstructionModel(start="uniform", emission="feature", n_paths=1).fit([ex]).decoder()
    played = np.concatenate([clip.push(ex.sensors[0:10], prefix=True)[0]]
                            + [clip.push(ex.sensors[6 * i : 6 * i + 10])[0] for i in range(1, 40)])
    # the thesis's playback at the clips' own speed falls behind within each hop
    assert quat.angle_between(played[:, 1:], want[:, 1:]).max() > 1e-3


def test_playback_parameter_is_checked_and_saved(tmp_path, walk):
    with pytest.raises(ValueError, match="The 'playback' parameter of ReconstructionModel must be"):
        ReconstructionModel(playback="fast").fit([walk])
    m = ReconstructionModel(start="uniform", emission="feature", playback="aligned").fit([walk])
    back = load_model(save_model(tmp_path / "m.smc", m))
    assert back.playback == "aligned"
    s = walk.sensors[:90]
    for a, b in zip(m.reconstruct(s), back.reconstruct(s)):
        np.testing.assert_array_equal(a, b)


def test_a_stop_restarts_the_playhead_at_rate_one(walk):
    m = ReconstructionModel(start="uniform", emission="feature", playback="aligned").fit([walk])
    dec = m.decoder()
    dec.push(walk.sensors[0:10], prefix=True)
    dec.push(walk.sensors[5:15])
    still = np.zeros_like(walk.sensors[0:10])
    still[..., 1] = 9.81
    for _ in range(8):  # enough windows to flush the moving frames from the gyro history
        hr, _ = dec.push(still)
    assert dec.stopped and dec.clock._pos is None
    np.testing.assert_allclose(hr, np.broadcast_to(hr[:1], hr.shape))
    rot, _ = dec.push(walk.sensors[100:110])
    assert rot.shape == (5, 5, 4) and np.isfinite(rot).all()
