"""HMM over the action graph (thesis §3.7, eqs. 12–18) and top-k Viterbi (eqs. 19–22).

Maths are plain functions on arrays in log space; :class:`ClipHMM` only builds
the three arrays (start, sparse transitions, emissions) from the graph and the
LDA discriminants.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from ._base import BaseEstimator, Integral, Interval, Real, StrOptions, check_is_fitted

__all__ = ["ClipHMM", "viterbi_topk", "max_product_step", "max_product_scores", "max_product_forward",
           "best_predecessors", "csr_row_positions", "soft_cluster_probabilities", "check_rows_sum_to_one",
           "median_nn_distance", "feature_log_likelihood"]

NEG_INF = -np.inf


def _segment_argmax(vals: np.ndarray, starts: np.ndarray, counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Max and argmax (flat position) of each segment ``vals[starts[s]:starts[s]+counts[s]]``.

    Segments are consecutive and cover ``vals``; empty segments give (-inf, -1).
    Ties go to the first position (the lowest predecessor index in sorted CSR rows).
    """
    n = len(counts)
    best = np.full(n, NEG_INF)
    arg = np.full(n, -1, dtype=np.int64)
    nz = counts > 0
    if not np.any(nz) or len(vals) == 0:
        return best, arg
    s = starts[nz]
    best[nz] = np.maximum.reduceat(vals, s)
    seg = np.repeat(np.arange(n), counts)
    # first position holding its segment's maximum: min over hit positions, O(nnz)
    pos = np.where(vals == best[seg], np.arange(len(vals)), len(vals))
    arg[nz] = np.minimum.reduceat(pos, s)
    return best, arg


def _segment_max(vals: np.ndarray, starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Max of each consecutive segment of ``vals`` (as :func:`_segment_argmax`, without the argmax)."""
    if len(vals) and counts.all():
        return np.maximum.reduceat(vals, starts)
    best = np.full(len(counts), NEG_INF)
    nz = counts > 0
    if len(vals) and nz.any():
        best[nz] = np.maximum.reduceat(vals, starts[nz])
    return best


_BLOCK_EDGES = 1 << 16  # edge values per block of _gather_add_max: 512 kB, stays in cache


def _gather_add_max(z: np.ndarray, idx: np.ndarray, data: np.ndarray, starts: np.ndarray,
                    counts: np.ndarray) -> np.ndarray:
    """Segment maxima of ``z[idx] + data`` (segments ``starts``/``counts``, consecutive, covering the edges).

    Large inputs go in row-aligned blocks of about ``_BLOCK_EDGES`` edges, so the
    edge values never leave the cache: at 6 M edges this is several times faster
    than one pass over a 50 MB temporary. Same values (a max does not depend on order).
    """
    E = len(idx)
    if E <= 2 * _BLOCK_EDGES:
        vals = np.take(z, idx, mode="clip")
        vals += data
        return _segment_max(vals, starts, counts)
    n = len(starts)
    cuts = np.unique(np.concatenate([[0], np.searchsorted(starts, np.arange(_BLOCK_EDGES, E, _BLOCK_EDGES)), [n]]))
    ends = np.append(starts[cuts[1:-1]], E)
    begins = starts[cuts[:-1]]
    buf = np.empty(int((ends - begins).max()))
    best = np.empty(n)
    for a, b, s, e in zip(cuts[:-1].tolist(), cuts[1:].tolist(), begins.tolist(), ends.tolist()):
        vals = np.take(z, idx[s:e], out=buf[: e - s], mode="clip")  # "clip": with "raise" numpy buffers ``out``
        vals += data[s:e]
        best[a:b] = _segment_max(vals, starts[a:b] - s, counts[a:b])
    return best


def csr_row_positions(indptr: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flat positions of the entries of CSR rows ``rows``, row after row, without a Python loop.

    Parameters
    ----------
    indptr : ndarray of shape (n + 1,)
        CSR row pointers.
    rows : ndarray of int, shape (t,)
        Rows in the order wanted (repeats allowed).

    Returns
    -------
    pos : ndarray of shape (Σ counts,), int
        ``indices[pos]`` / ``data[pos]`` are the rows' entries, concatenated.
    starts : ndarray of shape (t,), int
        Where each row's entries begin in ``pos``.
    counts : ndarray of shape (t,), int
        Entries per row.
    """
    rows = np.asarray(rows, dtype=np.int64)
    first = indptr[rows]
    counts = indptr[rows + 1] - first
    starts = np.zeros(len(rows), dtype=np.int64)
    np.cumsum(counts[:-1], out=starts[1:])
    pos = np.repeat(first - starts, counts)
    pos += np.arange(len(pos))
    return pos, starts, counts


def max_product_scores(z_prev: np.ndarray, log_trans_in: sp.csr_matrix, targets: np.ndarray | None = None,
                       out: np.ndarray | None = None) -> np.ndarray:
    """``max_x (log α_xj + Z(x))`` for each target state j (eq. 20), without the argmax of eq. 21.

    The decoder's per-step kernel: one gather, one add and one segmented max over
    the targets' incoming edges. The argmax is only needed for the few states a
    backtrack visits, which :func:`best_predecessors` gives from the same scores.

    Parameters
    ----------
    z_prev, log_trans_in, targets :
        As :func:`max_product_step`.
    out : ndarray of shape (nnz,), optional
        Scratch buffer for the edge values when ``targets`` is None (avoids an
        allocation per step).

    Returns
    -------
    best : ndarray of shape (len(targets),)
        -inf where no predecessor has a finite score.
    """
    indptr, indices, data = log_trans_in.indptr, log_trans_in.indices, log_trans_in.data
    if targets is None:
        if len(indices) > 2 * _BLOCK_EDGES:
            return _gather_add_max(z_prev, indices, data, indptr[:-1], np.diff(indptr))
        # mode="clip" (CSR indices are in range anyway): with mode="raise" numpy buffers ``out``
        vals = np.take(z_prev, indices, out=None if out is None else out[: len(indices)], mode="clip")
        vals += data
        return _segment_max(vals, indptr[:-1], np.diff(indptr))
    pos, starts, counts = csr_row_positions(indptr, targets)
    return _gather_add_max(z_prev, np.take(indices, pos), np.take(data, pos), starts, counts)


def max_product_forward(states: np.ndarray, scores: np.ndarray, log_trans: sp.csr_matrix,
                        scratch: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``max_{x ∈ states} (Z(x) + log α_xj)`` for every successor j of ``states`` (eq. 20, pushed forward).

    The lattice-beam kernel: only the out-edges of the kept states are relaxed,
    O(kept × out-degree) (plus one O(n) scan for the reached states) whatever the
    number of edges. With every finite state kept it gives
    :func:`max_product_scores` on the reachable states, bit for bit (the same
    sums; a max does not depend on order).

    Parameters
    ----------
    states : ndarray of int, shape (k,)
        States carrying a finite score (others are impossible).
    scores : ndarray of shape (k,)
        Their log scores Z(x).
    log_trans : csr_matrix of shape (n, n)
        *Outgoing* log transitions: row x holds log α_xj at column j.
    scratch : ndarray of shape (n,), optional
        All -inf; used and returned all -inf (saves an O(n) allocation per step).

    Returns
    -------
    targets : ndarray of int
        The successors, sorted, unique.
    best : ndarray of shape (len(targets),)
    """
    pos, _, counts = csr_row_positions(log_trans.indptr, states)
    tgt = np.take(log_trans.indices, pos)
    vals = np.repeat(np.asarray(scores, float), counts)
    vals += np.take(log_trans.data, pos)
    dense = np.full(log_trans.shape[1], NEG_INF) if scratch is None else scratch
    np.maximum.at(dense, tgt, vals)
    targets = np.flatnonzero(dense > NEG_INF)  # finite scores and log α: every successor is reached
    best = dense[targets]
    dense[targets] = NEG_INF
    return targets, best


def best_predecessors(z_prev: np.ndarray, log_trans_in: sp.csr_matrix, targets: np.ndarray) -> np.ndarray:
    """``argmax_x (log α_xj + Z(x))`` for each target state j (eq. 21, U_t(j)).

    Same values and ties (the lowest predecessor index) as :func:`max_product_step`;
    cost proportional to the targets' in-degree, so a backtrack asks only for the
    states on its paths.

    Returns
    -------
    pred : ndarray of shape (len(targets),), int
        -1 where no predecessor has a finite score.
    """
    indptr, indices, data = log_trans_in.indptr, log_trans_in.indices, log_trans_in.data
    if len(targets) <= 16:
        # a backtrack asks for a few states: one short slice each beats a dozen vectorised passes
        pred = np.full(len(targets), -1, dtype=np.int64)
        t = np.asarray(targets, dtype=np.int64)
        for i, (a, b) in enumerate(zip(indptr[t].tolist(), indptr[t + 1].tolist())):
            if a < b:
                vals = np.take(z_prev, indices[a:b])
                vals += data[a:b]
                k = int(vals.argmax())  # first maximum: the lowest predecessor index
                if vals[k] > NEG_INF:
                    pred[i] = indices[a + k]
        return pred
    pos, starts, counts = csr_row_positions(indptr, targets)
    preds = np.take(indices, pos)
    vals = np.take(z_prev, preds)
    vals += np.take(data, pos)
    best, arg = _segment_argmax(vals, starts, counts)
    return np.where(np.isfinite(best), preds[np.maximum(arg, 0)] if len(preds) else -1, -1)


def max_product_step(z_prev: np.ndarray, log_trans_in: sp.csr_matrix, targets: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``max_x (log α_xj + Z(x))`` and its argmax for each target state j (eqs. 20–21).

    Parameters
    ----------
    z_prev : ndarray of shape (n,)
        Log scores of the previous step (-inf where impossible).
    log_trans_in : csr_matrix of shape (n, n)
        *Incoming* log transitions: row j holds log α_xj at column x (the
        transpose of the transition matrix, in CSR).
    targets : ndarray of int, optional
        Restrict to these states (any order); all states if omitted.

    Returns
    -------
    best : ndarray of shape (len(targets),)
    argmax : ndarray of shape (len(targets),), int
        Predecessor state, -1 where no predecessor has a finite score.
    """
    indptr, indices, data = log_trans_in.indptr, log_trans_in.indices, log_trans_in.data
    if targets is None:
        starts, counts, preds = indptr[:-1], np.diff(indptr), indices
        vals = np.take(z_prev, preds)
        vals += data
    else:
        pos, starts, counts = csr_row_positions(indptr, targets)
        preds = np.take(indices, pos)
        vals = np.take(z_prev, preds)
        vals += np.take(data, pos)
    best, arg = _segment_argmax(vals, starts, counts)
    pred = np.where(np.isfinite(best), preds[np.maximum(arg, 0)] if len(preds) else -1, -1)
    return best, pred


def viterbi_topk(log_start: np.ndarray, log_trans: sp.spmatrix | np.ndarray, log_obs: np.ndarray, k: int):
    """Best paths ending in each of the top-k final states (thesis eqs. 19–22), log space.

    Z_1(i) = log γ_i + log β_i(o_1);  Z_t(i) = log β_i(o_t) + max_x [log α_xi + Z_{t−1}(x)];
    U_t(i) = argmax_x [...]; backtrack from the k best final states.

    Parameters
    ----------
    log_start : ndarray of shape (n,)
    log_trans : csr_matrix or ndarray of shape (n, n)
        log α_ij at (i, j); absent sparse entries are impossible transitions.
    log_obs : ndarray of shape (m, n)
        log β_i(o_t) for each observation t and state i.
    k : int

    Returns
    -------
    states : ndarray of shape (k',)
        Final states, best first (k' ≤ k: only states with a finite score).
    paths : ndarray of shape (k', m)
    log_probs : ndarray of shape (k',)
        Log joint probability of each path and the observations.
    """
    log_obs = np.asarray(log_obs, dtype=float)
    m, n = log_obs.shape
    if sp.issparse(log_trans):
        T_in = sp.csr_matrix(log_trans.T)
    else:
        dense = np.asarray(log_trans, float)
        r, c = np.nonzero(np.isfinite(dense))
        T_in = sp.csr_matrix((dense[r, c], (c, r)), shape=(n, n))
        T_in.sort_indices()
    z = np.asarray(log_start, float) + log_obs[0]
    back = []
    for t in range(1, m):
        best, pred = max_product_step(z, T_in)
        z = best + log_obs[t]
        back.append(pred)
    order = np.argsort(-z, kind="stable")
    order = order[np.isfinite(z[order])][:k]
    paths = np.empty((len(order), m), dtype=np.int64)
    paths[:, -1] = order
    for t in range(m - 1, 0, -1):
        paths[:, t - 1] = back[t - 1][paths[:, t]]
    return order, paths, z[order]


def soft_cluster_probabilities(distances: np.ndarray) -> np.ndarray:
    """p(k | window) from projected LDA distances, shape (n, C).

    The LDA projection whitens within-cluster scatter, so each cluster is read
    as a unit Gaussian around its projected mean: p ∝ exp(−d²/2).
    """
    d2 = np.asarray(distances, float) ** 2
    logit = -0.5 * (d2 - d2.min(axis=1, keepdims=True))
    p = np.exp(logit)
    return p / p.sum(axis=1, keepdims=True)


def check_rows_sum_to_one(name: str, P, atol: float = 1e-8) -> None:
    """Raise if the rows of a (sparse) probability matrix do not sum to 1."""
    s = np.asarray(P.sum(axis=1)).ravel()
    bad = np.flatnonzero(np.abs(s - 1.0) > atol)
    if len(bad):
        raise ValueError(f"{name} rows must sum to 1 (got row sums of {s[bad[:5]]} at rows {bad[:5]})")


def median_nn_distance(X: np.ndarray, max_rows: int = 2000, block: int = 512) -> float:
    """Median over rows of the Euclidean distance to the nearest *other* row of ``X`` (n, d).

    At most ``max_rows`` evenly spaced rows are queried (against all rows), so the
    cost stays O(max_rows · n · d) for large databases. Exact duplicates count as
    distance 0. Returns 0.0 for fewer than two rows.
    """
    X = np.asarray(X, float).reshape(len(X), -1)
    n = len(X)
    if n < 2:
        return 0.0
    q = np.unique(np.linspace(0, n - 1, min(n, max_rows)).astype(np.int64))
    sq = (X**2).sum(1)
    nn = np.empty(len(q))
    for a in range(0, len(q), block):
        rows = q[a : a + block]
        d2 = np.maximum(sq[rows, None] + sq[None] - 2.0 * X[rows] @ X.T, 0.0)
        d2[np.arange(len(rows)), rows] = np.inf  # not itself
        nn[a : a + block] = np.sqrt(d2.min(axis=1))
    return float(np.median(nn))


def feature_log_likelihood(observation: np.ndarray, templates: np.ndarray, sigma: float) -> np.ndarray:
    """log β_i(x) = −Σ_l ‖x_l − T_il‖² / (2 σ²) over the observed lags l (the ``"feature"`` emission).

    Parameters
    ----------
    observation : ndarray of shape (L, r) or (r,)
        Stacked window features, lag 0 first; rows holding NaN (lags not observed
        yet) are left out.
    templates : ndarray of shape (n, L, r) or (n, r)
    sigma : float
        σ, feature units.

    Returns
    -------
    ndarray of shape (n,)
    """
    x = np.asarray(observation, float)
    T = np.asarray(templates, float)
    if T.ndim == 2:
        T = T[:, None]
    x = x.reshape(-1, T.shape[2]) if x.ndim == 1 else x
    if x.shape != T.shape[1:]:
        raise ValueError(f"a feature observation must have shape {T.shape[1:]} (lags, features), got {x.shape}")
    ok = np.all(np.isfinite(x), axis=1)
    if not ok.all():
        x, T = x[ok], T[:, ok]
    diff = T - x
    return -np.einsum("nlr,nlr->n", diff, diff) / (2.0 * sigma**2)


class ClipHMM(BaseEstimator):
    """HMM whose states are action-graph nodes (thesis §3.7, eqs. 12–18).

    - Transitions (eq. 16): α_ij = (G − Dist_ij) / Σ_j' (G − Dist_ij') over edges
      leaving i. A forced natural-successor edge at or above G gets the small
      positive numerator ``1e-3 · G`` so it stays possible.
    - Emissions (eq. 17): β_i(k) = (1 − Disc_i(k)) / Σ_k' (1 − Disc_i(k')).
    - Start (eq. 18): ``"first"`` — γ = 1 for the first clip kept in the graph (the
      thesis); ``"uniform"`` — 1/n each.
    - ``emission="soft"`` (a variant, not the thesis): an observation is the
      vector p(k | window) from the LDA distances and its likelihood in state i
      is Σ_k p(k | window) β_i(k), instead of β_i(o) for the one nearest cluster.
    - ``emission="clip"`` (a variant, not the thesis): an observation is the
      window's LDA projection z and its log-likelihood in state i is
      −‖z − z_i‖² / (2 σ²), z_i the projection of clip i's own window and
      σ = ``clip_scale`` (LDA units, where within-cluster scatter is white). It
      tells apart clips of one cluster, which cluster ids cannot.
    - ``emission="feature"`` (a variant, not the thesis; replaces eq. 17): an
      observation is the window's weighted PCA feature vector x (the space
      k-means clusters, :attr:`ReconstructionModel.features_`) and
      log β_i(x) = −‖x − x_i‖² / (2 σ²), x_i clip i's own features. The LDA
      projection keeps only the M − 1 directions that separate the k-means
      clusters; the full feature space keeps what tells two clips apart (what
      the PCA/KNN baselines retrieve on). σ = ``feature_scale`` · the median
      distance between a state's template and its nearest other state's
      (``sigma_``, set in ``fit`` from training data only).
    - ``feature_history=h`` (with ``"feature"``): the observation is the
      current window's features stacked with the h previous windows' (lag 0
      first, shape (h+1, r)), and state i's template stacks clip i with the
      clips that naturally precede it in its take (lag l: l hops earlier; at a
      take's start the earliest clip is repeated), so
      log β_i = −Σ_l ‖x_{t−l} − x_{pred^l(i)}‖² / (2 σ²): a longer observation
      window, h·hop frames more, scored against each clip's own past. Lags not
      observed yet (NaN rows at the stream start) are left out for every state alike.
    - ``category_switch=c`` (a variant, not the thesis; extends eq. 16): an edge
      between clips of different motion categories has its numerator multiplied
      by e^(−c) before the row is normalised, α'_ij ∝ (G − Dist_ij) · e^(−c·[cat_i ≠ cat_j]),
      so a path changes category only when the observations favour the other
      category by more than about c (log units) — temporal consistency of the
      category over the whole carried lattice, not only the m-window.

    Parameters
    ----------
    threshold : float, default=0.2
        G_threshold, as used by the action graph.
    start : {"first", "uniform"}, default="first"
    emission : {"hard", "soft", "clip", "feature"}, default="hard"
    clip_scale : float, default=0.5
        σ of the ``"clip"`` emission.
    feature_scale : float, default=1.0
        σ of the ``"feature"`` emission in units of the median nearest-neighbour
        distance between state templates.
    feature_history : int, default=0
        h, previous windows stacked into a ``"feature"`` observation.
    category_switch : float, default=0.0
        c, log penalty of an edge between categories (needs ``state_category`` in ``fit``).

    Attributes
    ----------
    log_start_ : ndarray of shape (n,)
    trans_ : csr_matrix of shape (n, n)
        α (probabilities); rows sum to 1.
    log_trans_ : csr_matrix of shape (n, n)
    log_trans_in_ : csr_matrix of shape (n, n)
        Transpose of ``log_trans_`` (row j: incoming edges), for the decoder.
    emission_ : ndarray of shape (n, M)
        β; rows sum to 1.
    log_emission_ : ndarray of shape (n, M)
    templates_ : ndarray of shape (n, h+1, r)
        ``"feature"`` only: each state's stacked feature template, lag 0 first.
    feature_means_ : ndarray of shape (M, r)
        ``"feature"`` only: k-means centres (candidate clusters of an observation).
    sigma_ : float
        ``"feature"`` only: σ of the emission, feature units.
    """

    _parameter_constraints = {
        "threshold": [Interval(Real, 0, 1, closed="right")],
        "start": [StrOptions({"first", "uniform"})],
        "emission": [StrOptions({"hard", "soft", "clip", "feature"})],
        "clip_scale": [Interval(Real, 0, None, closed="neither")],
        "feature_scale": [Interval(Real, 0, None, closed="neither")],
        "feature_history": [Interval(Integral, 0, None, closed="left")],
        "category_switch": [Interval(Real, 0, None, closed="left")],
    }

    def __init__(self, threshold=0.2, start="first", emission="hard", clip_scale=0.5, feature_scale=1.0,
                 feature_history=0, category_switch=0.0):
        self.threshold = threshold
        self.start = start
        self.emission = emission
        self.clip_scale = clip_scale
        self.feature_scale = feature_scale
        self.feature_history = feature_history
        self.category_switch = category_switch

    def fit(self, dist, disc, projections=None, projected_means=None, templates=None, feature_means=None,
            state_category=None):
        """Build the HMM.

        Parameters
        ----------
        dist : csr_matrix of shape (n, n)
            Normalised edge distances of the action graph (``ActionGraph.dist_``).
        disc : ndarray of shape (n, M)
            Normalised discriminants Disc_i(k) in [0, 1] of each state's own sensor
            window (``ClusterLDA.discriminant``).
        projections : ndarray of shape (n, r), optional
            LDA projection of each state's window (needed for ``emission="clip"``).
        projected_means : ndarray of shape (M, r), optional
            Projected cluster means (``emission="clip"``: candidate clusters).
        templates : ndarray of shape (n, h+1, r), optional
            Stacked weighted PCA features of each state's clip and its h natural
            predecessors, lag 0 first (needed for ``emission="feature"``).
        feature_means : ndarray of shape (M, r), optional
            k-means centres in feature space (``emission="feature"``: candidate clusters).
        state_category : ndarray of int, shape (n,), optional
            Motion category of each state (needed for ``category_switch > 0``).
        """
        self._validate_params()
        dist = sp.csr_matrix(dist, copy=True)
        disc = np.asarray(disc, float)
        n = dist.shape[0]
        if dist.shape != (n, n) or disc.ndim != 2 or len(disc) != n:
            raise ValueError(f"dist must be (n, n) and disc (n, M) with the same n, got {dist.shape} and {disc.shape}")
        if np.any(disc < -1e-12) or np.any(disc > 1 + 1e-12):
            raise ValueError("disc must hold normalised discriminants in [0, 1]")
        G = self.threshold
        counts = np.diff(dist.indptr)
        if np.any(counts == 0):
            raise ValueError(f"state {int(np.flatnonzero(counts == 0)[0])} has no outgoing edge (prune the graph first)")
        num = np.maximum(G - dist.data, 1e-3 * G)
        if self.category_switch > 0:
            if state_category is None or len(state_category) != n:
                raise ValueError(f"category_switch={self.category_switch} needs state_category of shape ({n},), got "
                                 f"{None if state_category is None else np.shape(state_category)}")
            cat = np.asarray(state_category)
            rows = np.repeat(np.arange(n), counts)
            num = num * np.where(cat[rows] != cat[dist.indices], np.exp(-self.category_switch), 1.0)
        rowsum = np.add.reduceat(num, dist.indptr[:-1])
        trans = sp.csr_matrix((num / np.repeat(rowsum, counts), dist.indices.copy(), dist.indptr.copy()), shape=(n, n))
        check_rows_sum_to_one("trans_", trans)
        em_num = np.clip(1.0 - disc, 0.0, None)
        em_sum = em_num.sum(axis=1, keepdims=True)
        # a window equidistant from all clusters (all Disc = 1) carries no information
        emission = np.where(em_sum > 0, em_num / np.where(em_sum > 0, em_sum, 1.0), 1.0 / disc.shape[1])
        check_rows_sum_to_one("emission_", emission)
        if self.start == "first":
            log_start = np.full(n, NEG_INF)
            log_start[0] = 0.0
        else:
            log_start = np.full(n, -np.log(n))
        self.trans_ = trans
        with np.errstate(divide="ignore"):
            self.log_trans_ = sp.csr_matrix((np.log(trans.data), trans.indices, trans.indptr), shape=(n, n))
            self.log_emission_ = np.log(emission)
        self.log_trans_in_ = sp.csr_matrix(self.log_trans_.T)
        self.log_trans_in_.sort_indices()
        self.emission_ = emission
        if self.emission == "clip":
            if projections is None or projected_means is None or len(projections) != n:
                raise ValueError("emission='clip' needs projections (n, r) and projected_means (M, r)")
            self.projections_ = np.asarray(projections, float)
            self.projected_means_ = np.asarray(projected_means, float)
        if self.emission == "feature":
            L = self.feature_history + 1
            if templates is None or feature_means is None or np.ndim(templates) != 3 or len(templates) != n:
                raise ValueError(f"emission='feature' needs templates of shape (n={n}, h+1={L}, r) and feature_means (M, r), "
                                 f"got {None if templates is None else np.shape(templates)}")
            templates = np.asarray(templates, float)
            if templates.shape[1] != L:
                raise ValueError(f"templates have {templates.shape[1]} lags, feature_history={self.feature_history} needs {L}")
            nn = median_nn_distance(templates)
            # identical templates everywhere would make σ = 0: fall back to the feature spread
            nn = nn if nn > 0 else float(np.sqrt(templates.reshape(n, -1).var(0).sum()) or 1.0)
            self.templates_ = templates
            self.feature_means_ = np.asarray(feature_means, float)
            self.sigma_ = self.feature_scale * nn
        self.log_start_ = log_start
        self.n_states_ = n
        self.n_clusters_ = disc.shape[1]
        return self

    def log_likelihood(self, observation, states: np.ndarray | None = None) -> np.ndarray:
        """log P(observation | state) for ``states`` (all if omitted), up to a constant.

        ``observation`` is a cluster id (hard), a probability vector (M,) (soft), an
        LDA projection (r,) (clip) or stacked window features (h+1, r) (feature), as
        :meth:`ReconstructionModel.observe` and the model's Viterbi give.
        """
        check_is_fitted(self)
        return self._log_likelihood(observation, states)

    def _log_likelihood(self, observation, states=None) -> np.ndarray:
        if self.emission == "feature":
            return self._feature_log_likelihood(observation, states)
        if self.emission == "clip":
            z = np.asarray(observation, float)
            P = self.projections_ if states is None else self.projections_[states]
            return -((P - z) ** 2).sum(axis=1) / (2.0 * self.clip_scale**2)
        if np.ndim(observation) == 0:
            k = int(observation)
            # one column gathered, not every cluster's column of the candidate rows
            return self.log_emission_[:, k].copy() if states is None else self.log_emission_[states, k]
        em = self.log_emission_ if states is None else self.log_emission_[states]
        p = np.asarray(observation, float)
        if p.shape != (self.n_clusters_,):
            raise ValueError(f"a soft observation must have shape ({self.n_clusters_},), got {p.shape}")
        lin = (self.emission_ if states is None else self.emission_[states]) @ p
        with np.errstate(divide="ignore"):
            return np.log(lin)

    def _feature_log_likelihood(self, observation, states=None) -> np.ndarray:
        """:func:`feature_log_likelihood` of the templates as ‖x‖² − 2 T·x + ‖T‖² (the decoder's hot path).

        One matrix-vector product instead of an (n, L, r) difference: the
        Viterbi scores every state per observation, and the product is several
        times faster. −2 T and the squared template norms are computed once per
        fitted template array (not stored in the artifact). Equal to the
        difference form to rounding (~1e-13 relative to the largest of ‖x‖²,
        ‖T‖²; the features are PCA-centred, so that is the scale of the distances).
        """
        T = self.templates_
        cache = getattr(self, "_feature_cache", None)
        if cache is None or cache[0] is not T:
            sq = np.einsum("nlr,nlr->nl", T, T)
            # × −2 is exact in floating point: (−2 T) @ x is −2 (T @ x) bit for bit
            cache = self._feature_cache = (T, -2.0 * T.reshape(len(T), -1), sq, sq.sum(axis=1))
        _, m2t, sq, sq_all = cache
        x = np.asarray(observation, float)
        x = x.reshape(-1, T.shape[2]) if x.ndim == 1 else x
        if x.shape != T.shape[1:]:
            raise ValueError(f"a feature observation must have shape {T.shape[1:]} (lags, features), got {x.shape}")
        flat = x.reshape(-1)
        xx = float(flat @ flat)
        if math.isfinite(xx):  # every lag observed (a NaN or inf anywhere makes ‖x‖² non-finite)
            d2 = (m2t if states is None else m2t[states]) @ flat
            d2 += sq_all if states is None else sq_all[states]
        else:  # lags not observed yet (stream start): left out for every state alike
            ok = np.isfinite(x).all(axis=1)
            xk = x[ok].reshape(-1)
            xx = float(xk @ xk)
            Tk = T[:, ok] if states is None else T[states][:, ok]
            d2 = Tk.reshape(len(Tk), -1) @ xk
            d2 *= -2.0
            d2 += sq[:, ok].sum(axis=1) if states is None else sq[states][:, ok].sum(axis=1)
        d2 += xx
        np.maximum(d2, 0.0, out=d2)  # a squared distance: no negative rounding residue
        d2 *= -1.0 / (2.0 * self.sigma_**2)
        return d2

    def observation_clusters(self, observation) -> np.ndarray:
        """Clusters an observation most likely belongs to (for the decoder's candidate states)."""
        if self.emission in ("clip", "feature"):
            if self.emission == "clip":
                d = ((self.projected_means_ - np.asarray(observation, float)) ** 2).sum(axis=1)
            else:  # the current window's features (lag 0)
                x = np.asarray(observation, float).reshape(-1, self.feature_means_.shape[1])[0]
                d = ((self.feature_means_ - x) ** 2).sum(axis=1)
            order = np.argsort(d)[:2]
            return order[d[order] <= 4.0 * d[order[0]] + 1e-12]
        if np.ndim(observation) == 0:
            return np.array([int(observation)])
        p = np.asarray(observation, float)
        order = np.argsort(-p)[:2]
        return order[p[order] >= 0.1 * p[order[0]]]

    def decode(self, observations, k: int = 1):
        """Top-k Viterbi over a whole observation sequence (eqs. 19–22), see :func:`viterbi_topk`."""
        check_is_fitted(self)
        log_obs = np.stack([self.log_likelihood(o) for o in observations])
        return viterbi_topk(self.log_start_, self.log_trans_, log_obs, k)
