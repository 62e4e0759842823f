"""Incremental windowed Viterbi with top-v paths and their blend weights (thesis §3.7.3, §3.8).

Reading of the window
---------------------
The thesis re-runs Viterbi over the last m observations whenever a new one
arrives. Its initial distribution (eq. 18, "the user starts in the first clip's
pose") only makes sense at the start of the stream, so the lattice is carried:
the scores Z_t(i) are updated once per observation (eq. 20, log space,
shifted so the best is 0), back-pointers are kept for the last m steps, and the
v best final states are backtracked over the window. That is the re-run over
the last m observations with the previous scores as the window's prior, at the
cost of one lattice step per observation. ``prior="window"`` instead re-runs
each window from the HMM's start distribution (use it with ``start="uniform"``).

Candidates
----------
For speed, ``candidate_clusters=c`` restricts the states scored for an
observation to those that have one of the observation's clusters
(``hmm.observation_clusters``) among their c most likely clusters (a beam; the
others are treated as impossible for that step). With ``None`` every state is
scored and the decode is exact Viterbi. ``max_candidates=K`` then keeps only the
K candidates with the highest emission log-likelihood for the observation (with
the ``"clip"`` emission these are the K clips nearest the window in LDA space).
With either beam, the graph successors of the previous step's v best states are
always scored too, so the tracked paths can continue. If no candidate is
reachable from the previous step, the lattice restarts over the candidates
(``restarts_`` counts it), so the decoder never gets stuck.

Lattice beam
------------
``beam_width=B`` and/or ``beam_states=S`` prune the lattice instead of the
observation: after each step only the states scoring within B (log units) of
the best, at most the S best, carry their score on (the v kept paths always
do), and the next step scores exactly their graph successors, relaxing only
their out-edges (:func:`~sparsemocap.model.hmm.max_product_forward`): O(S ×
out-degree) per step whatever the database size. This is Viterbi beam search:
a state is lost only if every good predecessor of its best path was pruned
(with every finite state kept it is exact, bit for bit). How often either beam
picks exact Viterbi's best state is measured in ``bench/results/decode.md``: on
the fitted CMU models the lattice is flat (most states within a few log units of
the best) and the observation beams miss the paths the transitions prefer over
the observation's cluster, so a beam is a speed/accuracy trade, not a free
speed-up. The first step and a restart use the observation's candidates (all
states without that beam).

Cost of a step
--------------
Per observation: the likelihood of the scored states, one gather–add–max over
their incoming edges (:func:`~sparsemocap.model.hmm.max_product_scores`), and
the back-pointers (eq. 21) of only the v·(m−1) states the backtrack visits
(:func:`~sparsemocap.model.hmm.best_predecessors`, from the scores kept for the
window). The per-cluster candidate lists, their unions and their incoming edges
are gathered once, so an observation-beam step costs O(candidates × in-degree);
the exact decode costs O(edges), never O(n²). Recomputing the few back-pointers
gives the same paths as storing all of them (tests/model/test_decode.py checks
against brute force). Each past step keeps the back-pointers found so far (the
paths of consecutive observations share most of theirs), and the newest ones of
an exact step are read off the edge values its gather–add–max just computed, so
a step usually recomputes none. On the mixed CMU model (555 states, 17 k edges)
the exact step is then about half the gather–add–max and half Python overhead
of a few dozen small numpy calls.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from .hmm import (_BLOCK_EDGES, ClipHMM, _gather_add_max, best_predecessors, csr_row_positions, max_product_forward,
                  max_product_scores)

__all__ = ["WindowedViterbi", "DecodedPaths", "select_paths", "gate_paths", "nearest_template_spacings", "top_states",
           "lagged_paths", "FixedLagDecision"]


@dataclass
class DecodedPaths:
    """The kept paths after one observation.

    Attributes
    ----------
    path_states : ndarray of shape (v, m')
        Graph states of each kept path over the window, oldest first (m' ≤ m at
        the start of the stream); row 0 is the best path.
    probabilities : ndarray of shape (v,)
        d_i, normalised over the v best paths, then over the kept ones.
    weights : ndarray of shape (v,)
        Blend weights w_i = d_i / Σ_j d_j over kept paths (eq. 23).
    log_scores : ndarray of shape (v,)
        Lattice scores Z_m of the final states (relative to the best).
    """

    path_states: np.ndarray
    probabilities: np.ndarray
    weights: np.ndarray
    log_scores: np.ndarray

    @property
    def states(self) -> np.ndarray:
        """Current state (last column) of each kept path."""
        return self.path_states[:, -1]


def top_states(z: np.ndarray, v: int) -> np.ndarray:
    """Indices of the v highest scores, best first: ``np.argsort(-z, kind="stable")[:v]`` (ties: the lowest
    index first) without sorting all n scores."""
    neg = -np.asarray(z, float)
    if v >= len(neg):
        return np.argsort(neg, kind="stable")[:v]
    cut = np.partition(neg, v - 1)[v - 1]
    cand = np.flatnonzero(neg <= cut)  # every score at least the v-th best, in index order
    return cand[np.argsort(neg[cand], kind="stable")[:v]]


def select_paths(log_scores: np.ndarray, p_threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """Which of the v best paths to keep and their weights (thesis §3.8, eq. 23).

    d_i = exp(Z_i) / Σ_j exp(Z_j) over the v best (sorted best first); path 1 is
    always kept, path i ≥ 2 while d_i ≥ p_threshold; the kept d are renormalised
    to sum to 1 and are also the weights w_i = d_i / Σ d_j.

    Returns
    -------
    keep : ndarray of int
        Indices into ``log_scores`` of kept paths.
    d : ndarray
        Normalised probabilities of the kept paths (= eq. 23 weights).
    """
    # v is a handful: plain floats cost less than a dozen numpy calls on 3-element arrays
    z = np.asarray(log_scores, float).tolist()
    top = max(z)
    p = [math.exp(x - top) for x in z]
    total = sum(p)
    p = [x / total for x in p]
    n = 1
    while n < len(p) and not p[n] < p_threshold:
        n += 1
    kept = sum(p[:n])
    return np.arange(n), np.array([x / kept for x in p[:n]])


def nearest_template_spacings(max_log_likelihood: float, feature_scale: float) -> float:
    """Distance of a ``"feature"`` observation to its nearest state template, in median neighbour spacings.

    The feature emission is log β_i(x) = −‖x − x_i‖² / (2σ²) with σ =
    ``feature_scale`` · s, s the median distance between a state's template and
    its nearest other state's (:class:`~sparsemocap.model.hmm.ClipHMM`), so

        ρ(x) = min_i ‖x − x_i‖ / s = ``feature_scale`` · √(−2 max_i log β_i(x)),

    read off the log-likelihoods the lattice step has just computed (no second
    pass over the templates).

    Parameters
    ----------
    max_log_likelihood : float
        max_i log β_i(x) over the scored states, before any category bonus (≤ 0;
        −inf or NaN when no state can emit x: then ρ = inf or NaN).
    feature_scale : float
        σ / s of the emission (``ClipHMM.feature_scale``).

    Returns
    -------
    float
        ρ(x), dimensionless (0: x is a template).
    """
    z = float(max_log_likelihood)
    if not z < 0.0:  # 0 (rounding can give +0): on a template; NaN stays NaN
        return 0.0 if z >= 0.0 else z
    return feature_scale * math.sqrt(-2.0 * z)


def gate_paths(paths: DecodedPaths, spacings: float, radius: float | None) -> DecodedPaths:
    """Confidence gate on eq. 23's blend (``ReconstructionModel(single_path_radius=ρ₀)``).

    When the observation is within ``radius`` median neighbour spacings of its
    nearest state template (ρ(x) < ρ₀, :func:`nearest_template_spacings`), the
    best path is played alone (weight 1): the observation then pins the phase,
    and eq. 23 would mix in paths at other phases. Otherwise (or with ``radius``
    None) the paths are returned unchanged, the eq. 23 blend hedging where no
    template is near.

    Parameters
    ----------
    paths : DecodedPaths
        As the Viterbi's step returns them (row 0 the best path).
    spacings : float
        ρ(x) of the step's observation (NaN: never gated).
    radius : float or None
        ρ₀ > 0; None: off.

    Returns
    -------
    DecodedPaths
        ``paths`` itself, or its best path with probability and weight 1.
    """
    if radius is None or not spacings < radius:
        return paths
    return DecodedPaths(paths.path_states[:1], np.ones(1), np.ones(1), paths.log_scores[:1])


def lagged_paths(paths: DecodedPaths, lag: int) -> DecodedPaths:
    """The kept paths read ``lag`` steps back: the decision for an earlier observation (fixed-lag smoothing).

    Eqs. 19–22 back-track each of the v best paths over the window; its state
    ``lag`` steps before the end has been scored with ``lag`` more observations
    than the state the path then ended in. Paths that pass through the same
    state there are one choice: their blend weights and probabilities add up
    (eq. 23's weights, gate included, marginalised over the last ``lag``
    steps), and the best of them keeps its score and its row, truncated.

    Parameters
    ----------
    paths : DecodedPaths
        One observation's kept paths (row 0 the best).
    lag : int
        Steps back, ≥ 0; 0 returns ``paths`` itself. A path shorter than
        ``lag + 1`` states (the stream's start) gives its oldest state.

    Returns
    -------
    DecodedPaths
        Rows in the order their lagged state first appears (row 0: the best path's).
    """
    if lag == 0:
        return paths
    if lag < 0:
        raise ValueError(f"lag must be >= 0, got {lag}")
    end = max(paths.path_states.shape[1] - lag, 1)  # columns kept
    lagged = paths.path_states[:, end - 1]
    states, first, which = np.unique(lagged, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")  # first appearance: the best path's state first
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    group = rank[which.reshape(-1)]
    weights = np.bincount(group, weights=paths.weights, minlength=len(states))
    probabilities = np.bincount(group, weights=paths.probabilities, minlength=len(states))
    rows = first[order]
    return DecodedPaths(paths.path_states[rows, :end], probabilities, weights, paths.log_scores[rows])


class FixedLagDecision:
    """Each observation's paths played ``lag`` observations late (``ReconstructionModel(decision_lag=L)``).

    The windowed Viterbi (eqs. 19–22) decides the state of observation t when
    it arrives; here that decision waits until observation t + L, and is read
    off t + L's best paths (:func:`lagged_paths`), so each played clip has
    been scored with L later observations as well. The cost is L hops of
    latency. Whatever was computed with observation t and is needed to play it
    (its features, sensed heading, stop flag; the node's message) travels
    with it as an opaque ``context``. L = 0 is the thesis: every decision is
    returned at once, unchanged.

    Parameters
    ----------
    lag : int, default=0
        L, observations; smaller than the Viterbi's window m (the paths must reach back).
    """

    def __init__(self, lag: int = 0):
        if int(lag) != lag or lag < 0:
            raise ValueError(f"decision lag must be a whole number of observations >= 0, got {lag!r}")
        self.lag = int(lag)
        self.reset()

    def reset(self) -> None:
        self._pending: deque = deque()
        self._last: DecodedPaths | None = None

    def push(self, paths: DecodedPaths, context=None) -> list[tuple[DecodedPaths, object]]:
        """Observation t's paths and context in; the (paths, context) of t − L out once t ≥ L, else nothing."""
        self._pending.append(context)
        self._last = paths
        if len(self._pending) <= self.lag:
            return []
        return [(lagged_paths(paths, self.lag), self._pending.popleft())]

    def flush(self) -> list[tuple[DecodedPaths, object]]:
        """The end of the stream: every decision still waiting, from the last paths, oldest first."""
        out = []
        while self._pending:
            out.append((lagged_paths(self._last, len(self._pending) - 1), self._pending.popleft()))
        return out


def _check_radius(hmm, radius) -> None:
    """Refuse a ``single_path_radius`` the HMM's emission gives no template distance for."""
    if radius is None:
        return
    if not radius > 0:
        raise ValueError(f"single_path_radius must be > 0 (median neighbour spacings) or None, got {radius}")
    if getattr(hmm, "emission", None) != "feature":
        raise ValueError(f"single_path_radius={radius} gates on the observation's distance to the nearest state template "
                         f"in the feature emission's space; it needs an HMM with emission='feature', got "
                         f"emission={getattr(hmm, 'emission', None)!r}")


def _any_finite(a: np.ndarray) -> bool:
    """``np.any(np.isfinite(a))``, with one reduction when the maximum is finite (the usual case)."""
    if len(a):
        top = a.max()
        if -np.inf < top < np.inf:
            return True
    return bool(np.isfinite(a).any())


class WindowedViterbi:
    """Incremental top-v windowed Viterbi over a fitted :class:`~sparsemocap.model.hmm.ClipHMM`.

    Generic over the emission: it only calls ``hmm._log_likelihood(observation,
    states)`` (``states=None``: all) and, with ``candidate_clusters``,
    ``hmm.observation_clusters(observation)`` and ``hmm.log_emission_``.

    Parameters
    ----------
    hmm : ClipHMM
        Fitted.
    window : int, default=3
        m, observations per window.
    n_paths : int, default=3
        v, best final states kept.
    p_threshold : float, default=0.2
    category_bonus : float, default=0.0
        Log bonus added to Z of states of the category passed to :meth:`push`
        (thesis §3.9).
    state_category : ndarray of shape (n,), optional
        Category index per state (needed for the bonus).
    candidate_clusters : int or None, default=None
        Beam (module notes); ``None`` scores every state.
    prior : {"carry", "window"}, default="carry"
    max_candidates : int or None, default=None
        Beam (module notes): at most this many states (plus the kept paths'
        successors) scored per observation.
    beam_width : float or None, default=None
        Lattice beam (module notes), log units: states scoring more than this
        below the step's best do not propagate.
    beam_states : int or None, default=None
        Lattice beam: at most this many best states propagate.
    single_path_radius : float or None, default=None
        ρ₀ > 0 (``emission="feature"`` only): when the observation is within ρ₀
        median neighbour spacings of the nearest template among the states the
        step scored (all of them without a beam), the best path is played alone
        (:func:`gate_paths`); None: eq. 23 always.

    Attributes
    ----------
    n_steps_ : int
        Observations pushed since :meth:`reset`.
    restarts_ : int
        Steps where no candidate was reachable and the lattice restarted.
    scored_states_ : int
        States scored (likelihood and max-product) since :meth:`reset`; divided
        by ``n_steps_`` the beam's width.
    scored_edges_ : int
        Incoming edges relaxed since :meth:`reset`.
    nearest_spacings_ : float
        With ``single_path_radius``: ρ(x) of the last observation
        (:func:`nearest_template_spacings`); NaN before the first or without it.
    single_path_steps_ : int
        Observations since :meth:`reset` whose best path was played alone.
    """

    def __init__(self, hmm: ClipHMM, window=3, n_paths=3, p_threshold=0.2, category_bonus=0.0,
                 state_category=None, candidate_clusters=None, prior="carry", max_candidates=None,
                 beam_width=None, beam_states=None, single_path_radius=None):
        if window < 1 or n_paths < 1:
            raise ValueError(f"window and n_paths must be >= 1, got window={window}, n_paths={n_paths}")
        if not 0 <= p_threshold <= 1:
            raise ValueError(f"p_threshold must be in [0, 1], got {p_threshold}")
        if prior not in ("carry", "window"):
            raise ValueError(f"prior must be 'carry' or 'window', got {prior!r}")
        if prior == "window" and hmm.start == "first":
            raise ValueError("prior='window' restarts every window from the HMM's start distribution; "
                             "with start='first' every window would begin at the first clip: use start='uniform'")
        if category_bonus and state_category is None:
            raise ValueError("category_bonus needs state_category")
        _check_radius(hmm, single_path_radius)
        self.hmm = hmm
        self.single_path_radius = single_path_radius
        self.window = window
        self.n_paths = n_paths
        self.p_threshold = p_threshold
        self.category_bonus = category_bonus
        self.state_category = None if state_category is None else np.asarray(state_category)
        self.candidate_clusters = candidate_clusters
        self.prior = prior
        if max_candidates is not None and max_candidates < 1:
            raise ValueError(f"max_candidates must be >= 1 or None, got {max_candidates}")
        self.max_candidates = max_candidates
        if beam_width is not None and not beam_width >= 0:
            raise ValueError(f"beam_width must be >= 0 (log units) or None, got {beam_width}")
        if beam_states is not None and beam_states < 1:
            raise ValueError(f"beam_states must be >= 1 or None, got {beam_states}")
        self.beam_width = beam_width
        self.beam_states = beam_states
        self._lattice = beam_width is not None or beam_states is not None
        n = hmm.n_states_
        if candidate_clusters is not None:
            c = max(1, min(int(candidate_clusters), hmm.n_clusters_))
            top = np.argsort(-hmm.log_emission_, axis=1)[:, :c]
            self._cands = [np.flatnonzero((top == k).any(axis=1)) for k in range(hmm.n_clusters_)]
        else:
            self._cands = None
        self._union: dict = {}  # candidate states of a set of clusters, built on first use
        self._in_edges: dict = {}  # id(candidate list) -> (list, [(in-edge sources, log α, starts, counts)], order)
        self._trans_in = hmm.log_trans_in_
        self._succ_ptr, self._succ_idx = hmm.log_trans_.indptr, hmm.log_trans_.indices
        self._in_count = np.diff(self._trans_in.indptr)
        self._out_count = np.diff(self._succ_ptr)
        self._all = np.arange(n)
        self._z = np.full(n, -np.inf)
        self._scratch = np.full(n, -np.inf)  # dense scores of one past step, for its back-pointers
        self._member = np.zeros(n, dtype=bool)
        self._edge_buf = np.empty(self._trans_in.nnz)
        # every state has an incoming edge and the edges fit one pass: the exact step is take, add, reduceat
        # (what max_product_scores does then, without re-deriving the row counts per step)
        self._one_pass = bool(self._in_count.all()) and self._trans_in.nnz <= 2 * _BLOCK_EDGES
        if self._one_pass:  # platform-int sources: np.take would convert the CSR's int32 ones at every step
            self._in_src = self._trans_in.indices.astype(np.intp)
            self._in_starts = self._trans_in.indptr[:-1].astype(np.intp)
            self._in_ptr = self._trans_in.indptr.tolist()
        self.reset()

    def reset(self) -> None:
        """Forget the stream: the next observation starts from the HMM's start distribution."""
        self._z.fill(-np.inf)
        self._z_idx = None  # states holding finite scores in _z (None: none)
        # one entry per lattice step after the first: (previous step's states, their
        # scores, whether this step restarted, back-pointers found so far {state: predecessor})
        # — enough to recompute back-pointers; the next steps' backtracks reuse the found ones
        self._history: deque = deque(maxlen=max(self.window - 1, 0))
        self._obs: deque = deque(maxlen=self.window)
        self._cats: deque = deque(maxlen=self.window)
        self.n_steps_ = 0
        self.restarts_ = 0
        self.scored_states_ = 0
        self.scored_edges_ = 0
        self._prev_top = None
        self._carried = None  # lattice beam: (states, scores) that propagate to the next step
        self._edges_fresh = False  # _edge_buf holds the last step's z_prev[x] + log α_xj of every edge
        self._ll_top = -np.inf  # single_path_radius: the last step's best log-likelihood, before any bonus
        self.nearest_spacings_ = math.nan
        self.single_path_steps_ = 0

    def _candidates(self, observation) -> np.ndarray | None:
        """Sorted candidate states of an observation; None for all states."""
        if self._cands is None:
            return None
        ks = self.hmm.observation_clusters(observation)
        key = tuple(sorted({int(k) for k in ks}))
        cand = self._cands[key[0]] if len(key) == 1 else self._union.get(key)
        if cand is None:
            cand = self._union[key] = np.unique(np.concatenate([self._cands[k] for k in key]))
        if self.max_candidates is None and not self._lattice and id(cand) not in self._in_edges:
            self._in_edges_of(cand, key)
        return cand

    def _in_edges_of(self, cand: np.ndarray, key: tuple) -> None:
        """Gather once the incoming edges of each cluster's candidate list (O(its in-degree) memory).

        A union of disjoint lists (one cluster per state, ``candidate_clusters=1``)
        reuses its clusters' gathers and a permutation into the union's sorted order;
        overlapping unions are not gathered (up to M² of them would each hold a
        share of all edges) and take the generic path.
        """
        T = self._trans_in
        for k in key:
            lst = self._cands[k]
            if id(lst) not in self._in_edges:
                pos, starts, counts = csr_row_positions(T.indptr, lst)
                self._in_edges[id(lst)] = (lst, [(np.take(T.indices, pos), np.take(T.data, pos), starts, counts)], None)
        if len(key) > 1:
            sizes = sum(len(self._cands[k]) for k in key)
            if sizes == len(cand):  # disjoint
                order = np.argsort(np.concatenate([self._cands[k] for k in key]), kind="stable")
                parts = [self._in_edges[id(self._cands[k])][1][0] for k in key]
                self._in_edges[id(cand)] = (cand, parts, order)
            else:
                self._in_edges[id(cand)] = None  # checked once: not gathered

    def _scores_of(self, cand: np.ndarray) -> np.ndarray | None:
        """:func:`max_product_scores` of a candidate list from its gathered in-edges (None if not gathered)."""
        pre = self._in_edges.get(id(cand))
        if pre is None or pre[0] is not cand:
            return None
        _, parts, order = pre
        bests = []
        for idx, data, starts, counts in parts:
            bests.append(_gather_add_max(self._z, idx, data, starts, counts))
        return bests[0] if order is None else np.concatenate(bests)[order]

    def _bonus(self, states: np.ndarray, category) -> np.ndarray | float:
        if category is None or not self.category_bonus:
            return 0.0
        return np.where(self.state_category[states] == category, self.category_bonus, 0.0)

    def _successors_not_in(self, states: np.ndarray, cand: np.ndarray) -> np.ndarray:
        """Sorted graph successors of ``states`` that are not in ``cand``."""
        pos, _, _ = csr_row_positions(self._succ_ptr, states)
        nb = self._succ_idx[pos]
        member = self._member
        member[cand] = True
        new = nb[~member[nb]]
        member[cand] = False
        return np.unique(new)

    def _observation_candidates(self, observation):
        """States the observation's beam scores (all without one), their log-likelihoods, and all states' (or None)."""
        hmm = self.hmm
        cand = self._candidates(observation)
        ll_all = None
        if cand is None:
            cand = self._all
            ll = ll_all = hmm._log_likelihood(observation, None)
        else:
            ll = hmm._log_likelihood(observation, cand)
        K = self.max_candidates
        if K is not None and len(cand) > K:
            keep = np.sort(np.argpartition(-ll, K - 1)[:K])
            cand, ll = cand[keep], ll[keep]
        return cand, ll, ll_all

    def _prune(self, z_c: np.ndarray) -> np.ndarray:
        """Lattice beam: which of this step's states carry their score to the next step (bool mask)."""
        keep = np.isfinite(z_c) if self.beam_width is None else z_c >= -self.beam_width  # the best is 0
        K = self.beam_states
        if K is not None and len(z_c) > K:
            kth = np.partition(z_c, len(z_c) - K)[len(z_c) - K]
            keep &= z_c >= kth
        v = min(self.n_paths, len(z_c))
        vth = np.partition(z_c, len(z_c) - v)[len(z_c) - v]
        return keep | ((z_c >= vth) & np.isfinite(z_c))  # the v kept paths always continue

    def _step(self, observation, category, first: bool):
        """One lattice step.

        Returns (states scored, their scores, restarted, (states, scores) carried to the next step).
        """
        hmm = self.hmm
        self._edges_fresh = False
        lattice = self._lattice and not first
        if lattice:
            src, zsrc = self._carried
            cand, best = max_product_forward(src, zsrc, hmm.log_trans_, self._scratch)
            self.scored_edges_ += int(self._out_count[src].sum())
            ll = hmm._log_likelihood(observation, cand) if len(cand) else np.zeros(0)
        else:
            cand, ll, ll_all = self._observation_candidates(observation)
            # a candidate list of one cluster has its incoming edges gathered once (_in_edges_of)
            base, extra, order = cand, None, None
            if (self._cands is not None or self.max_candidates is not None) and not first \
                    and self._prev_top is not None and len(self._prev_top):
                # a beam must let the kept paths continue: add their successors in the graph
                extra = self._successors_not_in(self._prev_top, cand)
                if len(extra):
                    ll_x = ll_all[extra] if ll_all is not None else hmm._log_likelihood(observation, extra)
                    merged = np.concatenate([cand, extra])
                    order = np.argsort(merged, kind="stable")
                    cand, ll = merged[order], np.concatenate([ll, ll_x])[order]
        self.scored_states_ += len(cand)
        if self.single_path_radius is not None:
            self._ll_top = ll.max() if len(ll) else -np.inf
        if not _any_finite(ll):
            ll = np.zeros(len(cand))  # an observation no candidate can emit carries no information
        if category is not None and self.category_bonus:
            ll = ll + self._bonus(cand, category)
        restarted = first
        if first:
            z_c = hmm.log_start_[cand] + ll
        elif lattice:
            z_c = best + ll
        else:
            every = cand is self._all
            best = None if every else self._scores_of(base)
            if best is not None:
                # the successors added to the gathered list: scored apart, merged in sorted order
                if order is not None:
                    best = np.concatenate([best, max_product_scores(self._z, self._trans_in, extra)])[order]
            elif every and self._one_pass:
                best = self._scores_all()
            else:
                best = max_product_scores(self._z, self._trans_in, None if every else cand,
                                          out=self._edge_buf if every else None)
            self.scored_edges_ += len(self._edge_buf) if every else int(self._in_count[cand].sum())
            z_c = best + ll
        top = z_c.max() if len(z_c) else -np.inf
        if not (-np.inf < top < np.inf) and not _any_finite(z_c):
            # nothing reachable (or the start state is no candidate): restart here
            if not first or hmm.start == "first":
                self.restarts_ += 1
            if lattice:  # over the observation's own candidates, not the unreachable successors
                cand, ll, _ = self._observation_candidates(observation)
                self.scored_states_ += len(cand)
                if self.single_path_radius is not None:
                    self._ll_top = ll.max() if len(ll) else -np.inf
                if not np.any(np.isfinite(ll)):
                    ll = np.zeros(len(cand))
                ll = ll + self._bonus(cand, category)
            z_c = ll.copy()
            restarted = True
            top = np.max(z_c)
        z_c = z_c - top
        if self._lattice:
            keep = self._prune(z_c)
            self._carried = (cand[keep], z_c[keep])
            return cand, z_c, restarted, self._carried
        if cand is self._all:
            self._z[:] = z_c
        else:
            if self._z_idx is self._all:
                self._z.fill(-np.inf)
            elif self._z_idx is not None:
                self._z[self._z_idx] = -np.inf
            self._z[cand] = z_c
        self._z_idx = cand
        return cand, z_c, restarted, (cand, z_c)

    def _scores_all(self) -> np.ndarray:
        """:func:`max_product_scores` of every state from ``_z`` (``_one_pass`` only): same sums, same maxima."""
        # mode="wrap" (the indices are in range anyway): with mode="raise" numpy buffers ``out``
        vals = np.take(self._z, self._in_src, out=self._edge_buf, mode="wrap")
        vals += self._trans_in.data
        self._edges_fresh = True
        return np.maximum.reduceat(vals, self._in_starts)

    def _fresh_predecessors(self, targets: list) -> list:
        """:func:`best_predecessors` of the last step from the edge values :meth:`_scores_all` left in ``_edge_buf``.

        The same sums, the same first maximum (the lowest predecessor index), without recomputing them.
        """
        ptr, src, vals = self._in_ptr, self._in_src, self._edge_buf
        out = []
        for j in targets:
            a = ptr[j]
            k = a + int(vals[a : ptr[j + 1]].argmax())  # every state has an incoming edge (_one_pass)
            out.append(int(src[k]) if vals[k] > -np.inf else -1)
        return out

    def _clear(self) -> None:
        self._z.fill(-np.inf)
        self._z_idx = None
        self._history.clear()

    def push(self, observation, category=None) -> DecodedPaths:
        """Add one observation and decode the window.

        Parameters
        ----------
        observation : int or ndarray
            Cluster id (hard emissions), p(k | window) (soft), the window's LDA
            projection (clip) or what the HMM's emission takes, as
            ``ReconstructionModel.observe`` gives.
        category : int, optional
            Category index whose states get ``category_bonus`` this step.
        """
        self._obs.append(observation)
        self._cats.append(category)
        if self.prior == "window":
            self._prev_top = None
            self._clear()
            for t, (o, c) in enumerate(zip(self._obs, self._cats)):
                cand, z_c, restarted, carried = self._step(o, c, first=(t == 0))
                if t > 0:
                    self._history.append((*prev, restarted, {}))
                prev = carried
        else:
            cand, z_c, restarted, carried = self._step(observation, category, first=(self.n_steps_ == 0))
            if self.n_steps_ > 0:
                self._history.append((*self._prev_carried, restarted, {}))
            self._prev_carried = carried
        self.n_steps_ += 1
        v = min(self.n_paths, int(np.count_nonzero(np.isfinite(z_c))))
        top = top_states(z_c, v)
        final = cand[top]
        self._prev_top = final if self.prior == "carry" else None
        paths = self._backtrack(final)
        scores = z_c[top]
        keep, d = select_paths(scores, self.p_threshold)
        n = len(keep)  # the kept paths are the best n
        out = DecodedPaths(paths[:n], d, d.copy(), scores[:n])
        return out if self.single_path_radius is None else self._gate(out)

    def _gate(self, paths: DecodedPaths) -> DecodedPaths:
        """:func:`gate_paths` at the last step's nearest-template distance (``single_path_radius``)."""
        self.nearest_spacings_ = nearest_template_spacings(self._ll_top, self.hmm.feature_scale)
        gated = gate_paths(paths, self.nearest_spacings_, self.single_path_radius)
        self.single_path_steps_ += gated is not paths
        return gated

    def _backtrack(self, final: np.ndarray) -> np.ndarray:
        """Paths (v, m') ending in ``final``, oldest first.

        Back-pointers (eq. 21) are recomputed from the kept scores of each past
        step for the visited states only, once per step and state (the paths of
        consecutive observations share most of theirs); a restart leaves no
        pointer, and the path then repeats its oldest known state.
        """
        hist = self._history
        cur = np.asarray(final).tolist()
        cols = [cur]  # newest first; the paths are a handful of states per step, so plain lists
        alive = [True] * len(cur)
        for s in range(len(hist) - 1, -1, -1):
            prev_cand, prev_z, restarted, found = hist[s]
            if restarted:
                alive = [False] * len(cur)
                cols.append(cur)
                continue
            missing = [j for j in dict.fromkeys(cur) if j not in found]
            if missing and s == len(hist) - 1 and self._edges_fresh:  # the step just made: its edge values are at hand
                found.update(zip(missing, self._fresh_predecessors(missing)))
            elif missing:
                if prev_cand is self._all:  # scores of every state: already dense
                    p = best_predecessors(prev_z, self._trans_in, missing)
                else:
                    z = self._scratch
                    z[prev_cand] = prev_z
                    p = best_predecessors(z, self._trans_in, missing)
                    z[prev_cand] = -np.inf
                found.update(zip(missing, p.tolist()))
            nxt = []
            for i, j in enumerate(cur):
                p = found[j]
                alive[i] = alive[i] and p >= 0
                nxt.append(p if alive[i] else j)
            cur = nxt
            cols.append(cur)
        paths = np.array(cols[::-1], dtype=np.int64).T.copy()
        return paths
