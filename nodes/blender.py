"""blender: ``paths`` → ``pose``: a continuous 60 fps SkeletonPose stream (thesis §3.8–3.9).

Each decoded observation plays the last ``hop`` frames of the kept paths' clips,
blended by weight, with graph transitions, continuous root and the pose held when
stopped (:class:`sparsemocap.pipeline.stages.PoseBlender`, the model's own
``Blender``). Every frame is published with the stamp of the sensor frame it
reflects: the observation's stamp for its last frame, 1/rate earlier per frame before.

Parameters
----------
model : str (required)
    Model artifact.
method : str, default "ours"
    Written into each pose's ``method`` field.
junction_tau : float, default -1
    s; how consecutive observations' frames join: -1 keeps the model's own
    (``junction_tau`` of ``sparsemocap train``), 0 the pose offset decaying linearly
    over the model's ``transition_frames``, a positive value a spring of that time
    constant matching pose and speed (smoother; docs/results.md, "The spring junction").

Topics: subscribes ``paths`` (sparsemocap_msgs/DecodedPaths); publishes ``pose``
(sparsemocap_msgs/SkeletonPose).
"""

from __future__ import annotations

import numpy as np

from sparsemocap.graph.node import Node
from sparsemocap.graph.params import ParameterError
from sparsemocap.nodes.feature_extractor import load_node_model
from sparsemocap.pipeline.messages import DecodedPaths, SkeletonPose, pose_messages, stamp_of
from sparsemocap.pipeline.realtime import settle_gc
from sparsemocap.pipeline.stages import PoseBlender

__all__ = ["BlenderNode", "frame_stamps", "declare_junction"]


def frame_stamps(last_ns: int, n: int, rate: float) -> np.ndarray:
    """Stamps (n,) ns of n consecutive frames at ``rate`` Hz ending at ``last_ns``."""
    back = np.arange(n - 1, -1, -1, dtype=float) / rate
    return int(last_ns) - np.round(back * 1e9).astype(np.int64)


def declare_junction(node: Node, model) -> None:
    """Declare ``node``'s ``junction_tau`` parameter (s) and set it on ``model``, unless it is -1 (the model's own).

    0 is the linear junction, a positive value a spring of that time constant; anything else is refused.
    """
    tau = node.declare_parameter("junction_tau", -1.0, "s: the junction's spring (-1: the model's, 0: linear)")
    if tau == -1:
        return
    if not tau >= 0:  # NaN too
        raise ParameterError(f"node '{node.get_fully_qualified_name()}': parameter 'junction_tau': {tau} "
                             "is not a time constant >= 0 s (0: the linear junction; or -1: the model's own)")
    model.set_params(junction_tau=tau or None)


class BlenderNode(Node):
    def __init__(self, options=None):
        super().__init__("blender", options=options)
        model = load_node_model(self)
        self.method = self.declare_parameter("method", "ours", "method name written into each pose")
        declare_junction(self, model)
        self.blender = PoseBlender(model)
        self.rate = float(model.clips_.fps)
        self.take_names = list(model.clips_.take_names)
        self.pub = self.create_publisher(SkeletonPose, "pose", 1000)
        self.create_subscription(DecodedPaths, "paths", self.on_paths, 100)
        settle_gc()  # the loaded model is never traced by a collection again (full ones took ~100 ms)

    def on_paths(self, msg) -> None:
        v = len(msg.weights)
        states = np.asarray(msg.path_states, dtype=np.int64).reshape(v, -1)[:, -1]
        # a one-step path is the decoder's first observation: only then are the window's earlier frames new
        rot, root, pos = self.blender.step(states, msg.weights, msg.stopped, prefix=msg.window <= 1,
                                           sensed_dheading=msg.sensed_dheading, end_offsets=msg.end_offsets)
        best = int(states[int(np.argmax(msg.weights))])
        for p in pose_messages(frame_stamps(stamp_of(msg), len(rot), self.rate), rot, root, pos,
                               method=self.method, skeleton=self.take_names[0], clip=best,
                               category=msg.category, stopped=msg.stopped):
            self.pub.publish(p)
