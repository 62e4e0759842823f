"""The model's incremental decoder split at the graph's topics: observe → decode → blend.

:class:`~sparsemocap.model.pipeline.ReconstructionDecoder` does, per sensor
window: the observation (PCA, LDA, cluster), the per-limb variation of the
recent gyro, the category, one windowed-Viterbi step, the stop decision, and
the blender's frames. The live graph runs those steps in three processes
(feature_extractor, hmm_decoder, blender); these classes are the three parts.
They call the very objects the offline decoder builds (``model.decoder()``'s
``viterbi`` and ``blender``, ``model._observe_one``, the model's category
detector) in the same order, so the graph's poses equal the offline
``model.reconstruct`` of the same frames (checked by the parity test).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sparsemocap.model.category import limb_variation
from sparsemocap.model.hmm import soft_cluster_probabilities
from sparsemocap.motion import fk_positions, forward_kinematics, quat

__all__ = ["Observation", "Observer", "PathDecoder", "PoseBlender", "skeleton_offsets", "model_skeleton",
           "category_names"]


@dataclass
class Observation:
    """What the feature extractor publishes for one window.

    Attributes
    ----------
    cluster : int
        Nearest cluster (the hard emission's observation).
    cluster_scores : ndarray of shape (M,)
        Negative LDA-space distance to each cluster mean (dimensionless).
    features : ndarray of shape (r,)
        LDA projection of the window's weighted PCA features.
    limb_variation : ndarray of shape (W,)
        RMS orientation change per frame per site over the recent gyro, rad (eq. 24).
    still : bool
        Every site below its stop level.
    sensed_dheading : ndarray of shape (D,) or (0,)
        Gyro-sensed heading change into each window frame, rad, for the blender's
        complementary filter (``heading_source="gyro"``); empty otherwise.
    """

    cluster: int
    cluster_scores: np.ndarray
    features: np.ndarray
    limb_variation: np.ndarray
    still: bool
    sensed_dheading: np.ndarray


def category_names(model) -> list[str]:
    return list(model.clips_.categories)


class Observer:
    """Window → :class:`Observation` with a fitted :class:`ReconstructionModel`."""

    def __init__(self, model):
        self.model = model
        self.heading = model.heading_tracker()  # None unless the model tracks heading from the gyros
        self.reset()

    def reset(self) -> None:
        """Forget the stream: the next window is the first (all its frames new), as in ``ReconstructionDecoder.reset``."""
        if self.heading is not None:
            self.heading.reset()
        self._started = False

    def observe(self, window: np.ndarray, gyro_history: np.ndarray) -> Observation:
        """``window`` (D, W, 6) filtered sensors; ``gyro_history`` (h, W, 3) rad/s."""
        m = self.model
        window = np.asarray(window, float)
        if window.shape != m.pca_.window_shape_:
            raise ValueError(f"window has shape {window.shape}, the model expects {m.pca_.window_shape_}")
        # as ReconstructionDecoder.push: the tracker sees each frame once (all D of the first window)
        new = len(window) if not self._started else m.hop_
        self._started = True
        sensed = np.zeros(0) if self.heading is None else np.asarray(self.heading.dheading(window, new), float)
        feats = m.pca_.transform(window[None])
        z = m.lda_.transform(feats)[0]
        d = m.lda_.distances(feats)[0]
        obs = m._observe_one(window)  # the decoder's own observation, whatever the emission type
        if m.emission == "hard":
            cluster = int(obs)
        else:
            cluster = int(m.lda_.classes_[int(np.argmin(d))])
        if m.emission in ("clip", "feature"):
            z = np.asarray(obs, float)  # exactly what the offline decoder feeds its HMM
        var = limb_variation(np.asarray(gyro_history, float), m.categories_.fps)
        return Observation(cluster, -d, z, var, bool(m.categories_.stopped_at(var)), sensed)


@dataclass
class Decoded:
    """One hmm_decoder step: the kept paths, the category and the stop flag."""

    path_states: np.ndarray   # (v, m') graph states
    log_scores: np.ndarray    # (v,)
    weights: np.ndarray       # (v,)
    category: str
    stopped: bool


class PathDecoder:
    """The windowed-Viterbi half of ``ReconstructionDecoder.push`` (observation in, paths out)."""

    def __init__(self, model):
        self.model = model
        self.viterbi = model.decoder().viterbi
        self.categories = category_names(model)
        self.reset()

    def reset(self) -> None:
        self.viterbi.reset()
        self._started = False

    def emission_input(self, cluster: int, cluster_scores, features):
        """The HMM observation of the model's emission type from the message fields."""
        e = self.model.emission
        if e in ("clip", "feature"):
            return np.asarray(features, float)
        if e == "soft":
            return soft_cluster_probabilities(-np.asarray(cluster_scores, float)[None])[0]
        return cluster

    def step(self, cluster: int, cluster_scores, features, variation) -> Decoded:
        m = self.model
        var = np.asarray(variation, float)
        cat = m.categories_.category_of(var) if m.category_bonus else None
        paths = self.viterbi.push(self.emission_input(cluster, cluster_scores, features), cat)
        stopped = bool(m.stop_ratio > 0 and self._started and m.categories_.stopped_at(var))
        self._started = True
        shown = cat if cat is not None else m.categories_.category_of(var)
        name = self.categories[shown] if 0 <= shown < len(self.categories) else ""
        return Decoded(paths.path_states, paths.log_scores, paths.weights, name, stopped)


class PoseBlender:
    """The blending half: kept paths in, ``hop`` frames of pose out (``D`` on the first call)."""

    def __init__(self, model):
        self.model = model
        self.blender = model.decoder().blender
        self.parents, self.offsets = model_skeleton(model)
        self.reset()

    def reset(self) -> None:
        self.blender.reset()
        self._first = True

    def step(self, states, weights, stopped: bool, prefix: bool = True, sensed_dheading=None):
        """Returns rotations (k, J, 4), root translation (k, 3) m, positions (k, J, 3) m.

        ``sensed_dheading``: the observation's gyro-sensed heading changes (D,), rad, or
        None / empty when the model does not track heading from the gyros.

        ``prefix``: on this blender's first call, also play the first window's earlier
        frames (as offline). The blender node passes "the decoder's first step", so a
        respawned blender joining a running stream does not re-emit past frames.
        """
        if stopped and not self._first:
            rot, root = self.blender.hold()
        else:
            sensed = None if sensed_dheading is None or len(sensed_dheading) == 0 else np.asarray(sensed_dheading, float)
            rot, root = self.blender.step(np.asarray(states), np.asarray(weights, float),
                                          prefix=self._first and prefix, sensed_dheading=sensed)
        self._first = False
        return rot, root, self.positions(rot, root)

    def positions(self, rot, root):
        return fk_positions(self.parents, self.offsets, root, rot)


def skeleton_offsets(parents: np.ndarray, rotations: np.ndarray, root_translation: np.ndarray,
                     positions: np.ndarray) -> np.ndarray:
    """Bone offsets (J, 3), m, recovered from one FK frame (its rotations (J, 4), root (3,), positions (J, 3)).

    offset_j = R_parent⁻¹ (p_j − p_parent), the inverse of
    :func:`sparsemocap.motion.forward_kinematics`.
    """
    parents = np.asarray(parents)
    _, ori = forward_kinematics(parents, np.zeros((len(parents), 3)), root_translation[None], rotations[None])
    ori = ori[0]
    off = np.empty((len(parents), 3))
    for j, p in enumerate(parents):
        if p < 0:
            off[j] = positions[j] - root_translation
        else:
            off[j] = quat.rotate(quat.conj(ori[p]), positions[j] - positions[p])
    return off


def model_skeleton(model) -> tuple[np.ndarray, np.ndarray]:
    """Parents (J,) and bone offsets (J, 3) m of a fitted model's (or baseline's) clips."""
    c = model.clips_
    return np.asarray(c.parents), skeleton_offsets(c.parents, c.rotations[0, 0], c.root_translation[0, 0],
                                                   c.positions[0, 0])
