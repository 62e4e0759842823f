"""The protocol client against the virtual remote: bytes on the wire, SI values, faults."""

from __future__ import annotations


import numpy as np
import pytest
from driver_helpers import DEG, NOISELESS, make_driver, still, stream_all, swinging

from sparsemocap.sensors import reports as R
from sparsemocap.sensors.driver import WiimoteDriver, button_changes, match_hid_device, site_leds
from sparsemocap.sensors.hid import VirtualWiimote
from sparsemocap.sensors.wiimote import (DEFAULT_MOTIONPLUS_CALIBRATION, accel_counts_to_si, gyro_counts_to_si)

ZEROS15 = " 00" * 15
# Written by hand from ../shared/WIIMOTE.md (report ids, addresses, sizes, values).
STATUS_REQUEST = "15 00"
LEDS_2 = "11 20"                                  # LED 2 = bit 5 of the payload, rumble bit clear
READ_ACCEL_CAL = "17 00 00 00 16 00 0A"           # EEPROM 0x0016, 10 bytes
READ_ACCEL_COPY = "17 00 00 00 20 00 0A"          # the copy at 0x0020
READ_MP_ID = "17 04 A6 00 FA 00 06"               # register 0xA600FA, 6 bytes
READ_MP_CAL = "17 04 A6 00 20 00 20"              # register 0xA60020, 32 bytes
MP_INIT = "16 04 A6 00 F0 01 55" + ZEROS15        # 0x55 -> 0xA600F0
MP_ACTIVATE = "16 04 A6 00 FE 01 04" + ZEROS15    # 0x04 -> 0xA600FE
READ_ACTIVE_ID = "17 04 A4 00 FA 00 06"           # register 0xA400FA, 6 bytes
MODE_35 = "12 04 35"                              # continuous, mode 0x35

FULL_START = [STATUS_REQUEST, LEDS_2, READ_ACCEL_CAL, READ_MP_ID, READ_MP_CAL, MP_INIT, MP_ACTIVATE,
              READ_ACTIVE_ID, MODE_35]


def _hex(received):
    return [r.hex(" ").upper() for r in received]


def _h(seq):
    return [bytes.fromhex(s).hex(" ").upper() for s in seq]


def test_activation_sequence_on_the_wire():
    dev = VirtualWiimote(still(1.0), seed=3, paced=False, loop=False)
    d = make_driver(dev, leds=site_leds(1))
    assert d.connect()
    assert _hex(dev.received) == _h(FULL_START)
    st = d.status
    assert st.connected and st.motionplus_present and st.motionplus_active and st.motionplus_kind == "extension"
    assert st.battery == pytest.approx(1.0) and st.warning == ""
    assert st.calibration_source == "accel:eeprom motionplus:device"
    # what the driver read over the wire is the device's factory calibration
    assert d.calibration.accel == dev.model.calibration.accel
    assert d.calibration.motionplus.fast.zero == dev.model.calibration.motionplus.fast.zero
    assert d.calibration.motionplus.slow.scale == dev.model.calibration.motionplus.slow.scale


def test_tr_remote_builtin_motionplus():
    dev = VirtualWiimote(still(1.0), seed=5, paced=False, loop=False, faults={"tr": True})
    d = make_driver(dev, leds=site_leds(1))
    assert d.connect()
    assert _hex(dev.received) == _h(FULL_START)
    assert d.status.motionplus_kind == "builtin" and d.status.motionplus_active
    samples = stream_all(d)
    assert samples and all(s.gyro_counts is not None for s in samples)


def test_no_motionplus_runs_accelerometer_only():
    dev = VirtualWiimote(still(1.0), seed=5, paced=False, loop=False, faults={"no_motionplus": True})
    d = make_driver(dev, leds=site_leds(1))
    assert d.connect()
    # detect answers error 7, the active address too: no MotionPlus, no calibration read, no init
    assert _hex(dev.received) == _h([STATUS_REQUEST, LEDS_2, READ_ACCEL_CAL, READ_MP_ID, READ_ACTIVE_ID, MODE_35])
    st = d.status
    assert st.connected and not st.motionplus_present and not st.motionplus_active
    assert st.calibration_source == "accel:eeprom"
    samples = stream_all(d)
    assert len(samples) == len(dev.truth) > 50
    assert all(s.gyro_counts is None and s.gyro_slow is None for s in samples)


def test_si_values_match_truth_within_quantisation_and_fast_range_is_used():
    dev = VirtualWiimote(swinging(), seed=7, paced=False, loop=False, params=NOISELESS)
    d = make_driver(dev)
    assert d.connect()
    samples = stream_all(d)
    truth = dev.truth
    assert len(samples) == len(truth) > 250
    np.testing.assert_allclose([s.time for s in samples], truth.times)
    cal = d.calibration
    acc = accel_counts_to_si(np.array([s.accel_counts for s in samples]), cal.accel)
    gain = (np.array(cal.accel.one) - np.array(cal.accel.zero)) / 9.80665  # counts per m/s²
    # X has 1-count steps (±0.5 count), Y and Z 2-count steps (±1 count)
    tol_a = np.array([0.5, 1.0, 1.0]) / gain + 1e-9
    assert np.all(np.abs(acc - truth.accel[:, 0]) <= tol_a)
    counts = np.array([s.gyro_counts for s in samples], float)
    slow = np.array([s.gyro_slow for s in samples], bool)
    gyro = gyro_counts_to_si(counts, slow, cal.motionplus)
    cpd = np.where(slow, cal.motionplus.slow.counts_per_dps(), cal.motionplus.fast.counts_per_dps())
    tol_g = 0.5 / cpd * DEG + 1e-9  # half a count, in the range each sample was sent in
    assert np.all(np.abs(gyro - truth.gyro[:, 0]) <= tol_g)
    # the yaw burst went to the fast range and reads 900 °/s there (slow scale would be 4.5x off)
    fast = ~slow[:, 2]
    assert fast.sum() > 20 and slow[:, 0].all()
    burst = (truth.times > 1.1) & (truth.times < 1.4)
    np.testing.assert_allclose(np.degrees(gyro[burst, 2]), 900.0, atol=0.5)


def test_read_errors_retry_then_fall_back_to_the_copy():
    dev = VirtualWiimote(still(1.0), seed=2, paced=False, loop=False,
                         faults={"read_error_addresses": [R.ADDR_ACCEL_CAL]})
    d = make_driver(dev, leds=site_leds(1), read_retries=2)
    assert d.connect()
    sent = _hex(dev.received)
    assert sent[:6] == _h([STATUS_REQUEST, LEDS_2] + [READ_ACCEL_CAL] * 3 + [READ_ACCEL_COPY])
    assert d.calibration.accel_source == "eeprom_copy" and d.calibration.accel == dev.model.calibration.accel
    assert "0x0020" in d.status.warning and "error 8" in d.status.warning


def test_motionplus_calibration_read_error_gives_defaults_and_a_warning():
    dev = VirtualWiimote(still(1.0), seed=2, paced=False, loop=False,
                         faults={"read_error_addresses": [R.ADDR_MP_CAL]})
    d = make_driver(dev, read_retries=1)
    assert d.connect() and d.status.motionplus_active
    assert d.calibration.motionplus is DEFAULT_MOTIONPLUS_CALIBRATION
    assert d.calibration.motionplus_source == "default"
    assert "MotionPlus calibration" in d.status.warning and "defaults" in d.status.warning


def test_random_read_errors_are_retried():
    dev = VirtualWiimote(still(1.0), seed=11, paced=False, loop=False, faults={"read_error_prob": 0.3})
    d = make_driver(dev, read_retries=6)
    assert d.connect()
    assert d.status.motionplus_active and d.calibration.accel == dev.model.calibration.accel
    assert d.calibration.motionplus_source == "device"
    assert len(dev.received) > len(FULL_START)  # some reads were repeated


def test_bad_device_calibration():
    dev = VirtualWiimote(still(1.0), seed=2, paced=False, loop=False,
                         faults={"bad_accel_cal": True, "bad_motionplus_cal": True})
    d = make_driver(dev)
    assert d.connect()
    assert d.calibration.accel_source == "eeprom_copy"  # the copy at 0x20 is good
    # the MotionPlus block fails only its CRC (our rule, unconfirmed on real remotes): its plausible values are used
    assert d.calibration.motionplus_source == "device (crc mismatch)"
    used, stored = d.calibration.motionplus, dev.model.calibration.motionplus
    assert (used.fast.zero, used.fast.scale, used.slow.scale) == (stored.fast.zero, stored.fast.scale, stored.slow.scale)
    assert "checksum" in d.status.warning and "crc mismatch" in d.status.warning
    assert d.status.calibration_source == "accel:eeprom_copy motionplus:device (crc mismatch)"


class CountingDevice:
    """Wraps a device and counts the reports a correct parser must reject (unknown id or short)."""

    def __init__(self, dev):
        self.dev, self.bad = dev, 0

    def __getattr__(self, name):
        return getattr(self.dev, name)

    def read(self, n, timeout_ms=0):
        r = self.dev.read(n, timeout_ms)
        if r and (r[0] not in R.INPUT_LENGTHS or len(r) < R.INPUT_LENGTHS[r[0]]):
            self.bad += 1
        return r


def test_dropped_and_garbage_reports_are_counted():
    dev = VirtualWiimote(swinging(6.0), seed=4, paced=False, loop=False,
                         faults={"drop_prob": 0.05, "garbage_prob": 0.05})
    wrapped = CountingDevice(dev)

    def open_device():
        dev.open()
        return wrapped

    d = WiimoteDriver(open_device)
    assert d.connect()
    samples = stream_all(d)
    lost = [r for r in dev.stream if not r.sent]
    last_sent = max(r.time for r in dev.stream if r.sent)
    expected_drops = sum(1 for r in lost if r.time < last_sent)  # a loss shows only once a later report arrives
    assert expected_drops > 10 and d.status.dropped == expected_drops
    seq = np.array([s.sequence for s in samples])
    assert int(np.sum(np.diff(seq) - 1)) == expected_drops
    assert wrapped.bad > 10 and d.status.garbage == wrapped.bad
    assert len(samples) == sum(r.sent for r in dev.stream)


def test_disconnect_then_reconnect_redoes_the_start_up():
    dev = VirtualWiimote(still(3.0), seed=1, paced=False, loop=True,
                         faults={"disconnect_at": 1.0, "reconnect_after": 0.3})
    d = make_driver(dev, leds=site_leds(1))
    assert d.connect()
    seen_down = []

    def back():
        if not d.status.connected:
            seen_down.append(d.status.last_error)
        return d.connections == 2 and d.status.connected

    before = len(dev.received)
    samples = stream_all(d, until=back, timeout_s=15.0)
    assert seen_down and "link lost" in seen_down[0]
    assert d.status.reconnects == 1
    # the whole start-up again after the reconnection (the remote came back with MotionPlus inactive)
    assert _hex(dev.received[before:]) == _h(FULL_START)
    later = stream_all(d, until=lambda: len(d.poll(50)) > 0, timeout_s=5.0)
    assert d.status.motionplus_active
    assert max(s.time for s in samples + later) >= 0.99
    assert d.status.dropped == 0  # the silence while disconnected is not counted as dropped reports


def test_never_crashes_when_the_remote_is_unreachable():
    calls = []
    now = [0.0]

    def open_device():
        calls.append(now[0])
        raise OSError("no such device")

    d = WiimoteDriver(open_device, backoff_initial_s=0.1, backoff_max_s=0.4, clock=lambda: now[0])
    for _ in range(200):
        assert d.poll() == []
        now[0] += 0.01
    assert not d.status.connected and "open failed" in d.status.last_error
    gaps = np.diff(calls)
    # back-off doubles, then stays at the maximum
    np.testing.assert_allclose(gaps[:3], [0.1, 0.2, 0.4], atol=0.011)
    assert np.all(gaps[3:] <= 0.4 + 0.011)


def test_extension_unplugged_mid_stream():
    dev = VirtualWiimote(still(3.0), seed=1, paced=False, loop=False)
    d = make_driver(dev)
    assert d.connect()
    first = [s for _ in range(3) for s in d.poll(20)]
    assert first and all(s.gyro_counts is not None for s in first)
    dev.write(bytes.fromhex("16 04 A4 00 F0 01 55" + ZEROS15))  # deactivate: the extension "unplugs"
    n = len(dev.received)
    d.take_status_change()
    rest = stream_all(d)
    assert not d.status.motionplus_active and "unplugged" in d.status.warning and d.take_status_change()
    assert _hex(dev.received[n:]) == _h([MODE_35])  # the mode is set again after the status report
    assert rest and rest[-1].gyro_counts is None


def test_buttons_and_led_helpers():
    assert button_changes(R.BTN_A, R.BTN_A | R.BTN_B) == (R.BTN_B, 0)
    assert button_changes(R.BTN_A | R.BTN_B, R.BTN_B) == (0, R.BTN_A)
    assert [site_leds(k) for k in range(4)] == [1, 2, 4, 8]
    dev = VirtualWiimote(still(3.0), seed=1, paced=False, loop=False, buttons=[(1.0, "A+B", 0.5)])
    d = make_driver(dev)
    assert d.connect()
    samples = stream_all(d)
    held = [s.time for s in samples if s.buttons == R.BTN_A | R.BTN_B]
    assert held and min(held) >= 1.0 and max(held) < 1.5


def test_match_hid_device():
    entries = [{"path": b"/dev/hidraw4", "serial_number": "00:19:1d:bb:00:02", "product_id": 0x0306},
               {"path": b"/dev/hidraw2", "serial_number": "00:19:1D:AA:00:01", "product_id": 0x0330}]
    assert match_hid_device(entries, "/dev/hidraw4") is entries[0]
    assert match_hid_device(entries, "00-19-1d-aa-00-01") is entries[1]
    assert match_hid_device(entries, "", 0) is entries[1]  # sorted by serial
    assert match_hid_device(entries, "", 1) is entries[0]
    assert match_hid_device(entries, "", 2) is None
    assert match_hid_device(entries, "nope") is None
    assert match_hid_device([], "") is None


def test_extension_plugged_back_is_re_initialised_as_already_active():
    dev = VirtualWiimote(still(3.0), seed=1, paced=False, loop=False)
    d = make_driver(dev)
    assert d.connect()
    d.poll(20)
    dev.write(bytes.fromhex("16 04 A4 00 F0 01 55" + ZEROS15))  # unplug (deactivate)
    d.poll(20)
    assert not d.status.motionplus_active
    dev.write(bytes.fromhex(MP_ACTIVATE))  # someone activates it behind the driver's back: "plugged in"
    n = len(dev.received)
    samples = stream_all(d)
    # the status report (extension connected) makes the driver detect it again: not at 0xA600FA any more
    # (error 7), active at 0xA400FA, calibration read there, then the mode again
    assert _hex(dev.received[n:]) == _h([READ_MP_ID, READ_ACTIVE_ID, "17 04 A4 00 20 00 20", READ_ACTIVE_ID, MODE_35])
    assert d.status.motionplus_active and "unplugged" not in d.status.warning
    assert d.calibration.motionplus_source == "device"
    assert samples[-1].gyro_counts is not None
