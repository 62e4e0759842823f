"""A virtual Wii Remote behind hidapi's ``hid.device`` interface, and the real hidapi backend.

``VirtualWiimote`` speaks the remote's protocol (``../shared/WIIMOTE.md``) over
the same calls the driver makes on ``hid.device``: ``open``/``open_path``,
``write(bytes) -> int``, ``read(max_length, timeout_ms=0) -> list[int]``
(empty list on timeout), ``close``, ``set_nonblocking`` and the string getters;
``OSError`` on a closed or disconnected device. It streams data reports built
from a motion's virtual sensor through the seeded ``WiimoteModel``, either
paced in real time (default) or as fast as they are read (``paced=False``:
each read returns the next report and the device clock jumps to its sample
time — lock-step playback and tests; timeouts take no device time there, so a
stream starts at the first sample however long the start-up took).

Deviations from hidapi, on purpose: a blocking read (``timeout_ms=0``, blocking
mode) with nothing scheduled returns ``[]`` after 1 s instead of hanging.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from sparsemocap.sensors import reports as R
from sparsemocap.sensors.imu import SensorSignals
from sparsemocap.sensors.wiimote import WiimoteModel, WiimoteSamples

VENDOR_ID = 0x057E
PRODUCT_IDS = (0x0306, 0x0330)
_BLOCKING_CAP_S = 1.0
_HOST_BUFFER = 64  # reports the OS keeps for a slow reader (hidraw buffers about this many)


@dataclass
class Faults:
    """Fault switches of the virtual remote.

    Attributes
    ----------
    no_motionplus : bool
        No MotionPlus: detect and calibration reads answer error 7.
    tr : bool
        A -TR remote: MotionPlus built in (id ``00 00 A4 20 00 05``), product 0x0330.
    read_error_addresses : tuple of int
        Reads starting at these addresses always answer error 8.
    read_error_prob : float
        Probability that any read answers error 8.
    disconnect_at : float or None
        Device time (s since first open) at which the link drops.
    reconnect_after : float
        Wall-clock seconds after the drop before ``open`` succeeds again.
    drop_prob : float
        Probability that a data report is lost.
    garbage_prob : float
        Probability of a garbage report (unknown id or truncated) before a data report.
    bad_accel_cal : bool
        The EEPROM calibration at 0x16 fails its checksum (the copy at 0x20 is good).
    bad_motionplus_cal : bool
        The MotionPlus calibration block fails its CRC.
    """

    no_motionplus: bool = False
    tr: bool = False
    read_error_addresses: tuple = ()
    read_error_prob: float = 0.0
    disconnect_at: float | None = None
    reconnect_after: float = 0.5
    drop_prob: float = 0.0
    garbage_prob: float = 0.0
    bad_accel_cal: bool = False
    bad_motionplus_cal: bool = False

    @classmethod
    def from_dict(cls, d: dict | None) -> "Faults":
        d = dict(d or {})
        known = set(cls.__dataclass_fields__)
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"faults: unknown switch(es) {unknown}; expected some of {sorted(known)}")
        for name in ("no_motionplus", "tr", "bad_accel_cal", "bad_motionplus_cal"):
            if name in d and not isinstance(d[name], bool):
                raise ValueError(_fault_message(name, "a bool (true or false)", d[name]))
        for name in ("read_error_prob", "drop_prob", "garbage_prob"):
            if name in d and not (_is_number(d[name]) and 0.0 <= d[name] <= 1.0):
                raise ValueError(_fault_message(name, "a probability in the range [0, 1]", d[name]))
        if "reconnect_after" in d and not (_is_number(d["reconnect_after"]) and d["reconnect_after"] >= 0):
            raise ValueError(_fault_message("reconnect_after", "a number of seconds >= 0", d["reconnect_after"]))
        if d.get("disconnect_at") is not None and not (_is_number(d["disconnect_at"]) and d["disconnect_at"] >= 0):
            raise ValueError(_fault_message("disconnect_at", "a device time in seconds >= 0 (or null: never)",
                                            d["disconnect_at"]))
        if "read_error_addresses" in d:
            addrs = d["read_error_addresses"]
            if not isinstance(addrs, (list, tuple)) or not all(isinstance(a, int) and not isinstance(a, bool)
                                                               and 0 <= a <= 0xFFFFFFFF for a in addrs):
                raise ValueError(_fault_message("read_error_addresses", "a list of addresses (ints in [0, 0xFFFFFFFF])",
                                                addrs))
            d["read_error_addresses"] = tuple(int(a) for a in addrs)
        for name in ("read_error_prob", "drop_prob", "garbage_prob", "reconnect_after", "disconnect_at"):
            if d.get(name) is not None:
                d[name] = float(d[name])
        return cls(**d)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)


def _fault_message(name: str, expected: str, got) -> str:
    return f"The '{name}' fault of VirtualWiimote must be {expected}. Got {got!r} instead."


@dataclass
class _State:
    """What a power cycle / reconnect resets."""

    leds: int = 0
    rumble: bool = False
    mode: int | None = None
    continuous: bool = False
    blocked: bool = False  # after an unsolicited status report, until the mode is set again
    mp_initialised: bool = False
    mp_active: bool = False
    last_buttons: int = -1


@dataclass
class StreamRecord:
    """One data sample the device produced: its device time, sample index and fate."""

    time: float
    index: int
    sent: bool


class VirtualWiimote:
    """A Wii Remote + MotionPlus that streams a virtual sensor's signals.

    Parameters
    ----------
    source : SensorSignals, WiimoteSamples or Motion
        Ideal signals (sampled through ``WiimoteModel(params, seed)``), ready
        counts, or a motion (its default-site signals are synthesised).
    site : str, optional
        Sensor site to stream (needed when ``source`` has several).
    seed : int, default=0
        Device identity and noise.
    faults : Faults or dict, optional
    paced : bool, default=True
        Real-time pacing; False streams as fast as read.
    buttons : sequence of (t_s, chord, duration_s), optional
        Scripted presses in device time, e.g. ``[(2.0, "A+B", 2.5)]``.
    params : WiimoteParams or dict, optional
        Device model parameters.
    loop : bool, default=True
        Replay the signals when they end (a remote keeps running).
    loop_from : float, default=0.0
        Signal time (s from the first sample) each replay starts at: the part before it plays
        only once (``virtual_remote`` puts its rest there, so only the trial is replayed).

    Attributes
    ----------
    received : list of bytes
        Every output report written to the device, in order.
    stream : list of StreamRecord
        Every data sample produced (sent or dropped).
    last_report_time : float or None
        Device time (s) of the latest data report returned by ``read``.
    """

    def __init__(self, source, site: str | None = None, seed: int = 0, faults=None, paced: bool = True,
                 buttons=(), params=None, loop: bool = True, serial: str | None = None, loop_from: float = 0.0):
        self.faults = faults if isinstance(faults, Faults) else Faults.from_dict(faults)
        self.model = WiimoteModel(params, seed)
        if isinstance(source, WiimoteSamples):
            self.samples = source
            self.site = site or "site"
        else:
            if hasattr(source, "fk"):  # a Motion
                from sparsemocap.sensors.sites import DEFAULT_SITES, synthesize
                chosen = [s for s in DEFAULT_SITES if s.name == site] if site else list(DEFAULT_SITES[:1])
                if not chosen:
                    raise ValueError(f"unknown default site {site!r}; have {[s.name for s in DEFAULT_SITES]}")
                source = synthesize(source, chosen)
            if not isinstance(source, SensorSignals):
                raise TypeError(f"VirtualWiimote source must be SensorSignals, WiimoteSamples or a Motion; got {type(source).__name__}")
            self.site = site or source.sites[0]
            self.samples = self.model.sample(source, self.site)
        if len(self.samples) == 0:
            raise ValueError("VirtualWiimote needs at least one sample to stream")
        self.seed = seed
        self.paced = paced
        self.loop = loop
        self.buttons_script = [(float(t), R.parse_buttons(chord), float(d)) for t, chord, d in buttons]
        self.product_id = PRODUCT_IDS[1] if self.faults.tr else PRODUCT_IDS[0]
        self.serial = serial or f"00:19:1D:{(seed >> 16) & 0xFF:02X}:{(seed >> 8) & 0xFF:02X}:{seed & 0xFF:02X}"
        self.path = f"virtual:{self.serial}".encode()
        self.received: list[bytes] = []
        self.stream: list[StreamRecord] = []
        self.last_report_time: float | None = None
        self.overflow = 0
        self._rng = np.random.default_rng([int(seed), 3])
        self._lock = threading.Lock()
        self._open = False
        self._nonblocking = False
        self._t0: float | None = None  # wall clock of the first open (paced device time origin)
        self._vt = 0.0  # device time in unpaced mode
        self._disconnected_until: float | None = None
        self._disconnect_done = False
        self._pending: deque = deque()
        self._next_k = 0
        self._period = float(np.median(np.diff(self.samples.times))) if len(self.samples) > 1 else 0.01
        self._span = float(self.samples.times[-1] - self.samples.times[0]) + self._period
        rel = self.samples.times - self.samples.times[0]
        if not 0.0 <= float(loop_from) < self._span:
            raise ValueError(f"The 'loop_from' parameter of VirtualWiimote must be in [0, {self._span:.3f}) s "
                             f"(the signals' length). Got {loop_from!r} instead.")
        self.loop_from = float(loop_from)
        self._loop_k = min(int(np.searchsorted(rel, self.loop_from - 1e-9)), len(self.samples) - 1)
        self._loop_span = float(self.samples.times[-1] - self.samples.times[self._loop_k]) + self._period
        self._state = _State()
        cal = self.model.calibration
        self._eeprom = bytearray(0x1700)
        self._eeprom[0x16:0x20] = cal.accel.to_eeprom(corrupt=self.faults.bad_accel_cal)
        self._eeprom[0x20:0x2A] = cal.accel.to_eeprom()
        self._mp_cal = cal.motionplus.to_bytes(corrupt=self.faults.bad_motionplus_cal)

    # ------------------------------------------------------------------ hidapi interface
    def open(self, vendor_id: int = VENDOR_ID, product_id: int | None = None, serial_number: str | None = None):
        if vendor_id != VENDOR_ID or (product_id is not None and product_id != self.product_id) or \
                (serial_number is not None and serial_number != self.serial):
            raise OSError(f"open failed: no virtual Wii Remote {vendor_id:#06x}:{product_id or 0:#06x} {serial_number or ''}".strip())
        self._connect()

    def open_path(self, path):
        if bytes(path if isinstance(path, bytes) else str(path).encode()) != self.path:
            raise OSError(f"open failed: no device at {path!r} (this virtual remote is {self.path!r})")
        self._connect()

    def close(self):
        with self._lock:
            self._open = False

    def set_nonblocking(self, v) -> int:
        self._nonblocking = bool(v)
        return 0

    def get_manufacturer_string(self) -> str:
        return "Nintendo"

    def get_product_string(self) -> str:
        return "Nintendo RVL-CNT-01-TR" if self.faults.tr else "Nintendo RVL-CNT-01"

    def get_serial_number_string(self) -> str:
        return self.serial

    def error(self) -> str:
        return ""

    def write(self, buff) -> int:
        data = bytes(buff)
        with self._lock:
            self._check_link()
            self.received.append(data)
            self._handle_output(data)
        return len(data)

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]:
        if timeout_ms and timeout_ms > 0:
            wait = timeout_ms / 1000.0
        elif self._nonblocking:
            wait = 0.0
        else:
            wait = _BLOCKING_CAP_S
        return self._read(int(max_length), wait)

    # ------------------------------------------------------------------ truth / logs
    def now(self) -> float:
        """Device time, s since the first open."""
        if not self.paced:
            return self._vt
        return 0.0 if self._t0 is None else time.monotonic() - self._t0

    @property
    def truth(self) -> SensorSignals:
        """The ideal SI signals of every data report actually sent, at the device times they were sampled."""
        sent = [r for r in self.stream if r.sent]
        idx = np.array([self._index(r.index) for r in sent], dtype=int)
        t = np.array([r.time for r in sent], dtype=float)
        a = self.samples.truth_accel[idx][:, None] if len(idx) else np.zeros((0, 1, 3))
        g = self.samples.truth_gyro[idx][:, None] if len(idx) else np.zeros((0, 1, 3))
        return SensorSignals(t, a, g, (self.site,), self.model.params.rate_hz)

    def sent_samples(self) -> list[int]:
        """Sample indices (into ``samples``, unwrapped over loops) of the data reports sent."""
        return [r.index for r in self.stream if r.sent]

    # ------------------------------------------------------------------ internals
    def _connect(self):
        with self._lock:
            if self._disconnected_until is not None:
                if time.monotonic() < self._disconnected_until:
                    raise OSError("open failed: Wii Remote not reachable (disconnected)")
                self._disconnected_until = None
            if self._t0 is None:
                self._t0 = time.monotonic()
            if not self._open:
                self._state = _State()  # a (re)connected remote starts fresh: no mode, M+ inactive
                self._pending.clear()
            self._open = True

    def _check_link(self):
        if not self._open:
            raise OSError("device is not open")
        if self._disconnected_until is not None:
            raise OSError("read/write failed: Wii Remote disconnected")
        f = self.faults
        if f.disconnect_at is not None and not self._disconnect_done and self.now() >= f.disconnect_at:
            self._disconnect_done = True
            self._disconnected_until = time.monotonic() + f.reconnect_after
            self._open = False
            self._pending.clear()
            raise OSError("read/write failed: Wii Remote disconnected")

    def _buttons_at(self, t: float) -> int:
        w = 0
        for t0, word, d in self.buttons_script:
            if t0 <= t < t0 + d:
                w |= word
        return w

    def _index(self, k: int) -> int:
        """Index into ``samples`` of unwrapped sample ``k``: the first pass whole, replays from ``_loop_k``."""
        n = len(self.samples)
        return k if k < n else self._loop_k + (k - n) % (n - self._loop_k)

    def _sample_time(self, k: int) -> float:
        n = len(self.samples)
        times = self.samples.times
        if k < n:
            return float(times[k] - times[0])
        m, r = divmod(k - n, n - self._loop_k)
        i = self._loop_k + r
        return self._span + m * self._loop_span + float(times[i] - times[self._loop_k])

    def _streaming(self) -> bool:
        s = self._state
        return s.mode in R.DATA_MODES and not s.blocked and (self.loop or self._next_k < len(self.samples))

    def _status(self, unsolicited: bool) -> bytes:
        s = self._state
        if unsolicited:
            s.blocked = True
        return R.build_status(self._buttons_at(self.now()), extension=s.mp_active, leds=s.leds, battery=0xC8)

    def _handle_output(self, data: bytes):
        try:
            rep = R.parse_output_report(data)
        except R.ReportError:
            return  # a real remote ignores what it cannot parse
        s = self._state
        s.rumble = rep.rumble
        if rep.id == R.OUT_LEDS:
            s.leds = rep.leds
        elif rep.id == R.OUT_MODE:
            if rep.mode in R.DATA_MODES:
                if s.mode is None or s.blocked or rep.mode != s.mode:
                    self._start_stream()
                s.mode, s.continuous, s.blocked = rep.mode, rep.continuous, False
        elif rep.id == R.OUT_STATUS_REQUEST:
            self._pending.append(self._status(unsolicited=False))
        elif rep.id == R.OUT_READ:
            self._pending.extend(self._read_replies(rep.address, rep.size))
        elif rep.id == R.OUT_WRITE:
            err, status = self._write_memory(rep.address, rep.data)
            self._pending.append(R.build_ack(R.OUT_WRITE, err, self._buttons_at(self.now())))
            if status:
                self._pending.append(self._status(unsolicited=True))

    def _start_stream(self):
        """Data resume at the first sample at or after the current device time."""
        t = self.now()
        k = self._next_k
        while self._sample_time(k) < t - 1e-12:
            k += 1
        self._next_k = k

    # memory and registers
    def _register_block(self, base: int) -> bytes | None:
        """256 bytes of the register block at ``base`` (e.g. 0xA60000), None if absent."""
        s, f = self._state, self.faults
        blk = bytearray(256)
        if base == 0xA60000:
            if f.no_motionplus or s.mp_active:
                return None
            blk[0xFA:0x100] = R.MP_ID_BUILTIN if f.tr else R.MP_ID_ADDON
        elif base == 0xA40000:
            if not s.mp_active:
                return None
            blk[0xFA:0x100] = R.MP_ID_ACTIVE
        elif base in (0xA20000, 0xB00000):  # speaker, IR camera: present, zeros
            return bytes(blk)
        else:
            return None
        blk[0x20:0x40] = self._mp_cal
        return bytes(blk)

    def _read_bytes(self, address: int, size: int) -> tuple[int, bytes]:
        if address & R.REGISTER_SPACE:
            reg = address & 0xFFFFFF
            base = reg & 0xFFFF00
            if (reg & 0xFF) + size > 0x100:
                return R.ERR_BAD_ADDRESS, b""
            if base == 0xA60000 and self._state.mp_active and not self.faults.no_motionplus:
                # Real remotes remap the block once active; serve the calibration here too (documented leniency).
                if 0x20 <= (reg & 0xFF) < 0x40:
                    return R.ERR_OK, self._mp_cal[(reg & 0xFF) - 0x20:][:size]
            blk = self._register_block(base)
            if blk is None:
                return R.ERR_NOT_PRESENT, b""
            return R.ERR_OK, blk[reg & 0xFF:(reg & 0xFF) + size]
        if address + size > len(self._eeprom):
            return R.ERR_BAD_ADDRESS, b""
        return R.ERR_OK, bytes(self._eeprom[address:address + size])

    def _read_replies(self, address: int, size: int) -> list[bytes]:
        f = self.faults
        buttons = self._buttons_at(self.now())
        if address in f.read_error_addresses or (f.read_error_prob > 0 and self._rng.random() < f.read_error_prob):
            return [R.build_read_reply(address, b"", R.ERR_BAD_ADDRESS, buttons)]
        err, data = self._read_bytes(address, size)
        if err:
            return [R.build_read_reply(address, b"", err, buttons)]
        return [R.build_read_reply(address + i, data[i:i + 16], R.ERR_OK, buttons) for i in range(0, len(data), 16)]

    def _write_memory(self, address: int, data: bytes) -> tuple[int, bool]:
        """Returns (ack error code, whether an unsolicited status report follows)."""
        s, f = self._state, self.faults
        if not address & R.REGISTER_SPACE:
            if address + len(data) > len(self._eeprom):
                return R.ERR_BAD_ADDRESS, False
            self._eeprom[address:address + len(data)] = data
            return R.ERR_OK, False
        reg = address & 0xFFFFFF
        if reg & 0xFFFF00 == 0xA60000:
            if f.no_motionplus or s.mp_active:
                return R.ERR_NOT_PRESENT, False
            if reg == 0xA600F0 and data[:1] == b"\x55":
                s.mp_initialised = True
            elif reg == 0xA600FE and data[:1] in (b"\x04", b"\x05", b"\x07"):
                s.mp_active = True
                return R.ERR_OK, True
            return R.ERR_OK, False
        if reg & 0xFFFF00 == 0xA40000:
            if reg == 0xA400F0 and data[:1] == b"\x55" and s.mp_active:
                s.mp_active = False  # deactivated: the extension "unplugs"
                s.mp_initialised = False
                return R.ERR_OK, True
            return (R.ERR_OK, False) if s.mp_active else (R.ERR_NOT_PRESENT, False)
        if reg & 0xFFFF00 in (0xA20000, 0xB00000):
            return R.ERR_OK, False
        return R.ERR_BAD_ADDRESS, False

    # streaming
    def _data_report(self, k: int, t: float) -> bytes:
        i = self._index(k)
        s = self._state
        mp = b""
        if s.mp_active:
            gc, sl = self.samples.gyro_counts[i], self.samples.slow[i]
            mp = R.build_motionplus(R.MotionPlusData(int(gc[2]), int(gc[1]), int(gc[0]),
                                                     bool(sl[2]), bool(sl[1]), bool(sl[0]), False))
        return R.build_data_report(s.mode, self._buttons_at(t), tuple(int(v) for v in self.samples.accel_counts[i]), mp)

    def _garbage(self) -> bytes:
        if self._rng.random() < 0.5:
            return bytes([0x3F]) + self._rng.integers(0, 256, int(self._rng.integers(1, 22))).astype(np.uint8).tobytes()
        return bytes([0x35]) + self._rng.integers(0, 256, int(self._rng.integers(0, 20))).astype(np.uint8).tobytes()

    def _emit_sample(self) -> bool:
        """Produce data sample ``_next_k`` (maybe dropped / preceded by garbage); True if a report was queued."""
        k = self._next_k
        self._next_k += 1
        t = self._sample_time(k)
        s, f = self._state, self.faults
        if not s.continuous:  # non-continuous: report only when the buttons change
            b = self._buttons_at(t)
            if b == s.last_buttons:
                return False
            s.last_buttons = b
        if f.garbage_prob > 0 and self._rng.random() < f.garbage_prob:
            self._pending.append((self._garbage(), None))
        if f.drop_prob > 0 and self._rng.random() < f.drop_prob:
            self.stream.append(StreamRecord(t, k, False))
            return False
        self.stream.append(StreamRecord(t, k, True))
        self._pending.append((self._data_report(k, t), t))
        while len(self._pending) > _HOST_BUFFER:
            self._pending.popleft()
            self.overflow += 1
        return True

    def _pop(self, max_length: int) -> list[int]:
        item = self._pending.popleft()
        data, t = item if isinstance(item, tuple) else (item, None)
        if t is not None:
            self.last_report_time = t
        return list(data[:max_length])

    def _read(self, max_length: int, wait: float) -> list[int]:
        if not self.paced:
            with self._lock:
                self._check_link()
                # Bounded: all samples dropped, or a non-continuous mode with no button change, ends in [].
                budget = 10 * len(self.samples) + 1000
                while budget > 0:
                    budget -= 1
                    if self._pending:
                        return self._pop(max_length)
                    if not self._streaming():
                        return []  # unpaced: the clock moves only with samples, so streams start at sample 0
                    t = self._sample_time(self._next_k)
                    if self.faults.disconnect_at is not None and not self._disconnect_done and t >= self.faults.disconnect_at:
                        self._vt = max(self._vt, t)
                        self._check_link()  # raises
                    self._vt = max(self._vt, t)
                    self._emit_sample()
                return []
        deadline = time.monotonic() + wait
        while True:
            with self._lock:
                self._check_link()
                now = self.now()
                while self._streaming() and self._sample_time(self._next_k) <= now:
                    self._emit_sample()
                if self._pending:
                    return self._pop(max_length)
                nxt = (self._t0 + self._sample_time(self._next_k)) if self._streaming() else float("inf")
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return []
            time.sleep(max(0.0, min(remaining, nxt - time.monotonic(), 0.05)))


# ---------------------------------------------------------------------- the real thing

def hid_enumerate() -> list[dict]:
    """Paired Wii Remotes seen by hidapi (vendor 0x057E, products 0x0306/0x0330); [] without hidapi or Bluetooth."""
    try:
        import hid
        found = hid.enumerate(VENDOR_ID)
    except Exception:  # no hidapi library / no backend: nothing paired
        return []
    return [d for d in found if d.get("product_id") in PRODUCT_IDS]


class HidapiWiimote:
    """Thin wrapper over ``hid.device`` with the same interface as ``VirtualWiimote``.

    Normalises errors to ``OSError`` (hidapi raises ``ValueError`` on a closed
    device and may return -1 from ``write``).
    """

    def __init__(self):
        import hid
        self._dev = hid.device()

    def open(self, vendor_id: int = VENDOR_ID, product_id: int | None = None, serial_number: str | None = None):
        try:
            if product_id is None:
                for d in hid_enumerate():
                    if serial_number is None or d.get("serial_number") == serial_number:
                        return self._dev.open_path(d["path"])
                raise OSError("open failed: no paired Wii Remote found")
            return self._dev.open(vendor_id, product_id, serial_number)
        except (ValueError, IOError) as exc:
            raise OSError(str(exc)) from exc

    def open_path(self, path):
        try:
            return self._dev.open_path(path if isinstance(path, bytes) else str(path).encode())
        except (ValueError, IOError) as exc:
            raise OSError(str(exc)) from exc

    def write(self, buff) -> int:
        try:
            n = self._dev.write(bytes(buff))
        except (ValueError, IOError) as exc:
            raise OSError(str(exc)) from exc
        if n < 0:
            raise OSError(f"write failed: {self._dev.error()}")
        return n

    def read(self, max_length: int, timeout_ms: int = 0) -> list[int]:
        try:
            return list(self._dev.read(max_length, timeout_ms))
        except (ValueError, IOError) as exc:
            raise OSError(str(exc)) from exc

    def close(self):
        self._dev.close()

    def set_nonblocking(self, v) -> int:
        return self._dev.set_nonblocking(v)

    def get_manufacturer_string(self) -> str:
        return self._dev.get_manufacturer_string()

    def get_product_string(self) -> str:
        return self._dev.get_product_string()

    def get_serial_number_string(self) -> str:
        return self._dev.get_serial_number_string()

    def error(self) -> str:
        return self._dev.error()
