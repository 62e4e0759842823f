"""Motion categories and stop detection (thesis §3.9).

- :class:`CategoryDetector`: category by per-limb orientation-variation shares
  (eq. 24, Table 5.1), and holding the pose when every sensor goes still;
- :class:`FeatureCategoryVote`: category by a k-nearest-neighbour vote of the
  recent windows' sensor features among the training clips (not the thesis: an
  alternative detector for the §3.9 category bonus);
- :class:`CategoryFilter`: a causal forward filter (an HMM whose state is the
  category) over those features, with a switch probability set from a stated
  mean dwell time, so the category decision has temporal context and a stated
  stickiness, and follows a real switch within :func:`switch_delay` observations
  (not the thesis).
"""

from __future__ import annotations

import numpy as np

from ..motion import quat
from ._base import BaseEstimator, Integral, Interval, Real, check_is_fitted

__all__ = ["limb_variation", "limb_variation_shares", "CategoryDetector", "FeatureCategoryVote", "knn_category_votes",
           "nearest_category_distances", "category_groups", "switch_probability", "category_filter_step", "switch_delay",
           "CategoryFilter"]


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
        # |ω| per frame and site (einsum: np.linalg.norm's reshaping costs more than the sum on the live 30 frames)
        ang = np.sqrt(np.einsum("fwc,fwc->fw", signal, signal))
        ang /= fps
    else:
        if len(signal) < 2:
            return np.zeros(signal.shape[1])
        ang = quat.angle_between(signal[1:], signal[:-1])
    if not len(ang):
        return np.zeros(signal.shape[1])
    ang *= ang
    return np.sqrt(ang.sum(axis=0) / len(ang))  # the RMS: np.mean's sum and division without its overhead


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
        shares = self.category_shares_
        # whether the shares hold NaN (categories without training windows), once per fitted array: the
        # decoder calls this every observation, and without NaN nansum is the plain sum
        cache = getattr(self, "_nan_rows", None)
        if cache is None or cache[0] is not shares:
            cache = self._nan_rows = (shares, bool(np.isnan(shares).any()), np.isnan(shares).all(1))
        d = np.abs(shares - s)
        if cache[1]:
            d = np.nansum(d, axis=1)
            d[cache[2]] = np.inf
        else:
            d = d.sum(axis=1)
        return int(np.argmin(d))

    def stopped_at(self, variation: np.ndarray) -> bool:
        """:meth:`is_stopped` from a per-site variation (W,) already computed."""
        return bool(np.all(variation < self.stop_ratio * self.site_variation_))


def _squared_distances(queries, features, feature_sq=None) -> np.ndarray:
    """Squared Euclidean distances (q, n) between query rows and training rows (rounding may give tiny negatives).

    ``feature_sq`` (n,): the training rows' squared norms, if already computed (a decoder's fixed rows).
    """
    Q = np.asarray(queries, float).reshape(-1, np.shape(features)[1])
    X = np.asarray(features, float)
    sq = (X**2).sum(1) if feature_sq is None else feature_sq
    return (Q**2).sum(1)[:, None] + sq[None] - 2.0 * Q @ X.T


def category_groups(categories: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(order, starts, present): the rows sorted by category (stable), where each present category begins."""
    cat = np.asarray(categories)
    order = np.argsort(cat, kind="stable")
    present, starts = np.unique(cat[order], return_index=True)
    return order, starts, present


def _category_minima(d2: np.ndarray, groups: tuple, n_categories: int) -> np.ndarray:
    """Per row of ``d2`` (q, n), the minimum over each category's columns (``category_groups``); inf if none."""
    order, starts, present = groups
    out = np.full((len(d2), n_categories), np.inf)
    out[:, present] = np.minimum.reduceat(d2[:, order], starts, axis=1)
    return out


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
    d2 = _squared_distances(queries, features)
    k = int(min(k, d2.shape[1]))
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


def nearest_category_distances(queries: np.ndarray, features: np.ndarray, categories: np.ndarray,
                               n_categories: int) -> np.ndarray:
    """Per query and category, the squared Euclidean distance to the nearest training row of that category.

    Parameters
    ----------
    queries : ndarray of shape (q, r)
    features : ndarray of shape (n, r)
    categories : ndarray of int, shape (n,)
    n_categories : int

    Returns
    -------
    ndarray of shape (q, n_categories)
        inf for a category without rows.
    """
    d2 = np.maximum(_squared_distances(queries, features), 0.0)
    return _category_minima(d2, category_groups(categories), n_categories)


def switch_probability(dwell_s: float, hop: int, fps: float) -> float:
    """Per-observation probability of leaving the current category, from its mean dwell time.

    A category held for a geometric number of observations with mean
    ``dwell_s`` seconds, one observation every ``hop / fps`` seconds, leaves it
    with probability ε = hop / (fps · dwell_s) per observation.

    Raises
    ------
    ValueError
        If the dwell is not longer than one observation (ε would be ≥ 1).
    """
    eps = hop / (fps * dwell_s)
    if not 0 < eps < 1:
        raise ValueError(f"a mean dwell of {dwell_s} s must be longer than one observation ({hop / fps:.4g} s)")
    return float(eps)


def category_filter_step(log_belief: np.ndarray | None, log_evidence: np.ndarray, switch: float) -> np.ndarray:
    """One forward-filter step over the categories, log space: predict with the switch, then weigh the evidence.

    p'(c) = (1 − ε) p(c) + ε / (C − 1) · (1 − p(c)) (leave with probability ε, to
    any other category alike), then p(c | o_1..t) ∝ p'(c) · exp(ℓ_t(c)).

    Parameters
    ----------
    log_belief : ndarray of shape (C,) or None
        log p(c | o_1..t−1), normalised; None at the stream start (uniform prior, no prediction).
    log_evidence : ndarray of shape (C,)
        ℓ_t(c), log-likelihood of the observation per category, up to a constant; −inf rules a category out.
    switch : float
        ε, in [0, 1).

    Returns
    -------
    ndarray of shape (C,)
        log p(c | o_1..t), normalised (log-sum-exp 0).
    """
    ev = np.asarray(log_evidence, float)
    C = len(ev)
    if log_belief is None:
        prior = np.full(C, -np.log(C))
    else:
        p = np.exp(np.asarray(log_belief, float))
        with np.errstate(divide="ignore"):
            prior = np.log((1.0 - switch) * p + (switch / (C - 1) if C > 1 else 0.0) * (1.0 - p))
    post = prior + ev
    if not np.any(np.isfinite(post)):  # evidence ruling out every category carries no information
        post = prior
    top = np.max(post)
    return post - (top + np.log(np.sum(np.exp(post - top))))


def switch_delay(switch: float, margin: float, n_categories: int, confidence: float = 0.5,
                 max_steps: int = 100_000) -> int | None:
    """Observations after which the filter holds a new category with ``confidence``, whatever came before.

    Let q be the filtered probability of the new category. Prediction maps it to
    a·q + b with a = 1 − εC/(C − 1), b = ε/(C − 1), so q' ≥ b however long
    another category was held. If every observation from the switch on favours
    the new category over each other one by at least ``margin`` (λ, log units of
    the evidence), the update gives at least g(q') = q' / (q' + (1 − q') e^(−λ))
    (equality when all others are λ below it). Both maps increase with q, so
    q_n ≥ f^n(0) with f(q) = g(a·q + b): the delay is the first n with
    f^n(0) ≥ ``confidence``, tight when the old category was held with
    overwhelming evidence. A new category above probability 0.5 is also the
    most probable one.

    Parameters
    ----------
    switch : float
        ε, in (0, 1 − 1/C].
    margin : float
        λ > 0.
    n_categories : int
        C ≥ 2.
    confidence : float, default=0.5
        p in (0, 1).
    max_steps : int, default=100000

    Returns
    -------
    int or None
        n ≥ 1; None if the filter's fixed point under that evidence stays below
        ``confidence`` (the evidence is too weak for that dwell, it never gets so sure).
    """
    C = n_categories
    if not (0 < switch <= 1 - 1 / max(C, 2) and margin > 0 and C >= 2 and 0 < confidence < 1):
        raise ValueError(f"switch_delay needs 0 < switch <= 1 - 1/C, margin > 0, n_categories >= 2, "
                         f"0 < confidence < 1; got {switch}, {margin}, {n_categories}, {confidence}")
    a, b = 1.0 - switch * C / (C - 1), switch / (C - 1)
    r = np.exp(-margin)
    q = 0.0
    for n in range(1, max_steps + 1):
        x = a * q + b
        nxt = x / (x + (1.0 - x) * r)
        if nxt >= confidence:
            return n
        if nxt <= q + 1e-15:  # reached the fixed point below the confidence
            return None
        q = nxt
    return None


class CategoryFilter:
    """Causal forward filter over the motion categories of the recent sensor windows (not the thesis).

    State: the category the user is performing. Transition: leave it with
    probability ε per observation (:func:`switch_probability` of a stated mean
    dwell: a user does one activity for seconds, an observation is 83 ms), to
    any other category alike. Evidence of one observation x (its weighted PCA
    features): ℓ(c) = −min_{i in c} ‖x − x_i‖² / (2σ²), a Gaussian kernel at
    the nearest training clip of category c. σ is wider than the clip
    emission's (a few nearest-neighbour spacings, not a fraction of one):
    consecutive windows overlap (hop < D) and their errors come in runs, so one
    window must count as much less than an independent look, and only a window
    several spacings nearer one category than another counts strongly.
    Filtered online (:func:`category_filter_step`), no future. After a switch
    the filter holds the new category within :func:`switch_delay` observations.

    The decision is the most probable category when its posterior reaches
    ``confidence``, else None (uncertain: the lattice is left unrestricted).

    Parameters
    ----------
    vote : FeatureCategoryVote
        Fitted: its ``features_`` and ``categories_`` are the training clips.
    sigma : float
        σ, feature units.
    switch : float
        ε per observation, in (0, 1).
    confidence : float
        In (0, 1].

    Attributes
    ----------
    log_belief : ndarray of shape (C,) or None
        log p(c | observations so far); None before the first.
    """

    def __init__(self, vote: FeatureCategoryVote, sigma: float, switch: float, confidence: float):
        check_is_fitted(vote)
        if not (sigma > 0 and 0 < switch < 1 and 0 < confidence <= 1):
            raise ValueError(f"CategoryFilter needs sigma > 0, 0 < switch < 1, 0 < confidence <= 1; "
                             f"got sigma={sigma}, switch={switch}, confidence={confidence}")
        self.vote = vote
        self.sigma = float(sigma)
        self.switch = float(switch)
        self.confidence = float(confidence)
        # per step only the query's terms change: the training rows' squared norms and their grouping by
        # category are fixed, so nearest_category_distances' work on them is done once here
        self._X = np.asarray(vote.features_, float)
        self._sq = (self._X**2).sum(1)
        self._groups = category_groups(vote.categories_)
        self.reset()

    def reset(self) -> None:
        self.log_belief = None

    def evidence(self, x: np.ndarray) -> np.ndarray:
        """ℓ(c) of one observation's features (r,), shape (C,)."""
        d2 = np.maximum(_squared_distances(x, self._X, self._sq), 0.0)
        return -_category_minima(d2, self._groups, self.vote.n_categories_)[0] / (2.0 * self.sigma**2)

    def update(self, x: np.ndarray) -> int | None:
        """Filter one observation's features (r,); the decided category index, or None when uncertain."""
        self.log_belief = category_filter_step(self.log_belief, self.evidence(x), self.switch)
        c = int(np.argmax(self.log_belief))
        return c if self.log_belief[c] >= np.log(self.confidence) - 1e-12 else None
