"""quat.weighted_mean (closed forms for n ≤ 3 paths) against independent references.

References: numpy's eigh of the explicit 4×4 matrix Σ w_i q_i q_iᵀ built here
term by term; for rotations about one axis, the circular mean of their angles
(the principal eigenvector of Σ w_i q_i q_iᵀ for q_i = (cos θ_i/2, sin θ_i/2·n)
is the rotation by atan2(Σ w_i sin θ_i, Σ w_i cos θ_i)); the slerp midpoint.
"""

import numpy as np
import pytest

from sparsemocap.motion import quat

RNG = np.random.default_rng(7)


def _random_quats(*shape):
    q = RNG.normal(size=shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _reference(q, w):
    """Mean of q (n, 4) with weights w (n,) by eigh of the explicit matrix; hemisphere of the heaviest input.

    Also returns the relative gap (λ₁ − λ₂)/λ₁ that bounds how well the mean is defined.
    """
    m = np.zeros((4, 4))
    for qi, wi in zip(q, w):
        m += wi * np.outer(qi, qi)
    vals, vecs = np.linalg.eigh(m)
    mean = vecs[:, -1]
    if mean @ q[int(np.argmax(w))] < 0:
        mean = -mean
    return mean, (vals[-1] - vals[-2]) / vals[-1]


def _distance(a, b):
    """Distance between two rotations' quaternions, sign-free (arccos-based angles resolve only ~1e-8 near 0)."""
    return min(np.linalg.norm(a - b), np.linalg.norm(a + b))


def _about_y(angles):
    return quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.asarray(angles, float))


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_matches_eigh_of_the_explicit_matrix_on_random_inputs(n):
    q = _random_quats(400, n)
    q *= RNG.choice([-1.0, 1.0], size=(400, n, 1))  # q and −q are the same rotation
    w = RNG.uniform(0.0, 1.0, size=(400, n))
    got = quat.weighted_mean(q, w, axis=1)
    for k in range(400):
        ref, gap = _reference(q[k], w[k])
        if gap > 1e-5:  # a nearly repeated top eigenvalue leaves the mean ill-defined for every method
            assert np.abs(got[k] - ref).max() <= 1e-9, (k, gap)


@pytest.mark.parametrize("n", [2, 3])
def test_error_is_bounded_by_rounding_over_the_eigenvalue_gap(n):
    # the tested accuracy bound of the closed forms: |mean − eigh's| ≤ 1e-14 / relative gap (seen: ≤ 1.2e-15 / gap)
    q = _random_quats(20000, n) * RNG.choice([-1.0, 1.0], size=(20000, n, 1))
    w = RNG.uniform(0.0, 1.0, size=(20000, n))
    got = quat.weighted_mean(q, w, axis=1)
    m = np.einsum("bn,bni,bnj->bij", w, q, q)
    vals, vecs = np.linalg.eigh(m)
    ref = vecs[..., -1]
    heaviest = q[np.arange(20000), np.argmax(w, axis=1)]
    ref *= np.sign(np.sum(ref * heaviest, axis=1))[:, None]
    gap = (vals[:, -1] - vals[:, -2]) / vals[:, -1]
    err = np.abs(got - ref).max(axis=1)
    assert np.all(err <= 1e-14 / gap + 1e-15)


@pytest.mark.parametrize("angles, weights", [
    ([0.3, 1.1], [0.5, 0.5]),
    ([0.3, 1.1], [0.9, 0.1]),
    ([-2.0, 2.5], [0.4, 0.6]),  # across ±π: the short way round
    ([0.3, 1.1, -0.4], [0.2, 0.5, 0.3]),
    ([2.9, -2.9, 3.1], [1.0, 2.0, 0.5]),
    ([0.1, 0.2, 0.3, 0.4, 0.5], [1, 2, 3, 4, 5]),  # n > 3: the eigh fallback
])
def test_rotations_about_one_axis_average_to_the_circular_mean_angle(angles, weights):
    angles, weights = np.array(angles), np.array(weights, float)
    expected = np.arctan2(weights @ np.sin(angles), weights @ np.cos(angles))
    q = _about_y(angles) * np.where(np.arange(len(angles)) % 2, -1.0, 1.0)[:, None]  # alternate signs
    got = quat.weighted_mean(q, weights)
    assert _distance(got, _about_y(expected)) < 1e-12
    assert got @ q[int(np.argmax(weights))] > 0  # the heaviest input's hemisphere


def test_equal_weights_of_two_rotations_give_the_slerp_midpoint():
    a, b = _random_quats(2)
    for sa, sb in [(1, 1), (1, -1), (-1, 1)]:
        got = quat.weighted_mean(np.stack([sa * a, sb * b]), np.array([0.5, 0.5]))
        mid = quat.slerp(a, b, 0.5)
        assert np.abs(np.abs(got @ mid) - 1.0) < 1e-12
        assert got @ (sa * a) > 0  # equal weights: the first is the heaviest


def test_identical_and_zero_weight_inputs():
    q = _random_quats(1)[0]
    other = _random_quats(2)
    # identical rotations, signs mixed: the mean is that rotation, with the heaviest's sign
    for w in ([0.2, 0.3, 0.5], [1.0, 1.0, 1.0], [0.4, 0.6]):
        stack = np.stack([q, -q, q][: len(w)])
        got = quat.weighted_mean(stack, np.array(w))
        assert np.abs(got - stack[int(np.argmax(w))]).max() < 1e-12
    # a zero weight removes its input
    pair = quat.weighted_mean(np.stack([q, other[0]]), np.array([0.3, 0.7]))
    triple = quat.weighted_mean(np.stack([q, other[0], other[1]]), np.array([0.3, 0.7, 0.0]))
    assert np.abs(triple - pair).max() < 1e-12
    # one nonzero weight: that input itself
    only = quat.weighted_mean(np.stack([other[0], -q, other[1]]), np.array([0.0, 2.0, 0.0]))
    assert np.abs(only - (-q)).max() < 1e-12


@pytest.mark.parametrize("n", [2, 3])
def test_near_antipodal_inputs_are_one_rotation(n):
    q = _random_quats(1)[0]
    near = -q + 1e-9 * RNG.normal(size=4)
    near /= np.linalg.norm(near)
    stack = np.stack([q, near, q][:n])
    w = np.array([0.3, 0.7, 0.2][:n])
    got = quat.weighted_mean(stack, w)
    assert _distance(got, q) < 1e-8
    assert got @ near > 0  # near carries the largest weight


def test_per_element_weights_along_an_inner_axis():
    q = _random_quats(5, 3, 7)  # average over axis 1
    w = RNG.uniform(0.1, 1.0, size=(5, 3, 7))
    got = quat.weighted_mean(q, w, axis=1)
    assert got.shape == (5, 7, 4)
    assert np.allclose(np.linalg.norm(got, axis=-1), 1.0, atol=1e-14)
    for i in range(5):
        for j in range(7):
            ref, gap = _reference(q[i, :, j], w[i, :, j])
            assert gap > 1e-5 and np.abs(got[i, j] - ref).max() <= 1e-9
    # a negative axis names the same axis of q and of the per-element weights
    assert np.array_equal(quat.weighted_mean(q, w, axis=-3), got)


def test_shared_weights_blend_every_joint_and_frame_like_the_reference():
    # the blender's call: (paths, frames, joints, 4) with one weight per path
    q = _random_quats(3, 6, 31)
    w = np.array([0.5, 0.3, 0.2])
    got = quat.weighted_mean(q, w, axis=0)
    ref = quat._weighted_mean_eigh(q, w, axis=0)
    assert got.shape == (6, 31, 4)
    assert np.abs(got - ref).max() <= 1e-9


@pytest.mark.parametrize("w", [[0.5, -0.1, 0.6], [0.0, 0.0, 0.0]])
def test_bad_weights_are_refused(w):
    with pytest.raises(ValueError, match="blend weights must be non-negative with a positive sum"):
        quat.weighted_mean(_random_quats(3), np.array(w))
    with pytest.raises(ValueError, match="blend weights must be non-negative with a positive sum"):
        quat._weighted_mean_eigh(_random_quats(3), np.array(w))


def test_a_weight_count_other_than_the_quaternion_count_is_refused():
    with pytest.raises(ValueError, match=r"3 quaternions along axis 0 but 2 blend weights"):
        quat.weighted_mean(_random_quats(3, 5), np.array([0.5, 0.5]))
