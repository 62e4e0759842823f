"""Unit quaternions, (w, x, y, z), vectorised over any leading dimensions.

The one place for rotation maths in the project. A quaternion ``q`` rotates a
vector ``v`` as ``q v q*``; composition ``mul(a, b)`` applies ``b`` first, then
``a`` (the same order as rotation matrices, ``R_a @ R_b``). Angles in radians.
"""

from __future__ import annotations

import numpy as np

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])

_CONJ = np.array([1.0, -1.0, -1.0, -1.0])
_YZWX, _YZWX_SIGN = np.array([2, 3, 0, 1]), np.array([1.0, -1.0, -1.0, 1.0])  # yaw_split's partner terms
_AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}


def _shape(a: tuple, b: tuple) -> tuple:
    """``np.broadcast_shapes(a, b)``, without its cost when the shapes are equal (the common case)."""
    return a if a == b else np.broadcast_shapes(a, b)


def identity(shape: tuple[int, ...] = ()) -> np.ndarray:
    """Identity quaternions of shape ``shape + (4,)``."""
    q = np.zeros(tuple(shape) + (4,))
    q[..., 0] = 1.0
    return q


def normalize(q: np.ndarray) -> np.ndarray:
    """Scale quaternions to unit length; raises on zero-length input."""
    q = np.asarray(q, dtype=float)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n < 1e-12):
        raise ValueError("cannot normalise a zero-length quaternion")
    return q / n


def conj(q: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion)."""
    q = np.asarray(q, dtype=float)
    return q * _CONJ


inverse = conj


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` (rotate by ``b``, then by ``a``), broadcasting."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    # written into one preallocated array: np.stack of four temporaries cost more on the live path's small arrays
    out = np.empty(_shape(a.shape, b.shape))
    out[..., 0] = aw * bw - ax * bx - ay * by - az * bz
    out[..., 1] = aw * bx + ax * bw + ay * bz - az * by
    out[..., 2] = aw * by - ax * bz + ay * bw + az * bx
    out[..., 3] = aw * bz + ax * by - ay * bx + az * bw
    return out


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` (..., 3) by quaternions ``q`` (..., 4), broadcasting."""
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    # v' = v + w t + u × t with t = 2 u × v; written out, since np.cross costs
    # more than the arithmetic on the few-frame arrays of the live path.
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    out = np.empty(_shape(q.shape[:-1], v.shape[:-1]) + (3,))
    out[..., 0] = vx + w * tx + (y * tz - z * ty)
    out[..., 1] = vy + w * ty + (z * tx - x * tz)
    out[..., 2] = vz + w * tz + (x * ty - y * tx)
    return out


def from_axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Quaternion turning by ``angle`` (rad) about ``axis`` (normalised here)."""
    axis = np.asarray(axis, dtype=float)
    angle = np.asarray(angle, dtype=float)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * angle[..., None]
    return np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1)


def from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """Quaternion of a rotation vector (axis × angle, rad); the exponential map."""
    rotvec = np.asarray(rotvec, dtype=float)
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(θ/2)/θ → 1/2 as θ → 0: use its Taylor series near zero.
    small = angle < 1e-8
    safe = np.where(small, 1.0, angle)
    k = np.where(small, 0.5 - angle**2 / 48.0, np.sin(half) / safe)
    return np.concatenate([np.cos(half), k * rotvec], axis=-1)


def to_rotvec(q: np.ndarray) -> np.ndarray:
    """Rotation vector (axis × angle, angle in [0, π]) of quaternions; the logarithm map."""
    q = np.asarray(q, dtype=float)
    q = np.where(q[..., :1] < 0, -q, q)  # shortest rotation
    s = np.linalg.norm(q[..., 1:], axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    small = s < 1e-8
    k = np.where(small, 2.0 / np.maximum(q[..., :1], 1e-12), angle / np.where(small, 1.0, s))
    return k * q[..., 1:]


def angle(q: np.ndarray) -> np.ndarray:
    """Rotation angle in [0, π] of each quaternion."""
    q = np.asarray(q, dtype=float)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., 1:], axis=-1), np.abs(q[..., 0]))


def angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle in [0, π] of the rotation taking ``a`` to ``b``."""
    d = np.abs(np.sum(np.asarray(a, float) * np.asarray(b, float), axis=-1))
    return 2.0 * np.arccos(np.clip(d, -1.0, 1.0))


def from_euler(angles: np.ndarray, order: str) -> np.ndarray:
    """Quaternion of intrinsic-as-written Euler angles, e.g. ``order='zxy'``.

    ``angles[..., k]`` is the angle (rad) about axis ``order[k]``; the result is
    ``R(order[0]) · R(order[1]) · R(order[2])`` — the convention of BVH channel
    lists and of ASF ``axis`` strings read left to right as a matrix product.
    """
    angles = np.asarray(angles, dtype=float)
    order = order.lower()
    if len(order) != angles.shape[-1] or set(order) - set("xyz"):
        raise ValueError(f"Euler order {order!r} does not match {angles.shape[-1]} angles")
    q = identity(angles.shape[:-1])
    for k, ax in enumerate(order):
        q = mul(q, from_axis_angle(_AXES[ax], angles[..., k]))
    return q


def to_euler(q: np.ndarray, order: str) -> np.ndarray:
    """Euler angles (rad) with ``from_euler(to_euler(q, order), order) == ±q``.

    Only three distinct axes (e.g. 'zxy') are supported; gimbal lock picks the
    third angle as zero.
    """
    order = order.lower()
    if sorted(order) != ["x", "y", "z"]:
        raise ValueError(f"Euler order {order!r} must use each of x, y, z once")
    m = to_matrix(q)
    i, j, k = ("xyz".index(c) for c in order)
    # R = R_i(a) R_j(b) R_k(c); sign of the permutation decides the signs below.
    sign = 1.0 if (j - i) % 3 == 1 else -1.0
    sin_b = np.clip(sign * m[..., i, k], -1.0, 1.0)
    b = np.arcsin(sin_b)
    locked = np.abs(sin_b) > 1.0 - 1e-9
    a = np.arctan2(-sign * m[..., j, k], m[..., k, k])
    c = np.arctan2(-sign * m[..., i, j], m[..., i, i])
    a_locked = np.arctan2(sign * m[..., k, j], m[..., j, j])
    a = np.where(locked, a_locked, a)
    c = np.where(locked, 0.0, c)
    return np.stack([a, b, c], axis=-1)


def to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    # written into one preallocated array (as mul): nested np.stack cost more on the live path's few-frame arrays
    m = np.empty(q.shape[:-1] + (3, 3))
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz, wx, wy, wz = x * y, x * z, y * z, w * x, w * y, w * z
    m[..., 0, 0] = 1 - 2 * (yy + zz)
    m[..., 0, 1] = 2 * (xy - wz)
    m[..., 0, 2] = 2 * (xz + wy)
    m[..., 1, 0] = 2 * (xy + wz)
    m[..., 1, 1] = 1 - 2 * (xx + zz)
    m[..., 1, 2] = 2 * (yz - wx)
    m[..., 2, 0] = 2 * (xz - wy)
    m[..., 2, 1] = 2 * (yz + wx)
    m[..., 2, 2] = 1 - 2 * (xx + yy)
    return m


def from_matrix(m: np.ndarray) -> np.ndarray:
    """Unit quaternions (w ≥ 0) of rotation matrices (..., 3, 3) (Shepperd's method)."""
    m = np.asarray(m, dtype=float)
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    cand = np.stack(
        [
            np.stack([1 + tr, m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]], -1),
            np.stack([m[..., 2, 1] - m[..., 1, 2], 1 + 2 * m[..., 0, 0] - tr, m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0]], -1),
            np.stack([m[..., 0, 2] - m[..., 2, 0], m[..., 0, 1] + m[..., 1, 0], 1 + 2 * m[..., 1, 1] - tr, m[..., 1, 2] + m[..., 2, 1]], -1),
            np.stack([m[..., 1, 0] - m[..., 0, 1], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1], 1 + 2 * m[..., 2, 2] - tr], -1),
        ],
        axis=-2,
    )
    # The candidate with the largest diagonal term is the numerically stable one.
    diag = np.stack([1 + tr, 1 + 2 * m[..., 0, 0] - tr, 1 + 2 * m[..., 1, 1] - tr, 1 + 2 * m[..., 2, 2] - tr], -1)
    best = np.argmax(diag, axis=-1)
    q = np.take_along_axis(cand, best[..., None, None], axis=-2)[..., 0, :]
    q = normalize(q)
    return np.where(q[..., :1] < 0, -q, q)


def slerp(a: np.ndarray, b: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Spherical linear interpolation from ``a`` (t=0) to ``b`` (t=1), shortest arc."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    t = np.asarray(t, dtype=float)[..., None]
    d = (a * b).sum(axis=-1, keepdims=True)
    b = np.where(d < 0, -1.0, 1.0) * b
    d = np.abs(d)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    s = np.sin(theta)
    near = s < 1e-6  # nearly equal: linear interpolation is exact enough
    safe = np.where(near, 1.0, s)
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(near, t, np.sin(t * theta) / safe)
    q = wa * a + wb * b
    # unit inputs give a unit-length blend up to rounding (never zero): no zero check needed, as in normalize
    return q / np.sqrt((q * q).sum(axis=-1, keepdims=True))


def slerp_basis(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The arc from ``a`` to ``b`` (shortest), for :func:`slerp_along` at many ``t``.

    ``slerp(a, b, t) = a·cos(tθ) + v·sin(tθ)`` with θ the arc's angle (half the
    rotation angle between them) and ``v`` the unit quaternion orthogonal to ``a``
    in the plane of ``a`` and ``±b``. Computing them once saves the per-``t`` work of
    :func:`slerp` when the same pairs are interpolated again and again (a take's
    consecutive frames, a transition offset's decaying fractions). θ = atan2(|v'|, a·b),
    v' = b − (a·b)·a, is accurate at every angle, so no linear fallback is needed.

    Parameters
    ----------
    a, b : ndarray of shape (..., 4)
        Unit quaternions.

    Returns
    -------
    v : ndarray of shape (..., 4)
        Unit and orthogonal to ``a`` up to rounding over sin θ (for ``b`` within rounding of
        ``±a`` any direction, its weight sin(tθ) being at rounding level too; 0 where
        ``b − (a·b)·a`` is exactly 0).
    theta : ndarray of shape (..., 1), rad
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    d = (a * b).sum(axis=-1, keepdims=True)
    b = np.where(d < 0, -1.0, 1.0) * b
    d = np.abs(d)
    v = b - d * a
    s = np.sqrt((v * v).sum(axis=-1, keepdims=True))
    return v / np.where(s > 0, s, 1.0), np.arctan2(s, d)


def slerp_along(a: np.ndarray, v: np.ndarray, theta: np.ndarray, t: np.ndarray) -> np.ndarray:
    """:func:`slerp` from :func:`slerp_basis`'s ``v``, ``theta``: a·cos(tθ) + v·sin(tθ), normalised.

    ``t`` broadcasts with the quaternions' leading shape (as :func:`slerp`'s); equal to
    :func:`slerp` up to rounding.
    """
    tt = np.asarray(t, dtype=float)[..., None] * theta
    q = a * np.cos(tt) + v * np.sin(tt)
    return q / np.sqrt((q * q).sum(axis=-1, keepdims=True))


def slerp_from_identity(q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``slerp(identity, q, t)``, the fraction ``t`` of rotation ``q``, ``t`` broadcasting with ``q[..., 0]``.

    :func:`slerp_basis` from the identity then :func:`slerp_along`, without multiplying
    the identity's zero components (the same roundings): the arc once per ``q`` for all
    its ``t`` (a transition offset's decaying fractions).
    """
    q = np.asarray(q, dtype=float)
    d = q[..., :1]  # identity · q
    v = np.where(d < 0, -1.0, 1.0) * q
    d = np.abs(d)
    v[..., :1] = 0.0  # q − (identity · q)·identity
    s = np.sqrt((v * v).sum(axis=-1, keepdims=True))
    v = v / np.where(s > 0, s, 1.0)
    tt = np.asarray(t, dtype=float)[..., None] * np.arctan2(s, d)
    out = v * np.sin(tt)
    out[..., :1] += np.cos(tt)
    return out / np.sqrt((out * out).sum(axis=-1, keepdims=True))


def weighted_mean(q: np.ndarray, weights: np.ndarray, axis: int = 0) -> np.ndarray:
    """Weighted average rotation of quaternions along ``axis`` (Markley et al. 2007).

    The maximiser of Σ w_i (q_i · q)², i.e. the principal eigenvector of
    M = Σ w_i q_i q_iᵀ; insensitive to the sign of each q_i. For two rotations
    with weights (1−t, t) it lies on the arc between them (close to slerp). The
    sign is that of the heaviest input's hemisphere (the first of equal
    weights), so results are continuous in time.

    Parameters
    ----------
    q : ndarray of shape (..., n, ..., 4)
        Quaternions (w, x, y, z), the n to average along ``axis``.
    weights : ndarray of shape (n,) or of q's shape without the last axis
        Non-negative, with a positive sum along ``axis``.
    axis : int, default=0

    Returns
    -------
    ndarray of q's shape without ``axis``
        Unit quaternions.

    Notes
    -----
    M = QᵀWQ (Q the n×4 inputs, W = diag(w)) shares its nonzero eigenpairs with
    the n×n matrix K = W^½ Q Qᵀ W^½: if K u = λ u then M (QᵀW^½u) = λ (QᵀW^½u).
    So for n ≤ 3 (the decoder's paths) the mean is Σ_i √w_i u_i q_i, normalised,
    with u K's principal eigenvector in closed form, vectorised over all leading
    dimensions: n = 2 by the angle ½·atan2(2K₀₁, K₀₀ − K₁₁) of the 2×2
    symmetric eigenproblem; n = 3 by the trigonometric formula for the largest
    eigenvalue of a symmetric 3×3 matrix, the eigenvector as the largest column
    of adj(K − λI), and one more such step at the Rayleigh quotient of that
    vector (inverse iteration) to remove the trigonometric λ's rounding. Larger
    n use ``np.linalg.eigh`` of M (:func:`_weighted_mean_eigh`, the reference).
    Both agree with it to rounding over the relative eigenvalue gap, about
    1e-15·λ₁/(λ₁ − λ₂) (tests/motion/test_quat_mean.py); where λ₁ = λ₂ the mean
    is not unique and either answer is one.
    """
    q = np.asarray(q, dtype=float)
    w = np.asarray(weights, dtype=float)
    if w.ndim == 1 and q.ndim >= 2 and axis % q.ndim == 0 and len(w) == len(q) <= 3:
        return _shared_weights_mean(q, w)
    q, w = _mean_operands(q, weights, axis, broadcast=False)
    n = q.shape[-2]
    if n > 3:
        w = np.broadcast_to(w, q.shape[:-1])
        return _heaviest_hemisphere(_principal_eigh(q, w), q, w)
    batch = q.shape[:-2]
    # component-major (n, 4, B) and (n, B): every per-element quantity below is one contiguous row;
    # shared weights stay (n, 1) and broadcast
    x = np.ascontiguousarray(np.moveaxis(q, (-2, -1), (0, 1))).reshape(n, 4, -1)
    if w.ndim == 1:
        wt = w[:, None]
    else:
        wt = np.ascontiguousarray(np.moveaxis(np.broadcast_to(w, q.shape[:-1]), -1, 0)).reshape(n, -1)
    mean = _principal_small(x, wt)
    heaviest = np.argmax(wt, axis=0)
    if heaviest.size and np.all(heaviest == heaviest[0]):  # shared weights: one slice, no gather
        ref = x[heaviest[0]]
    else:
        ref = x[heaviest, :, np.arange(x.shape[2])].T
    sign = np.sign((mean * ref).sum(axis=0))
    mean = mean * np.where(sign == 0, 1.0, sign)
    return np.ascontiguousarray(mean.T).reshape(batch + (4,))


def _principal_small(x: np.ndarray, wt: np.ndarray) -> np.ndarray:
    """Unit principal quaternion (4, B) of n ≤ 3 component-major inputs ``x`` (n, 4, B), weights ``wt`` (n, 1 or B)."""
    n = len(x)
    mean = x[0] if n == 1 else (_principal_2(x, wt) if n == 2 else _principal_3(x, wt))
    return mean / np.sqrt((mean * mean).sum(axis=0))


def _shared_weights_mean(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """:func:`weighted_mean` along axis 0 of ``q`` (n ≤ 3, ..., 4) with one weight per input ``w`` (n,) (the blender's case).

    The same arithmetic as the general path, without its axis moves and per-element gathers.
    """
    wl = w.tolist()  # n <= 3 numbers: checked in Python (a NaN makes the sum NaN, which is refused)
    if not (min(wl) >= 0 and sum(wl) > 0):
        raise ValueError("blend weights must be non-negative with a positive sum; got a smallest weight of "
                         f"{w.min():g} and a sum of {w.sum():g}")
    n = len(q)
    x = np.ascontiguousarray(q.reshape(n, -1, 4).transpose(0, 2, 1))  # component-major (n, 4, B)
    wt = w[:, None]
    mean = _principal_small(x, wt)
    # into the heaviest input's hemisphere (sign 0 keeps the sign, as the general path's np.sign does)
    mean = mean * np.where((mean * x[wl.index(max(wl))]).sum(axis=0) < 0, -1.0, 1.0)
    return np.ascontiguousarray(mean.T).reshape(q.shape[1:])


def _weighted_mean_eigh(q: np.ndarray, weights: np.ndarray, axis: int = 0) -> np.ndarray:
    """:func:`weighted_mean` by the 4×4 eigendecomposition of M for every n (the reference; benchmarks and tests)."""
    q, w = _mean_operands(q, weights, axis)
    return _heaviest_hemisphere(_principal_eigh(q, w), q, w)


def _mean_operands(q, weights, axis: int, broadcast: bool = True):
    """``q`` as (..., n, 4) and the weights as (..., n) (``broadcast=False``: 1-D weights as given), validated."""
    q = np.asarray(q, dtype=float)
    shape = q.shape
    axis = axis % q.ndim  # the same axis of the weights' array when they have q's leading shape
    q = np.moveaxis(q, axis, -2)
    w = np.asarray(weights, dtype=float)
    if w.ndim != 1:
        w = np.moveaxis(w, axis, -1)
    if w.shape[-1] != q.shape[-2]:
        raise ValueError(f"{q.shape[-2]} quaternions along axis {axis} but {w.shape[-1]} blend weights "
                         f"(weights of shape {np.shape(weights)}, quaternions {shape})")
    # checked before broadcasting: shared weights (the blender's) are checked once, not per joint and frame
    if (w < 0).any() or (w.sum(axis=-1) <= 0).any():
        raise ValueError("blend weights must be non-negative with a positive sum; got a smallest weight of "
                         f"{w.min():g} and a smallest sum of {w.sum(axis=-1).min():g}")
    if broadcast and w.ndim == 1:
        w = np.broadcast_to(w, q.shape[:-1])
    return q, w


def _heaviest_hemisphere(mean: np.ndarray, q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Flip ``mean`` (..., 4) into the hemisphere of the heaviest of ``q`` (..., n, 4) by ``w`` (..., n)."""
    ref = np.take_along_axis(q, np.argmax(w, axis=-1)[..., None, None], axis=-2)[..., 0, :]
    sign = np.sign(np.sum(mean * ref, axis=-1, keepdims=True))
    return mean * np.where(sign == 0, 1.0, sign)


def _principal_eigh(q: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Unit principal eigenvector (..., 4) of Σ w_i q_i q_iᵀ by ``np.linalg.eigh`` (any n); unsigned."""
    m = np.einsum("...n,...ni,...nj->...ij", w, q, q)
    return np.linalg.eigh(m)[1][..., :, -1]


def _principal_2(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Principal eigenvector (4, B), not normalised, of w₀q₀q₀ᵀ + w₁q₁q₁ᵀ; x (2, 4, B), w (2, B); unsigned."""
    q0, q1 = x[0], x[1]
    s0, s1 = np.sqrt(w[0]), np.sqrt(w[1])
    k00 = w[0] * (q0 * q0).sum(axis=0)
    k11 = w[1] * (q1 * q1).sum(axis=0)
    k01 = s0 * s1 * (q0 * q1).sum(axis=0)
    # [[a, b], [b, c]] has its larger eigenvalue's eigenvector at the angle φ = ½·atan2(2b, a − c)
    phi = 0.5 * np.arctan2(2.0 * k01, k00 - k11)
    return (s0 * np.cos(phi)) * q0 + (s1 * np.sin(phi)) * q1


def _adjugate_column(k: tuple, lam: np.ndarray) -> tuple:
    """Column (x, y, z) of adj(K − λI) with the largest diagonal entry; K symmetric as (k00, k11, k22, k01, k02, k12).

    For λ an eigenvalue of multiplicity one, adj(K − λI) = c·x xᵀ with x the
    eigenvector: every nonzero column is ∝ x, the largest the best conditioned.
    """
    k00, k11, k22, k01, k02, k12 = k
    a00, a11, a22 = k00 - lam, k11 - lam, k22 - lam
    # the adjugate of a symmetric matrix is symmetric: six cofactors
    c00, c11, c22 = a11 * a22 - k12 * k12, a00 * a22 - k02 * k02, a00 * a11 - k01 * k01
    c01, c02, c12 = k02 * k12 - k01 * a22, k01 * k12 - k02 * a11, k01 * k02 - a00 * k12
    d0, d1, d2 = np.abs(c00), np.abs(c11), np.abs(c22)
    pick0 = (d0 >= d1) & (d0 >= d2)
    pick1 = d1 >= d2
    return (np.where(pick0, c00, np.where(pick1, c01, c02)), np.where(pick0, c01, np.where(pick1, c11, c12)),
            np.where(pick0, c02, np.where(pick1, c12, c22)))


def _principal_3(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Principal eigenvector (4, B), not normalised, of Σ_{i<3} w_i q_i q_iᵀ; x (3, 4, B), w (3, B); unsigned."""
    s = np.sqrt(w / w.sum(axis=0))  # scaled to unit sum: K's cofactors stay far from underflow
    g = np.einsum("iab,jab->ijb", x, x) * (s[:, None] * s[None, :])
    k = k00, k11, k22, k01, k02, k12 = g[0, 0], g[1, 1], g[2, 2], g[0, 1], g[0, 2], g[1, 2]
    # largest eigenvalue of a symmetric 3×3: λ = m + 2p·cos(acos(det(B)/2)/3), B = (K − mI)/p
    m = (k00 + k11 + k22) / 3.0
    b00, b11, b22 = k00 - m, k11 - m, k22 - m
    p = np.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (k01 * k01 + k02 * k02 + k12 * k12)) / 6.0)
    safe = np.where(p > 0, p, 1.0)  # p = 0: K = mI, every vector is an eigenvector
    det = b00 * (b11 * b22 - k12 * k12) - k01 * (k01 * b22 - k12 * k02) + k02 * (k01 * k12 - b11 * k02)
    r = np.minimum(np.maximum(det / (2.0 * safe**3), -1.0), 1.0)  # np.clip's arithmetic, without its overhead
    lam = m + 2.0 * p * np.cos(np.arccos(r) / 3.0)
    u0, u1, u2 = _adjugate_column(k, lam)
    # one inverse-iteration step at the Rayleigh quotient removes the rounding of the trigonometric λ
    un = u0 * u0 + u1 * u1 + u2 * u2
    lam = (k00 * u0 * u0 + k11 * u1 * u1 + k22 * u2 * u2
           + 2.0 * (k01 * u0 * u1 + k02 * u0 * u2 + k12 * u1 * u2)) / np.where(un > 0, un, 1.0)
    u0, u1, u2 = _adjugate_column(k, lam)
    # a zero column means λ₁ is repeated (K = mI or a tied top pair): then any eigenvector is one
    u0 = np.where(u0 * u0 + u1 * u1 + u2 * u2 > 0, u0, 1.0)
    return (s[0] * u0) * x[0] + (s[1] * u1) * x[1] + (s[2] * u2) * x[2]


def yaw(q: np.ndarray) -> np.ndarray:
    """Heading angle (rad) about world +Y of the rotated +Z axis (Y up, as CMU)."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    # the x and z components of rotate(q, (0, 0, 1)), written out (the same roundings); + 0.0 turns a -0 into
    # +0 as rotate's leading 0 + ... does (atan2(±0, x < 0) is ±π)
    return np.arctan2(2.0 * (w * y + x * z) + 0.0, 1.0 - 2.0 * (x * x + y * y))


def from_yaw(angle: np.ndarray) -> np.ndarray:
    """Rotation by ``angle`` (rad) about +Y, (..., 4): ``from_axis_angle((0, 1, 0), angle)`` without the general axis."""
    half = 0.5 * np.asarray(angle, dtype=float)
    q = np.zeros(half.shape + (4,))
    q[..., 0] = np.cos(half)
    q[..., 2] = np.sin(half)
    return q


def mul_yaw(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`mul` for ``a`` a rotation about +Y (x = z = 0, e.g. :func:`from_yaw`; x, z are not read), broadcasting.

    The same roundings as :func:`mul` (its terms in ``a``'s x and z are zero), in half the operations.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c, s = a[..., 0], a[..., 2]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out = np.empty(_shape(a.shape, b.shape))
    out[..., 0] = c * bw - s * by
    out[..., 1] = c * bx + s * bz
    out[..., 2] = c * by + s * bw
    out[..., 3] = c * bz - s * bx
    return out


def rotate_yaw(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """:func:`rotate` for ``q`` a rotation about +Y (x = z = 0; x, z are not read), broadcasting; y passes unchanged.

    The same roundings as :func:`rotate` (its terms in ``q``'s x and z are zero).
    """
    q = np.asarray(q, dtype=float)
    v = np.asarray(v, dtype=float)
    w, y = q[..., 0], q[..., 2]
    vx, vz = v[..., 0], v[..., 2]
    tx = 2.0 * (y * vz)
    tz = -2.0 * (y * vx)
    out = np.empty(_shape(q.shape[:-1], v.shape[:-1]) + (3,))
    out[..., 0] = vx + w * tx + y * tz
    out[..., 1] = v[..., 1]
    out[..., 2] = vz + w * tz - y * tx
    return out


def yaw_split(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`yaw` and :func:`swing_twist_yaw` of ``q`` in one pass (the same roundings, fewer operations).

    Returns
    -------
    heading : ndarray of q's shape without the last axis, rad
    yaw_q, rest : ndarray of q's shape
        ``q = mul(yaw_q, rest)``, ``yaw_q`` the rotation by ``heading`` about +Y.
    """
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    h = np.arctan2(2.0 * (w * y + x * z) + 0.0, 1.0 - 2.0 * (x * x + y * y))  # as yaw
    half = 0.5 * h
    c, s = np.cos(half), np.sin(half)
    yaw_q = np.zeros(q.shape)
    yaw_q[..., 0] = c
    yaw_q[..., 2] = s
    # mul_yaw(conj(yaw_q), q) = (c·w + s·y, c·x − s·z, c·y − s·w, c·z + s·x), as whole-quaternion operations
    # (the same roundings; fewer numpy calls on the few-frame arrays of a decoding step)
    rest = c[..., None] * q + s[..., None] * (q[..., _YZWX] * _YZWX_SIGN)
    return h, yaw_q, rest


def swing_twist_yaw(q: np.ndarray, heading: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Split ``q`` into (yaw about +Y, remainder) so that ``q = mul(yaw_q, rest)``.

    ``heading``: ``yaw(q)`` when the caller already has it (saves computing it twice).
    """
    q = np.asarray(q, dtype=float)
    h = yaw(q) if heading is None else heading
    yaw_q = from_yaw(h)
    return yaw_q, mul_yaw(conj(yaw_q), q)


def make_continuous(q: np.ndarray, axis: int = 0) -> np.ndarray:
    """Flip signs along ``axis`` so consecutive quaternions lie in the same hemisphere."""
    q = np.moveaxis(np.array(q, dtype=float), axis, 0)
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.cumprod(np.where(dots < 0, -1.0, 1.0), axis=0)
    q[1:] *= flips[..., None]
    return np.moveaxis(q, 0, axis)
