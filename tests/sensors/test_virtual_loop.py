"""Looping the virtual remote: the part before ``loop_from`` (the rest) plays once, the rest is replayed."""

from __future__ import annotations

import numpy as np
import pytest

from sparsemocap.sensors import reports as R
from sparsemocap.sensors.driver import virtual_remote
from sparsemocap.sensors.hid import VirtualWiimote
from sparsemocap.sensors.imu import G0, SensorSignals

RATE = 100.0


def _rest_then_spin(rest_s=1.0, trial_s=0.5):
    """Rest (no rotation) then a 'trial' spinning at 1 rad/s about Z."""
    n_rest, n_trial = int(rest_s * RATE), int(trial_s * RATE)
    n = n_rest + n_trial
    acc = np.zeros((n, 1, 3))
    acc[..., 2] = G0
    gyr = np.zeros((n, 1, 3))
    gyr[n_rest:, 0, 2] = 1.0
    return SensorSignals(np.arange(n) / RATE, acc, gyr, ("s",), RATE), n_rest, n_trial


def _stream(dev, count):
    dev.open()
    dev.write(R.build_mode(0x35, continuous=True))
    got = 0
    while got < count:
        raw = dev.read(64)
        got += bool(raw) and raw[0] == 0x35
    return dev.truth


def test_loop_from_replays_only_the_trial():
    sig, n_rest, n_trial = _rest_then_spin()
    dev = VirtualWiimote(sig, seed=1, paced=False, loop=True, loop_from=n_rest / RATE)
    truth = _stream(dev, n_rest + 3 * n_trial)
    resting = truth.gyro[:, 0, 2] < 0.5
    assert resting[:n_rest].all() and not resting[n_rest:].any()  # the rest only once, at the start
    dt = np.diff(truth.times)
    assert dt.min() > 0 and dt.max() < 1.5 * np.median(dt)  # device time keeps running smoothly across replays
    idx = [dev._index(k) for k in range(len(truth.times))]
    assert idx[n_rest + n_trial] == n_rest and idx[-1] == n_rest + n_trial - 1


def test_loop_from_zero_replays_everything_as_before():
    sig, n_rest, n_trial = _rest_then_spin()
    dev = VirtualWiimote(sig, seed=1, paced=False, loop=True)
    n = n_rest + n_trial
    truth = _stream(dev, 2 * n + 10)
    resting = truth.gyro[:, 0, 2] < 0.5
    assert resting[n:n + n_rest].all()  # the whole signal again
    np.testing.assert_allclose(dev._sample_time(n + 5) - dev._sample_time(5), dev._span)


def test_loop_from_outside_the_signal_is_refused():
    sig, _, _ = _rest_then_spin()
    with pytest.raises(ValueError, match="'loop_from' parameter of VirtualWiimote must be in"):
        VirtualWiimote(sig, loop_from=2.0)


def test_virtual_remote_loops_the_trial_not_the_rest():
    dev = virtual_remote("02_01", "right_wrist", seed=1, paced=False, rest_s=3.0, loop=True)
    assert dev.loop_from == pytest.approx(3.0, abs=0.01)
    n, k0 = len(dev.samples), dev._loop_k
    # the first replayed sample is the trial's first sample, at one period after the end of the first pass
    assert dev._index(n) == k0 and dev.samples.times[k0] - dev.samples.times[0] == pytest.approx(3.0, abs=0.02)
    assert dev._sample_time(n) - dev._sample_time(n - 1) == pytest.approx(dev._period, rel=0.2)
