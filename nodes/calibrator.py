"""``calibrator``: raw Wii Remote counts → ``sensor_msgs/Imu`` in SI units, with the gyro bias measured at rest.

Subscribes (relative names, beside one ``wiimote_driver``):

``raw`` (``sparsemocap_msgs/WiimoteRaw``), ``device_calibration`` (``sparsemocap_msgs/DeviceCalibration``,
latched), ``recalibrate`` and ``reset_yaw`` (``std_msgs/Empty``: request topics).

Publishes ``imu`` (``sensor_msgs/Imu``: m/s², rad/s, orientation sensor → world with Y up
from the tilt filter, yaw relative to the last reset and marked unobservable) and
``calibrated`` (``sparsemocap_msgs/CalibrationStatus``, latched) after every calibration
window. Holding ``chord`` (A+B) for ``chord_hold_s`` (2 s) also re-calibrates. The bias
survives reconnections of the same remote; a new remote (another ``device_id``) is
calibrated afresh. Until a window succeeds the gyro is published uncorrected, its
covariance widened by the turn-on bias spread.

The maths live in :mod:`sparsemocap.sensors.calibration`; parameters in ``config/calibrator.yaml``.
"""

from __future__ import annotations

import numpy as np

from sparsemocap.graph.node import Node
from sparsemocap.graph.params import ParameterError
from sparsemocap.graph.qos import QoSProfile, ReliabilityPolicy, qos_profile_latched, qos_profile_sensor_data
from sparsemocap.msgs import get_message_class
from sparsemocap.sensors import reports as R
from sparsemocap.sensors.calibration import (DEFAULT_MAX_ACCEL_STD, DEFAULT_MAX_GYRO_STD, ChordHold, ImuCalibrator,
                                             RestCalibrator, TiltFilter)

WiimoteRaw = get_message_class("sparsemocap_msgs/msg/WiimoteRaw")
DeviceCalibration = get_message_class("sparsemocap_msgs/msg/DeviceCalibration")
CalibrationStatus = get_message_class("sparsemocap_msgs/msg/CalibrationStatus")
Imu = get_message_class("sensor_msgs/msg/Imu")
Empty = get_message_class("std_msgs/msg/Empty")
Header = get_message_class("std_msgs/msg/Header")
Quaternion = get_message_class("geometry_msgs/msg/Quaternion")
Vector3 = get_message_class("geometry_msgs/msg/Vector3")


def _vec(v) -> object:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def device_warnings(own: list[str], sent: str) -> list[str]:
    """The warnings worth logging for one ``device_calibration`` message: the calibrator's own judgement of
    the bytes, plus what the driver's ``warning`` (its warnings joined by "; ") says beyond that — the driver
    judged the same bytes, so its copy of a warning is dropped, not logged twice."""
    rest = sent or ""
    for w in own:
        rest = rest.replace(w, "")
    rest = "; ".join(p for p in rest.split("; ") if p.strip())  # the separators the removals left behind
    return [*own, rest] if rest else list(own)


class CalibratorNode(Node):
    def __init__(self, options=None):
        super().__init__("calibrator", options=options)
        fqn = self.get_fully_qualified_name()
        ns = self.get_namespace().strip("/").split("/")[-1]
        self.site = self.declare_parameter("site", "", "site name in the messages ('' = the namespace's last part)") or ns
        warmup = self.declare_parameter("warmup", 100, "samples discarded before the window")
        window = self.declare_parameter("window", 100, "samples averaged for the gyro bias")
        max_gyro_std = self.declare_parameter("max_gyro_std", float(DEFAULT_MAX_GYRO_STD), "largest still gyro spread per axis, rad/s")
        max_accel_std = self.declare_parameter("max_accel_std", float(DEFAULT_MAX_ACCEL_STD), "largest still accelerometer spread per axis, m/s^2")
        gain = self.declare_parameter("tilt_gain", 1.0, "gravity pull of the tilt filter, 1/s")
        gate = self.declare_parameter("tilt_gate", 0.2, "gravity pull fades out as | |a|/g - 1 | reaches this")
        chord = self.declare_parameter("chord", "A+B", "button chord that re-calibrates when held")
        hold_s = self.declare_parameter("chord_hold_s", 2.0, "how long the chord must be held, s")
        self.retry = self.declare_parameter("retry", True, "start a new window after a refused one")
        on_start = self.declare_parameter("calibrate_on_start", True, "calibrate as soon as samples arrive")
        queue = self.declare_parameter("raw_queue", 200, "raw messages buffered (best effort)")
        try:
            chord_bits = R.parse_buttons(chord)
            self.cal = ImuCalibrator(RestCalibrator(warmup, window, max_gyro_std, max_accel_std), TiltFilter(gain, gate))
        except ValueError as exc:
            raise ParameterError(f"node '{fqn}': {exc}") from None
        self.chord = ChordHold(chord_bits, hold_s)
        self.device_id: str | None = None
        self._refusals = 0
        self._device_verdict: tuple | None = None  # (device_id, warnings) of the last device calibration
        if on_start:
            self.cal.recalibrate()
        self.imu_pub = self.create_publisher(Imu, "imu", qos_profile_sensor_data)
        self.status_pub = self.create_publisher(CalibrationStatus, "calibrated", qos_profile_latched)
        self.create_subscription(DeviceCalibration, "device_calibration", self.on_device_calibration, qos_profile_latched)
        self.create_subscription(Empty, "recalibrate", self.on_recalibrate, 10)
        self.create_subscription(Empty, "reset_yaw", self.on_reset_yaw, 10)
        self.create_subscription(WiimoteRaw, "raw", self.on_raw, QoSProfile(depth=queue, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.publish_status(None, "waiting for a still remote" if on_start else "not calibrated")

    def on_device_calibration(self, msg) -> None:
        warnings = self.cal.set_device_calibration(bytes(msg.accel_eeprom), bytes(msg.motionplus_block)
                                                   if msg.motionplus_present else None, msg.accel_source)
        warnings = device_warnings(warnings, msg.warning)
        # the same remote's same verdict again (the latched message re-delivered, a reconnection) only informs
        again = (msg.device_id, warnings) == self._device_verdict
        self._device_verdict = (msg.device_id, warnings)
        for w in warnings:
            (self.get_logger().info if again else self.get_logger().warning)("%s: %s", self.site, w)
        if self.device_id is not None and msg.device_id != self.device_id:
            self.get_logger().info("%s: a different remote (%s); calibrating afresh", self.site, msg.device_id)
            self.cal.bias_ = None
            self.cal.recalibrate()
        self.device_id = msg.device_id

    def on_recalibrate(self, _msg) -> None:
        self.get_logger().info("%s: re-calibration requested; keep the remote still", self.site)
        self.cal.recalibrate()
        self.publish_status(None, "collecting")

    def on_reset_yaw(self, _msg) -> None:
        self.cal.tilt.reset_yaw()

    def on_raw(self, msg) -> None:
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        if self.chord.update(t, int(msg.buttons)):
            self.on_recalibrate(None)
        gyro = slow = None
        if msg.motionplus_valid:  # the message orders rates (yaw, roll, pitch); the maths (pitch, roll, yaw)
            gyro = np.asarray(msg.gyro_counts, float)[::-1]
            slow = np.asarray(msg.gyro_slow, bool)[::-1]
        s = self.cal.process(t, np.asarray(msg.accel_counts, float), gyro, slow)
        q = s.orientation
        self.imu_pub.publish(Imu(
            header=Header(stamp=msg.header.stamp, frame_id=msg.header.frame_id or self.site),
            orientation=Quaternion(w=float(q[0]), x=float(q[1]), y=float(q[2]), z=float(q[3])),
            orientation_covariance=s.orientation_covariance,
            angular_velocity=_vec(s.gyro if s.gyro is not None else np.zeros(3)),
            angular_velocity_covariance=s.angular_velocity_covariance,
            linear_acceleration=_vec(s.accel), linear_acceleration_covariance=s.linear_acceleration_covariance))
        if s.calibration is not None:
            r = s.calibration
            if r.ok:
                self._refusals = 0
                self.get_logger().info("%s: calibrated, gyro bias %s rad/s from %d samples", self.site,
                                       np.array2string(r.gyro_bias, precision=5), r.samples)
            else:
                self._refusals += 1
                # the first refusal warns; repeats (a remote that keeps moving) only inform
                (self.get_logger().warning if self._refusals == 1 else self.get_logger().info)(
                    "%s: calibration refused: %s", self.site, r.reason)
                if self.retry:
                    self.cal.recalibrate()
            self.publish_status(msg.header.stamp, "" if r.ok else r.reason + (
                " (keeping the previous bias)" if self.cal.bias_ is not None else ""), r.samples)

    def publish_status(self, stamp, reason: str, samples: int = 0) -> None:
        bias = self.cal.bias_ if self.cal.bias_ is not None else np.zeros(3)
        header = Header(frame_id=self.site) if stamp is None else Header(stamp=stamp, frame_id=self.site)
        self.status_pub.publish(CalibrationStatus(header=header, site=self.site, calibrated=self.cal.bias_ is not None,
                                                  reason=reason, gyro_bias=bias, samples=samples))
