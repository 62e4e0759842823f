"""Zero-phase smoothing and differentiation of sampled trajectories.

Mocap positions carry sub-millimetre marker jitter; differentiating them twice
at 120 fps turns it into about 1 g of fake acceleration (spikes of tens of g).
Trajectories are therefore low-pass filtered *before* differentiation, with a
zero-phase Butterworth filter (forward-backward, so no lag is introduced and
the signal stays aligned with the motion frames). See ``docs/sensors.md`` for
the choice of cut-off.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import butter, sosfiltfilt

from sparsemocap.motion import Motion, quat

#: Default cut-off (Hz) of the position low-pass; see docs/sensors.md.
DEFAULT_POSITION_CUTOFF_HZ = 8.0
#: Default cut-off (Hz) of the orientation low-pass.
DEFAULT_ORIENTATION_CUTOFF_HZ = 8.0
#: Order of the Butterworth prototype (applied twice: forward and backward).
DEFAULT_ORDER = 4


def lowpass(x: np.ndarray, fps: float, cutoff_hz: float | None, order: int = DEFAULT_ORDER, axis: int = 0) -> np.ndarray:
    """Zero-phase Butterworth low-pass along ``axis``.

    Parameters
    ----------
    x : ndarray of shape (n_frames, ...)
        Samples (any unit) at ``fps``.
    fps : float
        Sampling rate, Hz.
    cutoff_hz : float or None
        -3 dB frequency of the one-way filter, Hz (the forward-backward
        result is -6 dB there). ``None`` returns ``x`` unchanged.
    order : int, default=4
        Butterworth order.

    Returns
    -------
    ndarray, same shape as ``x``.

    Notes
    -----
    Ends are padded by odd reflection (scipy's default), which keeps a linear
    trend but slightly disturbs curvature within about ``1/cutoff_hz`` seconds of
    each end.
    """
    x = np.asarray(x, dtype=float)
    if cutoff_hz is None:
        return x.copy()
    nyq = 0.5 * fps
    if not 0.0 < cutoff_hz < nyq:
        raise ValueError(f"cutoff_hz must be in (0, {nyq:g}) (Nyquist at fps={fps:g}); got {cutoff_hz!r}")
    n = x.shape[axis]
    sos = butter(order, cutoff_hz / nyq, output="sos")
    padlen = min(n - 1, int(3 * fps / cutoff_hz))
    if n < 2:
        return x.copy()
    return sosfiltfilt(sos, x, axis=axis, padlen=padlen)


def smooth_quaternions(q: np.ndarray, fps: float, cutoff_hz: float | None, order: int = DEFAULT_ORDER) -> np.ndarray:
    """Low-pass a quaternion trajectory (n_frames, 4) without leaving the unit sphere.

    The signs are first made continuous (q and -q are the same rotation), then
    the components are filtered and renormalised. For rotations that change
    little between frames this equals filtering on the rotation manifold to
    second order.
    """
    q = quat.make_continuous(quat.normalize(q), axis=0)
    if cutoff_hz is None:
        return q
    return quat.normalize(lowpass(q, fps, cutoff_hz, order))


def lowpass_motion(motion, cutoff_hz: float | None, order: int = DEFAULT_ORDER):
    """A :class:`~sparsemocap.motion.Motion` with its root translation and every joint rotation low-passed
    (:func:`lowpass`, :func:`smooth_quaternions`; zero-phase, at the motion's own rate), e.g. a training
    database's poses cleaned of marker jitter as the virtual sensors' trajectories are. ``None``: unchanged."""
    if cutoff_hz is None:
        return motion
    return Motion(motion.skeleton, lowpass(motion.root_translation, motion.fps, cutoff_hz, order),
                  smooth_quaternions(motion.rotations, motion.fps, cutoff_hz, order), motion.fps, name=motion.name,
                  source=motion.source, meta={**motion.meta, "pose_cutoff_hz": float(cutoff_hz)})


def second_derivative(x: np.ndarray, fps: float) -> np.ndarray:
    """Second time derivative along axis 0 by the 3-point central difference.

    ``(x[k+1] - 2 x[k] + x[k-1]) fps²``; the first and last frames copy their
    neighbours' values (exact for quadratics).
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    if n < 3:
        return np.zeros_like(x)
    a = np.empty_like(x)
    a[1:-1] = (x[2:] - 2.0 * x[1:-1] + x[:-2]) * fps * fps
    a[0] = a[1]
    a[-1] = a[-2]
    return a


def body_rates(q: np.ndarray, fps: float) -> np.ndarray:
    """Angular velocity in the body frame (n_frames, 3), rad/s, of orientations ``q``.

    ``q`` maps body to world. Central: ``ω_k = log(q_{k-1}⁻¹ q_{k+1}) · fps``
    (the rotation vector over two frames divided by 2/fps); one-sided at the
    ends. Exact for a constant-rate rotation about a fixed body axis.
    """
    q = np.asarray(q, dtype=float)
    n = q.shape[0]
    w = np.zeros(q.shape[:-1] + (3,))
    if n < 2:
        return w
    step = quat.to_rotvec(quat.mul(quat.conj(q[:-1]), q[1:])) * fps  # rates between frames
    if n == 2:
        return np.concatenate([step, step])
    w[1:-1] = quat.to_rotvec(quat.mul(quat.conj(q[:-2]), q[2:])) * (0.5 * fps)
    w[0] = step[0]
    w[-1] = step[-1]
    return w
