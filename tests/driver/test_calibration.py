"""Calibration at rest, the tilt filter, bad device calibration, the chord."""

from __future__ import annotations

import numpy as np
import pytest
from driver_helpers import DEG, make_driver, still, stream_all

from sparsemocap.motion import quat
from sparsemocap.sensors import reports as R
from sparsemocap.sensors.calibration import (UP, YAW_VARIANCE, ChordHold, ImuCalibrator, RestCalibrator, TiltFilter,
                                             device_calibration_from_bytes, orientation_from_gravity, tilt_step)
from sparsemocap.sensors.hid import VirtualWiimote
from sparsemocap.sensors.imu import G0, SensorSignals, imu_from_trajectory
from sparsemocap.sensors.wiimote import (DEFAULT_ACCEL_CALIBRATION, DEFAULT_MOTIONPLUS_CALIBRATION, AccelCalibration,
                                         MotionPlusBlock, MotionPlusCalibration, WiimoteParams)


def _run(dev, cal: ImuCalibrator, **kw):
    d = make_driver(dev, **kw)
    assert d.connect()
    cal.set_device_calibration(d.calibration.accel_bytes, d.calibration.motionplus_bytes
                               if d.status.motionplus_present else None)
    return [cal.process(s.time, s.accel_counts, s.gyro_counts, s.gyro_slow) for s in stream_all(d)]


def test_bias_recovered_from_a_still_remote_within_sigma_over_root_n():
    params = dict(gyro_bias_walk_dps_per_rts=0.0, gyro_turn_on_bias_dps=2.0)
    dev = VirtualWiimote(still(3.0), seed=21, paced=False, loop=False, params=params)
    cal = ImuCalibrator(RestCalibrator(warmup=100, window=150))
    cal.recalibrate()
    out = _run(dev, cal)
    results = [s.calibration for s in out if s.calibration is not None]
    assert len(results) == 1 and results[0].ok and results[0].samples == 150
    true_bias = dev.model.calibration.gyro_turn_on_bias_dps * DEG
    p = WiimoteParams.from_dict(params)
    sigma = p.gyro_sigma_si()
    step = DEG / dev.model.calibration.motionplus.slow.counts_per_dps()  # one count, rad/s
    tol = 4.0 * np.sqrt(sigma ** 2 + step ** 2 / 12.0) / np.sqrt(150)  # 4 σ of a mean of 150 (noise + rounding)
    assert np.all(np.abs(cal.bias_ - true_bias) < tol)
    assert np.linalg.norm(true_bias) > 5 * tol.max()  # the bias is really there, not ~0
    # after calibration the still remote reads ~0 rad/s (within its noise)
    late = np.array([s.gyro for s in out[250:]])
    assert len(late) > 30
    assert np.all(np.abs(late.mean(axis=0)) < tol * 2)


def test_refuses_when_the_remote_moves():
    t = np.arange(400) / 100.0
    acc = np.zeros((400, 1, 3))
    acc[..., 2] = G0
    gyr = np.zeros((400, 1, 3))
    gyr[:, 0, 0] = 10 * DEG * np.sin(2 * np.pi * t)  # a gentle 10 °/s wobble about X
    dev = VirtualWiimote(SensorSignals(t, acc, gyr, ("s",), 100.0), seed=3, paced=False, loop=False)
    cal = ImuCalibrator(RestCalibrator(warmup=50, window=100))
    cal.recalibrate()
    out = _run(dev, cal)
    (res,) = [s.calibration for s in out if s.calibration is not None]
    assert not res.ok and res.reason.startswith("moving") and "gyro x" in res.reason
    assert cal.bias_ is None


def test_refusal_reason_for_an_accelerometer_only_remote():
    dev = VirtualWiimote(still(3.0), seed=3, paced=False, loop=False, faults={"no_motionplus": True})
    cal = ImuCalibrator(RestCalibrator(warmup=10, window=50))
    cal.recalibrate()
    out = _run(dev, cal)
    (res,) = [s.calibration for s in out if s.calibration is not None]
    assert not res.ok and "no MotionPlus" in res.reason
    assert out[-1].gyro is None and out[-1].angular_velocity_covariance[0] == -1.0
    # tilt from gravity alone: flat remote -> sensor +Z is world up, within the factory
    # calibration's zero error (1 count ≈ 0.09 m/s² ≈ 0.55° per axis, 1 σ)
    np.testing.assert_allclose(quat.rotate(out[-1].orientation, [0, 0, 1.0]), UP, atol=np.radians(3))


def _tilting(seconds=14.0, fps=100.0):
    """Flat for 3 s, then tilting about X by 60° over 10 s while turning about world up at 0.3 rad/s."""
    t = np.arange(0, seconds, 1 / fps)
    ang = np.clip((t - 3) / 10, 0, 1) * np.radians(60)
    heading = quat.from_axis_angle(np.array([0, 1.0, 0]), 0.3 * np.clip(t - 3, 0, None))
    q = quat.mul(heading, quat.from_axis_angle(np.array([1.0, 0, 0]), ang - np.pi / 2))  # -90°: sensor Z -> world Y
    acc, gyr = imu_from_trajectory(np.zeros((len(t), 3)), q, fps, None, None)
    return t, q, SensorSignals(t, acc[:, None], gyr[:, None], ("s",), fps)


def test_tilt_error_small_on_a_slowly_tilting_remote_and_covariance_honest():
    t, q_true, sig = _tilting()
    dev = VirtualWiimote(sig, seed=2, paced=False, loop=False)
    cal = ImuCalibrator()
    cal.recalibrate()
    out = _run(dev, cal)
    assert cal.bias_ is not None
    times = dev.truth.times
    k = np.clip(np.rint(times * 100).astype(int), 0, len(t) - 1)
    up_true = quat.rotate(quat.conj(q_true[k]), UP)  # world up in the sensor frame
    up_est = quat.rotate(quat.conj(np.array([s.orientation for s in out])), UP)
    err = np.arccos(np.clip(np.sum(up_true * up_est, axis=1), -1, 1))
    moving = times > 3.0
    assert np.degrees(err[moving].max()) < 3.0
    # tilt error is 2-D: E[err²] = 2 σ² with σ² the per-axis variance the filter reports
    reported = np.array([s.orientation_covariance[0] for s in out])[moving]
    ratio = np.sqrt(np.mean(err[moving] ** 2) / np.mean(2 * reported))
    assert 0.3 < ratio < 3.0
    assert all(s.orientation_covariance[4] == YAW_VARIANCE for s in out)


def test_gravity_pulls_a_wrong_tilt_back_with_the_gain_time_constant():
    q_true = quat.from_axis_angle(np.array([1.0, 0, 0]), -np.pi / 2)  # flat: sensor +Z up
    accel = quat.rotate(quat.conj(q_true), UP * G0)
    q = quat.mul(q_true, quat.from_axis_angle(np.array([0, 1.0, 0]), np.radians(10)))  # 10° off in tilt
    gain, dt = 1.0, 0.01
    for _ in range(300):  # 3 time constants
        q, _, w = tilt_step(q, np.zeros(3), accel, dt, gain)
    err = quat.angle_between(q, q_true)
    assert w == pytest.approx(1.0)
    assert np.degrees(err) == pytest.approx(10 * np.exp(-3.0), rel=0.05)


def test_yaw_reset_keeps_tilt():
    f = TiltFilter()
    q0 = quat.mul(quat.from_axis_angle(np.array([0, 1.0, 0]), 1.2), quat.from_axis_angle(np.array([1.0, 0, 0]), -1.2))
    f.orientation_ = q0
    up_before = quat.rotate(quat.conj(f.orientation_), UP)
    f.reset_yaw()
    assert abs(quat.yaw(f.orientation_)) < 1e-9
    np.testing.assert_allclose(quat.rotate(quat.conj(f.orientation_), UP), up_before, atol=1e-9)


def test_orientation_from_gravity():
    for v in ([0, 0, 1.0], [0, 1.0, 0], [1.0, 0, 1.0], [0, 0, -1.0]):
        q = orientation_from_gravity(np.array(v) * G0)
        np.testing.assert_allclose(quat.rotate(q, np.array(v) / np.linalg.norm(v)), UP, atol=1e-9)
        assert abs(quat.yaw(q)) < 1e-9 or abs(quat.rotate(q, [0, 0, 1.0])[1]) > 0.999


def test_bad_calibration_bytes_fall_back_to_defaults_with_a_warning():
    good_acc = AccelCalibration((510, 505, 515), (615, 610, 620))
    acc, mp, warnings = device_calibration_from_bytes(good_acc.to_eeprom(corrupt=True), None)
    assert acc is DEFAULT_ACCEL_CALIBRATION and mp is None and "checksum" in warnings[0]
    # zero gain with a good checksum: refused rather than divided by
    flat = AccelCalibration((512, 512, 512), (512, 600, 600))
    acc, _, warnings = device_calibration_from_bytes(flat.to_eeprom(), None)
    assert acc is DEFAULT_ACCEL_CALIBRATION and "gain" in warnings[0]
    # a MotionPlus block with a zero degree factor but a valid CRC
    blk = MotionPlusBlock((32768,) * 3, (40000,) * 3, 0)
    zero_deg = MotionPlusCalibration(blk, blk).to_bytes()
    acc, mp, warnings = device_calibration_from_bytes(good_acc.to_eeprom(), zero_deg)
    assert acc == good_acc and mp is DEFAULT_MOTIONPLUS_CALIBRATION and "degree factor" in warnings[0]
    cal = ImuCalibrator()
    cal.set_device_calibration(good_acc.to_eeprom(), zero_deg)
    s = cal.process(0.0, (512, 512, 616), (8192, 8192, 8192), (True, True, True))
    assert np.all(np.isfinite(s.gyro)) and np.all(np.isfinite(s.accel))
    # a corrupted MotionPlus CRC
    good_mp = DEFAULT_MOTIONPLUS_CALIBRATION
    # a corrupted MotionPlus CRC with plausible values: used, with a warning (the CRC rule is unconfirmed)
    _, mp, warnings = device_calibration_from_bytes(good_acc.to_eeprom(), good_mp.to_bytes(corrupt=True))
    assert not mp.crc_ok and "crc mismatch" in warnings[0]
    assert (mp.fast.zero, mp.fast.scale, mp.slow.zero, mp.slow.scale) == (good_mp.fast.zero, good_mp.fast.scale,
                                                                          good_mp.slow.zero, good_mp.slow.scale)
    _, mp, warnings = device_calibration_from_bytes(good_acc.to_eeprom(), good_mp.to_bytes())
    assert mp.valid and warnings == []


def test_uncalibrated_gyro_covariance_is_wider_than_calibrated():
    dev = VirtualWiimote(still(3.0), seed=8, paced=False, loop=False)
    cal = ImuCalibrator(RestCalibrator(warmup=20, window=100))
    cal.recalibrate()
    out = _run(dev, cal)
    before, after = out[0].angular_velocity_covariance[0], out[-1].angular_velocity_covariance[0]
    assert before > (1.0 * DEG) ** 2 > after > 0


def test_chord_hold_fires_once_per_hold():
    c = ChordHold(R.BTN_A | R.BTN_B, 2.0)
    ab = R.BTN_A | R.BTN_B
    fired = [t for t in np.arange(0, 5, 0.01) if c.update(t, ab if 1.0 <= t < 4.5 else R.BTN_A)]
    assert len(fired) == 1 and fired[0] == pytest.approx(3.0, abs=0.011)
    assert not any(c.update(t, R.BTN_A) for t in np.arange(5, 8, 0.01))  # A alone never fires


def test_rest_calibrator_validates_its_arguments():
    with pytest.raises(ValueError, match="window >= 2"):
        RestCalibrator(window=1)


def test_same_calibration_keeps_the_bias_a_different_one_drops_it():
    dev = VirtualWiimote(still(3.0), seed=8, paced=False, loop=False)
    cal = ImuCalibrator(RestCalibrator(warmup=20, window=100))
    cal.recalibrate()
    _run(dev, cal)
    bias = cal.bias_.copy()
    acc = dev.model.calibration.accel.to_eeprom()
    cal.set_device_calibration(acc, dev.model.calibration.motionplus.to_bytes())  # a reconnection
    np.testing.assert_array_equal(cal.bias_, bias)
    assert not cal.rest.collecting
    cal.set_device_calibration(acc, DEFAULT_MOTIONPLUS_CALIBRATION.to_bytes())  # another remote's zero levels
    assert cal.bias_ is None and cal.rest.collecting


def test_unplugged_motionplus_keeps_the_bias_for_the_same_block_plugged_back():
    dev = VirtualWiimote(still(3.0), seed=8, paced=False, loop=False)
    cal = ImuCalibrator(RestCalibrator(warmup=20, window=100))
    cal.recalibrate()
    _run(dev, cal)
    bias = cal.bias_.copy()
    acc, block = dev.model.calibration.accel.to_eeprom(), dev.model.calibration.motionplus.to_bytes()
    cal.set_device_calibration(acc, None)  # device_calibration while unplugged: motionplus_present false
    cal.set_device_calibration(acc, block)  # the same MotionPlus back
    np.testing.assert_array_equal(cal.bias_, bias)
    cal.set_device_calibration(acc, None)
    cal.set_device_calibration(acc, DEFAULT_MOTIONPLUS_CALIBRATION.to_bytes())  # another MotionPlus
    assert cal.bias_ is None and cal.rest.collecting


def test_a_crc_warning_the_driver_already_sent_is_logged_once():
    from nodes.calibrator import device_warnings

    # a remote whose MotionPlus block fails its CRC (plausible values): the driver warns in its message, and
    # the calibrator judges the same bytes again; the node logs the verdict once, plus anything only the driver saw
    dev = VirtualWiimote(still(1.0), seed=3, paced=False, loop=False)
    dev._mp_cal = DEFAULT_MOTIONPLUS_CALIBRATION.to_bytes(corrupt=True)
    d = make_driver(dev)
    assert d.connect()
    sent = "; ".join(d.calibration.warnings)
    own = ImuCalibrator().set_device_calibration(d.calibration.accel_bytes, d.calibration.motionplus_bytes)
    assert "crc mismatch" in sent and len(own) == 1 and "crc mismatch" in own[0]
    assert device_warnings(own, sent) == own
    assert device_warnings(own, "") == own and device_warnings([], "") == []
    assert device_warnings(own, "battery low") == [*own, "battery low"]
    # a bad accelerometer EEPROM too: the driver read the good copy (so the calibrator does not warn about it)
    # and says so; that is kept, the CRC warning still appears once
    dev = VirtualWiimote(still(1.0), seed=3, paced=False, loop=False,
                         faults={"bad_accel_cal": True, "bad_motionplus_cal": True})
    d = make_driver(dev)
    assert d.connect()
    sent = "; ".join(d.calibration.warnings)
    own = ImuCalibrator().set_device_calibration(d.calibration.accel_bytes, d.calibration.motionplus_bytes)
    logged = device_warnings(own, sent)
    assert "checksum" in sent and len(own) == 1 and "crc mismatch" in own[0]
    assert sum(w.count("crc mismatch") for w in logged) == 1 and any("checksum" in w for w in logged)
