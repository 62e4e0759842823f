"""Re-performances: smooth time warp within the tempo band, re-strapped mountings."""

import numpy as np
import pytest

from sparsemocap.eval.takes import jitter_sites, smooth_tempo, time_warp
from sparsemocap.motion import Motion, Skeleton, quat
from sparsemocap.sensors.sites import DEFAULT_SITES


def _line_motion(n=600, fps=120.0):
    """A two-joint body whose root moves 1 m/s along x and whose joint turns 1 rad/s about y."""
    sk = Skeleton(["root", "arm"], [-1, 0], [[0, 0, 0], [0.3, 0, 0]], kind="asf")
    t = np.arange(n) / fps
    root = np.stack([t, np.zeros(n), np.zeros(n)], axis=1)
    rot = quat.identity((n, 2))
    rot[:, 1] = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), t)
    return Motion(sk, root, rot, fps, name="line")


def test_tempo_curve_stays_in_band_and_varies():
    t, tempo = smooth_tempo(5.0, 0.85, 1.15, seed=3)
    assert tempo.min() >= 0.85 - 1e-12 and tempo.max() <= 1.15 + 1e-12
    assert tempo.max() - tempo.min() > 0.15          # it really varies
    assert np.abs(np.diff(tempo)).max() < 0.01       # smoothly: < 1 % per frame at 120 fps


def test_time_warp_plays_the_source_at_the_tempo():
    m = _line_motion()
    w = time_warp(m, 0.85, 1.15, seed=1)
    assert w.fps == m.fps and w.skeleton is m.skeleton
    speed = np.diff(w.root_translation[:, 0]) * w.fps  # source seconds per output second = tempo
    assert speed.min() > 0.85 - 1e-6 and speed.max() < 1.15 + 1e-6 and speed.max() - speed.min() > 0.1
    # source time (root x) and the joint angle stay consistent: the same source instant everywhere
    ang = quat.to_rotvec(w.rotations[:, 1])[:, 1]
    np.testing.assert_allclose(np.unwrap(ang), w.root_translation[:, 0], atol=1e-6)
    # the whole source is played, not more
    assert w.root_translation[-1, 0] <= m.root_translation[-1, 0] + 1e-9
    assert w.root_translation[-1, 0] > m.root_translation[-1, 0] - 1.2 / m.fps
    assert w.meta["time_warp"]["frames_in"] == m.n_frames


def test_jitter_sites_turns_each_mounting_by_a_few_degrees(shared_data):
    from sparsemocap.motion import load_motion

    sk = load_motion(shared_data / "cmu/02/02_01.amc").skeleton
    jittered = jitter_sites(DEFAULT_SITES, sk, 5.0, seed=2)
    assert [s.name for s in jittered] == [s.name for s in DEFAULT_SITES]
    angles = []
    for a, b in zip(DEFAULT_SITES, jittered):
        ja, oa, ma = a.resolve(sk)
        jb, ob, mb = b.resolve(sk)
        assert ja == jb and np.allclose(oa, ob)
        angles.append(np.degrees(quat.angle_between(ma, mb)))
    assert all(0.1 < x < 30.0 for x in angles), angles
    assert jitter_sites(DEFAULT_SITES, sk, 5.0, seed=2)[0].mounting == jittered[0].mounting  # seeded
    with pytest.raises(KeyError):
        jitter_sites(DEFAULT_SITES, Skeleton(["hip"], [-1], [[0, 0, 0]], kind="bvh"), 5.0)


def test_lowpass_motion_keeps_slow_motion_and_removes_marker_jitter():
    from sparsemocap.sensors.filters import lowpass_motion

    # root: a 1 Hz sway plus 25 Hz "marker jitter" at 60 fps; the zero-phase 4th-order Butterworth at 8 Hz,
    # run forward and backward, passes |H|^2 = 1 / (1 + (f / 8)^8): 1 - 4e-8 at 1 Hz, 1.1e-4 at 25 Hz
    fps, n = 60.0, 600
    t = np.arange(n) / fps
    m = _line_motion(n, fps)
    slow, fast = 0.05 * np.sin(2 * np.pi * 1.0 * t), 0.002 * np.sin(2 * np.pi * 25.0 * t)
    m.root_translation[:, 2] = slow + fast
    assert lowpass_motion(m, None) is m
    f = lowpass_motion(m, 8.0)
    inner = slice(120, n - 120)  # away from the padded ends
    np.testing.assert_allclose(f.root_translation[inner, 2], slow[inner], atol=0.002 * 2e-4 + 0.05 * 1e-6)
    # the joint's constant-rate turn (0 Hz content plus a ramp) is kept; every rotation stays a unit quaternion
    np.testing.assert_allclose(np.linalg.norm(f.rotations, axis=-1), 1.0, atol=1e-12)
    assert np.max(quat.angle_between(f.rotations[inner, 1], m.rotations[inner, 1])) < 1e-3
    assert f.meta["pose_cutoff_hz"] == 8.0 and f.n_frames == m.n_frames and f.fps == fps


def test_make_take_filters_the_poses_it_trains_on_not_the_truth_nor_the_sensors(shared_data):
    from sparsemocap.eval.takes import make_take
    from sparsemocap.sensors.filters import lowpass_motion

    raw = make_take("02_01", category="walking", seed=1, data_root=shared_data, frames=240)
    smooth = make_take("02_01", category="walking", seed=1, data_root=shared_data, frames=240, pose_cutoff_hz=8.0)
    np.testing.assert_array_equal(smooth.canonical, raw.canonical)
    np.testing.assert_array_equal(smooth.truth.rotations, raw.truth.rotations)
    np.testing.assert_array_equal(smooth.sensors, raw.sensors)
    expected = lowpass_motion(raw.truth, 8.0)  # the truth is the motion at the model rate, as captured
    np.testing.assert_allclose(smooth.take.rotations, expected.rotations, atol=1e-12)
    np.testing.assert_allclose(smooth.take.root_translation, expected.root_translation, atol=1e-12)
    assert not np.allclose(smooth.take.rotations, raw.take.rotations, atol=1e-4)
    assert smooth.info["pose_cutoff_hz"] == 8.0 and "pose_cutoff_hz" not in raw.info
