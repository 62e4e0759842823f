"""sim_imu: a CMU trial's virtual, calibrated Wii Remote samples on ``<site>/imu``, in real time or lock-step.

The fast stand-in for the driver + calibrator pairs of ``sensors.yaml`` (same
topics, same message type): ``sparsemocap run sim_imu -p trial:=02_02``.
Library: :mod:`sparsemocap.pipeline.sim`.

Parameters
----------
trial : str, default "02_02"
    CMU trial id or motion file.
seed : int, default 2
    Device seed (as ``synth_take``'s ``seed``).
sites : list of str
    Sensor sites, default the four of ``DEFAULT_SITES``.
noise : bool, default true
    Virtual Wii Remote model (false: ideal signals at the mocap frames).
hold_after_s : float, default -1
    The subject stops at this trial time and stays still (< 0: never).
duration_s : float, default -1
    Play this many seconds (the held pose extends the trial; < 0: the trial's length).
rate_factor : float, default 1.0
    Playback speed; 0 = lock-step: each sample is published once the whole graph
    has processed the previous one (reproducible runs).
start_delay_s : float, default 0.2
    Wall time between the graph being ready and the first sample (stamps begin there).
loop : bool, default false
    Start over at the end (stamps keep increasing).
exit_when_done : bool, default false
    Exit after the last sample instead of idling.
wait_for_topics : list of str, default []
    Start only once each of these topics (and every ``<site>/imu``) has a subscriber, so
    a graph whose nodes are still starting misses nothing (no sleep-and-hope).
wait_timeout_s : float, default 120
    Start anyway (with a warning) after this long.

Timing: each sample is published when the wall clock reaches its due time, computed from
the start (absolute deadlines, so there is no drift), by a precise wait instead of a
polling timer (:func:`sparsemocap.pipeline.realtime.sleep_until_ns`); a sample whose
time has passed while the process was not running goes out at once, stamp unchanged.

Topics: publishes ``<site>/imu`` (sensor_msgs/Imu, stamp = sensor time) and the latched
``sim/start`` (std_msgs/Header: stamp = the trial's time 0, frame_id = trial), which the
ground-truth player aligns to.
"""

from __future__ import annotations

import math
import time

from sparsemocap.graph.node import Node
from sparsemocap.graph.params import ParameterError
from sparsemocap.graph.qos import QoSProfile, qos_profile_latched
from sparsemocap.pipeline import sim
from sparsemocap.pipeline.messages import Header, header, imu_message
from sparsemocap.pipeline.params import names_list
from sparsemocap.pipeline.realtime import settle_gc, sleep_until_ns
from sparsemocap.sensors.sites import DEFAULT_SITES

__all__ = ["SimImu", "SENSOR_QOS"]

#: Sensor topics: reliable with a deep queue, so a busy extractor loses no sample.
SENSOR_QOS = QoSProfile(depth=1000)


class SimImu(Node):
    def __init__(self, options=None):
        super().__init__("sim_imu", options=options)
        self.trial = self.declare_parameter("trial", "02_02", "CMU trial id or motion file")
        seed = self.declare_parameter("seed", 2, "virtual device seed")
        names = names_list(self.declare_parameter("sites", None, "sensor sites"), [s.name for s in DEFAULT_SITES])
        noise = self.declare_parameter("noise", True, "virtual Wii Remote model")
        hold = self.declare_parameter("hold_after_s", -1.0, "subject stops at this trial time (<0: never)")
        duration = self.declare_parameter("duration_s", -1.0, "seconds to play (<0: trial length)")
        self.rate_factor = self.declare_parameter("rate_factor", 1.0, "playback speed; 0 = lock-step")
        delay = self.declare_parameter("start_delay_s", 0.2, "seconds before the first sample")
        self.loop = self.declare_parameter("loop", False, "start over at the end")
        self.exit_when_done = self.declare_parameter("exit_when_done", False, "exit after the last sample")
        wait_for = names_list(self.declare_parameter("wait_for_topics", None, "start once these topics have subscribers"), [])
        self.wait_timeout_s = self.declare_parameter("wait_timeout_s", 120.0, "start anyway after this long, s")
        self.delay = delay
        if self.rate_factor < 0:
            raise ParameterError(f"node '{self.get_fully_qualified_name()}': parameter 'rate_factor' must be >= 0. "
                                 f"Got {self.rate_factor} instead.")
        by_name = {s.name: s for s in DEFAULT_SITES}
        unknown = [n for n in names if n not in by_name]
        if unknown:
            raise ParameterError(f"node '{self.get_fully_qualified_name()}': parameter 'sites' names unknown "
                                 f"site(s) {unknown}; expected some of {list(by_name)}")
        motion = sim.hold_after(sim.load_trial_parameter(self, self.trial), hold if hold >= 0 else None,
                                duration if duration > 0 else None)
        if duration > 0 and hold < 0:
            motion = sim.hold_after(motion, motion.n_frames / motion.fps, duration)
        self.samples = sim.device_samples(motion, [by_name[n] for n in names], seed=seed, noise=noise)
        self.sites = list(names)
        order = sim.merged_order(self.samples, self.sites)
        # the whole schedule precomputed: times (s), sites and plain-float payloads per sample
        self._times = [t for t, _, _ in order]
        self._site = [s for _, s, _ in order]
        self._accel = [tuple(float(v) for v in self.samples[s].accel[i]) for _, s, i in order]
        self._gyro = [tuple(float(v) for v in self.samples[s].gyro[i]) for _, s, i in order]
        self.n_samples = len(order)
        self.length_s = motion.n_frames / motion.fps
        self.pubs = {s: self.create_publisher(type(imu_message(0, s, [0] * 3, [0] * 3)), f"{s}/imu", SENSOR_QOS)
                     for s in self.sites}
        self.start_pub = self.create_publisher(Header, "sim/start", qos_profile_latched)
        self.wait_for = [self.resolve_topic_name(t) for t in wait_for if t] + [p.topic for p in self.pubs.values()]
        self.t0_ns: int | None = None
        self.created = time.monotonic()
        self._next_check = 0.0
        self.done = False
        self.i = 0
        self.lap = 0
        self.get_logger().info("trial %s: %d samples from %d sites over %.2f s, %s", self.trial, self.n_samples,
                               len(self.sites), self.length_s,
                               "lock-step" if self.rate_factor == 0 else f"x{self.rate_factor:g} speed")
        settle_gc()

    def _stamp(self, t: float) -> int:
        return self.t0_ns + int(round((t + self.lap * self.length_s) * 1e9))

    def _due_ns(self, k: int) -> int:
        """Wall-clock time, ns, at which sample ``k`` of the current lap is published (never before its stamp)."""
        return self.t0_ns + math.ceil(((self._times[k] + self.lap * self.length_s) / self.rate_factor) * 1e9)

    def _publish(self, k: int) -> None:
        s = self._site[k]
        self.pubs[s].publish(imu_message(self._stamp(self._times[k]), s, self._accel[k], self._gyro[k]))

    def _end_of_trial(self) -> bool:
        if self.i < self.n_samples:
            return False
        if self.loop:
            self.i, self.lap = 0, self.lap + 1
            return False
        self.done = True
        self.get_logger().info("trial %s: all %d samples published", self.trial, self.n_samples)
        if self.exit_when_done:
            self.request_shutdown()
        return True

    def _unheard(self) -> list[str]:
        """Topics of ``wait_for`` without a subscriber yet (asks the graph's registry)."""
        return [t for t in self.wait_for if not self.count_subscribers(t)]

    def _maybe_start(self) -> bool:
        if self.t0_ns is not None:
            return True
        if time.monotonic() < self._next_check:
            return False
        self._next_check = time.monotonic() + 0.1
        waiting = self._unheard()
        if waiting and time.monotonic() - self.created < self.wait_timeout_s:
            return False
        if waiting:
            self.get_logger().warning("starting without subscribers on %s", ", ".join(waiting))
        self.t0_ns = time.time_ns() + int(self.delay * 1e9)
        self.start_pub.publish(header(self.t0_ns, str(self.trial)))
        self.get_logger().info("graph ready: first sample in %.2f s", self.delay)
        return True

    def tick(self) -> None:
        """Publish what is due now (real time) or the next batch (lock-step)."""
        if self.done or not self._maybe_start():
            return
        if self.rate_factor == 0:
            if time.time_ns() < self.t0_ns:
                return
            # lock-step: everything the graph makes of one sample happens before the next
            # (a batch per tick, so the node's own spin still heartbeats)
            for _ in range(50):
                if self._end_of_trial():
                    return
                self._publish(self.i)
                self.i += 1
                if not self.wait_for_quiescence(timeout=30.0):
                    self.get_logger().warning("lock-step: graph not quiet after sample %d (%s)", self.i,
                                              self.last_quiescence_reason)
            return
        now = time.time_ns()
        while not self._end_of_trial():
            if self._due_ns(self.i) > now:
                break
            self._publish(self.i)
            self.i += 1

    def next_wake_ns(self) -> int | None:
        """When :meth:`tick` next has something to do, ns wall-clock (None: only serve the graph)."""
        if self.done:
            return None
        if self.t0_ns is None:
            return time.time_ns() + 20_000_000  # waiting for subscribers: ask again soon
        if self.rate_factor == 0:
            return max(self.t0_ns, time.time_ns())
        return self._due_ns(self.i)

    def spin(self) -> None:
        """Publish on schedule until shut down: wait precisely for each sample's due time, serving the graph."""
        while not self._shutdown:
            self.tick()
            if self._shutdown:
                return
            wake = self.next_wake_ns()
            if wake is None:
                self.spin_once(0.5)
            else:
                self.spin_once(0)  # sockets and heartbeat between samples
                sleep_until_ns(wake, self.spin_once)
