"""The reconstruction model of the thesis (§3.2–3.9) and its four baselines (§4).

Small estimators and pure functions on arrays; :class:`ReconstructionModel` ties
them together. See each module's docstring for the thesis equation it implements.
"""

from .artifact import ArtifactError, load_model, save_model
from .baselines import SHARED_PARAMS, KNNBaseline, LDABaseline, PCABaseline, PolynomialBaseline
from .blend import Blender
from .category import CategoryDetector, limb_variation, limb_variation_shares
from .clips import Clips, Take, make_clips, sensor_windows
from .cluster import ClipKMeans, ClusterLDA
from .decode import DecodedPaths, WindowedViterbi, select_paths
from .graph import ActionGraph, transition
from .hmm import ClipHMM, viterbi_topk
from .pipeline import ReconstructionDecoder, ReconstructionModel, run_stream
from .reduce import SensorPCA

__all__ = [
    "ArtifactError", "load_model", "save_model",
    "KNNBaseline", "LDABaseline", "PCABaseline", "PolynomialBaseline", "SHARED_PARAMS",
    "Blender", "CategoryDetector", "limb_variation", "limb_variation_shares",
    "Clips", "Take", "make_clips", "sensor_windows",
    "ClipKMeans", "ClusterLDA", "DecodedPaths", "WindowedViterbi", "select_paths",
    "ActionGraph", "transition", "ClipHMM", "viterbi_topk",
    "ReconstructionDecoder", "ReconstructionModel", "run_stream", "SensorPCA",
]
