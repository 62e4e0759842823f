"""The body's turning rate sensed by the gyros: yaw rate from accelerometer + gyro windows.

No sensor gives an absolute heading, but every gyro observes its limb's rate
of turn about the vertical. A sensor's angular velocity ω (sensor frame, rad/s)
projected on the world up direction expressed in the sensor frame, û, is the
rate of change of that limb's heading (about world +Y, the heading convention
of :func:`sparsemocap.motion.quat.yaw`)::

    ψ̇ = ω · û,    û ≈ a / |a|

The accelerometers read specific force, ``a = Rᵀ(p̈ − g)`` (+9.81 m/s² along
the local up axis when still, :mod:`sparsemocap.sensors.imu`), so the
low-passed accelerometer points up *only while the limb's own acceleration is
small against gravity*: this is the approximation, and it is worst on fast
wrists (a pitch, a sword swing). When the body turns, every limb turns with
it; within a gait or motion cycle the limbs also swing relative to the body,
but over the cycle their net yaw change equals the body's (the feet follow the
body). So the sum over time of a weighted mean of the sites' yaw rates tracks
the body's heading over seconds, noisy within a cycle and slowly drifting with
the residual gyro bias (:func:`sensed_heading`). The blender uses it as the
slow part of a complementary filter (:class:`~sparsemocap.model.blend.Blender`,
``sensed_dheading``).

Two refinements, both measured on the CMU trials through the virtual remotes
(docs/results.md, "Heading from the gyros"):

- ``up`` from :func:`track_up` (the gyros carry the tilt, the accelerometer
  only corrects it slowly) instead of a/|a| frame by frame;
- with ``axis``, :func:`vertical_rate` returns the exact rate of change of the
  heading of one sensor axis rather than ω·û, which is not a time derivative
  (a limb tilting round a loop collects a net ω·û without turning). The ankle
  remote's +X, the knee's hinge axis, stays near horizontal, so its heading is
  well defined throughout a step.

:class:`YawRateTracker` is the stream form the decoders use (default: the
ankles, their +X axis, tilt tracked).

The functions are pure and vectorised; they take the model's sensor windows
(:func:`sparsemocap.model.clips.sensor_windows`): ``(..., D, W, 6)`` with accel
(m/s²) in channels 0–2 and gyro (rad/s) in channels 3–5 of each of W sites, in
the sensor frame, calibrated and causally low-passed.
"""

from __future__ import annotations

import math

import numpy as np

from ..motion import quat
from ..sensors.imu import G0

__all__ = ["vertical_rate", "sensed_yaw_rate", "sensed_heading", "site_weights", "track_up", "YawRateTracker"]

#: Accelerometer magnitudes below this (m/s², 0.1 g) give no usable up direction (free fall, or noise).
MIN_ACCEL = 0.981
#: Floor of 1 − (e·û)² in the exact axis heading rate (an axis within ~13° of vertical has no stable heading).
_MIN_HORIZONTAL = 0.05
#: Accelerometer correction rate of :func:`track_up`, 1/s (time constant 0.5 s).
DEFAULT_TILT_GAIN = 2.0
#: The sensor axis whose heading is tracked by default: +X, for the default ankle mounting
#: ("along+forward", :mod:`sparsemocap.sensors.sites`) the knee's hinge axis, horizontal while the leg swings.
DEFAULT_AXIS = np.array([1.0, 0.0, 0.0])


def vertical_rate(window: np.ndarray, up: np.ndarray | None = None, axis: np.ndarray | None = None) -> np.ndarray:
    """Per-frame yaw rate of each site, ω·û (rad/s about world +Y), or of one sensor axis's heading.

    Parameters
    ----------
    window : ndarray of shape (..., F, W, 6)
        Accel (m/s², specific force, gravity included) and gyro (rad/s) per
        frame and site, sensor frame.
    up : ndarray of shape (..., F, W, 3) or broadcastable, optional
        World up in each sensor frame (unit vectors, e.g. the calibrator's
        tilt, or :func:`track_up`). Default: the accelerometer's direction,
        a/|a|, which is up only while the limb's acceleration is small against
        gravity.
    axis : ndarray of shape (W, 3) or (3,), optional
        A unit sensor axis e per site. Given, the result is the exact rate of
        change of that axis's heading (the heading of its horizontal part),
        ψ̇ = ω·û − (e·û)(ω·e − (ω·û)(e·û)) / (1 − (e·û)²): unlike ω·û this is a
        time derivative, so its integral returns to 0 whenever the axis's
        heading does (ω·û alone picks up a net turn from tilt loops). Best for
        an axis that stays near horizontal, e.g. the ankle remote's +X, the
        knee's hinge axis; tilts of e beyond ~77° from horizontal are clamped.

    Returns
    -------
    ndarray of shape (..., F, W), rad/s
        Frames whose accelerometer reads less than :data:`MIN_ACCEL` (no up
        direction) give 0.
    """
    window = np.asarray(window, float)
    if window.shape[-1] != 6:
        raise ValueError(f"window must end in 6 channels (accel m/s², gyro rad/s); got shape {window.shape}")
    gyro = window[..., 3:]
    if up is None:
        accel = window[..., :3]
        norm = np.linalg.norm(accel, axis=-1, keepdims=True)
        # a zero-g reading has no direction: contribute no turn rather than noise
        up = np.where(norm >= MIN_ACCEL, accel / np.maximum(norm, MIN_ACCEL), 0.0)
    up = np.broadcast_to(np.asarray(up, float), gyro.shape)
    wu = np.einsum("...c,...c->...", gyro, up)
    if axis is None:
        return wu
    e = np.broadcast_to(np.asarray(axis, float), gyro.shape)
    eu = np.einsum("...c,...c->...", e, up)
    we = np.einsum("...c,...c->...", gyro, e)
    return wu - eu * (we - wu * eu) / np.maximum(1.0 - eu**2, _MIN_HORIZONTAL)


def track_up(accel: np.ndarray, gyro: np.ndarray, fps: float, up0: np.ndarray | None = None,
             gain: float = DEFAULT_TILT_GAIN) -> np.ndarray:
    """World up in each sensor frame per frame: the gyros propagate it, the accelerometers correct it slowly.

    A complementary tilt filter: a world-fixed vector seen from a sensor
    turning at ω turns at −ω, û_t = exp(−ω_t/fps) û_{t−1}; then û moves toward
    a_t/|a_t| by ``gain``/fps, weighted by how close |a_t| is to 1 g (a limb
    accelerating hard says little about up), and is renormalised.

    Parameters
    ----------
    accel : ndarray of shape (F, W, 3), m/s²
    gyro : ndarray of shape (F, W, 3), rad/s
    fps : float, Hz
    up0 : ndarray of shape (W, 3), optional
        Up before frame 0 (then frame 0 is propagated from it); default
        frame 0's accelerometer direction.
    gain : float, 1/s

    Returns
    -------
    ndarray of shape (F, W, 3), unit vectors
    """
    accel = np.asarray(accel, float)
    gyro = np.asarray(gyro, float)
    norm = np.linalg.norm(accel, axis=-1, keepdims=True)
    a = accel / np.maximum(norm, MIN_ACCEL)
    k = np.clip(gain / fps * np.exp(-(((norm - G0) / (0.2 * G0)) ** 2)), 0.0, 1.0)  # (F, W, 1)
    # every frame's turn as a matrix at once, so the recursion below is a few small numpy calls per frame
    turn = quat.to_matrix(quat.from_rotvec(-gyro / fps))  # (F, W, 3, 3)
    out = np.empty_like(accel)
    if up0 is None:
        u = a[0].copy()
        out[0] = u
        first = 1
    else:
        u = np.asarray(up0, float)
        first = 0
    for t in range(first, len(accel)):
        u = np.einsum("wij,wj->wi", turn[t], u)
        u += k[t] * (a[t] - u)
        u /= np.sqrt(np.einsum("wc,wc->w", u, u))[:, None]
        out[t] = u
    return out


class YawRateTracker:
    """Stream form of :func:`track_up` + :func:`sensed_yaw_rate`: frames in, the body's yaw rate out.

    The same maths as those two functions, frame by frame (tests/model/test_heading.py
    checks it against them), for the decoder's few new frames per step: only the
    sites with a non-zero weight are tracked (the others add 0 to the mean), the
    weights and axes are checked once here, and the per-frame recursion runs on
    plain floats, each site's up vector a 3-tuple. On the live path's 5 frames
    × 2 ankles that is about half the vectorised functions' time, whose cost
    there is a few dozen numpy calls per frame on arrays of 2–4 rows; about half
    of what remains is the turn matrices (:func:`~sparsemocap.motion.quat.from_rotvec`,
    :func:`~sparsemocap.motion.quat.to_matrix`). A site with weight 0 is not
    read at all (a NaN there no longer reaches the mean).

    Parameters
    ----------
    fps : float, Hz
    site_weights : ndarray of shape (W,)
        See :func:`site_weights`.
    axis : ndarray of shape (3,) or (W, 3), or None, default=DEFAULT_AXIS
        See :func:`vertical_rate`; None uses ω·û.
    gain : float, 1/s
        See :func:`track_up`.
    """

    def __init__(self, fps: float, site_weights: np.ndarray, axis=DEFAULT_AXIS, gain: float = DEFAULT_TILT_GAIN):
        self.fps = float(fps)
        self.site_weights = np.asarray(site_weights, float)
        self.axis = None if axis is None else np.asarray(axis, float)
        self.gain = gain
        w = self.site_weights
        if w.ndim != 1 or np.any(w < 0) or not w.sum() > 0:
            raise ValueError(f"site_weights must be W non-negative numbers, not all 0; got {w!r}")
        if self.axis is not None and self.axis.shape not in ((3,), (len(w), 3)):
            raise ValueError(f"axis must have shape (3,) or ({len(w)}, 3); got {self.axis.shape}")
        self._sites = np.flatnonzero(w > 0)
        self._weights = (w / w.sum())[self._sites].tolist()
        self._axes = [None] * len(self._sites) if self.axis is None else \
            np.broadcast_to(self.axis, (len(w), 3))[self._sites].tolist()
        self.reset()

    def reset(self) -> None:
        self._up = None  # up (x, y, z) of each weighted site after the last frame

    def update(self, frames: np.ndarray) -> np.ndarray:
        """Yaw rate (k,) rad/s of new frames (k, W, 6) (accel m/s², gyro rad/s), oldest first."""
        frames = np.asarray(frames, float)
        if frames.shape[1:] != (len(self.site_weights), 6):
            raise ValueError(f"frames must have shape (k, {len(self.site_weights)}, 6) (accel m/s², gyro rad/s); "
                             f"got {frames.shape}")
        f = frames[:, self._sites]
        k = len(f)
        # the gyro's turn of each frame as a matrix, all at once (the recursion below is plain floats)
        turn = quat.to_matrix(quat.from_rotvec(-f[..., 3:] / self.fps)).reshape(k, len(self._sites), 9)
        gain = self.gain / self.fps
        rate = [0.0] * k
        ups = []
        for s, (weight, e) in enumerate(zip(self._weights, self._axes)):
            u = None if self._up is None else self._up[s]
            for t, ((ax, ay, az, gx, gy, gz), (r00, r01, r02, r10, r11, r12, r20, r21, r22)) in enumerate(
                    zip(f[:, s].tolist(), turn[:, s].tolist())):
                # track_up: the accelerometer's direction, and its correction weight by closeness to 1 g
                norm = math.sqrt(ax * ax + ay * ay + az * az)
                d = max(norm, MIN_ACCEL)
                ax, ay, az = ax / d, ay / d, az / d
                if u is None:  # the stream's first frame: up is the accelerometer's direction
                    ux, uy, uz = ax, ay, az
                else:  # turned by the gyro, pulled toward a, renormalised
                    ux, uy, uz = u
                    vx = r00 * ux + r01 * uy + r02 * uz
                    vy = r10 * ux + r11 * uy + r12 * uz
                    vz = r20 * ux + r21 * uy + r22 * uz
                    c = min(max(gain * math.exp(-(((norm - G0) / (0.2 * G0)) ** 2)), 0.0), 1.0)
                    vx += c * (ax - vx)
                    vy += c * (ay - vy)
                    vz += c * (az - vz)
                    n = math.sqrt(vx * vx + vy * vy + vz * vz)
                    ux, uy, uz = vx / n, vy / n, vz / n
                u = (ux, uy, uz)
                # vertical_rate (ω·û, or the exact heading rate of the axis e), weighted into the mean
                wu = gx * ux + gy * uy + gz * uz
                if e is not None:
                    ex, ey, ez = e
                    eu = ex * ux + ey * uy + ez * uz
                    we = gx * ex + gy * ey + gz * ez
                    wu = wu - eu * (we - wu * eu) / max(1.0 - eu * eu, _MIN_HORIZONTAL)
                rate[t] += weight * wu
            ups.append(u)
        if k:
            self._up = ups
        return np.array(rate)

    def dheading(self, window: np.ndarray, n_new: int) -> np.ndarray:
        """Sensed heading change (D,) rad into each frame of a window (D, W, 6) whose last ``n_new`` frames are new.

        Only the new frames are fed to :meth:`update` (windows overlap); the
        older frames were played before and get 0.
        """
        window = np.asarray(window, float)
        out = np.zeros(len(window))
        if n_new:
            out[len(window) - n_new:] = self.update(window[len(window) - n_new:]) / self.fps
        return out


def site_weights(n_sites: int, sites: str | None = None, names=None) -> np.ndarray:
    """Weights (W,) over sensor sites for :func:`sensed_yaw_rate`, summing to 1.

    Parameters
    ----------
    n_sites : int
    sites : {"all", "ankles", "wrists"} or None
        None or "all": equal weights. "ankles"/"wrists": equal weights on the
        sites whose name contains "ankle"/"wrist".
    names : sequence of str, optional
        Site names; default the four default sites (left_wrist, right_wrist,
        left_ankle, right_ankle), the order of :data:`sparsemocap.sensors.sites.DEFAULT_SITES`.
    """
    if sites is None or sites == "all":
        return np.full(n_sites, 1.0 / n_sites)
    if sites not in ("ankles", "wrists"):
        raise ValueError(f"sites must be 'all', 'ankles' or 'wrists'; got {sites!r}")
    names = ("left_wrist", "right_wrist", "left_ankle", "right_ankle") if names is None else tuple(names)
    if len(names) != n_sites:
        raise ValueError(f"{n_sites} sensor sites but {len(names)} site names {list(names)}")
    w = np.array([sites[:-1] in n for n in names], float)
    if not w.any():
        raise ValueError(f"no site named like {sites[:-1]!r} among {list(names)}")
    return w / w.sum()


def sensed_yaw_rate(window: np.ndarray, site_weights: np.ndarray | None = None, up: np.ndarray | None = None,
                    axis: np.ndarray | None = None) -> np.ndarray:
    """The body's yaw rate sensed by the gyros: weighted mean over sites of :func:`vertical_rate`.

    Parameters
    ----------
    window : ndarray of shape (..., F, W, 6)
        As :func:`vertical_rate`.
    site_weights : ndarray of shape (W,), optional
        Non-negative weights per site (normalised here); default equal.
    up, axis : optional
        As :func:`vertical_rate`.

    Returns
    -------
    ndarray of shape (..., F), rad/s
    """
    r = vertical_rate(window, up, axis)
    W = r.shape[-1]
    w = np.full(W, 1.0 / W) if site_weights is None else np.asarray(site_weights, float)
    if w.shape != (W,) or np.any(w < 0) or not w.sum() > 0:
        raise ValueError(f"site_weights must be {W} non-negative numbers, not all 0; got {w!r}")
    return r @ (w / w.sum())


def sensed_heading(rate: np.ndarray, fps: float, heading0: float = 0.0) -> np.ndarray:
    """Heading (F,) rad integrated from yaw rates (F,) rad/s at ``fps`` Hz: h_0 + Σ_{s≤t, s≥1} ψ̇_s / fps.

    The change into frame t is rate_t / fps (the rate at the end of the step:
    what a causal stream has); frame 0 is ``heading0``.
    """
    rate = np.asarray(rate, float)
    out = np.empty(rate.shape)
    out[..., 0] = heading0
    np.cumsum(rate[..., 1:] / fps, axis=-1, out=out[..., 1:])
    out[..., 1:] += heading0
    return out
