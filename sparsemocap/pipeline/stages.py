"""The model's incremental decoder split at the graph's topics: observe → decode → blend.

:class:`~sparsemocap.model.pipeline.ReconstructionDecoder` does, per sensor
window: the observation (PCA, LDA, cluster), the per-limb variation of the
recent gyro, the category, one windowed-Viterbi step, the stop decision, and
the blender's frames. The live graph runs those steps in three processes
(feature_extractor, hmm_decoder, blender); these classes are the three parts.
They call the very objects the offline decoder builds (``model.decoder()``'s
``viterbi`` and ``blender``, ``model._features_one`` / ``_emission_of``, the model's category
detector) in the same order, so the graph's poses equal the offline
``model.reconstruct`` of the same frames (checked by the parity test).

A model with ``playback="aligned"`` (tempo-adaptive playback) splits its timing the
same way: the decoder aligns each kept path's clip to the observation
(:func:`~sparsemocap.model.blend.phase_offsets`, by the same precomputed table
:class:`~sparsemocap.model.blend.WindowFeatures` as offline; it needs the observation's
features) and sends the per-path end offsets with the paths; the blender keeps the
playhead (:class:`~sparsemocap.model.blend.PlaybackClock`) and plays the frames it
gives (:meth:`~sparsemocap.model.blend.AlignedBlender.step_at`). In the graph this
needs ``emission="feature"``: only then are the observation message's features the
weighted PCA features the alignment is measured in.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sparsemocap.model.blend import PlaybackClock, TakeFrames, WindowFeatures, path_frames
from sparsemocap.model.category import limb_variation
from sparsemocap.model.hmm import soft_cluster_probabilities
from sparsemocap.motion import fk_positions, forward_kinematics, quat

__all__ = ["Observation", "Observer", "PathDecoder", "PoseBlender", "skeleton_offsets", "model_skeleton",
           "category_names", "aligned_playback", "Decoded"]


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


def aligned_playback(model) -> bool:
    """Whether ``model`` plays tempo-adaptively (``playback="aligned"``; older artifacts play clips)."""
    return getattr(model, "playback", "clip") == "aligned"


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
        f = m._features_one(window)
        z = m.lda_.transform(f[None])[0]
        d = m.lda_.distances(f[None])[0]
        obs = m._emission_of(f)  # the decoder's own observation, whatever the emission type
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
    """One hmm_decoder decision: the kept paths, the category and the stop flag of one observation.

    ``end_offsets`` (v,), frames: where the observed window's end aligns relative to each
    path's clip's last frame (``playback="aligned"``); empty for clip playback.
    ``context``: what the caller passed with that observation to :meth:`PathDecoder.step`
    (the node's message: with ``decision_lag`` the decision comes steps later).
    """

    path_states: np.ndarray   # (v, m') graph states
    log_scores: np.ndarray    # (v,)
    weights: np.ndarray       # (v,)
    category: str
    stopped: bool
    end_offsets: np.ndarray = field(default_factory=lambda: np.zeros(0))
    context: object = None


class PathDecoder:
    """The windowed-Viterbi half of ``ReconstructionDecoder.push`` (observation in, paths out).

    With the model's ``decision_lag`` L, :meth:`step` returns the decision of the
    observation L steps earlier (none for the first L), as the offline decoder plays it.

    Raises
    ------
    ValueError
        For a ``playback="aligned"`` model whose emission is not ``"feature"``: the
        observation message then carries no weighted PCA features to align in.
    """

    def __init__(self, model):
        self.model = model
        self.viterbi = model.decoder().viterbi
        self.decision = model.decision()
        self.categories = category_names(model)
        self._take_sensors = None
        if aligned_playback(model):
            if model.emission != "feature":
                raise ValueError(f"playback='aligned' in the live graph needs emission='feature' (the observation's "
                                 f"features are then the weighted PCA features the clips are aligned in); the model "
                                 f"has emission={model.emission!r}")
            c, nodes = model.clips_, model.graph_.nodes_
            self._take_sensors = TakeFrames(c.sensors, c.take, c.start)
            self._window_features = WindowFeatures(self._take_sensors, model.pca_.transform)  # as the offline decoder
            self._take, self._start = c.take[nodes], c.start[nodes]  # per graph state, as the model's blender
        self.reset()

    def reset(self) -> None:
        self.viterbi.reset()
        self.decision.reset()
        self._started = False

    def emission_input(self, cluster: int, cluster_scores, features):
        """The HMM observation of the model's emission type from the message fields."""
        e = self.model.emission
        if e in ("clip", "feature"):
            return np.asarray(features, float)
        if e == "soft":
            return soft_cluster_probabilities(-np.asarray(cluster_scores, float)[None])[0]
        return cluster

    def step(self, cluster: int, cluster_scores, features, variation, context=None) -> list[Decoded]:
        """One observation's message fields in; the decisions now due (one, or none while ``decision_lag`` fills).

        ``context``: anything to hand back with this observation's decision (:attr:`Decoded.context`).
        """
        m = self.model
        var = np.asarray(variation, float)
        cat = m.categories_.category_of(var) if m.category_bonus else None
        paths = self.viterbi.push(self.emission_input(cluster, cluster_scores, features), cat)
        stopped = bool(m.stop_ratio > 0 and self._started and m.categories_.stopped_at(var))
        self._started = True
        shown = cat if cat is not None else m.categories_.category_of(var)
        decided = getattr(self.viterbi, "category_filter", None)
        if decided is not None and decided.log_belief is not None:
            shown = int(np.argmax(decided.log_belief))  # category_source="filter": what gave the bonus, not eq. 24
        name = self.categories[shown] if 0 <= shown < len(self.categories) else ""
        return self._decided(self.decision.push(paths, (features, name, stopped, context)))

    def flush(self) -> list[Decoded]:
        """The end of a stream: the decisions still waiting (``decision_lag``), oldest first."""
        return self._decided(self.decision.flush())

    def _decided(self, decisions: list) -> list[Decoded]:
        out = []
        for paths, (features, name, stopped, context) in decisions:
            ends = np.zeros(0)
            if self._take_sensors is not None:
                # as ReconstructionDecoder._play_aligned, from the observation's features instead of its window
                states = paths.path_states[:, -1]
                ends = self._window_features.phase_offsets(np.asarray(features, float), self._take[states],
                                                           self._start[states], self.model.hop_)
            out.append(Decoded(paths.path_states, paths.log_scores, paths.weights, name, stopped, ends, context))
        return out


class PoseBlender:
    """The blending half: kept paths in, ``hop`` frames of pose out (``D`` on the first call).

    For a ``playback="aligned"`` model it keeps the playhead (the offline decoder's
    :class:`~sparsemocap.model.blend.PlaybackClock`) and plays each path at the frames
    the decoder's ``end_offsets`` give; paths without offsets (a clip-playback decoder,
    an old recording) are played at the clips' own speed.
    """

    def __init__(self, model):
        self.model = model
        self.blender = model.decoder().blender
        self.parents, self.offsets = model_skeleton(model)
        self.clock = PlaybackClock(model.length, model.hop_) if aligned_playback(model) else None
        self.reset()

    def reset(self) -> None:
        self.blender.reset()
        if self.clock is not None:
            self.clock.reset()
        self._first = True

    def step(self, states, weights, stopped: bool, prefix: bool = True, sensed_dheading=None, end_offsets=None):
        """Returns rotations (k, J, 4), root translation (k, 3) m, positions (k, J, 3) m.

        ``sensed_dheading``: the observation's gyro-sensed heading changes (D,), rad, or
        None / empty when the model does not track heading from the gyros.

        ``prefix``: on this blender's first call, also play the first window's earlier
        frames (as offline). The blender node passes "the decoder's first step", so a
        respawned blender joining a running stream does not re-emit past frames.

        ``end_offsets``: per path (p,), frames (:attr:`Decoded.end_offsets`); None or
        empty plays the clips at their own speed.
        """
        if stopped and not self._first:
            if self.clock is not None:
                self.clock.reset()  # as offline: after a stop the playhead resumes at rate 1
            rot, root = self.blender.hold()
        else:
            states, weights = np.asarray(states), np.asarray(weights, float)
            sensed = None if sensed_dheading is None or len(sensed_dheading) == 0 else np.asarray(sensed_dheading, float)
            first = self._first and prefix
            if self.clock is not None and end_offsets is not None and len(end_offsets) == len(states):
                b, m = self.blender, self.model
                n = m.length if (first and not b.started) else m.hop_ + 1
                frames = path_frames(self.clock, b.take[states], b.start[states], end_offsets, n)
                rot, root = b.step_at(states, weights, frames, prefix=first, sensed_dheading=sensed)
            else:
                if self.clock is not None:
                    self.clock.reset()  # clip timing in between: the playhead does not continue across it
                rot, root = self.blender.step(states, weights, prefix=first, sensed_dheading=sensed)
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
