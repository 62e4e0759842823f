"""From raw Wii Remote counts to SI inertial samples: calibration at rest, tilt filter.

Pieces, each usable alone (the ``calibrator`` node only wires them):

* :func:`device_calibration_from_bytes` — judge the bytes a remote reported (checksum,
  CRC, sane scales) and fall back to the documented defaults with a warning;
* :class:`RestCalibrator` — the gyro bias at rest (thesis §1.2, ``WIIMOTE.md``
  "calibration at rest"): discard ``warmup`` samples, average ``window`` samples,
  refuse with a reason when any axis's spread is above its limit or a gyro axis left
  its slow range (the remote moved);
* :func:`tilt_step` / :class:`TiltFilter` — a complementary filter (Mahony-style,
  proportional only): the gyro propagates the orientation, gravity pulls pitch and
  roll back; yaw has no reference and is marked unobservable in the covariance;
* :class:`ChordHold` — a button chord held for a time (A+B for 2 s re-calibrates);
* :class:`ImuCalibrator` — all of the above for one remote, sample by sample.

Frames: sensor axes as the remote's (``WIIMOTE.md``); the orientation is sensor →
world with the project's world frame, Y up (``DESIGN.md``), its heading (about +Y)
arbitrary until :meth:`TiltFilter.reset_yaw` sets it to zero. Units: m/s², rad/s, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from sparsemocap.motion import quat
from sparsemocap.sensors import reports as R
from sparsemocap.sensors.imu import G0
from sparsemocap.sensors.wiimote import (DEFAULT_ACCEL_CALIBRATION, DEFAULT_MOTIONPLUS_CALIBRATION, AccelCalibration,
                                         MotionPlusCalibration, WiimoteParams, accel_counts_to_si, gyro_counts_to_si)

__all__ = ["device_calibration_from_bytes", "motionplus_problems", "MP_ZERO_TOLERANCE", "MP_SLOW_COUNTS_PER_DPS_RANGE",
           "MP_FAST_COUNTS_PER_DPS_RANGE", "judge_motionplus", "RestResult", "RestCalibrator", "tilt_step", "TiltFilter", "ChordHold",
           "ImuSample", "ImuCalibrator", "UP", "YAW_VARIANCE", "DEFAULT_MAX_GYRO_STD", "DEFAULT_MAX_ACCEL_STD"]

#: World up (Y up, as CMU).
UP = np.array([0.0, 1.0, 0.0])
#: Variance (rad²) given to the heading: unobservable without a reference (ROS convention: very large).
YAW_VARIANCE = 1e6
#: ROS ``wiimote`` node's limit of 50 gyro counts, in the slow range (8192/440 counts per °/s), rad/s.
DEFAULT_MAX_GYRO_STD = 50.0 / (8192.0 / 440.0) * np.pi / 180.0
#: Accelerometer spread limit, m/s². The ROS node allows 1 count of its 8-bit data (4 ten-bit counts ≈
#: 0.38 m/s²); Y and Z here have 2-count steps, so a still remote sitting on a step boundary already
#: shows ≈ 1 count (0.094 m/s²) of spread. 0.2 m/s² is above that and well below any hand motion.
DEFAULT_MAX_ACCEL_STD = 0.2


# Plausible MotionPlus calibration values (../shared/WIIMOTE.md), used to judge a block whose CRC fails
# (the CRC rule is ours, unconfirmed on real remotes, so a mismatch alone is only a warning) and to refuse
# nonsense in any block:
# * zero points: the rates are 14-bit, 0…16383, ≈ 8192 at rest. Both ranges span the full 14 bits
#   (slow ±440 °/s at 8192/440 counts per °/s = ±8192 counts), so a zero more than 1/8 of the half
#   scale (1024 counts) from mid-scale would cut one direction's range by more than 1/8 (55 °/s slow):
#   not a working sensor. The virtual model's zero spread is σ 150 counts (7σ inside).
# * scales, counts per °/s = (scale − zero) / (degrees_div_6 × 6) in 14-bit counts: the sources give
#   16.1 (Dolphin) … 20 (wiibrew) slow and 3.63 … 4.4 fast; we accept that span widened by 25 % on
#   each side (the virtual model's per-device spread is σ 1 %). A degree factor of 0 divides by zero.
#: Largest distance of a block's zero point from the 14-bit mid-scale 8192, 14-bit counts.
MP_ZERO_TOLERANCE = 1024.0
#: Accepted counts per °/s of the slow (sensitive) block: the sources' 16.1…20, widened by 25 %.
MP_SLOW_COUNTS_PER_DPS_RANGE = (16.1 / 1.25, 20.0 * 1.25)
#: Accepted counts per °/s of the fast block: the sources' 3.63…4.4, widened by 25 %.
MP_FAST_COUNTS_PER_DPS_RANGE = (3.63 / 1.25, 4.4 * 1.25)
_MID_SCALE = 8192.0


def motionplus_problems(mp: MotionPlusCalibration) -> list[str]:
    """Why the values of a MotionPlus calibration are not plausible (empty list: they are).

    Checks each block's degree factor, zero points (within ``MP_ZERO_TOLERANCE`` of 8192) and
    scales (counts per °/s within ``MP_SLOW_COUNTS_PER_DPS_RANGE`` / ``MP_FAST_COUNTS_PER_DPS_RANGE``).
    The CRC is not looked at.
    """
    problems = []
    for name, blk, (lo, hi) in (("fast", mp.fast, MP_FAST_COUNTS_PER_DPS_RANGE),
                                ("slow", mp.slow, MP_SLOW_COUNTS_PER_DPS_RANGE)):
        if blk.degrees_div_6 <= 0:
            problems.append(f"{name} block has a zero degree factor")
            continue
        zero, cpd = blk.zero14(), blk.counts_per_dps()
        for axis, z, c in zip(("x (pitch)", "y (roll)", "z (yaw)"), zero, cpd):
            if abs(z - _MID_SCALE) > MP_ZERO_TOLERANCE:
                problems.append(f"{name} {axis} zero {z:.0f} is not within {MP_ZERO_TOLERANCE:.0f} of {_MID_SCALE:.0f}")
            if not lo <= c <= hi:
                problems.append(f"{name} {axis} scale {c:.2f} counts per deg/s is not in [{lo:.2f}, {hi:.2f}]")
    return problems


def judge_motionplus(mp: MotionPlusCalibration) -> tuple[bool, str]:
    """``(use it, warning)`` for a parsed MotionPlus block: implausible values are refused (CRC or not);
    plausible values are used, a CRC mismatch only warned about. ``warning`` is "" for a clean block."""
    problems = motionplus_problems(mp)
    if problems:
        crc = "fails its CRC and " if not mp.crc_ok else ""
        return False, f"{crc}has implausible values ({'; '.join(problems)})"
    if not mp.crc_ok:
        return True, ("crc mismatch (the CRC rule is not confirmed on real remotes); its values are plausible, "
                      "so it is used")
    return True, ""


def device_calibration_from_bytes(accel_bytes: bytes, motionplus_bytes: bytes | None) -> tuple[
        AccelCalibration, MotionPlusCalibration | None, list[str]]:
    """Parse and judge a remote's calibration bytes.

    Parameters
    ----------
    accel_bytes : bytes
        The 10 EEPROM bytes (0x0016 layout, checksum last).
    motionplus_bytes : bytes or None
        The 32-byte MotionPlus block (0x04A60020); None or all zeros when there is no MotionPlus.

    Returns
    -------
    accel : AccelCalibration
        The device's, or ``DEFAULT_ACCEL_CALIBRATION`` when it fails its checksum or has a
        non-positive gain.
    motionplus : MotionPlusCalibration or None
        The device's when its values are plausible (:func:`motionplus_problems`; a CRC mismatch
        alone only warns), ``DEFAULT_MOTIONPLUS_CALIBRATION`` when they are not, None when absent.
    warnings : list of str
        One per fallback or CRC mismatch, saying why.
    """
    warnings = []
    try:
        acc = AccelCalibration.from_eeprom(bytes(accel_bytes))
        if not acc.valid:
            why = "fails its checksum" if not acc.checksum_ok else f"has a non-positive gain (zero {acc.zero}, one g {acc.one})"
            warnings.append(f"accelerometer calibration {why}; using the documented defaults")
            acc = DEFAULT_ACCEL_CALIBRATION
    except ValueError as exc:
        warnings.append(f"accelerometer calibration unreadable ({exc}); using the documented defaults")
        acc = DEFAULT_ACCEL_CALIBRATION
    mp = None
    if motionplus_bytes is not None and any(bytes(motionplus_bytes)):
        try:
            mp = MotionPlusCalibration.from_bytes(bytes(motionplus_bytes))
            use, why = judge_motionplus(mp)
            if not use:
                warnings.append(f"MotionPlus calibration {why}; using the documented defaults")
                mp = DEFAULT_MOTIONPLUS_CALIBRATION
            elif why:
                warnings.append(f"MotionPlus calibration: {why}")
        except ValueError as exc:
            warnings.append(f"MotionPlus calibration unreadable ({exc}); using the documented defaults")
            mp = DEFAULT_MOTIONPLUS_CALIBRATION
    return acc, mp, warnings


# --------------------------------------------------------------------------- rest calibration

@dataclass(frozen=True)
class RestResult:
    """Outcome of one calibration window.

    Attributes
    ----------
    ok : bool
    reason : str
        Why it was refused ("" when ok).
    gyro_bias : ndarray of shape (3,), rad/s
        Mean gyro rate over the window (the bias, if the remote was still).
    gyro_std, accel_std : ndarray of shape (3,)
        Per-axis spread over the window, rad/s and m/s².
    accel_mean : ndarray of shape (3,), m/s²
    samples : int
    """

    ok: bool
    reason: str
    gyro_bias: np.ndarray
    gyro_std: np.ndarray
    accel_std: np.ndarray
    accel_mean: np.ndarray
    samples: int


def rest_statistics(accel: np.ndarray, gyro: np.ndarray | None, slow: np.ndarray | None,
                    max_gyro_std: float, max_accel_std: float) -> RestResult:
    """Judge one window of samples taken at rest.

    Parameters
    ----------
    accel : ndarray of shape (n, 3), m/s²
    gyro : ndarray of shape (n, 3), rad/s, or None (no MotionPlus)
    slow : ndarray of bool, shape (n, 3), or None
    max_gyro_std : float, rad/s
    max_accel_std : float, m/s²
    """
    accel = np.asarray(accel, float)
    n = len(accel)
    a_std = accel.std(axis=0)
    a_mean = accel.mean(axis=0)
    if gyro is None:
        return RestResult(False, "no MotionPlus data: no gyro bias to measure", np.zeros(3), np.zeros(3), a_std, a_mean, n)
    gyro = np.asarray(gyro, float)
    g_std = gyro.std(axis=0)
    bias = gyro.mean(axis=0)
    reasons = []
    if slow is not None and not np.all(slow):
        axes = [name for name, s in zip(("x (pitch)", "y (roll)", "z (yaw)"), np.all(slow, axis=0)) if not s]
        reasons.append(f"gyro axis {', '.join(axes)} left its slow range")
    for k, name in enumerate("xyz"):
        if g_std[k] > max_gyro_std:
            reasons.append(f"gyro {name} spread {np.degrees(g_std[k]):.2f} deg/s > limit {np.degrees(max_gyro_std):.2f} deg/s")
        if a_std[k] > max_accel_std:
            reasons.append(f"accel {name} spread {a_std[k]:.3f} m/s^2 > limit {max_accel_std:.3f} m/s^2")
    if reasons:
        return RestResult(False, "moving: " + "; ".join(reasons), bias, g_std, a_std, a_mean, n)
    return RestResult(True, "", bias, g_std, a_std, a_mean, n)


class RestCalibrator:
    """Gyro bias from a still remote: warm-up discard, averaging window, refusal if it moved.

    Parameters
    ----------
    warmup : int, default=100
        Samples discarded first (the remote settling after being put down, ~1 s).
    window : int, default=100
        Samples averaged. The bias error is about σ/√window per axis (σ the per-sample noise).
    max_gyro_std : float, default=DEFAULT_MAX_GYRO_STD
        Largest per-axis gyro spread (rad/s) accepted as "still".
    max_accel_std : float, default=DEFAULT_MAX_ACCEL_STD
        Largest per-axis accelerometer spread (m/s²) accepted as "still".

    Attributes
    ----------
    collecting : bool
        A window is being gathered.
    result_ : RestResult or None
        The last window's outcome.
    """

    def __init__(self, warmup: int = 100, window: int = 100, max_gyro_std: float = DEFAULT_MAX_GYRO_STD,
                 max_accel_std: float = DEFAULT_MAX_ACCEL_STD):
        if int(warmup) < 0 or int(window) < 2:
            raise ValueError(f"RestCalibrator needs warmup >= 0 and window >= 2; got warmup={warmup!r}, window={window!r}")
        self.warmup, self.window = int(warmup), int(window)
        self.max_gyro_std, self.max_accel_std = float(max_gyro_std), float(max_accel_std)
        self.collecting = False
        self.result_: RestResult | None = None
        self._seen = 0
        self._a: list = []
        self._g: list = []
        self._s: list = []

    def start(self) -> None:
        """Begin a new window (warm-up first)."""
        self.collecting = True
        self._seen = 0
        self._a, self._g, self._s = [], [], []

    def add(self, accel: np.ndarray, gyro: np.ndarray | None, slow: np.ndarray | None = None) -> RestResult | None:
        """Add one sample (m/s², rad/s or None); returns the window's result when it completes."""
        if not self.collecting:
            return None
        self._seen += 1
        if self._seen <= self.warmup:
            return None
        self._a.append(np.asarray(accel, float))
        self._g.append(None if gyro is None else np.asarray(gyro, float))
        self._s.append(None if slow is None else np.asarray(slow, bool))
        if len(self._a) < self.window:
            return None
        self.collecting = False
        no_gyro = any(g is None for g in self._g)
        res = rest_statistics(np.array(self._a), None if no_gyro else np.array(self._g),
                              None if no_gyro or any(s is None for s in self._s) else np.array(self._s),
                              self.max_gyro_std, self.max_accel_std)
        self.result_ = res
        return res


# --------------------------------------------------------------------------- tilt filter

def orientation_from_gravity(accel: np.ndarray, up: np.ndarray = UP) -> np.ndarray:
    """The sensor → world quaternion (4,) that turns the measured up direction onto world ``up``, heading 0.

    ``accel`` (3,) m/s² is the specific force of a still remote (it points up).
    """
    v = np.asarray(accel, float)
    v = v / np.linalg.norm(v)
    axis = np.cross(v, up)
    s = np.linalg.norm(axis)
    c = float(np.dot(v, up))
    if s < 1e-9:  # parallel or anti-parallel: any perpendicular axis
        q = quat.identity() if c > 0 else quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi)
    else:
        q = quat.from_axis_angle(axis, np.arctan2(s, c))
    return quat.swing_twist_yaw(q)[1]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross costs ~10x more on single vectors; this runs per sample)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def tilt_step(q: np.ndarray, gyro: np.ndarray, accel: np.ndarray, dt: float, gain: float,
              gate: float = 0.2, up: np.ndarray = UP) -> tuple[np.ndarray, np.ndarray, float]:
    """One complementary-filter step.

    Parameters
    ----------
    q : ndarray of shape (4,), sensor → world
    gyro : ndarray of shape (3,), rad/s, sensor frame (bias removed)
    accel : ndarray of shape (3,), m/s², sensor frame
    dt : float, s
    gain : float, 1/s
        Pull toward gravity: tilt errors decay with time constant 1/gain.
    gate : float, default=0.2
        The pull fades linearly to zero as ``| |accel|/g - 1 |`` grows to ``gate``
        (a remote being accelerated does not measure gravity).

    Returns
    -------
    q : ndarray of shape (4,), updated
    residual : ndarray of shape (3,), rad
        ``v_meas × v_est``, the tilt disagreement (sensor frame) that was fed back.
    weight : float
        The gate's weight in [0, 1].
    """
    a = np.asarray(accel, float)
    norm = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    w = 0.0 if norm < 1e-9 else max(0.0, 1.0 - abs(norm / G0 - 1.0) / gate)
    v_est = up @ quat.to_matrix(q)  # where the filter thinks up is, sensor frame (Rᵀ up)
    e = _cross(a / norm, v_est) if norm >= 1e-9 else np.zeros(3)
    # q ⊗ exp(ω dt) turns v_est by −ω dt; the added gain·e turns it toward v_meas.
    omega = np.asarray(gyro, float) + gain * w * e
    q = quat.normalize(quat.mul(q, quat.from_rotvec(omega * dt)))
    return q, e, w


class TiltFilter:
    """Pitch and roll from gravity, propagated by the gyro; yaw relative to the last reset.

    Parameters
    ----------
    gain : float, default=1.0
        Gravity pull, 1/s (time constant 1 s: slow enough to ride through steps and
        swings, fast enough to bound drift from a residual bias b at b/gain).
    gate : float, default=0.2
        See :func:`tilt_step`.

    Attributes
    ----------
    orientation_ : ndarray of shape (4,) or None
        Sensor → world (Y up), wxyz; None before the first sample.
    residual_var_ : float
        Running mean (over ~1/gain s) of the squared gated gravity disagreement, rad².
    """

    def __init__(self, gain: float = 1.0, gate: float = 0.2):
        if not gain > 0 or not gate > 0:
            raise ValueError(f"TiltFilter needs gain > 0 and gate > 0; got gain={gain!r}, gate={gate!r}")
        self.gain, self.gate = float(gain), float(gate)
        self.orientation_: np.ndarray | None = None
        self.residual_var_ = 0.0

    def update(self, gyro: np.ndarray | None, accel: np.ndarray, dt: float) -> np.ndarray:
        """Advance by one sample (``gyro`` None: accelerometer only) and return the orientation."""
        if self.orientation_ is None:
            self.orientation_ = orientation_from_gravity(accel)
            return self.orientation_
        g = np.zeros(3) if gyro is None else gyro
        self.orientation_, e, w = tilt_step(self.orientation_, g, accel, float(dt), self.gain, self.gate)
        alpha = min(1.0, self.gain * float(dt))
        self.residual_var_ += alpha * (w * float(e @ e) - self.residual_var_)
        return self.orientation_

    def reset_yaw(self) -> None:
        """Make the current heading zero (keeps pitch and roll)."""
        if self.orientation_ is not None:
            self.orientation_ = quat.normalize(quat.swing_twist_yaw(self.orientation_)[1])

    def tilt_variance(self, accel_std: np.ndarray, gyro_std: np.ndarray, bias_std: np.ndarray, dt: float,
                      accel_bias_std: np.ndarray | float = 0.0) -> float:
        """Steady-state pitch/roll error variance, rad², of the first-order loop.

        With ``e ← (1 − k dt) e + k dt n_a + dt n_g + dt b`` (k the gain, n_a the accelerometer's
        tilt noise σ_a/g per sample, n_g the gyro noise per sample, b the residual bias),
        ``var ≈ k dt σ_a'²/2 + dt σ_g²/(2k) + (σ_b/k)²``; σ_a'² adds the measured residual
        (dynamic acceleration the gate let through) to the white noise. An accelerometer zero
        error (``accel_bias_std``, m/s², from the factory calibration) is not averaged away:
        it tilts the gravity reference itself by about ``σ_z/g``.
        """
        k = self.gain
        sa2 = float(np.mean(np.square(accel_std))) / G0 ** 2 + self.residual_var_
        sg2 = float(np.mean(np.square(gyro_std)))
        sb2 = float(np.mean(np.square(bias_std)))
        sz2 = float(np.mean(np.square(accel_bias_std))) / G0 ** 2
        return k * dt * sa2 / 2.0 + dt * sg2 / (2.0 * k) + sb2 / k ** 2 + sz2

    def covariance(self, tilt_var: float) -> np.ndarray:
        """Row-major 3×3 orientation covariance about world x, y, z: tilt on x and z, yaw (about Y) unobservable."""
        return np.diag([tilt_var, YAW_VARIANCE, tilt_var]).ravel()


class ChordHold:
    """Fires once when all buttons of ``chord`` have been held for ``hold_s`` seconds (sample time)."""

    def __init__(self, chord: int = R.BTN_A | R.BTN_B, hold_s: float = 2.0):
        self.chord, self.hold_s = int(chord), float(hold_s)
        self._since: float | None = None
        self._fired = False

    def update(self, t: float, buttons: int) -> bool:
        if (buttons & self.chord) != self.chord:
            self._since, self._fired = None, False
            return False
        if self._since is None:
            self._since = t
        if not self._fired and t - self._since >= self.hold_s:
            self._fired = True
            return True
        return False


# --------------------------------------------------------------------------- one remote

@dataclass
class ImuSample:
    """One calibrated sample (what ``sensor_msgs/Imu`` carries).

    ``gyro`` is None without MotionPlus data; covariances are row-major 3×3 (9,).
    """

    time: float
    accel: np.ndarray
    gyro: np.ndarray | None
    orientation: np.ndarray
    orientation_covariance: np.ndarray
    angular_velocity_covariance: np.ndarray
    linear_acceleration_covariance: np.ndarray
    calibration: RestResult | None = None  # set on the sample that completed a calibration window


@dataclass
class ImuCalibrator:
    """Counts → calibrated SI samples for one remote: device calibration, rest bias, tilt filter.

    Parameters
    ----------
    rest : RestCalibrator
    tilt : TiltFilter
    params : WiimoteParams
        Noise figures used until a rest window measures them, and the uncertainty of an
        unmeasured bias (``gyro_turn_on_bias_dps``) and its drift (``gyro_bias_walk_dps_per_rts``).
    max_dt : float, default=0.1
        Longer gaps between samples (a reconnection) are not integrated.

    Attributes
    ----------
    bias_ : ndarray of shape (3,) or None
        The gyro bias in use, rad/s (kept across reconnections).
    bias_time_ : float or None
        Sample time it was measured.
    warnings_ : list of str
        From the last device calibration.
    """

    rest: RestCalibrator = field(default_factory=RestCalibrator)
    tilt: TiltFilter = field(default_factory=TiltFilter)
    params: WiimoteParams = field(default_factory=WiimoteParams)
    max_dt: float = 0.1

    def __post_init__(self):
        self.accel_cal: AccelCalibration = DEFAULT_ACCEL_CALIBRATION
        self.motionplus_cal: MotionPlusCalibration | None = DEFAULT_MOTIONPLUS_CALIBRATION
        self.accel_source = "default"
        self.warnings_: list[str] = []
        self.bias_: np.ndarray | None = None
        self.bias_std_: np.ndarray | None = None
        self.bias_time_: float | None = None
        self.accel_std_ = self.params.accel_sigma_si()
        self.gyro_std_ = self.params.gyro_sigma_si()
        self._last_t: float | None = None

    def set_device_calibration(self, accel_bytes: bytes, motionplus_bytes: bytes | None,
                               accel_source: str = "eeprom") -> list[str]:
        """Use a remote's reported calibration (judged by :func:`device_calibration_from_bytes`); returns warnings.

        The same calibration again (a reconnection, a MotionPlus unplugged — ``motionplus_bytes``
        None — and plugged back) keeps the bias. A different MotionPlus
        calibration invalidates a bias measured through the old one (its zero levels differ),
        so the bias is dropped and a new window started; a window in progress restarts.
        """
        old_mp = self.motionplus_cal
        self.accel_cal, mp, self.warnings_ = device_calibration_from_bytes(accel_bytes, motionplus_bytes)
        # No MotionPlus now (unplugged): no gyro data to convert; keep the last block so that the same
        # MotionPlus plugged back keeps its bias and only a different block drops it.
        self.motionplus_cal = mp if mp is not None else old_mp
        if self.motionplus_cal != old_mp:
            if self.bias_ is not None:
                self.bias_ = self.bias_std_ = self.bias_time_ = None
                self.rest.start()
            elif self.rest.collecting:
                self.rest.start()
        self.accel_source = "default" if self.accel_cal is DEFAULT_ACCEL_CALIBRATION else accel_source
        return self.warnings_

    def to_si(self, accel_counts, gyro_counts, slow) -> tuple[np.ndarray, np.ndarray | None]:
        """Counts → (accel (3,) m/s², gyro (3,) rad/s with the bias removed, or None)."""
        a = accel_counts_to_si(np.asarray(accel_counts, float), self.accel_cal)
        if gyro_counts is None:
            return a, None
        g = gyro_counts_to_si(np.asarray(gyro_counts, float), np.asarray(slow, bool), self.motionplus_cal)
        return a, g

    def recalibrate(self) -> None:
        """Start a new rest window (the old bias stays in use until a window succeeds)."""
        self.rest.start()

    def process(self, t: float, accel_counts, gyro_counts=None, slow=None) -> ImuSample:
        """One raw sample (counts; gyro in sensor order (pitch, roll, yaw)) → :class:`ImuSample`."""
        a, g_raw = self.to_si(accel_counts, gyro_counts, slow)
        result = self.rest.add(a, g_raw, slow) if self.rest.collecting else None
        if result is not None and result.ok:
            self.bias_ = result.gyro_bias
            self.bias_std_ = result.gyro_std / np.sqrt(result.samples)
            self.bias_time_ = t
            self.gyro_std_ = np.maximum(result.gyro_std, 1e-6)
            self.accel_std_ = np.maximum(result.accel_std, 1e-6)
        g = None if g_raw is None else g_raw - (self.bias_ if self.bias_ is not None else 0.0)
        dt = 0.0 if self._last_t is None else t - self._last_t
        self._last_t = t
        if not 0.0 <= dt <= self.max_dt:
            dt = 0.0  # a gap (reconnection) or a step back: do not integrate across it
        q = self.tilt.update(g, a, dt)
        bias_var = self._bias_variance(t)
        gain = (np.asarray(self.accel_cal.one, float) - np.asarray(self.accel_cal.zero, float)) / G0  # counts per m/s²
        zero_err = (self.params.accel_zero_spread_counts if self.accel_source == "default"
                    else self.params.accel_cal_error_counts) / gain  # m/s², (3,)
        nominal_dt = 1.0 / self.params.rate_hz
        tilt_var = self.tilt.tilt_variance(self.accel_std_, self.gyro_std_ if g is not None else np.zeros(3),
                                           np.sqrt(bias_var) if g is not None else np.zeros(3), nominal_dt, zero_err)
        if g is None:
            gyro_cov = np.zeros(9)
            gyro_cov[0] = -1.0  # ROS: not estimated
        else:
            gyro_cov = np.diag(self.gyro_std_ ** 2 + bias_var).ravel()
        accel_cov = np.diag(self.accel_std_ ** 2 + zero_err ** 2).ravel()
        return ImuSample(t, a, g, q.copy(), self.tilt.covariance(tilt_var), gyro_cov, accel_cov, result)

    def _bias_variance(self, t: float) -> np.ndarray:
        """Per-axis variance (3,) of the bias in use, rad²/s²: window error plus drift since, or the turn-on spread."""
        p = self.params
        walk = (p.gyro_bias_walk_dps_per_rts * np.pi / 180.0) ** 2
        if self.bias_ is None:
            return np.full(3, (p.gyro_turn_on_bias_dps * np.pi / 180.0) ** 2)
        return self.bias_std_ ** 2 + walk * max(0.0, t - self.bias_time_)
