"""The Wii Remote protocol client: pure logic over any hidapi-like device (no sockets).

:class:`WiimoteDriver` talks to one remote through an object with hidapi's
``hid.device`` interface (``write``, ``read(max_length, timeout_ms)``, ``close``,
``set_nonblocking``; ``OSError`` when the link is gone) — the real
:class:`~sparsemocap.sensors.hid.HidapiWiimote` or the
:class:`~sparsemocap.sensors.hid.VirtualWiimote`, which speak the same bytes.

Start-up (``../shared/WIIMOTE.md``), in this order, each step waiting for its reply:

1. ``15 00`` status request → 0x20 (battery, extension flag);
2. ``11 LL`` player LEDs (bit 0, rumble, stays clear);
3. ``17 00 00 00 16 00 0A`` accelerometer calibration; a bad checksum or a read
   error falls back to the copy at 0x0020, then to the documented defaults (with a
   warning);
4. ``17 04 A6 00 FA 00 06`` MotionPlus detect (``00 00 A6 20 00 05`` add-on,
   ``00 00 A4 20 00 05`` built-in / -TR); error 7 → look for an already active one at
   ``04 A4 00 FA``, else none (accelerometer only);
5. ``17 04 A6 00 20 00 20`` the 32-byte MotionPlus calibration, read while it is still
   at its documented address (before activation; an already active one is read at
   ``04 A4 00 20``); a failed CRC with plausible values → used, with a warning (our CRC
   rule is unconfirmed on real remotes); implausible values or a read error → documented
   defaults + warning;
6. ``16 04 A6 00 F0 01 55`` initialise, ``16 04 A6 00 FE 01 04`` activate; wait for the
   status report that says the extension is connected, then check the active id at
   ``04 A4 00 FA``;
7. ``12 04 35`` continuous mode 0x35 (buttons, accelerometer, 16 extension bytes).

Error 8 (bad address, e.g. a flaky link) is retried ``read_retries`` times before a
step falls back. Streaming: every status report (an extension plugged or unplugged,
or our periodic battery request) is followed by the mode again, and an extension
change re-runs the MotionPlus steps. Undecodable or unknown reports are counted
(``status.garbage``) and skipped. A silence watchdog (``silence_timeout_s``, 0.5 s) warns
when no data report arrives while connected, lets ``report_rate_hz`` decay and re-sends
``12 04 35`` with back-off until data flow again. Every change of the calibration or of the
MotionPlus presence is flagged for republishing (:meth:`WiimoteDriver.take_calibration_change`).
Any ``OSError`` marks the remote disconnected;
:meth:`WiimoteDriver.poll` retries with exponential back-off and redoes the whole
start-up on return.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

from sparsemocap.sensors import reports as R
from sparsemocap.sensors.calibration import judge_motionplus
from sparsemocap.sensors.wiimote import (DEFAULT_ACCEL_CALIBRATION, DEFAULT_MOTIONPLUS_CALIBRATION, AccelCalibration,
                                         MotionPlusCalibration)

__all__ = ["Sample", "DriverStatus", "DeviceCalibrationInfo", "WiimoteDriver", "StartupError", "match_hid_device",
           "open_hidapi", "button_changes", "site_leds", "BATTERY_FULL", "rest_signals", "virtual_remote"]

#: Battery byte of a full set of batteries (WIIMOTE.md: full ≈ 0xC8).
BATTERY_FULL = 0xC8
_READ_SIZE = 64
#: Where an already active MotionPlus shows its calibration block (its registers move to 0xA400xx).
_ADDR_ACTIVE_MP_CAL = 0x04A40020


class StartupError(OSError):
    """The remote did not answer a start-up step in time (treated like a lost link: retried)."""


@dataclass(frozen=True)
class Sample:
    """One data report.

    Attributes
    ----------
    time : float
        Sample time, s, on the driver's clock (the device's own sample time when the
        device tells it, as the virtual remote does; else the host arrival time).
    sequence : int
        Report counter; jumps by more than 1 where reports were estimated lost.
    accel_counts : tuple of 3 int
        10-bit accelerometer X, Y, Z.
    gyro_counts : tuple of 3 int or None
        14-bit MotionPlus rates in sensor order (pitch, roll, yaw) = about (x, y, z);
        None when the report carried no MotionPlus data.
    gyro_slow : tuple of 3 bool or None
        Slow (sensitive) range per axis, same order.
    buttons : int
        Button word (``reports.BTN_*``).
    """

    time: float
    sequence: int
    accel_counts: tuple
    gyro_counts: tuple | None
    gyro_slow: tuple | None
    buttons: int


@dataclass
class DeviceCalibrationInfo:
    """What the remote said about its own calibration, and what the driver chose.

    ``accel_bytes`` / ``motionplus_bytes`` are the bytes actually used (the defaults'
    encoding when falling back); ``*_source`` says where they came from.
    """

    accel: AccelCalibration = DEFAULT_ACCEL_CALIBRATION
    accel_bytes: bytes = DEFAULT_ACCEL_CALIBRATION.to_eeprom()
    accel_source: str = "default"
    motionplus: MotionPlusCalibration | None = None
    motionplus_bytes: bytes = bytes(32)
    motionplus_source: str = "none"
    warnings: list = field(default_factory=list)


@dataclass
class DriverStatus:
    """Health of the remote as the driver sees it (what ``WiimoteStatus`` carries)."""

    connected: bool = False
    device_id: str = ""
    motionplus_present: bool = False
    motionplus_active: bool = False
    motionplus_kind: str = ""  # "builtin", "extension" or ""
    battery: float = 0.0  # 0..1
    calibration_source: str = ""
    warning: str = ""
    report_rate_hz: float = 0.0
    dropped: int = 0
    garbage: int = 0
    reconnects: int = 0
    last_error: str = ""


def site_leds(index: int) -> int:
    """LED bits (bit 0 = LED 1) showing site number ``index`` (0-based): LED ``index + 1``."""
    return 1 << (index % 4)


def button_changes(previous: int, current: int) -> tuple[int, int]:
    """``(pressed, released)`` bit masks between two button words."""
    return current & ~previous & R.BUTTON_MASK, previous & ~current & R.BUTTON_MASK


def _norm_id(text: str) -> str:
    return str(text).strip().lower().replace("-", ":")


def match_hid_device(entries: list[dict], device: str = "", index: int = 0) -> dict | None:
    """The ``hid_enumerate()`` entry whose path, serial number or Bluetooth address is ``device``.

    ``""`` picks entry ``index`` of the entries sorted by serial number (so four drivers
    with sites 0–3 and no ids share out four paired remotes). Bluetooth addresses compare
    case-insensitively with ``-`` or ``:`` separators (hidapi reports the address as the
    serial number).
    """
    if not device:
        ordered = sorted(entries, key=lambda d: _norm_id(d.get("serial_number") or ""))
        return ordered[index] if 0 <= index < len(ordered) else None
    want = _norm_id(device)
    for d in entries:
        path = d.get("path", b"")
        path = path.decode(errors="replace") if isinstance(path, bytes) else str(path)
        if device == path or want == _norm_id(d.get("serial_number") or ""):
            return d
    return None


def open_hidapi(device: str = "", index: int = 0):
    """Open a paired remote through hidapi by path, serial or Bluetooth address (``""``: see :func:`match_hid_device`).

    Raises
    ------
    OSError
        None paired, none matching ``device``, or the open failed.
    """
    from sparsemocap.sensors.hid import HidapiWiimote, hid_enumerate

    entries = hid_enumerate()
    hit = match_hid_device(entries, device, index)
    dev = HidapiWiimote()
    if hit is not None or device.startswith("/") or device.startswith("\\"):
        # a listed remote, or a hidraw path not listed (e.g. permissions on enumerate)
        path = hit["path"] if hit is not None else device.encode()
        try:
            dev.open_path(path)
        except OSError as exc:  # hidapi says only "open failed": name what, and the usual cause
            name = path.decode(errors="replace") if isinstance(path, bytes) else str(path)
            raise OSError(f"cannot open {name}: {exc} (no such device, or no read/write permission on it)") from None
    else:
        known = ", ".join(f"{(d.get('path') or b'').decode(errors='replace')} ({d.get('serial_number')})" for d in entries)
        want = repr(device) if device else f"number {index + 1} (no device id given)"
        raise OSError(f"no paired Wii Remote matches {want}; paired: {known or 'none'}")
    return dev


def _is_real(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


#: ``name: (check, expected)`` of WiimoteDriver's arguments (one message template for all).
_CONSTRAINTS = {
    "leds": (lambda v: isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 15, "an int in the range [0, 15] (bit 0 = LED 1)"),
    "nominal_rate_hz": (lambda v: _is_real(v) and v > 0, "a float > 0"),
    "reply_timeout_s": (lambda v: _is_real(v) and v > 0, "a float > 0"),
    "activate_timeout_s": (lambda v: _is_real(v) and v > 0, "a float > 0"),
    "read_retries": (lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0, "an int >= 0"),
    "backoff_initial_s": (lambda v: _is_real(v) and v > 0, "a float > 0"),
    "backoff_max_s": (lambda v: _is_real(v) and v > 0, "a float > 0"),
    "status_period_s": (lambda v: _is_real(v) and v >= 0, "a float >= 0 (0 = never)"),
    "silence_timeout_s": (lambda v: _is_real(v) and v > 0, "a float > 0"),
}


def _check_args(**kw) -> None:
    """Raise ``ValueError`` (sklearn's template) for the first argument outside its range."""
    for name, value in kw.items():
        ok, expected = _CONSTRAINTS[name]
        if not ok(value):
            raise ValueError(f"The '{name}' parameter of WiimoteDriver must be {expected}. Got {value!r} instead.")
    if kw["backoff_max_s"] < kw["backoff_initial_s"]:
        raise ValueError(f"The 'backoff_max_s' parameter of WiimoteDriver must be >= backoff_initial_s "
                         f"({kw['backoff_initial_s']!r}). Got {kw['backoff_max_s']!r} instead.")


def _is_tr(dev) -> bool:
    """A Wii Remote Plus (RVL-CNT-01-TR, product 0x0330: MotionPlus built in)?"""
    if getattr(dev, "product_id", None) == 0x0330:
        return True
    try:
        return "-TR" in str(dev.get_product_string() or "")
    except Exception:  # optional string: not every backend has it
        return False


class WiimoteDriver:
    """Protocol client for one Wii Remote (+ MotionPlus) behind a hidapi-like device.

    Parameters
    ----------
    open_device : callable
        ``open_device() -> device``: opens (or re-opens) the remote; raises ``OSError``
        when it cannot be reached. Called again on every reconnection attempt.
    leds : int, default=1
        Player LEDs to light (bit 0 = LED 1), 0..15.
    nominal_rate_hz : float, default=100.0
        Continuous-mode report rate, for the drop estimate.
    reply_timeout_s : float, default=1.0
        How long a start-up step waits for its reply.
    activate_timeout_s : float, default=1.0
        How long to wait for the status report after activating the MotionPlus.
    read_retries : int, default=3
        Retries of a memory read answered with error 8.
    backoff_initial_s, backoff_max_s : float, default=0.2, 5.0
        Reconnection back-off: doubles after each failed attempt up to the maximum.
    status_period_s : float, default=10.0
        Period of battery status requests while streaming (0 = never).
    silence_timeout_s : float, default=0.5
        Silence watchdog: after this long connected without a data report, ``status.warning``
        says so, ``report_rate_hz`` decays (the silence counts in its window) and the
        report-mode request (``12 04 35``) is re-sent, first at once, then with back-off
        doubling up to ``backoff_max_s``. The first data report clears the warning.
    clock : callable, default=time.monotonic
        Seconds; used for back-off, timeouts and (without a device clock) sample times.
    log : callable, optional
        ``log(level, message)`` with level ``"info"`` / ``"warning"``.

    Attributes
    ----------
    status : DriverStatus
    calibration : DeviceCalibrationInfo
        Of the current (last) connection.
    connections : int
        Successful start-ups so far (the first one and every reconnection).
    """

    def __init__(self, open_device: Callable[[], object], leds: int = 1, nominal_rate_hz: float = 100.0,
                 reply_timeout_s: float = 1.0, activate_timeout_s: float = 1.0, read_retries: int = 3,
                 backoff_initial_s: float = 0.2, backoff_max_s: float = 5.0, status_period_s: float = 10.0,
                 silence_timeout_s: float = 0.5, clock: Callable[[], float] = time.monotonic, log: Callable[[str, str], None] | None = None):
        _check_args(leds=leds, nominal_rate_hz=nominal_rate_hz, reply_timeout_s=reply_timeout_s,
                    activate_timeout_s=activate_timeout_s, read_retries=read_retries,
                    backoff_initial_s=backoff_initial_s, backoff_max_s=backoff_max_s, status_period_s=status_period_s,
                    silence_timeout_s=silence_timeout_s)
        self.open_device = open_device
        self.leds = int(leds)
        self.period = 1.0 / float(nominal_rate_hz)
        self.reply_timeout_s = float(reply_timeout_s)
        self.activate_timeout_s = float(activate_timeout_s)
        self.read_retries = int(read_retries)
        self.backoff_initial_s = float(backoff_initial_s)
        self.backoff_max_s = float(backoff_max_s)
        self.status_period_s = float(status_period_s)
        self.silence_timeout_s = float(silence_timeout_s)
        self.clock = clock
        self._log = log or (lambda level, msg: None)
        self.status = DriverStatus()
        self.calibration = DeviceCalibrationInfo()
        self.connections = 0
        self.dev = None
        self._backoff = self.backoff_initial_s
        self._next_attempt = float("-inf")
        self._seq = -1
        self._last_t: float | None = None
        self._recent: list[float] = []
        self._next_status_request = float("inf")
        self._changed = True
        self._cal_changed = False
        self._stream_warning = ""
        self._silence_warning = ""
        self._last_data = float("-inf")  # host clock of the last data report
        self._mode_retry_s = self.silence_timeout_s
        self._next_mode_resend = float("inf")
        self._logged: set[str] = set()

    # ------------------------------------------------------------------ public
    def take_status_change(self) -> bool:
        """True once after any change of ``status`` worth publishing (connection, MotionPlus, battery, warning)."""
        changed, self._changed = self._changed, False
        return changed

    def take_calibration_change(self) -> bool:
        """True once, while connected, after ``calibration`` or the MotionPlus presence changed.

        That is every (re)connection, a MotionPlus re-initialised mid-stream (perhaps another one,
        with another block) and a MotionPlus unplugged; what ``device_calibration`` republishes.
        """
        if not self.status.connected:
            return False
        changed, self._cal_changed = self._cal_changed, False
        return changed

    def connect(self) -> bool:
        """One attempt: open the device and run the start-up. False (and a scheduled retry) on failure."""
        self._close()
        try:
            dev = self.open_device()
        except OSError as exc:
            self._failed(f"open failed: {exc}")
            return False
        self.dev = dev
        try:
            self._start_up()
        except OSError as exc:
            self._failed(f"start-up failed: {exc}")
            return False
        was = self.connections
        self.connections += 1
        self.status.connected = True
        self.status.last_error = ""
        if was:
            self.status.reconnects += 1
        self._backoff = self.backoff_initial_s
        self._next_attempt = float("-inf")
        self._last_t = None
        self._recent.clear()
        self._next_status_request = self.clock() + self.status_period_s if self.status_period_s > 0 else float("inf")
        self._last_data = self.clock()
        self._mode_retry_s = self.silence_timeout_s
        self._changed = True
        self._cal_changed = True
        self._log("info", f"connected to {self.status.device_id or 'the remote'}: MotionPlus "
                          f"{'active (' + self.status.motionplus_kind + ')' if self.status.motionplus_active else 'absent'}, "
                          f"calibration {self.status.calibration_source}")
        return True

    def poll(self, max_reports: int = 50) -> list[Sample]:
        """Read the reports waiting now (at most ``max_reports``); reconnect first when a retry is due.

        Never raises for device trouble: a lost link is recorded in ``status`` and retried.
        """
        if self.dev is None:
            if self.clock() >= self._next_attempt:
                self.connect()
            if self.dev is None:
                return []
        out: list[Sample] = []
        try:
            if self.clock() >= self._next_status_request:
                self._next_status_request = self.clock() + self.status_period_s
                self._write(R.build_status_request())
            for _ in range(int(max_reports)):
                raw = self.dev.read(_READ_SIZE)
                if not raw:
                    break
                s = self._handle_stream_report(bytes(raw))
                if s is not None:
                    out.append(s)
            self._watch_silence(bool(out))
        except OSError as exc:
            self._lost(f"link lost: {exc}")
        return out

    def _watch_silence(self, got_data: bool) -> None:
        """The silence watchdog (see ``silence_timeout_s``); runs after every poll while connected."""
        now = self.clock()
        if got_data:
            self._last_data = now
            self._mode_retry_s = self.silence_timeout_s
            if self._silence_warning:
                self._silence_warning = ""
                self._log("info", "data reports resumed")
                self._refresh_calibration_status()
                self._changed = True
            return
        silence = now - self._last_data
        if silence < self.silence_timeout_s:
            return
        if not self._silence_warning:
            self._silence_warning = (f"no data reports for more than {self.silence_timeout_s:g} s; "
                                     f"re-sending the report mode")
            self._log("warning", self._silence_warning)
            self._next_mode_resend = now
            self._refresh_calibration_status()
            self._changed = True
        # the rate decays: the silence so far counts in the averaging window
        n = len(self._recent)
        span = (self._recent[-1] - self._recent[0]) if n >= 2 else 0.0
        self.status.report_rate_hz = (n - 1) / (span + silence) if n >= 2 else 0.0
        if now >= self._next_mode_resend:
            self._set_mode()
            self._next_mode_resend = now + self._mode_retry_s
            # doubling, but never more than 2 s apart: a remote that only needs the request again (it missed a
            # status report) should not wait out a reconnection back-off in a long silence
            cap = max(self.silence_timeout_s, min(self.backoff_max_s, 2.0))
            self._mode_retry_s = min(2.0 * self._mode_retry_s, cap)

    def reset(self, why: str) -> None:
        """Drop the link as if it had been lost (e.g. after an unexpected error): reconnect with back-off."""
        self._lost(why)

    @property
    def next_attempt(self) -> float:
        """Clock time of the next reconnection attempt (``-inf`` when connected or due)."""
        return self._next_attempt

    def close(self) -> None:
        """Close the device; the driver stays disconnected until :meth:`connect` or :meth:`poll`."""
        self._close()
        if self.status.connected:
            self.status.connected = False
            self._changed = True

    # ------------------------------------------------------------------ link state
    def _close(self) -> None:
        if self.dev is not None:
            try:
                self.dev.close()
            except Exception:  # closing a dead link must not raise
                pass
        self.dev = None

    def _failed(self, why: str) -> None:
        self._close()
        self.status.last_error = why
        self.status.connected = False
        self._next_attempt = self.clock() + self._backoff
        self._log("warning", f"{why}; retrying in {self._backoff:.1f} s")
        self._backoff = min(self._backoff * 2.0, self.backoff_max_s)
        self._changed = True

    def _lost(self, why: str) -> None:
        self.status.motionplus_active = False
        self.status.report_rate_hz = 0.0
        self._failed(why)

    def _write(self, data: bytes) -> None:
        n = self.dev.write(data)
        if n is not None and n < 0:
            raise OSError("write failed")

    # ------------------------------------------------------------------ replies
    def _await(self, accept: Callable[[object], bool], timeout: float, what: str):
        """Read until a report ``accept`` takes; status reports are noted, data skipped, garbage counted."""
        deadline = self.clock() + timeout
        while True:
            left = deadline - self.clock()
            if left <= 0:
                raise StartupError(f"no {what} within {timeout:.1f} s")
            raw = self.dev.read(_READ_SIZE, max(1, int(min(left, 0.05) * 1000)))
            if not raw:
                continue
            try:
                rep = R.parse_input_report(bytes(raw))
            except R.ReportError:
                self.status.garbage += 1
                continue
            if isinstance(rep, R.Status):
                self._note_status(rep)
            if accept(rep):
                return rep

    def _read_mem(self, address: int, size: int) -> tuple[int, bytes]:
        """Read ``size`` bytes at ``address``: ``(error code, data)``; error 8 retried."""
        for attempt in range(self.read_retries + 1):
            self._write(R.build_read(address, size))
            data = b""
            err = R.ERR_OK
            while len(data) < size:
                want = (address + len(data)) & 0xFFFF
                rep = self._await(lambda r, w=want: isinstance(r, R.ReadReply) and r.address == w,
                                  self.reply_timeout_s, f"read reply for {address + len(data):#010x}")
                if rep.error:
                    err = rep.error
                    break
                data += rep.data
            if err != R.ERR_BAD_ADDRESS:
                return err, data[:size]
            self._log("info", f"read of {size} bytes at {address:#010x} answered error 8 (attempt {attempt + 1})")
        return err, b""

    def _write_reg(self, address: int, value: bytes) -> int:
        self._write(R.build_write(address, value))
        ack = self._await(lambda r: isinstance(r, R.Ack) and r.report == R.OUT_WRITE, self.reply_timeout_s,
                          f"acknowledge of the write at {address:#010x}")
        return ack.error

    def _note_status(self, st: R.Status) -> None:
        battery = min(1.0, st.battery / BATTERY_FULL)
        if abs(battery - self.status.battery) > 1e-6:
            self.status.battery = battery
            self._changed = True

    # ------------------------------------------------------------------ start-up
    def _start_up(self) -> None:
        dev = self.dev
        try:
            dev.set_nonblocking(1)
        except (AttributeError, OSError):
            pass
        st = self.status
        st.device_id = self._device_id(dev)
        st.motionplus_present = st.motionplus_active = False
        st.motionplus_kind = ""
        self._stream_warning = self._silence_warning = ""
        self._logged: set[str] = set()
        self._write(R.build_status_request())
        self._await(lambda r: isinstance(r, R.Status), self.reply_timeout_s, "status report")
        self._write(R.build_leds(self.leds))
        cal = DeviceCalibrationInfo()
        self._read_accel_calibration(cal)
        self.calibration = cal
        self._init_motionplus()
        self._set_mode()

    @staticmethod
    def _device_id(dev) -> str:
        """The virtual remote's path, else hidapi's serial number (the Bluetooth address)."""
        path = getattr(dev, "path", None)
        if isinstance(path, bytes):
            return path.decode(errors="replace")
        try:
            return str(dev.get_serial_number_string() or "")
        except Exception:  # optional string: not every backend has it
            return ""

    def _read_accel_calibration(self, cal: DeviceCalibrationInfo) -> None:
        problems = []
        for address, source in ((R.ADDR_ACCEL_CAL, "eeprom"), (R.ADDR_ACCEL_CAL_COPY, "eeprom_copy")):
            err, data = self._read_mem(address, 10)
            if err:
                problems.append(f"read at {address:#06x} failed (error {err})")
                continue
            acc = AccelCalibration.from_eeprom(data)
            if not acc.checksum_ok:
                problems.append(f"calibration at {address:#06x} fails its checksum")
                continue
            if not acc.sane:
                problems.append(f"calibration at {address:#06x} has a non-positive gain (zero {acc.zero}, one g {acc.one})")
                continue
            cal.accel, cal.accel_bytes, cal.accel_source = acc, bytes(data), source
            break
        else:
            cal.accel, cal.accel_bytes, cal.accel_source = (DEFAULT_ACCEL_CALIBRATION,
                                                            DEFAULT_ACCEL_CALIBRATION.to_eeprom(), "default")
        if problems:
            cal.warnings.append(f"accelerometer: {'; '.join(problems)}; using the "
                                f"{'copy at 0x0020' if cal.accel_source == 'eeprom_copy' else 'documented defaults'}")
        self._refresh_calibration_status()

    def _refresh_calibration_status(self) -> None:
        cal = self.calibration
        parts = [f"accel:{cal.accel_source}"]
        if cal.motionplus_source != "none":
            parts.append(f"motionplus:{cal.motionplus_source}")
        self.status.calibration_source = " ".join(parts)
        warnings = list(cal.warnings) + [w for w in (self._stream_warning, self._silence_warning) if w]
        self.status.warning = "; ".join(warnings)
        for w in cal.warnings:
            if w not in self._logged:
                self._logged.add(w)
                self._log("warning", w)

    def _init_motionplus(self) -> None:
        """Detect, read calibration, initialise and activate the MotionPlus (steps 4–6)."""
        st, cal = self.status, self.calibration
        st.motionplus_present = st.motionplus_active = False
        st.motionplus_kind = ""
        err, ident = self._read_mem(R.ADDR_MP_ID, 6)
        already_active = False
        if err == R.ERR_OK and ident in (R.MP_ID_ADDON, R.MP_ID_BUILTIN):
            st.motionplus_kind = "builtin" if ident == R.MP_ID_BUILTIN else "extension"
        else:
            err2, ident2 = self._read_mem(R.ADDR_EXT_ID, 6)
            if err2 == R.ERR_OK and ident2 == R.MP_ID_ACTIVE:
                already_active = True
                st.motionplus_kind = "builtin" if _is_tr(self.dev) else "extension"
            else:
                if err == R.ERR_BAD_ADDRESS:
                    cal.warnings.append("MotionPlus detect kept failing (error 8); running accelerometer only")
                elif err == R.ERR_OK:
                    cal.warnings.append(f"unknown extension id {ident.hex(' ')} at 0x04A600FA; running accelerometer only")
                cal.motionplus, cal.motionplus_bytes, cal.motionplus_source = None, bytes(32), "none"
                self._refresh_calibration_status()
                self._changed = self._cal_changed = True
                return
        st.motionplus_present = True
        self._read_motionplus_calibration(_ADDR_ACTIVE_MP_CAL if already_active else R.ADDR_MP_CAL)
        if not already_active:
            e1 = self._write_reg(R.ADDR_MP_INIT, b"\x55")
            e2 = self._write_reg(R.ADDR_MP_ACTIVATE, b"\x04")
            if e1 or e2:
                cal.warnings.append(f"MotionPlus initialise/activate refused (errors {e1}, {e2})")
            else:
                try:
                    self._await(lambda r: isinstance(r, R.Status) and r.extension, self.activate_timeout_s,
                                "status report after MotionPlus activation")
                except StartupError as exc:
                    cal.warnings.append(str(exc))
        err, ident = self._read_mem(R.ADDR_EXT_ID, 6)
        st.motionplus_active = err == R.ERR_OK and ident == R.MP_ID_ACTIVE
        if not st.motionplus_active:
            cal.warnings.append(f"MotionPlus did not identify as active at 0x04A400FA "
                                f"({'error ' + str(err) if err else ident.hex(' ')}); running accelerometer only")
        self._refresh_calibration_status()
        self._changed = self._cal_changed = True

    def _read_motionplus_calibration(self, address: int) -> None:
        """Read and judge the 32-byte block (:func:`~sparsemocap.sensors.calibration.judge_motionplus`).

        Plausible values are used even when the CRC fails (our CRC rule is unconfirmed on real
        remotes): source ``"device (crc mismatch)"`` and a warning. A read error or implausible
        values fall back to the documented defaults.
        """
        cal = self.calibration
        err, data = self._read_mem(address, 32)
        problem = ""
        if err:
            problem = f"read at {address:#010x} failed (error {err})"
        else:
            mp = MotionPlusCalibration.from_bytes(data)
            use, why = judge_motionplus(mp)
            if not use:
                problem = f"block {why}"
            else:
                cal.motionplus, cal.motionplus_bytes = mp, bytes(data)
                cal.motionplus_source = "device" if mp.crc_ok else "device (crc mismatch)"
                if why:
                    cal.warnings.append(f"MotionPlus calibration: {why}")
        if problem:
            cal.motionplus = DEFAULT_MOTIONPLUS_CALIBRATION
            cal.motionplus_bytes = DEFAULT_MOTIONPLUS_CALIBRATION.to_bytes()
            cal.motionplus_source = "default"
            cal.warnings.append(f"MotionPlus calibration: {problem}; using the documented defaults")

    def _set_mode(self) -> None:
        self._write(R.build_mode(0x35, continuous=True))

    # ------------------------------------------------------------------ streaming
    def _handle_stream_report(self, raw: bytes) -> Sample | None:
        try:
            rep = R.parse_input_report(raw)
        except R.ReportError:
            self.status.garbage += 1
            return None
        if isinstance(rep, R.DataReport):
            return self._sample(rep) if rep.accel is not None else None
        if isinstance(rep, R.Status):
            self._note_status(rep)
            if rep.extension != self.status.motionplus_active:
                self._extension_changed(rep.extension)
            self._set_mode()  # the remote stops reporting after any status report until told again
        return None  # stray read replies / acks: nothing to do

    def _extension_changed(self, connected: bool) -> None:
        if connected:
            self._log("info", "an extension was plugged in; re-initialising the MotionPlus")
            self.calibration.warnings = [w for w in self.calibration.warnings if not w.startswith("MotionPlus")]
            self._stream_warning = ""
            self._init_motionplus()
        else:
            self.status.motionplus_active = self.status.motionplus_present = False
            self.status.motionplus_kind = ""
            self._cal_changed = True  # device_calibration says the MotionPlus is gone
            self._stream_warning = "MotionPlus unplugged (or deactivated); running accelerometer only"
            self._log("warning", self._stream_warning)
            self._refresh_calibration_status()
        self._changed = True

    def _sample(self, rep: R.DataReport) -> Sample:
        t = getattr(self.dev, "last_report_time", None)
        device_clock = t is not None
        t = float(t) if device_clock else self.clock()
        step = 1
        if self._last_t is not None:
            gap = (t - self._last_t) / self.period
            # With a device clock a gap of k periods means k - 1 lost reports; host arrival
            # times come in Bluetooth bursts, so only a clearly long silence counts there.
            missing = int(round(gap)) - 1 if device_clock else int(gap - 1.5)
            if missing > 0:
                self.status.dropped += missing
                step += missing
        self._last_t = t
        self._seq += step
        self._recent.append(t)
        if len(self._recent) > 100:
            del self._recent[0]
        if len(self._recent) >= 2 and self._recent[-1] > self._recent[0]:
            self.status.report_rate_hz = (len(self._recent) - 1) / (self._recent[-1] - self._recent[0])
        mp = rep.motionplus if self.status.motionplus_active else None
        return Sample(t, self._seq, tuple(int(v) for v in rep.accel),
                      None if mp is None else tuple(int(v) for v in mp.counts),
                      None if mp is None else tuple(bool(v) for v in mp.slow), rep.buttons)


# --------------------------------------------------------------------------- virtual backend

def rest_signals(duration_s: float, rate_hz: float, site: str, t0: float = 0.0):
    """``SensorSignals`` of a remote lying flat, buttons up (+Z up: +1 g on Z, no rotation)."""
    import numpy as np

    from sparsemocap.sensors.imu import G0, SensorSignals

    n = max(2, int(round(duration_s * rate_hz)))
    acc = np.zeros((n, 1, 3))
    acc[..., 2] = G0
    return SensorSignals(t0 + np.arange(n) / rate_hz, acc, np.zeros((n, 1, 3)), (site,), rate_hz)


def virtual_remote(trial: str, site: str, seed: int = 0, faults=None, paced: bool = True, rest_s: float = 3.0,
                   loop: bool = True, buttons=(), sensors_config=None):
    """A ``VirtualWiimote`` streaming CMU ``trial`` at sensor ``site``, after ``rest_s`` s lying still.

    The rest comes first so the calibrator can measure the gyro bias, as with a real remote
    put down on a table before it is strapped on; with ``loop`` only the trial is replayed
    after it (the rest plays once). ``trial="still"`` streams only the rest (``rest_s``
    seconds, at least 1; looped whole). Sites and the device model come from
    ``config/sensors.yaml`` (or ``sensors_config``).

    Raises
    ------
    ValueError
        Unknown site (the message lists the known ones).
    """
    import numpy as np

    from sparsemocap.sensors.config import load_sensor_config
    from sparsemocap.sensors.hid import VirtualWiimote
    from sparsemocap.sensors.imu import SensorSignals

    cfg = load_sensor_config(sensors_config)
    by_name = {s.name: s for s in cfg["sites"]}
    if site not in by_name:
        raise ValueError(f"unknown sensor site {site!r}; expected one of {sorted(by_name)}")
    rate = 120.0
    loop_from = 0.0
    if trial == "still":
        sig = rest_signals(max(rest_s, 1.0), rate, site)
    else:
        from sparsemocap.motion import load_trial
        from sparsemocap.sensors.sites import synthesize

        motion = synthesize(load_trial(trial), [by_name[site]])
        rate = motion.rate
        if rest_s > 0:
            rest = rest_signals(rest_s, rate, site)
            shift = rest.times[-1] + 1.0 / rate
            sig = SensorSignals(np.concatenate([rest.times, motion.times + shift]),
                                np.concatenate([rest.accel, motion.accel]), np.concatenate([rest.gyro, motion.gyro]),
                                (site,), rate, dict(motion.meta))
            loop_from = float(shift)  # replays start at the trial, not at the rest
        else:
            sig = motion
    return VirtualWiimote(sig, site, seed=seed, faults=faults, paced=paced, buttons=buttons,
                          params=cfg["wiimote"], loop=loop, loop_from=loop_from)
