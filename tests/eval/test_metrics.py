"""Metric functions on hand-computed cases."""

import numpy as np
import pytest

from sparsemocap.eval import metrics
from sparsemocap.motion import CANONICAL_NAMES, quat


def _pose(rng, F=6):
    """Random canonical-like poses with the hips left/right of the root."""
    p = rng.normal(scale=0.3, size=(F, len(CANONICAL_NAMES), 3))
    p[:, 0] = rng.normal(size=(F, 3))
    p[:, metrics.LEFT_HIP] = p[:, 0] + [0.1, -0.1, 0.02]
    p[:, metrics.RIGHT_HIP] = p[:, 0] + [-0.1, -0.1, 0.0]
    return p


def test_offset_of_one_cm_on_every_coordinate_is_one_cm_rms():
    true = _pose(np.random.default_rng(0))
    pred = true + 0.01
    assert metrics.rms_cm(pred, true) == pytest.approx(1.0)
    np.testing.assert_allclose(metrics.rms_per_frame_cm(pred, true), 1.0)
    # a common offset is no pose error once root-relative
    assert metrics.rms_cm(pred, true, root=0) == pytest.approx(0.0, abs=1e-12)
    assert metrics.mpjpe_cm(pred, true) == pytest.approx(0.0, abs=1e-12)


def test_rms_and_mpjpe_of_one_displaced_joint_by_hand():
    true = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]])
    pred = np.array([[[0.0, 0.0, 0.0], [1.0, 0.03, 0.04]]])
    # local coordinates of the one non-root joint differ by (0, 3, 4) cm: sqrt((9 + 16) / 3) cm RMS, 5 cm distance
    assert metrics.rms_cm(pred, true, root=0) == pytest.approx(np.sqrt(25.0 / 3.0))
    assert metrics.mpjpe_cm(pred, true) == pytest.approx(5.0)
    # eq. 25 per frame is averaged over frames: a second, perfect frame halves the mean
    t2 = np.concatenate([true, true])
    p2 = np.concatenate([pred, true])
    np.testing.assert_allclose(metrics.rms_per_frame_cm(p2, t2, root=0), [np.sqrt(25.0 / 3.0), 0.0])
    assert metrics.rms_cm(p2, t2, root=0) == pytest.approx(np.sqrt(25.0 / 3.0) / 2)


def test_heading_from_hips_angles():
    p = np.zeros((2, len(CANONICAL_NAMES), 3))
    p[0, metrics.LEFT_HIP] = [1.0, 0, 0]     # hip line along +x: heading 0
    p[1, metrics.LEFT_HIP] = [0, 0, -1.0]    # +x turned +90 deg about +y goes to -z
    np.testing.assert_allclose(metrics.heading_from_hips(p), [0.0, np.pi / 2], atol=1e-12)


def test_pure_yaw_rotation_has_zero_heading_free_error():
    true = _pose(np.random.default_rng(1))
    q = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.deg2rad(40.0))
    pred = true[:, :1] + quat.rotate(q, true - true[:, :1])  # turned about each frame's root
    assert metrics.rms_cm(pred, true, root=0) > 5.0
    assert metrics.rms_heading_free_cm(pred, true, root=0) == pytest.approx(0.0, abs=1e-9)


def test_heading_free_does_not_remove_tilt():
    true = _pose(np.random.default_rng(2))
    q = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.deg2rad(30.0))  # pitch, not yaw
    pred = true[:, :1] + quat.rotate(q, true - true[:, :1])
    assert metrics.rms_heading_free_cm(pred, true, root=0) > 1.0


def test_explicit_yaw_is_used():
    true = _pose(np.random.default_rng(3))
    q = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), 0.5)
    pred = quat.rotate(q, true)  # about the origin
    F = len(true)
    assert metrics.rms_heading_free_cm(pred, true, yaw_pred=np.full(F, 0.5), yaw_true=np.zeros(F)) == pytest.approx(0.0, abs=1e-9)


def test_jitter_of_polynomial_trajectories():
    f = np.arange(10.0)
    cubic = np.zeros((10, 1, 3))
    cubic[:, 0, 0] = f**3           # third difference of f^3 is 6 everywhere
    quad = np.zeros((10, 1, 3))
    quad[:, 0, 1] = 5 * f**2 + f    # third difference 0
    np.testing.assert_allclose(metrics.jitter(cubic, root=None), 6.0)
    np.testing.assert_allclose(metrics.jitter(quad, root=None), 0.0, atol=1e-9)
    assert metrics.jitter_ratio(2 * cubic, cubic, root=None) == pytest.approx(2.0)
    assert metrics.jitter_ratio(cubic + quad, cubic, root=None) == pytest.approx(1.0)


def test_shape_mismatch_is_refused():
    with pytest.raises(ValueError, match=r"\(F, K, 3\)"):
        metrics.rms_cm(np.zeros((3, 4, 3)), np.zeros((3, 5, 3)))


def test_oracle_finds_the_training_pose_whatever_its_heading():
    from sparsemocap.eval.methods import oracle_pose

    rng = np.random.default_rng(4)
    train = _pose(rng, F=30)
    train = train - train[:, :1]
    pick = np.array([3, 17, 17, 25])
    q = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.array([0.3, -1.0, 2.0, 0.0]))
    truth = quat.rotate(q[:, None, :], train[pick]) + rng.normal(size=(4, 1, 3))  # turned and moved
    got = oracle_pose([train], truth)
    np.testing.assert_allclose(got, truth - truth[:, :1], atol=1e-9)


def test_a_per_group_oracle_takes_each_group_from_its_own_nearest_frame():
    """Truth = the upper joints of training frame 3 and the lower joints of frame 17 (same heading): the
    per-group search rebuilds it exactly; the whole-pose search must take one frame and cannot."""
    from sparsemocap.eval.methods import oracle_pose

    rng = np.random.default_rng(6)
    train = _pose(rng, F=30)
    train = train - train[:, :1]
    K = train.shape[1]
    lower = np.array([0, metrics.LEFT_HIP, metrics.RIGHT_HIP])  # the hips carry the heading: the same in both
    upper = np.setdiff1d(np.arange(K), lower)
    train[17, lower] = train[3, lower]
    truth = train[3].copy()
    truth[upper[: len(upper) // 2]] = train[17, upper[: len(upper) // 2]]
    groups = [np.concatenate([lower, upper[len(upper) // 2:]]), upper[: len(upper) // 2]]
    np.testing.assert_allclose(oracle_pose([train], truth[None], groups=groups)[0], truth, atol=1e-9)
    assert metrics.rms_cm(oracle_pose([train], truth[None]), truth[None], root=0) > 0.1


def test_heading_alignment_removes_one_constant_turn_only():
    rng = np.random.default_rng(5)
    true = _pose(rng, F=20)
    turn = np.deg2rad(np.where(np.arange(20) < 10, 50.0, 80.0))  # 50 deg off, drifting to 80 after frame 10
    q = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), turn)
    pred = true[:, :1] + quat.rotate(q[:, None, :], true - true[:, :1])
    aligned = metrics.align_heading(pred, true, frames=10)
    np.testing.assert_allclose(aligned[:10], true[:10], atol=1e-9)           # the start facing is reset
    assert metrics.rms_cm(aligned[10:], true[10:], root=0) > 1.0               # later drift (30 deg) still counts
    np.testing.assert_allclose(metrics.align_heading(pred, true, frames=0), pred)
    # over the whole take: for one pose held, half the frames at +50 and half at +80 deg, the best
    # single turn is the midpoint, -65 deg
    held = np.repeat(true[:1], 20, axis=0)
    pred = held[:, :1] + quat.rotate(q[:, None, :], held - held[:, :1])
    true = held
    whole = metrics.align_heading(pred, true)
    err = np.degrees(metrics.heading_from_hips(whole) - metrics.heading_from_hips(true))
    np.testing.assert_allclose(np.abs(err), 15.0, atol=1e-6)
    # and it never increases the error
    noisy = pred + rng.normal(scale=0.05, size=pred.shape)
    assert metrics.rms_cm(metrics.align_heading(noisy, true), true, root=0) <= metrics.rms_cm(noisy, true, root=0)
