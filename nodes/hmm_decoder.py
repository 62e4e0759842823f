"""hmm_decoder: ``observation`` → ``paths``: one windowed-Viterbi step per observation (thesis §3.7–3.9).

Thin over :class:`sparsemocap.pipeline.stages.PathDecoder` (the model's own
``WindowedViterbi`` and category detector). A model trained with ``decision_lag`` L
publishes each observation's paths L observations late, stamped with that
observation's stamp (the poses then lag the sensors by L hops more).

Parameters
----------
model : str (required)
    Model artifact.
decision_lag : int, default -1
    Observations each decision waits for (fixed-lag smoothing, the model's
    ``decision_lag``); -1 keeps the model's own. 0 plays every observation at
    once: one hop (83 ms) less latency for a model trained with lag 1.

Topics: subscribes ``observation`` (sparsemocap_msgs/Observation); publishes ``paths``
(sparsemocap_msgs/DecodedPaths: graph states per path and step, log scores, blend
weights, category, stopped, per-path end offsets for playback="aligned").
"""

from __future__ import annotations

from sparsemocap.graph.node import Node
from sparsemocap.graph.params import ParameterError
from sparsemocap.nodes.feature_extractor import load_node_model
from sparsemocap.pipeline.messages import DecodedPaths, Observation, header, stamp_of
from sparsemocap.pipeline.realtime import settle_gc
from sparsemocap.pipeline.stages import PathDecoder

__all__ = ["HmmDecoder"]


class HmmDecoder(Node):
    def __init__(self, options=None):
        super().__init__("hmm_decoder", options=options)
        model = load_node_model(self)
        lag = self.declare_parameter("decision_lag", -1, "observations each decision waits for (-1: the model's)")
        if lag != -1:
            model.set_params(decision_lag=lag)
            try:
                model.decision()  # the model's own check: a whole number of observations, below its Viterbi window
            except ValueError as exc:
                raise ParameterError(f"node '{self.get_fully_qualified_name()}': parameter 'decision_lag': {exc} "
                                     f"(or -1: the model's own)") from None
        self.decoder = PathDecoder(model)
        self.pub = self.create_publisher(DecodedPaths, "paths", 100)
        self.create_subscription(Observation, "observation", self.on_observation, 100)
        settle_gc()  # the loaded model is never traced by a collection again (full ones took ~100 ms)

    def on_observation(self, msg) -> None:
        # with the model's decision_lag the decision is an earlier observation's: its stamp and heading go with it
        for d in self.decoder.step(msg.cluster, msg.cluster_scores, msg.features, msg.limb_variation, context=msg):
            src = d.context
            self.pub.publish(DecodedPaths(header=header(stamp_of(src)), window=d.path_states.shape[1],
                                          path_states=d.path_states.ravel(), probabilities=d.log_scores,
                                          weights=d.weights, category=d.category, stopped=d.stopped,
                                          sensed_dheading=src.sensed_dheading, end_offsets=d.end_offsets))
