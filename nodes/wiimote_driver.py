"""``wiimote_driver``: one Wii Remote (+ MotionPlus) on the graph, real (hidapi) or virtual.

Publishes (relative names, so a namespace such as ``/left_wrist`` groups one remote):

``raw`` (``sparsemocap_msgs/WiimoteRaw``, best effort)
    one message per data report (~100 Hz), stamped with the sample time;
``buttons`` (``sparsemocap_msgs/ButtonEvent``)
    on every change of the buttons;
``status`` (``sparsemocap_msgs/WiimoteStatus``, latched)
    on every change (connection lost / back, MotionPlus, battery, warning) and every
    ``status_period_s``;
``device_calibration`` (``sparsemocap_msgs/DeviceCalibration``, latched)
    the factory calibration bytes in use, on every change: (re)connection, a MotionPlus
    re-initialised mid-stream (its block read again) or unplugged (``motionplus_present``
    false).

The protocol lives in :mod:`sparsemocap.sensors.driver`; this node only wires it.
Parameters: see ``config/wiimote_driver.yaml``.
"""

from __future__ import annotations

import math
import time

import yaml

from sparsemocap.graph.node import Node
from sparsemocap.graph.params import ParameterError
from sparsemocap.graph.qos import QoSProfile, qos_profile_latched, qos_profile_sensor_data
from sparsemocap.msgs import get_message_class
from sparsemocap.sensors.driver import WiimoteDriver, button_changes, open_hidapi, site_leds, virtual_remote
from sparsemocap.sensors.hid import Faults

WiimoteRaw = get_message_class("sparsemocap_msgs/msg/WiimoteRaw")
ButtonEvent = get_message_class("sparsemocap_msgs/msg/ButtonEvent")
WiimoteStatus = get_message_class("sparsemocap_msgs/msg/WiimoteStatus")
DeviceCalibration = get_message_class("sparsemocap_msgs/msg/DeviceCalibration")
Header = get_message_class("std_msgs/msg/Header")
Time = get_message_class("builtin_interfaces/msg/Time")


def _finite(v) -> bool:
    return math.isfinite(v)


SITES = ("left_wrist", "right_wrist", "left_ankle", "right_ankle")
BACKENDS = ("virtual", "hidapi")


def stamp(t: float):
    """``builtin_interfaces/Time`` of ``t`` seconds."""
    sec = math.floor(t)
    ns = min(int(round((t - sec) * 1e9)), 999_999_999)
    return Time(sec=int(sec), nanosec=ns)


class WiimoteDriverNode(Node):
    def __init__(self, options=None):
        super().__init__("wiimote_driver", options=options)
        fqn = self.get_fully_qualified_name()
        backend = self.declare_parameter("backend", "virtual", "hidapi (a paired remote) or virtual (a mocap trial)")
        device = self.declare_parameter("device", "", "hidapi: path, serial or Bluetooth address ('' = the paired remote at this site's index)")
        self.site = self.declare_parameter("site", "right_wrist", "body site the remote is strapped to")
        trial = self.declare_parameter("trial", "02_02", "virtual: CMU trial id streamed (or 'still')")
        seed = self.declare_parameter("seed", 0, "virtual: seed of the set of remotes; the device seed is seed * 4 + site index")
        faults = self.declare_parameter("faults", "", "virtual: fault switches as a YAML mapping, e.g. '{drop_prob: 0.01}'")
        paced = self.declare_parameter("paced", True, "virtual: real-time pacing (false: as fast as read)")
        rest_s = self.declare_parameter("rest_s", 3.0, "virtual: seconds lying still before the trial, s")
        loop = self.declare_parameter("loop", True, "virtual: replay the trial when it ends")
        presses = self.declare_parameter("buttons", "", "virtual: scripted presses, YAML list of [t_s, chord, duration_s]")
        sensors_config = self.declare_parameter("sensors_config", "", "virtual: sensors config file ('' = the project's)")
        leds = self.declare_parameter("leds", 0, "LED bits (bit 0 = LED 1); 0 = by site index")
        self.max_reports = self.declare_parameter("max_reports_per_tick", 50, "reports read per poll at most")
        poll_period_s = self.declare_parameter("poll_period_s", 0.005, "device poll period, s")
        status_period_s = self.declare_parameter("status_period_s", 1.0, "status republish period, s")
        battery_period_s = self.declare_parameter("battery_period_s", 10.0, "battery status request period, s")
        backoff_initial_s = self.declare_parameter("backoff_initial_s", 0.2, "first reconnection delay, s")
        backoff_max_s = self.declare_parameter("backoff_max_s", 5.0, "longest reconnection delay, s")
        silence_s = self.declare_parameter("silence_timeout_s", 0.5, "no data reports this long: warn, re-send the mode, s")
        # (parameter, value, ok, expected): refused at start-up (ParameterError, exit 78: not respawned)
        checks = [("leds", leds, 0 <= leds <= 15, "an int in the range [0, 15] (bit 0 = LED 1; 0 = by site)"),
                  ("poll_period_s", poll_period_s, _finite(poll_period_s) and poll_period_s > 0, "a float > 0"),
                  ("max_reports_per_tick", self.max_reports, self.max_reports >= 1, "an int >= 1"),
                  ("status_period_s", status_period_s, _finite(status_period_s) and status_period_s > 0, "a float > 0"),
                  ("battery_period_s", battery_period_s, _finite(battery_period_s) and battery_period_s >= 0,
                   "a float >= 0 (0 = never)"),
                  ("backoff_initial_s", backoff_initial_s, _finite(backoff_initial_s) and backoff_initial_s > 0,
                   "a float > 0"),
                  ("backoff_max_s", backoff_max_s, _finite(backoff_max_s) and backoff_max_s >= backoff_initial_s,
                   f"a float >= backoff_initial_s ({backoff_initial_s!r})"),
                  ("silence_timeout_s", silence_s, _finite(silence_s) and silence_s > 0, "a float > 0"),
                  ("rest_s", rest_s, _finite(rest_s) and rest_s >= 0, "a float >= 0"),
                  ("seed", seed, seed >= 0, "an int >= 0")]
        for name, value, ok, expected in checks:
            if not ok:
                raise ParameterError(f"node '{fqn}': parameter '{name}' must be {expected}. Got {value!r} instead.")
        if backend not in BACKENDS:
            raise ParameterError(f"node '{fqn}': parameter 'backend' must be one of {list(BACKENDS)}. Got {backend!r} instead.")
        if self.site not in SITES and backend == "virtual":
            raise ParameterError(f"node '{fqn}': parameter 'site' must be one of {list(SITES)}. Got {self.site!r} instead.")
        try:
            fault_map = yaml.safe_load(faults) if faults else {}
            script = yaml.safe_load(presses) if presses else []
            if not isinstance(fault_map, dict) or not isinstance(script, list):
                raise ValueError("expected a mapping for 'faults' and a list for 'buttons'")
        except (yaml.YAMLError, ValueError) as exc:
            raise ParameterError(f"node '{fqn}': parameters 'faults'/'buttons' do not parse: {exc}") from None
        try:
            Faults.from_dict(fault_map)
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"node '{fqn}': parameter 'faults': {exc}") from None
        log = self.get_logger()
        site_index = SITES.index(self.site) if self.site in SITES else 0
        if backend == "virtual":
            try:
                self.device = virtual_remote(trial, self.site, seed=seed * 4 + site_index, faults=fault_map, paced=paced, rest_s=rest_s,
                                             loop=loop, buttons=[tuple(b) for b in script],
                                             sensors_config=sensors_config or None)
            except (ValueError, TypeError, LookupError, OSError) as exc:
                raise ParameterError(f"node '{fqn}': cannot build the virtual remote: {exc}") from None
            self._wall_origin = None

            def open_device():
                if self._wall_origin is None:
                    self._wall_origin = time.time()  # device time 0 = the first open
                self.device.open()
                return self.device
        else:
            self._wall_origin = time.time() - time.monotonic()  # samples come stamped by time.monotonic

            def open_device():
                return open_hidapi(device, site_index)
        self.driver = WiimoteDriver(open_device, leds=leds or site_leds(site_index), backoff_initial_s=backoff_initial_s,
                                    backoff_max_s=backoff_max_s, status_period_s=battery_period_s,
                                    silence_timeout_s=silence_s,
                                    log=lambda level, msg: getattr(log, level)("%s", msg))
        self.raw_pub = self.create_publisher(WiimoteRaw, "raw", qos_profile_sensor_data)
        self.button_pub = self.create_publisher(ButtonEvent, "buttons", QoSProfile(depth=50))
        self.status_pub = self.create_publisher(WiimoteStatus, "status", qos_profile_latched)
        self.cal_pub = self.create_publisher(DeviceCalibration, "device_calibration", qos_profile_latched)
        self._buttons = 0
        self.create_timer(poll_period_s, self.poll)
        self.create_timer(status_period_s, self.publish_status)

    def _header(self, t: float):
        return Header(stamp=stamp(t), frame_id=self.site)

    def poll(self) -> None:
        d = self.driver
        try:
            samples = d.poll(self.max_reports)
        except Exception as exc:  # never let one bad moment take the graph's sensor down: start over
            self.get_logger().exception("unexpected error talking to the remote; reconnecting")
            d.reset(f"unexpected error: {type(exc).__name__}: {exc}")
            samples = []
        if d.take_calibration_change():
            self.publish_calibration()
        for s in samples:
            t = (self._wall_origin or 0.0) + s.time
            gyro = s.gyro_counts or (0, 0, 0)
            slow = s.gyro_slow or (False, False, False)
            # WiimoteRaw orders the rates as the wire does (yaw, roll, pitch): reversed sensor order.
            self.raw_pub.publish(WiimoteRaw(header=self._header(t), sequence=s.sequence & 0xFFFFFFFF,
                                            accel_counts=list(s.accel_counts), gyro_counts=list(gyro[::-1]),
                                            gyro_slow=list(slow[::-1]), motionplus_valid=s.gyro_counts is not None,
                                            buttons=s.buttons))
            if s.buttons != self._buttons:
                pressed, released = button_changes(self._buttons, s.buttons)
                self._buttons = s.buttons
                self.button_pub.publish(ButtonEvent(header=self._header(t), buttons=s.buttons, pressed=pressed,
                                                    released=released))
        if d.take_status_change():
            self.publish_status()

    def publish_status(self) -> None:
        st = self.driver.status
        self.status_pub.publish(WiimoteStatus(
            header=self._header(time.time()), device_id=st.device_id, site=self.site, connected=st.connected,
            motionplus_present=st.motionplus_present, motionplus_active=st.motionplus_active,
            motionplus_kind=st.motionplus_kind, battery=st.battery, calibration_source=st.calibration_source,
            warning=st.warning if st.connected else (st.last_error or st.warning),
            report_rate_hz=st.report_rate_hz if st.connected else 0.0, reports_dropped=st.dropped,
            reports_garbage=st.garbage))

    def publish_calibration(self) -> None:
        c, st = self.driver.calibration, self.driver.status
        self.cal_pub.publish(DeviceCalibration(
            header=self._header(time.time()), device_id=st.device_id, accel_eeprom=list(c.accel_bytes[:10]),
            accel_source=c.accel_source, motionplus_present=st.motionplus_present,
            motionplus_block=list(c.motionplus_bytes[:32].ljust(32, b"\0")), motionplus_source=c.motionplus_source,
            warning="; ".join(c.warnings)))

    def destroy_node(self) -> None:
        try:
            self.driver.close()
        finally:
            super().destroy_node()
