"""collector: the training-collection state machine (thesis §3.1) on the graph, with the exemplar on screen.

The user imitates an exemplar mocap motion segment by segment, driven by buttons 1
and 2 of one remote (:class:`sparsemocap.sensors.collection.CollectionSession`).
This node feeds it every site's calibrated ``<site>/imu`` and the remote's
``<button_site>/buttons``, ticks it at the exemplar rate, publishes the exemplar
frame to show as ``exemplar/pose`` and the state as the latched ``collect/state``,
and saves the collected take as a training dataset when every segment is recorded.

Parameters
----------
trial : str, default "02_07"
    Exemplar CMU trial (or motion file).
category : str, default ""
    Category of the collected take ("" = the thesis category of the trial, if any).
sites : list of str, default the four of ``DEFAULT_SITES``
button_site : str, default "right_wrist"
    Whose buttons drive the session.
boundaries_s : float, default 1.0
    Segment length, s.
warp : str, default "activity"
    ``CollectionSession`` warp mode.
out : str, default "collected.npz"
    Dataset file written when done. Its folders are made, and it is checked writable, at start-up; if
    writing fails at the end anyway, the take goes to the temporary folder and the log says where.

Topics: subscribes ``<site>/imu`` (sensor_msgs/Imu), ``<button_site>/buttons``
(sparsemocap_msgs/ButtonEvent); publishes ``exemplar/pose`` (SkeletonPose, method
"exemplar") and ``collect/state`` (std_msgs/String, latched: ``STATE|progress|message``).
"""

from __future__ import annotations

import time

import numpy as np

from sparsemocap.graph.node import Node
from sparsemocap.graph.qos import qos_profile_latched
from sparsemocap.msgs import get_message_class
from sparsemocap.nodes.sim_imu import SENSOR_QOS
from sparsemocap.pipeline import sim
from sparsemocap.pipeline.messages import Imu, SkeletonPose, String, imu_arrays, pose_messages, stamp_of
from sparsemocap.pipeline.params import names_list
from sparsemocap.sensors.collection import CollectionSession
from sparsemocap.sensors.sites import DEFAULT_SITES

__all__ = ["Collector", "format_state"]

ButtonEvent = get_message_class("sparsemocap_msgs/ButtonEvent")


def format_state(screen, n_frames: int) -> str:
    """``STATE|progress|message`` text of a collection screen (progress = frames recorded / all)."""
    return f"{screen.state.name}|{screen.start_frame / max(n_frames, 1):.3f}|{screen.message}"


class Collector(Node):
    def __init__(self, options=None):
        super().__init__("collector", options=options)
        self.trial = self.declare_parameter("trial", "02_07", "exemplar trial")
        category = self.declare_parameter("category", "", "category of the collected take")
        self.sites = names_list(self.declare_parameter("sites", None, "sensor sites"), [s.name for s in DEFAULT_SITES])
        button_site = self.declare_parameter("button_site", "right_wrist", "whose buttons drive the session")
        boundaries = self.declare_parameter("boundaries_s", 1.0, "segment length, s")
        warp = self.declare_parameter("warp", "activity", "activity, buttons or none")
        self.out = self.declare_parameter("out", "collected.npz", "dataset written when done")
        from sparsemocap.graph.params import ParameterError
        from sparsemocap.resources import OutputError, prepare_output

        try:  # checked (and its folders made) now: a take must not be lost at the end for a missing folder
            prepare_output(self.out)
        except OutputError as exc:
            raise ParameterError(f"node '{self.get_fully_qualified_name()}': parameter 'out': {exc}") from None
        self._refused = 0
        from sparsemocap.sensors.dataset import THESIS_CATEGORIES

        self.category = category or THESIS_CATEGORIES.get(str(self.trial), "unknown")
        self.exemplar = sim.load_trial_parameter(self, self.trial).resample(60.0)
        self.rot, self.root, self.pos, _ = sim.truth_frames(self.exemplar, 60.0)
        self.session = CollectionSession(self.exemplar.n_frames, 60.0, sites=self.sites, boundaries=boundaries,
                                         warp=warp)
        self.pose_pub = self.create_publisher(SkeletonPose, "exemplar/pose", 100)
        self.state_pub = self.create_publisher(String, "collect/state", qos_profile_latched)
        for s in self.sites:
            self.create_subscription(Imu, f"{s}/imu", lambda m, s=s: self.on_imu(s, m), SENSOR_QOS)
        self.create_subscription(ButtonEvent, f"{button_site}/buttons", self.on_buttons, 50)
        self._last_state = None
        self.saved = False
        self.create_timer(1.0 / 60.0, self.on_timer)
        self.get_logger().info("exemplar %s (%d frames): %s", self.trial, self.exemplar.n_frames,
                               self.session.screen().message)

    def on_imu(self, site: str, msg) -> None:
        a, g = imu_arrays(msg)
        if not (np.isfinite(a).all() and np.isfinite(g).all()):  # never into a training take
            self._refused += 1
            if self._refused == 1 or self._refused % 1000 == 0:
                self.get_logger().warning("site '%s': refused %d sample(s) so far: not finite (a NaN, or a field "
                                          "its covariance marks as not measured: no MotionPlus?)", site, self._refused)
            return
        self.session.on_sample(stamp_of(msg) * 1e-9, a, g, site=site)

    def on_buttons(self, msg) -> None:
        self._show(self.session.on_button(int(msg.buttons), stamp_of(msg) * 1e-9))

    def on_timer(self) -> None:
        self._show(self.session.tick(time.time_ns() * 1e-9))
        if self.session.done and not self.saved:
            from sparsemocap.sensors.dataset import TrainingDataset

            take = TrainingDataset([self.session.to_take(self.exemplar, category=self.category)])
            self.saved = True
            try:
                take.save(self.out)
            except OSError as exc:  # checked at start, but the disk can fill or the folder go: keep the take
                from pathlib import Path
                import tempfile

                rescue = Path(tempfile.gettempdir()) / f"collected-{time.strftime('%Y%m%d-%H%M%S')}.npz"
                take.save(rescue)
                self.get_logger().error("cannot write %s (%s): the take is saved as %s instead", self.out, exc, rescue)
                return
            self.get_logger().info("collection done: wrote %s", self.out)

    def _show(self, screen) -> None:
        k = int(np.clip(screen.frame, 0, len(self.rot) - 1))
        p = pose_messages([time.time_ns()], self.rot[k:k + 1], self.root[k:k + 1], self.pos[k:k + 1],
                          method="exemplar", skeleton=str(self.trial), clip=k, category=screen.state.name)[0]
        self.pose_pub.publish(p)
        text = format_state(screen, self.exemplar.n_frames)
        if text != self._last_state:
            self._last_state = text
            self.state_pub.publish(String(data=text))
            self.get_logger().info("%s: %s", screen.state.name, screen.message)
