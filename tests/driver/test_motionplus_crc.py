"""A MotionPlus block failing its CRC: plausible values are used (warned once), implausible ones refused."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from driver_helpers import NOISELESS, make_driver, stream_all, swinging

from sparsemocap.sensors.calibration import (MP_FAST_COUNTS_PER_DPS_RANGE, MP_SLOW_COUNTS_PER_DPS_RANGE,
                                             MP_ZERO_TOLERANCE, device_calibration_from_bytes, motionplus_problems)
from sparsemocap.sensors.hid import VirtualWiimote
from sparsemocap.sensors.wiimote import (DEFAULT_ACCEL_CALIBRATION, DEFAULT_MOTIONPLUS_CALIBRATION, MotionPlusBlock,
                                         MotionPlusCalibration, gyro_counts_to_si)


def _block(zero14, cpd, deg6):
    z16 = int(round(zero14 * 4))
    return MotionPlusBlock((z16,) * 3, (int(round((zero14 + cpd * deg6 * 6) * 4)),) * 3, deg6)


def test_fast_range_is_right_with_a_crc_mismatch_block():
    dev = VirtualWiimote(swinging(), seed=7, paced=False, loop=False, params=NOISELESS,
                         faults={"bad_motionplus_cal": True})
    logs = []
    d = make_driver(dev, log=lambda level, msg: logs.append((level, msg)))
    assert d.connect()
    samples = stream_all(d)
    cal = d.calibration
    assert cal.motionplus_source == "device (crc mismatch)"
    assert "motionplus:device (crc mismatch)" in d.status.calibration_source
    assert "crc mismatch" in d.status.warning
    assert sum("crc mismatch" in m for lv, m in logs if lv == "warning") == 1  # warned once
    truth = dev.truth
    counts = np.array([s.gyro_counts for s in samples], float)
    slow = np.array([s.gyro_slow for s in samples], bool)
    gyro = gyro_counts_to_si(counts, slow, cal.motionplus)
    burst = (truth.times > 1.1) & (truth.times < 1.4)
    assert (~slow[burst, 2]).all()
    # the device's own block: within quantisation (the defaults would be off by the block's zero/scale spread)
    np.testing.assert_allclose(np.degrees(gyro[burst, 2]), 900.0, atol=0.5)


def test_crc_mismatch_with_implausible_values_falls_back_to_defaults():
    dev = VirtualWiimote(swinging(1.0), seed=7, paced=False, loop=False, faults={"bad_motionplus_cal": True})
    wild = MotionPlusCalibration(_block(8192, 4.1, 60), _block(8192 + 3000, 18.6, 15))
    dev._mp_cal = wild.to_bytes(corrupt=True)
    d = make_driver(dev)
    assert d.connect()
    assert d.calibration.motionplus is DEFAULT_MOTIONPLUS_CALIBRATION
    assert d.calibration.motionplus_source == "default"
    assert "implausible" in d.status.warning and "slow z (yaw) zero" in d.status.warning


@pytest.mark.parametrize("fast,slow,bad", [
    ((8192, 4.1, 60), (8192, 18.6, 15), ""),                        # the hid-wiimote defaults
    ((8192 - MP_ZERO_TOLERANCE + 1, 3.63, 60), (8192 + 900, 20.0, 15), ""),  # the sources' extremes
    ((8192, 4.1, 60), (8192 + MP_ZERO_TOLERANCE + 8, 18.6, 15), "slow x (pitch) zero"),
    ((8192, 4.1, 60), (8192, 4.1, 15), "slow x (pitch) scale"),     # a fast scale in the slow block
    ((8192, 18.6, 60), (8192, 18.6, 15), "fast x (pitch) scale"),   # a slow scale in the fast block
    ((8192, 4.1, 0), (8192, 18.6, 15), "fast block has a zero degree factor"),
])
def test_motionplus_plausibility(fast, slow, bad):
    mp = MotionPlusCalibration(_block(*fast), _block(*slow))
    problems = motionplus_problems(mp)
    assert (bad in "; ".join(problems)) and (bool(problems) == bool(bad))
    _, used, warnings = device_calibration_from_bytes(DEFAULT_ACCEL_CALIBRATION.to_eeprom(), mp.to_bytes(corrupt=True))
    if bad:
        assert used is DEFAULT_MOTIONPLUS_CALIBRATION and "implausible" in warnings[0]
    else:
        assert (used.fast, used.slow) == (replace(mp.fast, crc_half=used.fast.crc_half),
                                          replace(mp.slow, crc_half=used.slow.crc_half))
        assert "crc mismatch" in warnings[0]


def test_plausible_ranges_cover_the_documented_sources():
    # WIIMOTE.md: slow 16.1 (Dolphin) ... 20 (wiibrew), fast 3.63 ... 4.4 counts per deg/s
    assert MP_SLOW_COUNTS_PER_DPS_RANGE[0] < 16.1 and MP_SLOW_COUNTS_PER_DPS_RANGE[1] > 20.0
    assert MP_FAST_COUNTS_PER_DPS_RANGE[0] < 3.63 and MP_FAST_COUNTS_PER_DPS_RANGE[1] > 4.4
    assert MP_FAST_COUNTS_PER_DPS_RANGE[1] < MP_SLOW_COUNTS_PER_DPS_RANGE[0]  # the ranges cannot be confused
