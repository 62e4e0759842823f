"""The spring junction (``junction_tau``): a critically damped offset that matches pose and angular velocity.

The rotations here turn one joint about a fixed axis, where rotation vectors add exactly, so the expected
angles follow from the spring's equation and from constant-velocity clips by hand.
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sparsemocap.model import KNNBaseline, PolynomialBaseline, ReconstructionModel
from sparsemocap.model.blend import Blender, spring_offsets
from sparsemocap.motion import quat

D, HOP = 10, 5
AXIS = np.array([0.0, 0.0, 1.0])


def test_spring_offsets_solve_the_critically_damped_equation():
    # x'' + 2x'/τ + x/τ² = 0, x(0) = x0, x'(0) = v0, integrated numerically (not the closed form)
    tau, x0, v0 = 3.0, np.array([0.4, -0.2, 0.1]), np.array([-0.05, 0.3, 0.0])
    sol = solve_ivp(lambda t, y: np.concatenate([y[3:], -2 * y[3:] / tau - y[:3] / tau**2]), (0, 12),
                    np.concatenate([x0, v0]), t_eval=np.arange(1, 13), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(spring_offsets(x0, v0, tau, 12), sol.y[:3].T, atol=1e-8)


def test_without_a_velocity_the_spring_decays_without_overshoot():
    x = spring_offsets(np.array([0.5, 0.0, -0.3]), np.zeros(3), 2.0, 40)
    assert np.all(x[:, 0] > 0) and np.all(x[:, 2] < 0)  # never crosses zero
    assert np.all(np.diff(np.abs(x[:, 0])) < 0) and abs(x[-1, 0]) < 1e-6


def _clips(angle_at_frame):
    """Clips (n, D, 2, 4): joint 1 at ``angle_at_frame(clip, frame)`` rad about z, root still."""
    n = 8
    rot = np.tile(quat.identity((1, 1, 2)), (n, D, 1, 1))
    for i in range(n):
        rot[i, :, 1] = quat.from_axis_angle(AXIS, np.array([angle_at_frame(i, f) for f in range(D)]))
    return rot, np.zeros((n, D, 3))


def _angles(rotations):
    return quat.to_rotvec(rotations[:, 1])[:, 2]


def _junction(junction_tau, omega_a=0.02, omega_b=0.08):
    """Clip 0 (speed ω_a), then clips 1, 2, … continuing one motion of speed ω_b from the pose shown last."""
    end_a = omega_a * (D - 1)  # the last frame clip 0 plays
    c = end_a - omega_b * (D - HOP - 1)  # clip 1's frame before its played ones is that pose: no pose offset

    def angle(i, f):
        return omega_a * f if i == 0 else c + omega_b * (f + (i - 1) * HOP)

    rot, root = _clips(angle)
    b = Blender(rot, root, HOP, transition_frames=4, junction_tau=junction_tau)
    out = [b.step([0], [1.0], prefix=True)[0]] + [b.step([i], [1.0])[0] for i in range(1, 8)]
    theta = _angles(np.concatenate(out))
    target = np.array([angle(1 + (k - D) // HOP, D - HOP + (k - D) % HOP) for k in range(D, len(theta))])
    return theta, target


def test_the_linear_junction_keeps_the_pose_but_not_the_speed():
    theta, target = _junction(None)
    # no pose offset: clip 1 is played exactly, so the speed jumps from ω_a to ω_b at once
    np.testing.assert_allclose(theta[D:], target, atol=1e-9)
    assert np.diff(theta)[D - 1] == pytest.approx(0.08, abs=1e-9)


def test_the_spring_junction_keeps_the_speed_and_then_plays_the_new_motion():
    tau = 3.6
    theta, target = _junction(tau)
    speed = np.diff(theta)
    # continuous-time speed ω_a at the junction; the first discrete step has moved (1 − e^(−1/τ)) of the way
    assert speed[D - 2] == pytest.approx(0.02, abs=1e-9)
    assert speed[D - 1] == pytest.approx(0.02 + (0.08 - 0.02) * (1 - np.exp(-1 / tau)), abs=1e-6)
    # the spring's acceleration v0·e^(−t/τ)(t/τ² − 2/τ) is largest at t = 0, 2|v0|/τ: at τ 3.6 frames
    # 0.56 of the speed jump (0.06 rad/frame) the linear junction makes in one frame
    assert np.abs(np.diff(speed)).max() < 2 * (0.08 - 0.02) / tau
    # and the velocity offset dies away: after six more hops the new motion is played to within 0.1 mrad
    assert abs(theta[-1] - target[-1]) < 1e-4


def test_a_held_pose_is_left_at_rest():
    rot, root = _clips(lambda i, f: 0.05 * f + 0.3 * i)
    b = Blender(rot, root, HOP, junction_tau=2.0)
    b.step([0], [1.0])
    held = _angles(b.hold()[0])
    # resuming from a hold starts from rest: the velocity to match is zero, not the speed before the stop
    after = _angles(b.step([1], [1.0])[0])
    first_step = after[0] - held[-1]
    tau = 2.0
    x0 = (0.05 * (D - 1)) - (0.05 * (D - HOP - 1) + 0.3)  # pose offset to the held pose
    v0 = 0.0 - 0.05  # rest − the new clip's speed
    x1 = (x0 + (v0 + x0 / tau)) * np.exp(-1 / tau)  # the critically damped solution at t = 1
    assert first_step == pytest.approx(0.05 + x1 - x0, abs=1e-9)


@pytest.mark.parametrize("estimator", [ReconstructionModel, KNNBaseline, PolynomialBaseline])
def test_every_method_refuses_a_non_positive_spring(estimator):
    with pytest.raises(ValueError, match="junction_tau"):
        estimator(junction_tau=0.0)._validate_params()


def test_the_blender_refuses_a_non_positive_spring():
    rot, root = _clips(lambda i, f: 0.0)
    with pytest.raises(ValueError, match="junction_tau must be > 0 frames"):
        Blender(rot, root, HOP, junction_tau=-1.0)
