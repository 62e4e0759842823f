"""Motion categories and stop detection (thesis §3.9).

- :class:`CategoryDetector`: category by per-limb orientation-variation shares
  (eq. 24, Table 5.1), and holding the pose when every sensor goes still;
- :class:`FeatureCategoryVote`: category by a k-nearest-neighbour vote of the
  recent windows' sensor features among the training clips (not the thesis: an
  alternative detector for the §3.9 category bonus).
"""

from __future__ import annotations

import numpy as np

from ..motion import quat
from ._base import BaseEstimator, Integral, Interval, Real, check_is_fitted

__all__ = ["limb_variation", "limb_variation_shares", "CategoryDetector", "FeatureCategoryVote", "knn_category_votes"]


def limb_variation(signal: np.ndarray, fps: float = 60.0) -> np.ndarray:
    """RMS frame-to-frame orientation change per sensor site (eq. 24 before normalising).

    Parameters
    ----------
    signal : ndarray of shape (F, W, 3) or (F, W, 4)
        Angular velocity (rad/s) per site — the change over one frame is |ω|/fps —
        or orientations (unit quaternions) per site.
    fps : float, default=60.0

    Returns
    -------
    ndarray of shape (W,)
        RMS rotation angle per frame, rad.
    """
    signal = np.asarray(signal, float)
    if signal.ndim != 3 or signal.shape[-1] not in (3, 4):
        raise ValueError(f"signal must have shape (F, W, 3) gyro or (F, W, 4) orientations, got {signal.shape}")
    if signal.shape[-1] == 3:
        ang = np.linalg.norm(signal, axis=-1) / fps
    else:
        if len(signal) < 2:
            return np.zeros(signal.shape[1])
        ang = quat.angle_between(signal[1:], signal[:-1])
    return np.sqrt(np.mean(ang**2, axis=0)) if len(ang) else np.zeros(signal.shape[1])


def limb_variation_shares(signal: np.ndarray, fps: float = 60.0) -> np.ndarray:
    """Per-limb share of the orientation variation, percent summing to 100 (eq. 24, Table 5.1).

    All-still input gives equal shares.
    """
    v = limb_variation(signal, fps)
    total = v.sum()
    return np.full_like(v, 100.0 / len(v)) if total <= 0 else 100.0 * v / total


class CategoryDetector(BaseEstimator):
    """Category by nearest per-limb variation shares, and stop detection (thesis §3.9).

    Parameters
    ----------
    stop_ratio : float, default=0.15
        Stopped when every site's variation is below ``stop_ratio`` times that
        site's median variation over the training windows.
    fps : float, default=60.0

    Attributes
    ----------
    category_shares_ : ndarray of shape (C, W)
        Mean shares (%) per category over its training takes (Table 5.1).
    site_variation_ : ndarray of shape (W,)
        Median per-window variation of each site over all training windows, rad/frame.
    """

    _parameter_constraints = {
        "stop_ratio": [Interval(Real, 0, 1, closed="both")],
        "fps": [Interval(Real, 0, None, closed="neither")],
    }

    def __init__(self, stop_ratio=0.15, fps=60.0):
        self.stop_ratio = stop_ratio
        self.fps = fps

    def fit(self, windows, categories, n_categories: int | None = None):
        """Fit on gyro windows (n, D, W, 3) (rad/s) and their category ids (n,)."""
        self._validate_params()
        windows = np.asarray(windows, float)
        categories = np.asarray(categories)
        C = int(categories.max()) + 1 if n_categories is None else n_categories
        var = np.stack([limb_variation(w, self.fps) for w in windows])  # (n, W)
        tot = var.sum(1, keepdims=True)
        shares = np.where(tot > 0, 100.0 * var / np.where(tot > 0, tot, 1.0), 100.0 / var.shape[1])
        self.category_shares_ = np.stack([
            shares[categories == c].mean(0) if np.any(categories == c) else np.full(var.shape[1], np.nan)
            for c in range(C)
        ])
        self.site_variation_ = np.median(var, axis=0)
        return self

    def predict(self, gyro) -> int:
        """Category whose shares are nearest (L1) to the shares of ``gyro`` (F, W, 3)."""
        check_is_fitted(self)
        return self.category_of(limb_variation(gyro, self.fps))

    def is_stopped(self, gyro) -> bool:
        """True when every site's variation in ``gyro`` (F, W, 3) is below its stop level."""
        check_is_fitted(self)
        return self.stopped_at(limb_variation(gyro, self.fps))

    def category_of(self, variation: np.ndarray) -> int:
        """:meth:`predict` from a per-site variation (W,) already computed."""
        total = variation.sum()
        s = np.full_like(variation, 100.0 / len(variation)) if total <= 0 else 100.0 * variation / total
        d = np.nansum(np.abs(self.category_shares_ - s), axis=1)
        d[np.isnan(self.category_shares_).all(1)] = np.inf
        return int(np.argmin(d))

    def stopped_at(self, variation: np.ndarray) -> bool:
        """:meth:`is_stopped` from a per-site variation (W,) already computed."""
        return bool(np.all(variation < self.stop_ratio * self.site_variation_))


def knn_category_votes(queries: np.ndarray, features: np.ndarray, categories: np.ndarray, n_categories: int,
                       k: int) -> np.ndarray:
    """Per query, how many of its k nearest training rows (Euclidean) fall in each category.

    Parameters
    ----------
    queries : ndarray of shape (q, r)
    features : ndarray of shape (n, r)
    categories : ndarray of int, shape (n,)
    n_categories : int
    k : int
        Capped at n.

    Returns
    -------
    ndarray of shape (q, n_categories), int
    """
    Q = np.asarray(queries, float).reshape(-1, np.shape(features)[1])
    X = np.asarray(features, float)
    d2 = (Q**2).sum(1)[:, None] + (X**2).sum(1)[None] - 2.0 * Q @ X.T
    k = int(min(k, len(X)))
    idx = np.argpartition(d2, k - 1, axis=1)[:, :k]
    cat = np.asarray(categories)[idx]
    return np.stack([np.bincount(c, minlength=n_categories) for c in cat])


class FeatureCategoryVote(BaseEstimator):
    """Motion category of the recent sensor windows by a k-nearest-neighbour vote (not the thesis).

    The thesis's detector (eq. 24, :class:`CategoryDetector`) compares per-limb
    shares of orientation variation, a four-number summary that confuses
    running with walking and sword play with the free throw. This one compares
    whole windows: each of the last ``memory`` observations' weighted PCA
    features (the space :class:`~sparsemocap.model.hmm.ClipHMM`'s ``"feature"``
    emission scores in) gives its ``n_neighbors`` nearest training clips one
    vote each for their category; the category with the most votes wins (ties:
    the lower category index). It feeds the §3.9 category bonus in place of eq. 24.

    Parameters
    ----------
    n_neighbors : int, default=5
    memory : int, default=6
        Recent observations voting (6 observations of hop 5 at 60 fps: 0.5 s).

    Attributes
    ----------
    features_ : ndarray of shape (n, r)
    categories_ : ndarray of shape (n,)
    n_categories_ : int
    """

    _parameter_constraints = {
        "n_neighbors": [Interval(Integral, 1, None, closed="left")],
        "memory": [Interval(Integral, 1, None, closed="left")],
    }

    def __init__(self, n_neighbors=5, memory=6):
        self.n_neighbors = n_neighbors
        self.memory = memory

    def fit(self, features, categories, n_categories: int | None = None):
        """Fit on the training clips' features (n, r) and category ids (n,)."""
        self._validate_params()
        X = np.asarray(features, float)
        c = np.asarray(categories, dtype=np.int64)
        if X.ndim != 2 or c.shape != (len(X),):
            raise ValueError(f"features must be (n, r) and categories (n,) with the same n, got {X.shape} and {c.shape}")
        self.features_ = X
        self.categories_ = c
        self.n_categories_ = int(c.max()) + 1 if n_categories is None else int(n_categories)
        return self

    def votes(self, recent) -> np.ndarray:
        """Votes per category (C,) of the observations ``recent`` (t, r), only the last ``memory`` counted."""
        check_is_fitted(self)
        Q = np.asarray(recent, float).reshape(-1, self.features_.shape[1])[-self.memory :]
        return knn_category_votes(Q, self.features_, self.categories_, self.n_categories_, self.n_neighbors).sum(0)

    def predict(self, recent) -> int:
        """Category index with the most votes among the recent observations (t, r)."""
        return int(np.argmax(self.votes(recent)))
