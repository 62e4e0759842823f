"""The blender's special-purpose quaternion functions against the general ones and closed forms.

``from_yaw``, ``mul_yaw``, ``rotate_yaw`` and ``yaw_split`` claim the general functions'
roundings (their skipped terms are exact zeros), so they are compared for equality;
``slerp_basis``/``slerp_along`` are another formula of slerp, compared to rounding and to
rotations about one axis, whose slerp is known in closed form.
"""

import numpy as np
import pytest

from sparsemocap.motion import quat

Y = np.array([0.0, 1.0, 0.0])


def _random_quats(*shape, seed=0):
    return quat.normalize(np.random.default_rng(seed).normal(size=shape + (4,)))


def test_yaw_is_the_heading_of_the_rotated_forward_axis():
    q = _random_quats(500)
    fwd = quat.rotate(q, np.array([0.0, 0.0, 1.0]))
    np.testing.assert_array_equal(quat.yaw(q), np.arctan2(fwd[:, 0], fwd[:, 2]))
    # a heading θ followed by (applied before) a pitch of less than 90° keeps the heading θ
    theta = np.linspace(-3.0, 3.0, 13)
    pitched = quat.mul(quat.from_axis_angle(Y, theta), quat.from_axis_angle(np.array([1.0, 0, 0]), np.full(13, 0.7)))
    np.testing.assert_allclose(quat.yaw(pitched), theta, atol=1e-12)


def test_yaw_of_a_half_turn_with_signed_zeros_is_plus_pi_as_rotate_gives():
    # w·y + x·z = −0 + −0: without care the heading would be atan2(−0, −1) = −π
    q = np.array([-0.0, 0.0, 1.0, -0.0])
    fwd = quat.rotate(q, np.array([0.0, 0.0, 1.0]))
    assert np.arctan2(fwd[0], fwd[2]) == np.pi
    assert quat.yaw(q) == np.pi


def test_from_yaw_equals_the_general_axis_angle_and_the_closed_form():
    a = np.random.default_rng(1).uniform(-7, 7, (40, 3))
    np.testing.assert_array_equal(quat.from_yaw(a), quat.from_axis_angle(Y, a))
    got = quat.from_yaw(np.pi / 3)
    np.testing.assert_allclose(got, [np.cos(np.pi / 6), 0.0, np.sin(np.pi / 6), 0.0], atol=1e-16)


def test_yaw_products_and_rotations_equal_the_general_ones():
    rng = np.random.default_rng(2)
    yq = quat.from_yaw(rng.uniform(-4, 4, (30, 5)))
    q = _random_quats(30, 5, seed=3)
    v = rng.normal(size=(30, 5, 3))
    np.testing.assert_array_equal(quat.mul_yaw(yq, q), quat.mul(yq, q))
    np.testing.assert_array_equal(quat.mul_yaw(quat.conj(yq), q), quat.mul(quat.conj(yq), q))
    np.testing.assert_array_equal(quat.rotate_yaw(yq, v), quat.rotate(yq, v))
    np.testing.assert_array_equal(quat.rotate_yaw(quat.conj(yq[:, :1]), v), quat.rotate(quat.conj(yq[:, :1]), v))


def test_yaw_split_is_yaw_and_swing_twist_in_one():
    q = _random_quats(7, 6)
    h, yq, rest = quat.yaw_split(q)
    np.testing.assert_array_equal(h, quat.yaw(q))
    want_yaw, want_rest = quat.swing_twist_yaw(q)
    np.testing.assert_array_equal(yq, want_yaw)
    np.testing.assert_array_equal(rest, want_rest)
    np.testing.assert_allclose(quat.mul(yq, rest), q, atol=1e-15)
    np.testing.assert_allclose(quat.yaw(rest), 0.0, atol=1e-14)  # the remainder has no heading


def test_slerp_along_a_basis_equals_slerp():
    a, b = _random_quats(200, seed=4), _random_quats(200, seed=5)
    b[:20] = a[:20]                                              # identical: the result is a
    b[20:40] = -a[20:40]                                         # the same rotation, other sign
    b[40:60] = quat.normalize(a[40:60] + 1e-9 * _random_quats(20, seed=6))  # nearly equal
    v, theta = quat.slerp_basis(a, b)
    assert v.shape == a.shape and theta.shape == a.shape[:-1] + (1,)
    # orthogonal where the arc is not at rounding level (within rounding of ±a, v's weight sin(tθ) is)
    apart = theta[:, 0] > 1e-6
    assert apart.sum() == 140
    sin = np.sin(theta[apart, 0])
    assert np.all(np.abs((v * a).sum(axis=-1)[apart]) <= 1e-15 / sin)
    np.testing.assert_allclose(np.linalg.norm(v[apart], axis=-1), 1.0, atol=1e-15)
    np.testing.assert_array_less(theta[:40], 1e-15)
    for t in (0.0, 0.3, 0.5, 0.9, 1.0):
        np.testing.assert_allclose(quat.slerp_along(a, v, theta, np.full(200, t)), quat.slerp(a, b, np.full(200, t)),
                                   atol=2e-15)
    # t broadcasts with the leading shape, as slerp's does
    tt = np.array([[0.25], [0.75]])
    got = quat.slerp_along(a[:5], v[:5], theta[:5], tt)
    assert got.shape == (2, 5, 4)
    np.testing.assert_allclose(got[1], quat.slerp(a[:5], b[:5], np.full(5, 0.75)), atol=2e-15)


def test_slerp_along_one_axis_turns_by_the_fraction_of_the_angle():
    # from a rotation by α to one by β about the same axis (β − α < π): the rotation by α + t(β − α)
    x = np.array([0.3, -0.4, 0.866])
    alpha, beta = np.array([0.2, -1.0, 2.5]), np.array([1.9, 1.5, -3.0])  # the last pair is shorter the other way
    a, b = quat.from_axis_angle(x, alpha), quat.from_axis_angle(x, beta)
    v, theta = quat.slerp_basis(a, b)
    end = beta.copy()
    end[2] += 2 * np.pi
    for t in (0.0, 0.25, 0.6, 1.0):
        got = quat.slerp_along(a, v, theta, np.full(3, t))
        want = quat.from_axis_angle(x, alpha + t * (end - alpha))
        np.testing.assert_allclose(quat.angle_between(got, want), 0.0, atol=1e-7)
        np.testing.assert_allclose(np.abs((got * want).sum(axis=-1)), 1.0, atol=1e-15)


def test_slerp_from_identity_is_the_basis_slerp_from_the_identity():
    q = _random_quats(40, seed=8)
    q[:5] = quat.IDENTITY                      # no rotation: every fraction is the identity
    q[5:10] *= -1.0                            # the other sign of a rotation: the same fractions
    t = np.array([[0.9], [0.5], [0.1], [0.0]])
    v, theta = quat.slerp_basis(quat.IDENTITY, q)
    got = quat.slerp_from_identity(q, t)
    assert got.shape == (4, 40, 4)
    np.testing.assert_array_equal(got, quat.slerp_along(quat.IDENTITY, v, theta, t))
    np.testing.assert_allclose(got, quat.slerp(quat.identity((4, 40)), np.broadcast_to(q, (4, 40, 4)),
                                               np.broadcast_to(t, (4, 40))), atol=2e-15)
    np.testing.assert_array_equal(got[:, :5], np.broadcast_to(quat.IDENTITY, (4, 5, 4)))
    # the fraction t of a rotation by α about an axis is the rotation by tα
    a = quat.from_axis_angle(np.array([0.0, 0.6, 0.8]), np.array([2.0]))
    np.testing.assert_allclose(quat.slerp_from_identity(a, t)[:, 0],
                               quat.from_axis_angle(np.array([0.0, 0.6, 0.8]), 2.0 * t[:, 0]), atol=1e-15)


def test_shared_weights_fast_path_equals_the_per_element_path():
    q = _random_quats(3, 6, 31, seed=7)
    for w in (np.array([0.5, 0.3, 0.2]), np.array([0.2, 0.8]), np.array([1.0])):
        qq = q[: len(w)]
        per_element = np.broadcast_to(w[:, None, None], qq.shape[:-1]).copy()  # takes the general path
        np.testing.assert_array_equal(quat.weighted_mean(qq, w), quat.weighted_mean(qq, per_element))
        # the same blend along another axis (no fast path) agrees too
        np.testing.assert_array_equal(quat.weighted_mean(np.moveaxis(qq, 0, 1), w, axis=1), quat.weighted_mean(qq, w))


@pytest.mark.parametrize("w", [[0.5, np.nan, 0.5], [-0.1, 0.6, 0.5]])
def test_shared_weights_fast_path_refuses_bad_weights(w):
    with pytest.raises(ValueError, match="blend weights must be non-negative with a positive sum"):
        quat.weighted_mean(_random_quats(3, 4), np.array(w))
