"""baseline_decoder: ``window`` → ``<method>/pose`` with one of the thesis's four comparison methods (§4).

KNN, PCA, LDA or polynomial regression, each a fitted baseline artifact whose
incremental decoder (``decoder().push``) is the one offline evaluation uses.

Parameters
----------
model : str (required)
    Baseline artifact (KNNBaseline, PCABaseline, LDABaseline or PolynomialBaseline), or
    the methods file of ``sparsemocap train`` (its ``method`` entry is used).
method : str, default "knn"
    One of knn, pca, lda, polynomial; must match the artifact; names the output topic.
junction_tau : float, default -1
    As the blender's: s, -1 the artifact's own junction, 0 linear, > 0 a spring.

Topics: subscribes ``window`` (sparsemocap_msgs/SensorWindow from the feature extractor);
publishes ``<method>/pose`` (sparsemocap_msgs/SkeletonPose).
"""

from __future__ import annotations

import numpy as np

from sparsemocap.graph.node import Node
from sparsemocap.graph.params import ParameterError
from sparsemocap.nodes.blender import declare_junction, frame_stamps
from sparsemocap.nodes.feature_extractor import load_node_model
from sparsemocap.pipeline.messages import SensorWindow, SkeletonPose, pose_messages, stamp_of
from sparsemocap.pipeline.realtime import settle_gc
from sparsemocap.motion import fk_positions
from sparsemocap.pipeline.stages import model_skeleton
from sparsemocap.pipeline.training import METHODS

__all__ = ["BaselineDecoder"]


class BaselineDecoder(Node):
    def __init__(self, options=None):
        super().__init__("baseline_decoder", options=options)
        self.method = self.declare_parameter("method", "knn", "knn, pca, lda or polynomial")
        if self.method not in METHODS:
            raise ParameterError(f"node '{self.get_fully_qualified_name()}': parameter 'method' must be one of "
                                 f"{list(METHODS)}. Got {self.method!r} instead.")
        model = load_node_model(self, self.method)
        if type(model).__name__ != METHODS[self.method]:
            raise ParameterError(f"node '{self.get_fully_qualified_name()}': parameter 'model' holds a "
                                 f"{type(model).__name__}, method {self.method!r} needs a {METHODS[self.method]}")
        declare_junction(self, model)
        self.decoder = model.decoder()
        self.decoder.reset()
        self.parents, self.offsets = model_skeleton(model)
        self.shape = model.clips_.sensors.shape[1:]
        self.skeleton = list(model.clips_.take_names)[0]
        self.first = True
        self.pub = self.create_publisher(SkeletonPose, f"{self.method}/pose", 1000)
        self.create_subscription(SensorWindow, "window", self.on_window, 100)
        settle_gc()  # the loaded model is never traced by a collection again (full ones took ~100 ms)

    def on_window(self, msg) -> None:
        window = np.asarray(msg.data, float).reshape(self.shape)
        rot, root = self.decoder.push(window, prefix=self.first)
        self.first = False
        pos = fk_positions(self.parents, self.offsets, root, rot)
        for p in pose_messages(frame_stamps(stamp_of(msg), len(rot), msg.rate), rot, root, pos,
                               method=self.method, skeleton=self.skeleton):
            self.pub.publish(p)
