"""The silence watchdog: a remote that stops streaming is warned about, its rate decays, the mode is re-sent."""

from __future__ import annotations

import time

import numpy as np
from driver_helpers import make_driver, still

from sparsemocap.sensors.hid import VirtualWiimote

MODE_35 = bytes.fromhex("12 04 35")


def _run(d, seconds):
    n, end = 0, time.monotonic() + seconds
    while time.monotonic() < end:
        n += len(d.poll(50))
        time.sleep(0.005)
    return n


def test_a_blocked_remote_is_woken_by_re_sending_the_mode():
    dev = VirtualWiimote(still(5.0), seed=1, paced=True, loop=True)
    d = make_driver(dev, status_period_s=0.0)  # no battery polls: only the watchdog can wake it
    assert d.connect()
    assert _run(d, 0.5) > 20 and d.status.warning == ""
    with dev._lock:  # as after a status report the host missed: the remote waits for the mode
        dev._state.blocked = True
    n_sent = len(dev.received)
    d.take_status_change()
    got = _run(d, 1.5)
    assert dev.received[n_sent:].count(MODE_35) >= 1  # re-sent ...
    assert got > 50 and d.status.warning == "" and d.status.connected  # ... and the stream came back
    assert d.take_status_change()  # the warning was published (and cleared)


def test_a_silent_remote_warns_and_its_rate_decays_with_back_off():
    dev = VirtualWiimote(still(5.0), seed=1, paced=True, loop=True)
    logs = []
    d = make_driver(dev, status_period_s=0.0, backoff_max_s=1.0, log=lambda lv, m: logs.append((lv, m)))
    assert d.connect()
    _run(d, 0.5)
    assert d.status.report_rate_hz > 80
    dev.faults.drop_prob = 1.0  # nothing reaches the host any more
    n_sent = len(dev.received)
    t0 = time.monotonic()
    sends = []
    end = t0 + 3.2
    while time.monotonic() < end:
        assert d.poll(50) == []
        if len(dev.received) > n_sent + len(sends):
            sends.append(time.monotonic() - t0)
        time.sleep(0.005)
    assert "no data reports" in d.status.warning and d.status.connected
    assert sum("no data reports" in m for lv, m in logs if lv == "warning") == 1  # warned once
    assert d.status.report_rate_hz < 25  # decayed: ~100 reports over ~0.5 s + 3.2 s
    assert all(r == MODE_35 for r in dev.received[n_sent:])
    # first at 0.5 s of silence, then 0.5, 1.0, 1.0 s apart (doubling up to backoff_max_s); the bounds allow
    # a loaded machine's late polls (each is checked only between polls) but not the pattern's absence
    # (the silence counts from the last report, up to one poll before t0, and sends are seen between polls)
    gaps = np.diff(sends)
    assert 3 <= len(sends) <= 4 and 0.3 <= sends[0] < 1.2, sends
    assert 0.35 <= gaps[0] < 0.9 and all(0.8 <= g < 1.6 for g in gaps[1:]), sends
    dev.faults.drop_prob = 0.0
    assert _run(d, 0.5) > 20 and d.status.warning == ""
    assert any("resumed" in m for _, m in logs)
