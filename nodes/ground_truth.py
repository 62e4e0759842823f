"""ground_truth: the mocap trial the virtual sensors are driven by, as ``truth/pose``, aligned in sensor time.

Frame k of the trial (at ``rate``) has stamp ``start + k / rate``, where ``start`` is the
sensor source's trial time 0 (the latched ``sim/start``; without one, the first
sample's stamp). Frames are published as the sensor stream reaches them (the
``follow`` topic), so truth keeps pace with the data in real time and in lock-step.

Parameters
----------
trial, hold_after_s, duration_s, loop : as sim_imu (must match the source's).
rate : float, default 60.0
    Frame rate of the published poses, Hz.
follow : str, default "left_wrist/imu"
    A sensor topic whose stamps pace the output.
offset_s : float, default 0.0
    Without ``sim/start``: the trial's time 0 is this long after the first sample
    (e.g. the virtual remotes' ``rest_s`` of lying still first).

A pacing stamp more than 5 s after the previous one is refused (one bad clock must not make the node
fill years of frames), unless 30 come in a row: the clock moved, and the output goes on from there.

Topics: subscribes ``sim/start`` (std_msgs/Header, latched) and ``follow`` (sensor_msgs/Imu);
publishes ``truth/pose`` (sparsemocap_msgs/SkeletonPose, method "truth").
"""

from __future__ import annotations

import numpy as np

from sparsemocap.graph.node import Node
from sparsemocap.graph.qos import qos_profile_latched
from sparsemocap.nodes.sim_imu import SENSOR_QOS
from sparsemocap.pipeline import sim
from sparsemocap.pipeline.messages import Header, Imu, SkeletonPose, pose_messages, stamp_of
from sparsemocap.pipeline.realtime import settle_gc
from sparsemocap.pipeline.stream import StampGuard

__all__ = ["GroundTruth"]


class GroundTruth(Node):
    def __init__(self, options=None):
        super().__init__("ground_truth", options=options)
        self.trial = self.declare_parameter("trial", "02_02", "CMU trial id or motion file")
        hold = self.declare_parameter("hold_after_s", -1.0, "subject stops at this trial time (<0: never)")
        duration = self.declare_parameter("duration_s", -1.0, "seconds (<0: trial length)")
        self.rate = self.declare_parameter("rate", 60.0, "output frame rate, Hz")
        follow = self.declare_parameter("follow", "left_wrist/imu", "sensor topic pacing the output")
        self.loop = self.declare_parameter("loop", False, "the source repeats the trial")
        self.offset_ns = int(self.declare_parameter("offset_s", 0.0, "trial start after the first sample, s") * 1e9)
        motion = sim.hold_after(sim.load_trial_parameter(self, self.trial), hold if hold >= 0 else None,
                                duration if duration > 0 else None)
        if duration > 0 and hold < 0:
            motion = sim.hold_after(motion, motion.n_frames / motion.fps, duration)
        self.rot, self.root, self.pos, self.t = sim.truth_frames(motion, self.rate)
        self.lap_s = motion.n_frames / motion.fps  # the source's lap length (sim_imu)
        self.skeleton = motion.name or str(self.trial)
        self.start_ns: int | None = None
        self.k = 0
        self.guard, self.last_ns = StampGuard(), None
        self.pub = self.create_publisher(SkeletonPose, "truth/pose", 1000)
        self.create_subscription(Header, "sim/start", self.on_start, qos_profile_latched)
        self.follow = follow
        self.create_subscription(Imu, follow, self.on_sample, SENSOR_QOS)
        settle_gc()  # the trial's frames are never traced by a collection again

    def on_start(self, msg) -> None:
        if self.start_ns is None:
            self.start_ns = int(msg.stamp.to_ns())

    def on_sample(self, msg) -> None:
        now = stamp_of(msg)
        verdict = self.guard.check(now, self.last_ns)
        if verdict == "jump ahead":
            if self.guard.off == 1:
                self.get_logger().warning("'%s' stamp %d ns jumps ahead of the previous one: ignored",
                                          self.follow, now)
            return
        if verdict == "resync" and self.start_ns is not None:  # the clock moved: go on from its new time
            self.start_ns += now - self.last_ns
        self.last_ns = now
        if self.start_ns is None:
            self.start_ns = now + self.offset_ns
        if now < self.start_ns:
            return
        elapsed = (now - self.start_ns) * 1e-9
        if self.loop:
            n = int(np.floor(elapsed * self.rate + 1e-9)) + 1
        else:
            n = int(np.searchsorted(self.t, elapsed, side="right"))
        if n <= self.k:
            return
        k = np.arange(self.k, n)
        t = k / self.rate
        # frame of the trial shown at global frame k (laps of the source's length when looping)
        local = t - np.floor(t / self.lap_s + 1e-12) * self.lap_s if self.loop else t
        idx = np.minimum(np.round(local * self.rate).astype(int), len(self.t) - 1)
        stamps = self.start_ns + np.round(t * 1e9).astype(np.int64)
        for p in pose_messages(stamps, self.rot[idx], self.root[idx], self.pos[idx], method="truth",
                               skeleton=self.skeleton, category="", clip=-1):
            self.pub.publish(p)
        self.k = n
