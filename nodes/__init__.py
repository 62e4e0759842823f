"""The node executables: ``sparsemocap run EXEC`` looks ``EXEC`` up in :data:`EXECUTABLES`.

Each entry is ``"module:Class"``, a :class:`~sparsemocap.graph.node.Node` subclass whose
``__init__`` takes ``options`` (a :class:`~sparsemocap.graph.args.NodeOptions`) as a keyword.
"""

EXECUTABLES: dict[str, str] = {
    "talker": "sparsemocap.nodes.demo:Talker",
    "listener": "sparsemocap.nodes.demo:Listener",
    "relay": "sparsemocap.nodes.demo:Relay",
    "wiimote_driver": "sparsemocap.nodes.wiimote_driver:WiimoteDriverNode",
    "calibrator": "sparsemocap.nodes.calibrator:CalibratorNode",
    # the live pipeline (issue 6)
    "sim_imu": "sparsemocap.nodes.sim_imu:SimImu",
    "feature_extractor": "sparsemocap.nodes.feature_extractor:FeatureExtractor",
    "hmm_decoder": "sparsemocap.nodes.hmm_decoder:HmmDecoder",
    "blender": "sparsemocap.nodes.blender:BlenderNode",
    "baseline_decoder": "sparsemocap.nodes.baseline_decoder:BaselineDecoder",
    "ground_truth": "sparsemocap.nodes.ground_truth:GroundTruth",
    "visualiser": "sparsemocap.nodes.visualiser:Visualiser",
    "collector": "sparsemocap.nodes.collector:Collector",
    # several of the above in one process (``container:`` in a launch file; sparsemocap.graph.container)
    "component_container": "sparsemocap.graph.container:ComponentContainer",
}
