"""The whole method as one estimator: takes in, a live decoder and offline reconstruction out.

:class:`ReconstructionModel` fits every stage of thesis §3.2–3.9 from a list of
:class:`~sparsemocap.model.clips.Take`; :meth:`ReconstructionModel.decoder`
returns a fresh incremental decoder (windowed Viterbi + blender) that turns one
sensor window per observation into ``hop`` frames of pose;
:meth:`ReconstructionModel.reconstruct` runs that same decoder over a whole
recording, so offline evaluation and the live pipeline share one code path.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from ._base import BaseEstimator, Integral, Interval, Real, StrOptions, check_is_fitted
from .blend import AlignedBlender, Blender, PlaybackClock, TakeFrames, WindowFeatures, path_frames, time_in_frames
from .category import CategoryDetector, CategoryFilter, FeatureCategoryVote, limb_variation, switch_probability
from .clips import Clips, Take, make_clips, sensor_windows
from .cluster import ClipKMeans, ClusterLDA
from .decode import DecodedPaths, FixedLagDecision, WindowedViterbi
from .graph import ActionGraph
from .heading import YawRateTracker, site_weights
from .hmm import ClipHMM, soft_cluster_probabilities
from .jump import JumpViterbi
from .reduce import SensorPCA

__all__ = ["ReconstructionModel", "ReconstructionDecoder", "run_stream", "FeatureViterbi", "history_clips"]


def run_stream(decoder, sensors: np.ndarray, length: int, hop: int, position0=None,
               heading0=None) -> tuple[np.ndarray, np.ndarray]:
    """Feed a whole recording to an incremental decoder, one window per ``hop`` frames.

    Parameters
    ----------
    decoder
        Has ``reset()``, ``push(window, prefix=False) -> (rotations, root)`` and ``hold(n)``; with a
        ``flush() -> (rotations, root)`` (a decoder whose decisions come late, ``decision_lag``), the
        frames still waiting at the end are played before any hold.
    sensors : ndarray of shape (F, W, 6)
        Accel (m/s²) and gyro (rad/s) at the model rate.
    position0 : ndarray of shape (3,), optional
        Root position (m) of the first output frame; default the first decoded clip's own.
    heading0 : float, optional
        Root heading (rad about +Y) of the first output frame; default the clip's own.

    Returns
    -------
    rotations : ndarray of shape (F, J, 4)
    root_translation : ndarray of shape (F, 3), m
        Frame-aligned with ``sensors``: window i covers frames hop·i … hop·i+D−1 and
        its output is that window's last ``hop`` frames (the first window outputs
        all D); frames after the last full window hold the last pose.
    """
    sensors = np.asarray(sensors, float)
    F = len(sensors)
    if F < length:
        raise ValueError(f"a recording of {F} frames is shorter than one window ({length} frames)")
    decoder.reset()
    if position0 is not None or heading0 is not None:
        decoder.blender.reset(position0, heading0)
    rots, roots = [], []
    for i, w in enumerate(sensor_windows(sensors, length, hop)):
        r, t = decoder.push(w, prefix=(i == 0))
        rots.append(r)
        roots.append(t)
    if hasattr(decoder, "flush"):
        r, t = decoder.flush()
        rots.append(r)
        roots.append(t)
    covered = sum(len(r) for r in rots)
    if covered < F:
        r, t = decoder.hold(F - covered)
        rots.append(r)
        roots.append(t)
    return np.concatenate(rots)[:F], np.concatenate(roots)[:F]


def history_clips(successor: np.ndarray, states: np.ndarray, history: int) -> np.ndarray:
    """Clip of each state and of its ``history`` natural predecessors, lag 0 first, shape (n, history+1).

    Lag l is the clip l hops earlier in the same take (the inverse of
    ``Clips.successor``); at a take's start the earliest clip is repeated.
    """
    successor = np.asarray(successor)
    pred = np.full(len(successor), -1, dtype=np.int64)
    has = np.flatnonzero(successor >= 0)
    pred[successor[has]] = has
    out = np.empty((len(states), history + 1), dtype=np.int64)
    cur = np.asarray(states, dtype=np.int64)
    out[:, 0] = cur
    for lag in range(1, history + 1):
        nxt = pred[cur]
        cur = np.where(nxt >= 0, nxt, cur)
        out[:, lag] = cur
    return out


class _FeatureObservations:
    """What :class:`FeatureViterbi` adds to a lattice (mixed in before it): history stacking and the category source.

    Each pushed observation is one window's weighted PCA features (r,). It is
    stacked with the ``history`` previous ones (lag 0 first; NaN rows until that
    many have arrived, which the emission leaves out) before the lattice step,
    and, given a :class:`FeatureCategoryVote`, the category that gets the bonus
    is that vote over the recent observations instead of the caller's (eq. 24)
    category. Given a :class:`CategoryFilter` instead, the bonus goes to the
    filtered category when the filter is confident and to none while it is
    uncertain (``category_filter.update`` returns None). Being the model's own
    Viterbi, the offline decoder and the live graph's ``hmm_decoder`` both do this.
    """

    def __init__(self, *args, history: int = 0, category_vote: FeatureCategoryVote | None = None,
                 category_filter: CategoryFilter | None = None, **kwargs):
        self.history = int(history)
        self.category_vote = category_vote
        self.category_filter = category_filter
        self._recent: deque = deque(maxlen=max(self.history + 1, category_vote.memory if category_vote else 1))
        super().__init__(*args, **kwargs)

    def reset(self) -> None:
        super().reset()
        self._recent.clear()
        if self.category_filter is not None:
            self.category_filter.reset()

    def push(self, observation, category=None) -> DecodedPaths:
        x = np.asarray(observation, float).reshape(-1)
        self._recent.append(x)
        if self.category_filter is not None:
            category = self.category_filter.update(x)
        elif self.category_vote is not None:
            category = self.category_vote.predict(np.asarray(self._recent))
        if self.history:
            recent = list(self._recent)[::-1][: self.history + 1]
            stacked = np.full((self.history + 1, len(x)), np.nan)
            stacked[: len(recent)] = recent
            return super().push(stacked, category)
        return super().push(x, category)


class FeatureViterbi(_FeatureObservations, WindowedViterbi):
    """:class:`WindowedViterbi` for the ``"feature"`` emission with observation history and a feature category
    vote or filter (:class:`_FeatureObservations`)."""


class FeatureJumpViterbi(_FeatureObservations, JumpViterbi):
    """:class:`~sparsemocap.model.jump.JumpViterbi` (paths that may jump) with the same observation history and
    category vote or filter as :class:`FeatureViterbi`: the mixed model's category filter with jumps."""


class ReconstructionModel(BaseEstimator):
    """The thesis's method: clips → PCA → k-means → LDA → action graph → HMM (§3.2–3.9).

    Parameters
    ----------
    length : int, default=10
        D, frames per clip and per sensor window.
    hop : int or None, default=None
        Frames between clip starts and between observations; None = length // 2.
    variance, accel_weight, gyro_weight :
        :class:`SensorPCA`.
    n_clusters, random_state :
        :class:`ClipKMeans`.
    shrinkage :
        :class:`ClusterLDA`.
    threshold, entry, max_out_degree, transition_frames :
        :class:`ActionGraph` (threshold is also the HMM's G).
    heading_tau : float or None, default=None
        s; the blended heading returns to the start heading with this time
        constant (:class:`Blender`); None integrates the clips' yaw changes
        uncorrected (the thesis).
    junction_tau : float or None, default=None
        s; the junction between consecutive observations' frames is a
        critically damped spring with this time constant, matching the pose
        and its angular velocity (:func:`~sparsemocap.model.blend.spring_offsets`),
        instead of the pose offset decaying linearly over ``transition_frames``
        (None). Decoding is the same; only how the played frames join.
    heading_source : {"start", "gyro"}, default="start"
        What the heading leaks back to: the stream's start heading, or the
        heading sensed by the gyros (:mod:`sparsemocap.model.heading`: the
        yaw rate of the ``heading_sites`` remotes, integrated), a
        complementary filter in the :class:`Blender`. Needs ``heading_tau``
        (without it the clips' yaw changes are integrated as is either way).
    heading_sites : {"ankles", "wrists", "all"}, default="ankles"
        Sites whose gyros sense the heading (``heading_source="gyro"``); the
        sites are the default four (left/right wrist, left/right ankle) in
        that order.
    playback : {"clip", "aligned"}, default="clip"
        Timing of the played frames. ``"clip"`` (the thesis): each observation
        plays the last ``hop`` frames of the kept paths' clips at the clips'
        own speed, so the phase is quantised to the hop and a tempo other than
        the exemplar's is followed only by repeating or skipping clips.
        ``"aligned"``: tempo-adaptive playback — each kept path's clip is
        aligned to the observed window to a fraction of a frame (the nearest
        of the training windows starting up to ``hop`` frames before or after
        the clip in the weighted PCA feature space, :func:`~sparsemocap.model.blend.phase_offsets`),
        and the frames since the previous observation are played along the
        training take at the rate the best path's alignment implies
        (:class:`~sparsemocap.model.blend.PlaybackClock`, rates 0.5–2×).
        Changes only which training frames are played; decoding is the same.
    start, emission, clip_scale, feature_scale, feature_history, category_switch :
        :class:`ClipHMM` (``emission="feature"``: scored in the weighted PCA
        feature space, with ``feature_history`` previous windows stacked into
        each observation by the model's Viterbi, :class:`FeatureViterbi`).
    window, n_paths, p_threshold, candidate_clusters, prior, category_bonus, max_candidates :
        :class:`WindowedViterbi`.
    stop_ratio : float, default=0.15
        :class:`CategoryDetector`; 0 disables holding the pose.
    category_frames : int, default=30
        Recent frames whose gyro decides the category and stops.
    category_source : {"variation", "features", "filter"}, default="variation"
        What decides the category that gets ``category_bonus``: the per-limb
        variation shares (eq. 24, the thesis), a k-nearest-neighbour vote of
        the recent windows' features (:class:`FeatureCategoryVote`) or a
        forward filter over the categories (:class:`CategoryFilter`: sticky by
        a stated dwell time, no bonus while it is uncertain); both need
        ``emission="feature"``.
    category_neighbors, category_memory : int, default=5, 6
        :class:`FeatureCategoryVote` (k, observations voting).
    category_dwell : float, default=2.0
        s, ``category_source="filter"``: mean time a user keeps one activity;
        the filter leaves a category with probability hop / (fps · dwell) per
        observation (:func:`~sparsemocap.model.category.switch_probability`).
    category_scale : float, default=2.0
        ``category_source="filter"``: width σ of the filter's per-category
        evidence (a Gaussian kernel at the category's nearest clip) in units of
        the median distance between a state's features and its nearest other
        state's (the unit of ``feature_scale``).
    category_confidence : float, default=0.5
        ``category_source="filter"``: posterior the filtered category needs to
        get the bonus; below it no category gets one.
    transition_jump : float or None, default=None
        ε in (0, 1): each step of a decoded path is a graph edge with
        probability (1 − ε)·α_ij or a jump to any state with probability ε / n
        (:class:`~sparsemocap.model.jump.JumpViterbi`), so the lattice can leave
        the action graph where the observation asks for a clip no edge reaches.
        None (the thesis): edges only. Needs the exact decoder (no
        ``candidate_clusters`` / ``max_candidates``) and ``prior="carry"``; with
        ``feature_history`` or a feature category source it decodes with
        :class:`FeatureJumpViterbi`.
    single_path_radius : float or None, default=None
        ρ₀ > 0, a confidence gate on eq. 23's blend (needs ``emission="feature"``):
        the observation's distance to its nearest state template in units of the
        emission's median neighbour spacing s (the unit of ``feature_scale``,
        σ = ``feature_scale`` · s),

            ρ(x) = min_i ‖x − x_i‖ / s = ``feature_scale`` · √(−2 max_i log β_i(x)),

        read off the step's own emission log-likelihoods
        (:func:`~sparsemocap.model.decode.nearest_template_spacings`). When
        ρ(x) < ρ₀ the best path is played alone (weight 1: near a template the
        observation pins the phase, and the blend would mix in paths at other
        phases); otherwise the v paths are blended by eq. 23 as before
        (:func:`~sparsemocap.model.decode.gate_paths`). Applied inside the
        model's Viterbi (:class:`WindowedViterbi` or :class:`JumpViterbi`), so
        the offline decoder and the live ``hmm_decoder`` both gate. None (the
        thesis): eq. 23 always. With ``candidate_clusters`` / ``max_candidates``
        the nearest template is the nearest of the states scored.
    decision_lag : int, default=0
        L, observations: play each observation's clips L observations late, read
        off the later observation's best paths (fixed-lag smoothing,
        :class:`~sparsemocap.model.decode.FixedLagDecision`), so the choice has
        seen L more windows; costs L hops (L × 83 ms at the defaults) of latency.
        Must be smaller than ``window``. 0 (the thesis): each observation plays
        its own paths' last states. Decoding is the same; only what is played, and
        when, changes. The offline decoder plays the last L observations at the
        end of a recording; the live graph plays them when the next observations come.

    Attributes
    ----------
    clips_ : Clips
    pca_ : SensorPCA
    kmeans_ : ClipKMeans
    lda_ : ClusterLDA
    graph_ : ActionGraph
    hmm_ : ClipHMM
    categories_ : CategoryDetector
    category_vote_ : FeatureCategoryVote or None
        Fitted when ``category_source="features"``.
    features_ : ndarray of shape (n_clips, n_components)
        Weighted PCA features of every clip.
    state_category_ : ndarray of shape (n_states,)
    provenance_ : dict
        Takes (name, category, frames) the model was fitted on.
    """

    _parameter_constraints = {
        "length": [Interval(Integral, 2, None, closed="left")],
        "hop": [Interval(Integral, 1, None, closed="left"), None],
        "variance": [Interval(Real, 0, 1, closed="right")],
        "accel_weight": [Interval(Real, 0, None, closed="left")],
        "gyro_weight": [Interval(Real, 0, None, closed="left")],
        "n_clusters": [Interval(Integral, 2, None, closed="left")],
        "shrinkage": [Interval(Real, 0, 1, closed="both")],
        "threshold": [Interval(Real, 0, 1, closed="right")],
        "entry": [StrOptions({"playback", "first"})],
        "max_out_degree": [Interval(Integral, 1, None, closed="left")],
        "transition_frames": [Interval(Integral, 0, None, closed="left")],
        "heading_tau": [Interval(Real, 0, None, closed="neither"), None],
        "junction_tau": [Interval(Real, 0, None, closed="neither"), None],
        "heading_source": [StrOptions({"start", "gyro"})],
        "heading_sites": [StrOptions({"ankles", "wrists", "all"})],
        "playback": [StrOptions({"clip", "aligned"})],
        "start": [StrOptions({"first", "uniform"})],
        "emission": [StrOptions({"hard", "soft", "clip", "feature"})],
        "clip_scale": [Interval(Real, 0, None, closed="neither")],
        "feature_scale": [Interval(Real, 0, None, closed="neither")],
        "feature_history": [Interval(Integral, 0, None, closed="left")],
        "category_source": [StrOptions({"variation", "features", "filter"})],
        "category_dwell": [Interval(Real, 0, None, closed="neither")],
        "category_scale": [Interval(Real, 0, None, closed="neither")],
        "category_confidence": [Interval(Real, 0, 1, closed="right")],
        "category_switch": [Interval(Real, 0, None, closed="left")],
        "category_neighbors": [Interval(Integral, 1, None, closed="left")],
        "category_memory": [Interval(Integral, 1, None, closed="left")],
        "window": [Interval(Integral, 1, None, closed="left")],
        "n_paths": [Interval(Integral, 1, None, closed="left")],
        "p_threshold": [Interval(Real, 0, 1, closed="both")],
        "candidate_clusters": [Interval(Integral, 1, None, closed="left"), None],
        "prior": [StrOptions({"carry", "window"})],
        "max_candidates": [Interval(Integral, 1, None, closed="left"), None],
        "category_bonus": [Interval(Real, 0, None, closed="left")],
        "stop_ratio": [Interval(Real, 0, 1, closed="both")],
        "category_frames": [Interval(Integral, 2, None, closed="left")],
        "random_state": [Interval(Integral, 0, None, closed="left")],
        "transition_jump": [Interval(Real, 0, 1, closed="neither"), None],
        "single_path_radius": [Interval(Real, 0, None, closed="neither"), None],
        "decision_lag": [Interval(Integral, 0, None, closed="left")],
    }

    def __init__(self, length=10, hop=None, variance=0.99, accel_weight=1.0, gyro_weight=1.0, n_clusters=10,
                 shrinkage=1e-3, threshold=0.2, entry="playback", max_out_degree=32, transition_frames=4,
                 start="first", emission="hard", clip_scale=0.5, window=3, n_paths=3, p_threshold=0.2, candidate_clusters=None,
                 prior="carry", max_candidates=None, category_bonus=0.0, stop_ratio=0.15, category_frames=30, random_state=0,
                 heading_tau=None, feature_scale=1.0, feature_history=0, category_source="variation",
                 category_neighbors=5, category_memory=6, category_switch=0.0, heading_source="start",
                 heading_sites="ankles", category_dwell=2.0, category_scale=2.0, category_confidence=0.5,
                 playback="clip", transition_jump=None, single_path_radius=None, decision_lag=0, junction_tau=None):
        self.length = length
        self.hop = hop
        self.variance = variance
        self.accel_weight = accel_weight
        self.gyro_weight = gyro_weight
        self.n_clusters = n_clusters
        self.shrinkage = shrinkage
        self.threshold = threshold
        self.entry = entry
        self.max_out_degree = max_out_degree
        self.transition_frames = transition_frames
        self.start = start
        self.emission = emission
        self.clip_scale = clip_scale
        self.window = window
        self.n_paths = n_paths
        self.p_threshold = p_threshold
        self.candidate_clusters = candidate_clusters
        self.prior = prior
        self.max_candidates = max_candidates
        self.category_bonus = category_bonus
        self.stop_ratio = stop_ratio
        self.category_frames = category_frames
        self.random_state = random_state
        self.heading_tau = heading_tau
        self.feature_scale = feature_scale
        self.feature_history = feature_history
        self.category_source = category_source
        self.category_neighbors = category_neighbors
        self.category_memory = category_memory
        self.category_switch = category_switch
        self.heading_source = heading_source
        self.heading_sites = heading_sites
        self.playback = playback
        self.category_dwell = category_dwell
        self.category_scale = category_scale
        self.category_confidence = category_confidence
        self.transition_jump = transition_jump
        self.single_path_radius = single_path_radius
        self.decision_lag = decision_lag
        self.junction_tau = junction_tau

    @classmethod
    def from_config(cls, config: dict, where: str = "config") -> "ReconstructionModel":
        """Build from a mapping of parameters; an unknown key is refused by name."""
        known = cls._get_param_names()
        for key in config:
            if key not in known:
                raise ValueError(f"{where}: unknown model parameter '{key}' (expected one of {', '.join(known)})")
        return cls(**config)

    @property
    def hop_(self) -> int:
        return self.length // 2 if self.hop is None else self.hop

    def check_combinations(self) -> None:
        """Refuse parameters that are valid alone but not together (what needs no data; ``fit`` runs it first).

        Raises
        ------
        ValueError
            Naming the parameters and values that conflict.
        """
        if self.hop_ >= self.length:
            raise ValueError(f"hop={self.hop_} must be smaller than length={self.length}")
        self._check_decision_lag()
        if self.category_source in ("features", "filter") and self.emission != "feature":
            raise ValueError(f"category_source={self.category_source!r} works on feature observations: it needs "
                             f"emission='feature', got emission={self.emission!r}")
        if self.transition_jump is not None:  # JumpViterbi: the exact carried lattice, without beams
            unsupported = {k: v for k, v in (("candidate_clusters", self.candidate_clusters),
                                             ("max_candidates", self.max_candidates))
                           if v is not None}
            if self.prior != "carry":
                unsupported["prior"] = self.prior
            if unsupported:
                raise ValueError(f"transition_jump={self.transition_jump} decodes exactly with the carried lattice; "
                                 f"it cannot be combined with {unsupported} (use the defaults)")
        if self.single_path_radius is not None and self.emission != "feature":
            raise ValueError(f"single_path_radius={self.single_path_radius} gates on the distance to the nearest "
                             f"state template in the feature emission's space: it needs emission='feature', got "
                             f"emission={self.emission!r}")

    def fit(self, takes: list[Take], y=None):
        """Fit every stage on ``takes`` (list of :class:`Take`)."""
        self._validate_params()
        self.check_combinations()
        clips = make_clips(takes, self.length, self.hop_)
        if self.category_source == "filter":
            switch_probability(self.category_dwell, self.hop_, clips.fps)  # refuses a dwell of one hop or less
        if self.heading_source == "gyro":
            try:
                site_weights(clips.sensors.shape[2], self.heading_sites)
            except ValueError as e:
                raise ValueError(f"heading_sites={self.heading_sites!r}: {e} (the names assumed for the model's sites; "
                                 f"use heading_sites='all' with other sites)") from e
        if self.n_clusters > len(clips):
            raise ValueError(f"n_clusters={self.n_clusters} must be <= the number of clips={len(clips)}")
        pca = SensorPCA(self.variance, self.accel_weight, self.gyro_weight).fit(clips.sensors)
        feats = pca.transform(clips.sensors)
        km = ClipKMeans(self.n_clusters, random_state=self.random_state).fit(feats)
        lda = ClusterLDA(self.shrinkage).fit(feats, km.labels_)
        try:
            graph = ActionGraph(self.threshold, self.entry, self.max_out_degree, self.transition_frames,
                                random_state=self.random_state).fit(clips)
        except ValueError as e:
            names = ", ".join(f"{t.name} ({t.n_frames} frames)" for t in takes)
            raise ValueError(f"takes {names}: {e}") from e
        disc = lda.discriminant(feats[graph.nodes_])
        templates = feats[history_clips(clips.successor, graph.nodes_, self.feature_history)]  # (n, h+1, r)
        hmm = ClipHMM(self.threshold, self.start, self.emission, self.clip_scale, self.feature_scale,
                      self.feature_history, self.category_switch).fit(
            graph.dist_, disc, lda.transform(feats[graph.nodes_]), lda.projected_means_, templates,
            km.cluster_centers_, clips.category[graph.nodes_])
        cats = CategoryDetector(self.stop_ratio, clips.fps).fit(clips.sensors[..., 3:], clips.category, len(clips.categories))
        self.category_vote_ = None
        if self.category_source == "features":
            self.category_vote_ = FeatureCategoryVote(self.category_neighbors, self.category_memory).fit(
                feats, clips.category, len(clips.categories))
        elif self.category_source == "filter":  # it decides among what the lattice can play: the graph's states
            self.category_vote_ = FeatureCategoryVote(self.category_neighbors, self.category_memory).fit(
                feats[graph.nodes_], clips.category[graph.nodes_], len(clips.categories))
        self.clips_ = clips
        self.pca_, self.kmeans_, self.lda_, self.graph_, self.hmm_, self.categories_ = pca, km, lda, graph, hmm, cats
        self.features_ = feats
        self.state_category_ = clips.category[graph.nodes_]
        self.provenance_ = {
            "takes": [{"name": t.name, "category": t.category, "frames": int(t.n_frames)} for t in takes],
            "n_clips": int(len(clips)),
            "n_states": int(len(graph.nodes_)),
        }
        return self

    def observe(self, windows: np.ndarray):
        """Observations of sensor windows (n, D, W, 6).

        Cluster ids (n,) (hard), p(k | window) (n, M) (soft), LDA projections (n, r)
        (clip) or weighted PCA features (n, r) (feature; the model's Viterbi stacks
        the previous windows' onto each, see :class:`FeatureViterbi`).
        """
        check_is_fitted(self)
        feats = self.pca_.transform(windows)
        if self.emission == "feature":
            return feats
        if self.emission == "clip":
            return self.lda_.transform(feats)
        if self.emission == "soft":
            return soft_cluster_probabilities(self.lda_.distances(feats))
        return self.lda_.predict(feats)

    def _observe_one(self, window: np.ndarray):
        """:meth:`observe` of one window without the fitted checks (the decoder's hot path)."""
        return self._emission_of(self._features_one(window))

    def _features_one(self, window: np.ndarray) -> np.ndarray:
        """The window's weighted PCA features (r,): ``pca_.transform`` of one window, unchecked."""
        pca = self.pca_
        a = window[..., :3].reshape(-1)
        g = window[..., 3:].reshape(-1)
        return np.concatenate([pca.accel_weight * ((a - pca.accel_mean_) @ pca.accel_components_.T),
                               pca.gyro_weight * ((g - pca.gyro_mean_) @ pca.gyro_components_.T)])

    def _emission_of(self, f: np.ndarray):
        """The HMM observation of the model's emission type from the weighted PCA features ``f``."""
        lda = self.lda_
        if self.emission == "feature":
            return f
        z = (f - lda.xbar_) @ lda.scalings_
        if self.emission == "clip":
            return z
        d = np.sqrt(((lda.projected_means_ - z) ** 2).sum(axis=1))
        if self.emission == "soft":
            return soft_cluster_probabilities(d[None])[0]
        return lda.classes_[int(np.argmin(d))]

    def blender(self) -> Blender:
        """A fresh :class:`Blender` whose clip ids are graph states (as in ``DecodedPaths``)."""
        check_is_fitted(self)
        nodes = self.graph_.nodes_
        tau, junction = time_in_frames(self, "heading_tau"), time_in_frames(self, "junction_tau")
        c = self.clips_
        if getattr(self, "playback", "clip") == "aligned":
            return AlignedBlender(c.rotations[nodes], c.root_translation[nodes], self.hop_, self.transition_frames, tau,
                                  take=c.take[nodes], start=c.start[nodes],
                                  take_rotations=TakeFrames(c.rotations, c.take, c.start),
                                  take_root=TakeFrames(c.root_translation, c.take, c.start), junction_tau=junction)
        return Blender(c.rotations[nodes], c.root_translation[nodes], self.hop_, self.transition_frames, tau, junction)

    def heading_tracker(self) -> YawRateTracker | None:
        """A fresh gyro :class:`YawRateTracker` when ``heading_source="gyro"`` (with ``heading_tau``), else None."""
        check_is_fitted(self)
        if getattr(self, "heading_source", "start") != "gyro" or self.heading_tau is None:
            return None
        W = self.pca_.window_shape_[1]
        return YawRateTracker(self.clips_.fps, site_weights(W, getattr(self, "heading_sites", "ankles")))

    def viterbi(self) -> WindowedViterbi | JumpViterbi:  # FeatureViterbi / FeatureJumpViterbi are subclasses
        """A fresh :class:`WindowedViterbi` with this model's decoding parameters.

        With ``transition_jump``: a :class:`~sparsemocap.model.jump.JumpViterbi` (same ``reset``/``push``), or
        :class:`FeatureJumpViterbi` with the feature history or category vote / filter.
        Either applies ``single_path_radius``'s gate to the paths its ``push`` returns.
        """
        check_is_fitted(self)
        radius = getattr(self, "single_path_radius", None)  # artifacts from before the option: eq. 23 always
        vote = getattr(self, "category_vote_", None)
        filt = None
        if getattr(self, "category_source", "variation") == "filter":
            # σ_ = feature_scale × the median nearest-neighbour distance between state templates
            sigma = self.category_scale * self.hmm_.sigma_ / self.hmm_.feature_scale
            filt = CategoryFilter(vote, sigma, switch_probability(self.category_dwell, self.hop_, self.clips_.fps),
                                  self.category_confidence)
            vote = None
        extras = self.emission == "feature" and (self.feature_history > 0 or vote is not None or filt is not None)
        inputs = dict(history=self.feature_history, category_vote=vote, category_filter=filt) if extras else {}
        if getattr(self, "transition_jump", None) is not None:  # artifacts from before the option: edges only
            args = (self.hmm_, self.transition_jump, self.window, self.n_paths, self.p_threshold,
                    self.category_bonus, self.state_category_)
            return (FeatureJumpViterbi if extras else JumpViterbi)(*args, single_path_radius=radius, **inputs)
        args = (self.hmm_, self.window, self.n_paths, self.p_threshold, self.category_bonus,
                self.state_category_, self.candidate_clusters, self.prior, self.max_candidates)
        return (FeatureViterbi if extras else WindowedViterbi)(*args, single_path_radius=radius, **inputs)

    def _check_decision_lag(self) -> int:
        lag = getattr(self, "decision_lag", 0)  # artifacts from before the option: no lag
        if lag >= self.window:
            raise ValueError(f"decision_lag={lag} must be smaller than window={self.window}: the decision is read off "
                             f"the window's paths, which reach {self.window - 1} observations back")
        return lag

    def decision(self) -> FixedLagDecision:
        """A fresh :class:`~sparsemocap.model.decode.FixedLagDecision` of ``decision_lag``."""
        return FixedLagDecision(self._check_decision_lag())

    def decoder(self) -> "ReconstructionDecoder":
        """A fresh incremental decoder + blender."""
        check_is_fitted(self)
        return ReconstructionDecoder(self)

    def reconstruct(self, sensors: np.ndarray, position0=None, heading0=None) -> tuple[np.ndarray, np.ndarray]:
        """Offline reconstruction of a recording (F, W, 6) with the live decoder, see :func:`run_stream`."""
        check_is_fitted(self)
        return run_stream(self.decoder(), sensors, self.length, self.hop_, position0, heading0)


class ReconstructionDecoder:
    """Live decoder of a fitted :class:`ReconstructionModel`: one sensor window in, ``hop`` frames out.

    Attributes
    ----------
    last_paths : DecodedPaths or None
        The kept paths of the last observation (states are graph states).
    last_played : list of DecodedPaths
        The decisions the last :meth:`push` or :meth:`flush` played, oldest first:
        ``[last_paths]`` without ``decision_lag``; with it, earlier observations'
        (none while the lag fills).
    last_category : int or None
        Index into ``model.clips_.categories`` of the category whose per-limb
        variation shares are nearest the recent sensor data.
    stopped : bool
        Whether the last observation held the pose.

    With ``decision_lag`` L > 0, :meth:`push` returns the frames of the
    observation L pushes earlier (none for the first L) and :meth:`flush` those
    of the last L at the end of a recording.
    """

    def __init__(self, model: ReconstructionModel):
        self.model = model
        self.viterbi = model.viterbi()
        self.blender = model.blender()
        self.decision = model.decision()
        self.heading = model.heading_tracker()
        # playback="aligned": the playhead and the training takes' sensor frames the clips are aligned in
        self.clock, self._take_sensors = None, None
        if getattr(model, "playback", "clip") == "aligned":
            c = model.clips_
            self.clock = PlaybackClock(model.length, model.hop_)
            self._take_sensors = TakeFrames(c.sensors, c.take, c.start)
            # every training window's feature, once per decoder: a step is then a lookup (phase_offsets' candidates)
            self._window_features = WindowFeatures(self._take_sensors, model.pca_.transform)
        self.reset()

    def reset(self) -> None:
        self.viterbi.reset()
        self.blender.reset()
        self.decision.reset()
        if self.heading is not None:
            self.heading.reset()
        if self.clock is not None:
            self.clock.reset()
        # the last category_frames gyro frames (rad/s), oldest first, in a preallocated buffer
        sites = self.model.pca_.window_shape_[1]
        self._gyro = np.empty((self.model.category_frames, sites, 3))
        self._n_gyro = 0
        self.last_paths: DecodedPaths | None = None
        self.last_played: list[DecodedPaths] = []
        self.last_category: int | None = None
        self.stopped = False
        self._started = False

    def push(self, window: np.ndarray, prefix: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Decode one sensor window (D, W, 6) and play its frames.

        Returns
        -------
        rotations : ndarray of shape (hop, J, 4)   (D on a first call with ``prefix``; with ``decision_lag``
            the frames of the observation that many pushes earlier, none for the first ones)
        root_translation : ndarray of shape (hop, 3), m
        """
        m = self.model
        window = np.asarray(window, float)
        if window.shape != m.pca_.window_shape_:
            raise ValueError(f"window has shape {window.shape}, the model expects {m.pca_.window_shape_}")
        new = window if not self._started else window[-m.hop_:]
        gyro = self._recent_gyro(new[..., 3:])
        # gyro-sensed heading change into each window frame, for the blender's complementary filter
        sensed = None if self.heading is None else self.heading.dheading(window, len(new))
        features = m._features_one(window)
        obs = m._emission_of(features)
        var = limb_variation(gyro, m.categories_.fps)
        cat = m.categories_.category_of(var)
        self.last_category = cat
        self.last_paths = self.viterbi.push(obs, cat if m.category_bonus else None)
        self.stopped = bool(m.stop_ratio > 0 and self._started and m.categories_.stopped_at(var))
        self._started = True
        return self._play(self.decision.push(self.last_paths, (features, prefix, sensed, self.stopped)))

    def flush(self) -> tuple[np.ndarray, np.ndarray]:
        """The end of a recording: the frames of the observations whose decision is still waiting (``decision_lag``)."""
        return self._play(self.decision.flush())

    def _play(self, decisions: list) -> tuple[np.ndarray, np.ndarray]:
        """Frames of each (paths, (features, prefix, sensed, stopped)) decided, in order."""
        self.last_played = [p for p, _ in decisions]
        out = [self._play_one(p, *ctx) for p, ctx in decisions]
        if len(out) == 1:
            return out[0]
        if not out:
            J = self.blender.rotations.shape[2]
            return np.zeros((0, J, 4)), np.zeros((0, 3))
        return np.concatenate([r for r, _ in out]), np.concatenate([t for _, t in out])

    def _play_one(self, p: DecodedPaths, features, prefix: bool, sensed, stopped: bool):
        if stopped:
            if self.clock is not None:
                self.clock.reset()  # the performer stopped: resume at rate 1 wherever the paths are then
            return self.blender.hold()
        if self.clock is not None:
            return self._play_aligned(features, p, prefix, sensed)
        return self.blender.step(p.states, p.weights, prefix=prefix, sensed_dheading=sensed)

    def _play_aligned(self, features, p: DecodedPaths, prefix: bool, sensed):
        """``playback="aligned"``: every kept path at the best path's rate, ending where its own clip aligns.

        ``features``: the window's weighted PCA features, the ones the live graph's
        observation message carries.
        """
        m, b = self.model, self.blender
        states = p.states
        take, start = b.take[states], b.start[states]
        ends = self._window_features.phase_offsets(features, take, start, m.hop_)
        n = m.length if (prefix and not b.started) else m.hop_ + 1
        return b.step_at(states, p.weights, path_frames(self.clock, take, start, ends, n), prefix=prefix,
                         sensed_dheading=sensed)

    def _recent_gyro(self, new: np.ndarray) -> np.ndarray:
        """Append gyro frames (k, W, 3) to the buffer; the last ``category_frames`` frames, oldest first."""
        buf, n, k = self._gyro, self._n_gyro, len(new)
        cap = len(buf)
        if k >= cap:
            buf[:] = new[k - cap:]
            n = cap
        elif n + k <= cap:
            buf[n : n + k] = new
            n += k
        else:
            keep = cap - k
            buf[:keep] = buf[n - keep : n]  # numpy copies overlapping ranges safely
            buf[keep:] = new
            n = cap
        self._n_gyro = n
        return buf[:n]

    def hold(self, n_frames: int | None = None):
        return self.blender.hold(n_frames)
