"""The thesis's four comparison methods (§4), with our method's inputs and outputs.

Each is fitted on takes, turns sensor windows (D, W, 6) into a pose stream with
the same :class:`~sparsemocap.model.blend.Blender` as ours (so root motion is
integrated and never teleports), and has ``decoder()`` / ``reconstruct()`` like
:class:`~sparsemocap.model.pipeline.ReconstructionModel`.

- :class:`KNNBaseline` — the k training windows nearest in raw sensor space,
  blended with inverse-distance weights.
- :class:`PCABaseline` — the nearest training clip in PCA-reduced space.
- :class:`LDABaseline` — one discriminant per training clip, the LDA-projected
  distance of the window to that clip's window; the minimum wins.
- :class:`PolynomialBaseline` — pose as a polynomial of the PCA sensor features,
  coefficients by SVD least squares (``numpy.linalg.lstsq``).

Every baseline takes ``heading_tau`` (s, default None = the thesis): the same
post-processing as ours's blender offers (the played root heading leaks back to
the start heading with this time constant, see
:class:`~sparsemocap.model.blend.Blender`), so a gain from it is not credited
to one method only; likewise ``heading_source="gyro"`` (the leak's target is the
gyro-sensed heading, :mod:`sparsemocap.model.heading`) and ``heading_sites``.

For the same reason the clip-retrieving baselines (KNN, PCA, LDA) take ``playback``
("clip", default, the thesis; or "aligned"): ours's tempo-adaptive playback
(:class:`~sparsemocap.model.blend.AlignedBlender`), post-processing any clip player can
use. Each retrieved clip is aligned to the observed window to a fraction of a frame
(:func:`~sparsemocap.model.blend.phase_offsets`, looked up in a
:class:`~sparsemocap.model.blend.WindowFeatures` table) in the space the method retrieves in
(KNN: raw sensor windows; PCA and LDA: their PCA features, where ours aligns too) and
played along its training take at the rate the nearest clip's alignment implies
(:class:`~sparsemocap.model.blend.PlaybackClock`); KNN's k windows are aligned one by
one, as ours's kept paths.
"""

from __future__ import annotations

import numpy as np
from sklearn.preprocessing import PolynomialFeatures

from ..motion import quat
from ._base import BaseEstimator, Integral, Interval, Real, StrOptions, check_is_fitted
from .blend import (AlignedBlender, Blender, PlaybackClock, TakeFrames, WindowFeatures, path_frames,
                    root_motion, time_in_frames)
from .clips import Clips, make_clips
from .cluster import ClipKMeans, ClusterLDA
from .heading import YawRateTracker, site_weights
from .pipeline import run_stream
from .reduce import SensorPCA

__all__ = ["KNNBaseline", "PCABaseline", "LDABaseline", "PolynomialBaseline", "SHARED_PARAMS"]

# parameters of ours that every baseline has too, with the same meaning: a model config's value is given to them all
SHARED_PARAMS = ("length", "hop", "transition_frames", "junction_tau")


def _clips_of(takes, length, hop) -> Clips:
    return takes if isinstance(takes, Clips) else make_clips(list(takes), length, hop)


def _heading_tracker(method) -> YawRateTracker | None:
    """The gyro heading tracker of a fitted method with ``heading_source="gyro"`` and ``heading_tau``, else None."""
    if getattr(method, "heading_source", "start") != "gyro" or getattr(method, "heading_tau", None) is None:
        return None
    c = method.clips_
    return YawRateTracker(c.fps, site_weights(c.sensors.shape[2], getattr(method, "heading_sites", "ankles")))


class _SensedHeading:
    """The decoders' shared gyro-heading state: the sensed heading change of each pushed window's frames."""

    def _init_heading(self, method):
        self.heading = _heading_tracker(method)
        self._started = False

    def _reset_heading(self):
        if self.heading is not None:
            self.heading.reset()
        self._started = False

    def _sensed(self, window) -> np.ndarray | None:
        """(D,) rad, or None without a tracker; a window's last hop frames are new after the first."""
        n_new = len(window) if not self._started else self.method.hop_
        self._started = True
        return None if self.heading is None else self.heading.dheading(window, n_new)


class _ClipDecoder(_SensedHeading):
    """Stream decoder for a method that picks (clips, weights) per window, best clip first.

    With ``playback="aligned"`` the clips are played at fractional frames along their
    training takes, exactly as ours's ``ReconstructionDecoder`` plays its kept paths.
    """

    def __init__(self, method):
        self.method = method
        c = method.clips_
        tau = time_in_frames(method, "heading_tau")
        self.clock = None
        if getattr(method, "playback", "clip") == "aligned":  # artifacts from before the option play clips
            self.blender = AlignedBlender(c.rotations, c.root_translation, method.hop_, method.transition_frames, tau,
                                          take=c.take, start=c.start,
                                          take_rotations=TakeFrames(c.rotations, c.take, c.start),
                                          take_root=TakeFrames(c.root_translation, c.take, c.start),
                                          junction_tau=time_in_frames(method, "junction_tau"))
            self.clock = PlaybackClock(method.length, method.hop_)
            self._take_sensors = TakeFrames(c.sensors, c.take, c.start)
            # the candidates' features once per decoder (KNN's raw windows: none to precompute)
            self._window_features = WindowFeatures(self._take_sensors,
                                                   None if method._align_raw else method._alignment_features)
        else:
            self.blender = Blender(c.rotations, c.root_translation, method.hop_, method.transition_frames, tau,
                                   time_in_frames(method, "junction_tau"))
        self._init_heading(method)

    def reset(self):
        self.blender.reset()
        if self.clock is not None:
            self.clock.reset()
        self._reset_heading()

    def push(self, window, prefix=False):
        window = np.asarray(window, float)
        sensed = self._sensed(window)
        states, weights = self.method.select(window[None])
        states, weights = states[0], weights[0]
        if self.clock is None:
            return self.blender.step(states, weights, prefix=prefix, sensed_dheading=sensed)
        m, b = self.method, self.blender
        take, start = b.take[states], b.start[states]
        ends = self._window_features.phase_offsets(m._alignment_features(window[None])[0], take, start, m.hop_)
        n = m.length if (prefix and not b.started) else m.hop_ + 1
        return b.step_at(states, weights, path_frames(self.clock, take, start, ends, n), prefix=prefix,
                         sensed_dheading=sensed)

    def hold(self, n_frames=None):
        return self.blender.hold(n_frames)


class _Baseline(BaseEstimator):
    _common = {
        "length": [Interval(Integral, 2, None, closed="left")],
        "hop": [Interval(Integral, 1, None, closed="left"), None],
        "transition_frames": [Interval(Integral, 0, None, closed="left")],
        "heading_tau": [Interval(Real, 0, None, closed="neither"), None],
        "junction_tau": [Interval(Real, 0, None, closed="neither"), None],
        "heading_source": [StrOptions({"start", "gyro"})],
        "heading_sites": [StrOptions({"ankles", "wrists", "all"})],
    }
    # the clip-retrieving baselines (not the polynomial, which predicts frames: there is no clip to re-time)
    _clip_common = {**_common, "playback": [StrOptions({"clip", "aligned"})]}
    # playback="aligned" compares raw sensor windows (no transform to precompute, see WindowFeatures)
    _align_raw = False

    @property
    def hop_(self) -> int:
        return self.length // 2 if self.hop is None else self.hop

    def decoder(self):
        """A fresh incremental decoder: ``push(window (D, W, 6)) -> (rotations, root)``."""
        check_is_fitted(self)
        return _ClipDecoder(self)

    def reconstruct(self, sensors, position0=None, heading0=None):
        """Offline pose stream (F, J, 4), (F, 3) of a recording (F, W, 6), frame-aligned (see ``run_stream``)."""
        check_is_fitted(self)
        return run_stream(self.decoder(), sensors, self.length, self.hop_, position0, heading0)


class KNNBaseline(_Baseline):
    """k nearest training windows (raw sensor space), blended by inverse distance (thesis §4).

    Parameters
    ----------
    k : int, default=5
    length, hop, transition_frames, heading_tau, heading_source, heading_sites, junction_tau :
        As :class:`~sparsemocap.model.pipeline.ReconstructionModel` (all baselines).
    playback : {"clip", "aligned"}, default="clip"
        As :class:`~sparsemocap.model.pipeline.ReconstructionModel` (KNN, PCA, LDA); KNN
        aligns each of its k windows in raw sensor space, the space it retrieves in.
    """

    _parameter_constraints = {"k": [Interval(Integral, 1, None, closed="left")], **_Baseline._clip_common}
    _align_raw = True

    def __init__(self, k=5, length=10, hop=None, transition_frames=4, heading_tau=None, heading_source="start",
                 heading_sites="ankles", playback="clip", junction_tau=None):
        self.k = k
        self.junction_tau = junction_tau
        self.length = length
        self.hop = hop
        self.transition_frames = transition_frames
        self.heading_tau = heading_tau
        self.heading_source = heading_source
        self.heading_sites = heading_sites
        self.playback = playback

    def fit(self, takes, y=None):
        self._validate_params()
        self.clips_ = _clips_of(takes, self.length, self.hop_)
        self.X_ = self.clips_.sensors.reshape(len(self.clips_), -1)
        self.sq_ = (self.X_**2).sum(1)
        return self

    @staticmethod
    def _alignment_features(windows):
        """Windows (k, D, W, 6) as KNN compares them: flattened raw sensors (k, D·W·6)."""
        windows = np.asarray(windows, float)
        return windows.reshape(len(windows), -1)

    def select(self, windows):
        """k nearest clips and weights per window: (n, k) ids, (n, k) weights summing to 1."""
        check_is_fitted(self)
        Q = np.asarray(windows, float).reshape(len(windows), -1)
        d2 = np.maximum((Q**2).sum(1)[:, None] + self.sq_[None] - 2.0 * Q @ self.X_.T, 0.0)
        k = min(self.k, d2.shape[1])
        idx = np.argpartition(d2, k - 1, axis=1)[:, :k]
        dd = np.take_along_axis(d2, idx, 1)
        order = np.argsort(dd, axis=1)
        idx, dd = np.take_along_axis(idx, order, 1), np.sqrt(np.take_along_axis(dd, order, 1))
        w = 1.0 / (dd + 1e-9)
        return idx, w / w.sum(1, keepdims=True)


class PCABaseline(_Baseline):
    """The nearest training clip in PCA-reduced sensor space (thesis §4).

    Parameters
    ----------
    variance, accel_weight, gyro_weight :
        :class:`~sparsemocap.model.reduce.SensorPCA`.
    playback : {"clip", "aligned"}, default="clip"
        As :class:`KNNBaseline`; the clip is aligned in the PCA feature space (as ours).
    """

    _parameter_constraints = {
        "variance": [Interval(Real, 0, 1, closed="right")],
        "accel_weight": [Interval(Real, 0, None, closed="left")],
        "gyro_weight": [Interval(Real, 0, None, closed="left")],
        **_Baseline._clip_common,
    }

    def __init__(self, variance=0.99, accel_weight=1.0, gyro_weight=1.0, length=10, hop=None, transition_frames=4,
                 heading_tau=None, heading_source="start", heading_sites="ankles", playback="clip", junction_tau=None):
        self.variance = variance
        self.junction_tau = junction_tau
        self.accel_weight = accel_weight
        self.gyro_weight = gyro_weight
        self.length = length
        self.hop = hop
        self.transition_frames = transition_frames
        self.heading_tau = heading_tau
        self.heading_source = heading_source
        self.heading_sites = heading_sites
        self.playback = playback

    def fit(self, takes, y=None):
        self._validate_params()
        self.clips_ = _clips_of(takes, self.length, self.hop_)
        self.pca_ = SensorPCA(self.variance, self.accel_weight, self.gyro_weight).fit(self.clips_.sensors)
        self.features_ = self.pca_.transform(self.clips_.sensors)
        return self

    def _alignment_features(self, windows):
        """Windows (k, D, W, 6) to their weighted PCA features (k, r): where ours aligns its clips (LDA too)."""
        return self.pca_.transform(windows)

    def select(self, windows):
        check_is_fitted(self)
        Z = self.pca_.transform(windows)
        d2 = ((Z[:, None, :] - self.features_[None]) ** 2).sum(-1)
        return np.argmin(d2, axis=1)[:, None], np.ones((len(Z), 1))


class LDABaseline(PCABaseline):
    """Per-clip LDA discriminant; the clip whose discriminant is minimal is played (thesis §4).

    The discriminant of clip i is the distance between the window's and clip i's
    projections on the cluster LDA axes (PCA → k-means → LDA, as ours).

    Parameters
    ----------
    n_clusters, shrinkage, random_state :
        As :class:`~sparsemocap.model.pipeline.ReconstructionModel`.
    playback : {"clip", "aligned"}, default="clip"
        As :class:`PCABaseline` (aligned in the PCA features, before the LDA projection:
        as ours, whose clusters and LDA are these).
    """

    _parameter_constraints = {
        **PCABaseline._parameter_constraints,
        "n_clusters": [Interval(Integral, 2, None, closed="left")],
        "shrinkage": [Interval(Real, 0, 1, closed="both")],
        "random_state": [Interval(Integral, 0, None, closed="left")],
    }

    def __init__(self, n_clusters=10, shrinkage=1e-3, variance=0.99, accel_weight=1.0, gyro_weight=1.0,
                 length=10, hop=None, transition_frames=4, random_state=0, heading_tau=None, heading_source="start",
                 heading_sites="ankles", playback="clip", junction_tau=None):
        super().__init__(variance, accel_weight, gyro_weight, length, hop, transition_frames, heading_tau,
                         heading_source, heading_sites, playback, junction_tau)
        self.n_clusters = n_clusters
        self.shrinkage = shrinkage
        self.random_state = random_state

    def fit(self, takes, y=None):
        super().fit(takes)
        km = ClipKMeans(self.n_clusters, random_state=self.random_state).fit(self.features_)
        self.lda_ = ClusterLDA(self.shrinkage).fit(self.features_, km.labels_)
        self.projections_ = self.lda_.transform(self.features_)
        return self

    def select(self, windows):
        check_is_fitted(self)
        Z = self.lda_.transform(self.pca_.transform(windows))
        d2 = ((Z[:, None, :] - self.projections_[None]) ** 2).sum(-1)
        return np.argmin(d2, axis=1)[:, None], np.ones((len(Z), 1))


class _PolyDecoder(_SensedHeading):
    def __init__(self, method):
        self.method = method
        J = method.clips_.rotations.shape[2]
        D = method.length
        # the blender only integrates here; its clip tables are unused
        self.blender = Blender(np.tile(quat.identity((1, D, J)), (1, 1, 1, 1)), np.zeros((1, D, 3)),
                               method.hop_, method.transition_frames, time_in_frames(method, "heading_tau"),
                               time_in_frames(method, "junction_tau"))
        self._init_heading(method)

    def reset(self):
        self.blender.reset()
        self._reset_heading()

    def push(self, window, prefix=False):
        window = np.asarray(window, float)
        sensed = self._sensed(window)
        pose, dh, step, y = self.method.predict_frames(window[None])
        if prefix and self.blender._last is None:
            # the polynomial predicts the played part only: hold its first frame before it
            D, hop = self.method.length, self.method.hop_
            pad = D - hop - 1
            pose = np.concatenate([np.repeat(pose[:1], pad, 0), pose])
            dh = np.concatenate([np.zeros(pad), dh])
            step = np.concatenate([np.zeros((pad, 3)), step])
            y = np.concatenate([np.repeat(y[:1], pad), y])
        return self.blender.play(pose, dh, step, y, prefix=prefix,
                                 sensed_dheading=None if sensed is None else sensed[len(sensed) - len(dh):])

    def hold(self, n_frames=None):
        return self.blender.hold(n_frames)


def polynomial_design(Z: np.ndarray, powers: np.ndarray) -> np.ndarray:
    """Every monomial of the rows of ``Z`` (n, d): ``A[i, t] = prod_j Z[i, j] ** powers[t, j]`` (n, T).

    ``powers`` (T, d) is scikit-learn's ``PolynomialFeatures.powers_`` (same columns, same order):
    one product per row and term, without the transformer's per-call validation, which cost more
    than the regression itself on the one window a live step predicts from. A row at a time;
    the whole training set goes through in chunks so degree 2 on ~2000 clips stays small.
    """
    out = np.empty((Z.shape[0], powers.shape[0]))
    chunk = max(1, 2**22 // max(1, powers.size))
    for i in range(0, Z.shape[0], chunk):
        out[i : i + chunk] = np.prod(Z[i : i + chunk, None, :] ** powers[None], axis=2)
    return out


class PolynomialBaseline(_Baseline):
    """Pose as a polynomial of the sensor features, SVD least squares (thesis §4).

    The targets of each training clip are its last hop+1 frames: local joint
    rotations (root as its heading-free rest rotation; each quaternion in the
    w ≥ 0 hemisphere, renormalised after prediction) and the root's heading
    change, heading-frame step and height; the regressors are the standardised
    PCA features expanded to all monomials up to ``degree``.

    The targets are centred on their training mean before the solve, so the
    minimum-norm SVD solution (there are more monomials than clips at degree 2)
    and the ridge term both shrink toward the mean training pose, not toward
    zero; the predicted root height is kept within the training heights (a
    regression far outside its data otherwise floats the body above the floor).

    It has no ``playback`` option (unlike KNN, PCA, LDA): it predicts the played
    frames themselves from the window, not a training clip that could be re-timed
    along its take; its timing is the observed window's by construction.

    Parameters
    ----------
    degree : int, default=2
    ridge : float, default=0.0
        Optional Tikhonov term (0 = plain least squares as the thesis).
    """

    _parameter_constraints = {
        "degree": [Interval(Integral, 1, None, closed="left")],
        "ridge": [Interval(Real, 0, None, closed="left")],
        "variance": [Interval(Real, 0, 1, closed="right")],
        **_Baseline._common,
    }

    def __init__(self, degree=2, ridge=0.0, variance=0.99, length=10, hop=None, transition_frames=4, heading_tau=None,
                 heading_source="start", heading_sites="ankles", junction_tau=None):
        self.degree = degree
        self.junction_tau = junction_tau
        self.ridge = ridge
        self.variance = variance
        self.length = length
        self.hop = hop
        self.transition_frames = transition_frames
        self.heading_tau = heading_tau
        self.heading_source = heading_source
        self.heading_sites = heading_sites

    def _design(self, windows):
        Z = (self.pca_.transform(windows) - self.feature_mean_) / self.feature_scale_
        return polynomial_design(Z, self._powers(Z.shape[1]))

    def _powers(self, n_features: int) -> np.ndarray:
        # fitted models carry powers_; artifacts written before it get it rebuilt once (not per window)
        if getattr(self, "powers_", None) is None or self.powers_.shape[1] != n_features:
            self.powers_ = PolynomialFeatures(self.degree).fit(np.zeros((1, n_features))).powers_
        return self.powers_

    def fit(self, takes, y=None):
        self._validate_params()
        clips = _clips_of(takes, self.length, self.hop_)
        self.clips_ = clips
        self.pca_ = SensorPCA(self.variance).fit(clips.sensors)
        Z = self.pca_.transform(clips.sensors)
        self.feature_mean_ = Z.mean(0)
        self.feature_scale_ = np.where(Z.std(0) > 0, Z.std(0), 1.0)
        A = self._design(clips.sensors)
        rest, dh, step, height = root_motion(clips.rotations, clips.root_translation)
        frames = np.arange(self.length - self.hop_ - 1, self.length)
        rot = clips.rotations[:, frames].copy()
        rot[:, :, 0] = rest[:, frames]
        rot = np.where(rot[..., :1] < 0, -rot, rot)
        n = len(clips)
        Y = np.concatenate([rot.reshape(n, -1), dh[:, frames], step[:, frames].reshape(n, -1), height[:, frames]], axis=1)
        self.target_mean_ = Y.mean(axis=0)
        self.height_range_ = (float(height.min()), float(height.max()))
        Y = Y - self.target_mean_
        if self.ridge > 0:
            A_ = np.vstack([A, np.sqrt(self.ridge) * np.eye(A.shape[1])])
            Y_ = np.vstack([Y, np.zeros((A.shape[1], Y.shape[1]))])
        else:
            A_, Y_ = A, Y
        self.coef_, _, self.rank_, _ = np.linalg.lstsq(A_, Y_, rcond=None)
        self.target_shape_ = (len(frames),) + clips.rotations.shape[2:]
        return self

    def predict_frames(self, windows):
        """Predicted (pose (f, J, 4), dheading (f,), step (f, 3), height (f,)) of one window."""
        check_is_fitted(self)
        # artifacts written before centring have neither attribute: they predict as they were fitted
        Y = (self._design(windows) @ self.coef_)[0] + getattr(self, "target_mean_", 0.0)
        f, J, _ = self.target_shape_
        k = f * J * 4
        pose = quat.normalize(Y[:k].reshape(f, J, 4) + 1e-12 * np.array([1.0, 0, 0, 0]))
        dh = Y[k : k + f]
        step = Y[k + f : k + 4 * f].reshape(f, 3)
        y = Y[k + 4 * f : k + 5 * f]
        if hasattr(self, "height_range_"):
            y = np.clip(y, *self.height_range_)
        return pose, dh, step, y

    def decoder(self):
        check_is_fitted(self)
        return _PolyDecoder(self)
