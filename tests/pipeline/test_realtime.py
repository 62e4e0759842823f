"""Keeping the live graph on time: the precise wait, GC settling, and sim_imu publishing on its schedule."""

from __future__ import annotations

import gc
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import Probe, private_graph, stop

from sparsemocap.pipeline import realtime, sim
from sparsemocap.pipeline.messages import Header, Imu, stamp_of
from sparsemocap.sensors.sites import DEFAULT_SITES

pytestmark = pytest.mark.timeout(120)


class FakeClock:
    """A clock (ns) that only moves when someone waits: spin_once and sleep advance it by what they were asked."""

    def __init__(self, now_ns: int):
        self.now = now_ns
        self.calls: list[tuple[str, float]] = []

    def __call__(self) -> int:
        return self.now

    def spin_once(self, timeout_s: float) -> None:
        self.calls.append(("spin", timeout_s))
        self.now += int(timeout_s * 1e9)

    def sleep(self, s: float) -> None:
        self.calls.append(("sleep", s))
        self.now += int(round(s * 1e9))


def test_sleep_until_serves_the_node_then_sleeps_the_rest_precisely(monkeypatch):
    clock = FakeClock(1_000_000_000)
    monkeypatch.setattr(realtime.time, "sleep", clock.sleep)
    deadline = clock.now + 10_000_000   # 10 ms ahead
    realtime.sleep_until_ns(deadline, clock.spin_once, clock)
    kinds = [k for k, _ in clock.calls]
    # the long part is spent serving the node, ending a slice before the deadline; then one exact sleep
    assert kinds == ["spin", "sleep"]
    assert clock.calls[0][1] == pytest.approx(0.010 - realtime.POLL_SLICE_S)
    assert clock.calls[1][1] == pytest.approx(realtime.POLL_SLICE_S)
    assert clock.now == deadline


def test_sleep_until_never_returns_early_even_if_waits_overshoot_or_fall_short(monkeypatch):
    clock = FakeClock(0)
    # a sleep that wakes 0.3 ms early the first time (as a signal could), then exactly
    short = iter([-300_000])

    def sleep(s):
        clock.calls.append(("sleep", s))
        clock.now += int(round(s * 1e9)) + next(short, 0)

    monkeypatch.setattr(realtime.time, "sleep", sleep)
    realtime.sleep_until_ns(1_000_000, None, clock)      # 1 ms, no node: sleeps only
    assert clock.now >= 1_000_000
    assert [k for k, _ in clock.calls] == ["sleep", "sleep"]
    # a deadline in the past returns at once, waiting for nothing
    clock.calls.clear()
    realtime.sleep_until_ns(clock.now - 5, clock.spin_once, clock)
    assert clock.calls == []


def test_sleep_until_with_the_real_clock_is_not_early():
    deadline = time.time_ns() + 3_000_000
    realtime.sleep_until_ns(deadline)
    assert time.time_ns() >= deadline


def _traced(obj) -> bool:
    """``obj`` is in one of the generations a collection traces (by identity)."""
    return any(o is obj for o in gc.get_objects())


def test_settle_gc_freezes_what_exists_and_collects_what_comes_later():
    class Cycle:
        pass

    kept = Cycle()
    kept.self = kept            # a long-lived object in a cycle (as a loaded model's are)
    try:
        n = realtime.settle_gc()
        assert n == gc.get_freeze_count() > 0
        assert gc.is_tracked(kept) and not _traced(kept)   # frozen objects are not traced
        later = Cycle()
        later.self = later
        import weakref

        ref = weakref.ref(later)
        del later
        gc.collect()
        assert ref() is None       # made after the freeze: collected as usual
    finally:
        gc.unfreeze()
    assert _traced(kept)


def test_sim_imu_publishes_every_sample_on_its_schedule_never_early(shared_data):
    """Stamps are the trial's sample times from the announced start; no sample leaves before its stamp."""
    from sparsemocap.graph.daemon import daemon_command, is_running

    duration = 1.0
    g = private_graph()
    env = dict(os.environ, SPARSEMOCAP_GRAPH=g, SPARSEMOCAP_DATA=str(shared_data), PYTHONUNBUFFERED="1")
    procs = [subprocess.Popen(daemon_command(g), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    sites = [s.name for s in DEFAULT_SITES]
    try:
        deadline = time.monotonic() + 20
        while not is_running(g, 0.2):
            assert time.monotonic() < deadline, "no daemon"
        probe = Probe(g, {"sim/start": Header})
        got = {s: [] for s in sites}
        for s in sites:
            probe.create_subscription(Imu, f"{s}/imu", lambda m, s=s: got[s].append((stamp_of(m), time.time_ns())),
                                      10000)
        src = subprocess.Popen([sys.executable, "-m", "sparsemocap", "run", "sim_imu", "--ros-args",
                                "-p", "trial:=02_02", "-p", f"duration_s:={duration}", "-p", "exit_when_done:=true"],
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        procs.append(src)
        motion = sim.hold_after(sim.load_trial("02_02", shared_data), motion_end(shared_data), duration)
        expected = sim.device_samples(motion, seed=2)
        n_expected = sum(len(v.times) for v in expected.values())
        probe.spin_until(lambda: sum(map(len, got.values())) >= n_expected, 90, "every sample")
        probe.spin_once(0.2)
        t0 = int(probe.msgs["sim/start"][0].stamp.to_ns())
        probe.destroy_node()
        assert src.wait(30) == 0
    finally:
        for p in reversed(procs):
            stop(p, signal.SIGINT)
    for s in sites:
        st, recv = np.array(got[s], dtype=np.int64).T
        np.testing.assert_array_equal(st, t0 + np.round(expected[s].times * 1e9).astype(np.int64))
        assert np.all(recv >= st), f"{s}: a sample was published before its stamp"


def motion_end(shared_data) -> float:
    """The trial's own length, s (sim_imu with only duration_s holds the last frame beyond it)."""
    m = sim.load_trial("02_02", shared_data)
    return m.n_frames / m.fps
