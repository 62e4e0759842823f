"""Windowed Viterbi whose paths may also jump: a robust transition model (``ReconstructionModel(transition_jump=ε)``).

Why
---
The action graph only links clips whose ends meet (§3.6), so a decoded path
can move only along its edges. When the performer does something the database
holds only in pieces (on the training data: a time block of a one-trial motion
held out, ``selection.single_trial: blocks``), the nearest clip is often not
reachable from the current one, and the lattice keeps a path of worse clips
that are reachable; a nearest-window retrieval (the KNN and PCA baselines) is
not bound that way. Measured on the validation folds of ``config/eval.yaml``
(training data, seed 3; docs/results.md): the single-motion models' pooled
validation error of ``feature-aligned`` is 0.586 against KNN's 0.568, most of
it on such blocks (baseball block 3 22.0 vs 19.1 cm, free throw block 3 17.6 vs
14.7 cm), while on the re-performance folds ours leads.

Model
-----
Each step of a path is either a graph edge, with probability (1 − ε)·α_ij
(eq. 16 scaled), or a jump to any state, with probability ε / n (n states).
Viterbi over paths with that latent route choice scores

    Z_t(j) = log β_j(o_t) + max( max_i [Z_{t−1}(i) + log α_ij] + log(1 − ε),  max_i Z_{t−1}(i) + log(ε / n) ),

the eq. 20 recursion with a floor: the jump term is one maximum over the
previous scores, so a step costs the same O(edges) as without it — the sparse
transition matrix is never densified. A path that follows natural successors
and edges is kept as before whenever the observation supports it (an edge costs
log(1 − ε), a jump log(ε / n), several log units more); it leaves the graph only
when the emission gains more than that. ε → 0 is the thesis's lattice; ε → 1
forgets the previous step (a per-window nearest-template retrieval with the
v-path blend). This is a change of the HMM, not post-processing: the baselines
have no transition model to relax.

Back-pointers (eq. 21) follow the same route choice: the predecessor of j is
its best graph predecessor when the edge term wins (ties go to the edge),
else the best state of the previous step.

Pruning without loss
--------------------
The jump route is a floor under every state's score, so a previous state i
can win an edge route only if Z_{t−1}(i) + max_j log α_ij + log(1 − ε) reaches
the floor max Z_{t−1} + log(ε / n). Every other state's out-edges are skipped
(:func:`jump_scores` with ``log_trans``): the states within about log(n / ε) of
the best (less their best edge's log α) relax their out-edges
(:func:`~sparsemocap.model.hmm.max_product_forward`), the rest of the lattice
gets the floor. The scores, and so the paths, are
identical to relaxing every edge (the same sums, and a skipped route never
exceeds the floor); the step costs O(n) plus the kept states' out-edges instead
of O(edges), which is what keeps a 100,000-clip database real-time
(bench/results/decode.md).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from .decode import DecodedPaths, _check_radius, gate_paths, nearest_template_spacings, select_paths, top_states
from .hmm import ClipHMM, max_product_forward, max_product_scores

__all__ = ["JumpViterbi", "jump_scores"]


def jump_scores(z_prev: np.ndarray, log_trans_in, epsilon: float, log_trans=None, out_max: np.ndarray | None = None,
                scratch: np.ndarray | None = None) -> tuple[np.ndarray, float, int]:
    """The max-product of one step with jumps: per target state the better of the edge and the jump route.

    Parameters
    ----------
    z_prev : ndarray of shape (n,)
        Previous step's log scores (-inf: impossible).
    log_trans_in : csr_matrix of shape (n, n)
        Row j holds log α_ij of the edges into j (``ClipHMM.log_trans_in_``).
    epsilon : float
        ε in (0, 1), jump probability per step.
    log_trans : csr_matrix of shape (n, n), optional
        Row i holds log α_ij of the edges out of i (``ClipHMM.log_trans_``). Given,
        only the out-edges of states that can reach the jump floor are relaxed
        (module notes) when they are fewer than a quarter of the edges (the
        forward kernel costs about three times the pulled one per edge); the
        result is the same bit for bit.
    out_max : ndarray of shape (n,), optional
        max_j log α_ij of each row of ``log_trans`` (a tighter bound than log α ≤ 0).
    scratch : ndarray of shape (n,), optional
        All -inf, as :func:`~sparsemocap.model.hmm.max_product_forward`'s.

    Returns
    -------
    best : ndarray of shape (n,)
        max(max_i [z_prev(i) + log α_ij] + log(1 − ε), max_i z_prev(i) + log(ε / n)).
    jump : float
        The jump route's score, max_i z_prev(i) + log(ε / n).
    edges : int
        Edges relaxed.
    """
    n = len(z_prev)
    stay = np.log1p(-epsilon)
    jump = float(np.max(z_prev)) + np.log(epsilon) - np.log(n)
    if log_trans is not None:
        # (z_i + log α_ij) + log(1 − ε) ≤ (z_i + max_j log α_ij) + log(1 − ε) in floating point too (rounding is
        # monotone), so a state below the floor by that bound wins no route
        bound = z_prev if out_max is None else z_prev + out_max
        src = np.flatnonzero(bound + stay >= jump)
        ptr = log_trans.indptr
        relaxed = int((ptr[src + 1] - ptr[src]).sum())
        if 4 * relaxed < log_trans.nnz:
            best = np.full(n, jump)
            targets, edge = max_product_forward(src, z_prev[src], log_trans, scratch)
            best[targets] = np.maximum(edge + stay, jump)
            return best, jump, relaxed
    edge = max_product_scores(z_prev, log_trans_in, None) + stay
    return np.maximum(edge, jump), jump, log_trans_in.nnz


class JumpViterbi:
    """Exact incremental top-v windowed Viterbi with jumps (module notes), the decoder of ``transition_jump``.

    The same interface and window reading as :class:`~sparsemocap.model.decode.WindowedViterbi`
    with ``prior="carry"`` and every state scored (no beam): the scores are carried
    from observation to observation, the v best final states are backtracked over
    the last m observations, and :func:`~sparsemocap.model.decode.select_paths`
    keeps paths and gives their eq. 23 weights.

    Parameters
    ----------
    hmm : ClipHMM
        Fitted.
    epsilon : float
        ε in (0, 1), jump probability per observation.
    window, n_paths, p_threshold, category_bonus, state_category, single_path_radius :
        As :class:`~sparsemocap.model.decode.WindowedViterbi` (every state is scored, so
        ``single_path_radius`` gates on the observation's nearest template of all).
    prune : bool, default=True
        Relax only the out-edges of states that can beat the jump floor (module
        notes); False relaxes every edge each step, the same scores and paths
        (kept for the benchmark and the tests that compare the two). A plain
        attribute, read at every step.

    Attributes
    ----------
    n_steps_, restarts_, scored_states_, scored_edges_, single_path_steps_ : int
        As :class:`~sparsemocap.model.decode.WindowedViterbi` (a restart happens only
        when no state is possible at the first step).
    nearest_spacings_ : float
        As :class:`~sparsemocap.model.decode.WindowedViterbi`.
    jumps_ : int
        Steps whose best state was entered by a jump.
    """

    def __init__(self, hmm: ClipHMM, epsilon: float, window: int = 3, n_paths: int = 3, p_threshold: float = 0.2,
                 category_bonus: float = 0.0, state_category=None, single_path_radius=None, prune: bool = True):
        if not 0 < epsilon < 1:
            raise ValueError(f"epsilon (transition_jump) must be in (0, 1), got {epsilon}")
        if window < 1 or n_paths < 1:
            raise ValueError(f"window and n_paths must be >= 1, got window={window}, n_paths={n_paths}")
        if not 0 <= p_threshold <= 1:
            raise ValueError(f"p_threshold must be in [0, 1], got {p_threshold}")
        if category_bonus and state_category is None:
            raise ValueError("category_bonus needs state_category")
        _check_radius(hmm, single_path_radius)
        self.hmm = hmm
        self.single_path_radius = single_path_radius
        self.epsilon = float(epsilon)
        self.window = window
        self.n_paths = n_paths
        self.p_threshold = p_threshold
        self.category_bonus = category_bonus
        self.state_category = None if state_category is None else np.asarray(state_category)
        self._trans_in = hmm.log_trans_in_
        self.prune = bool(prune)
        self._trans_out = hmm.log_trans_
        # each state's best out-edge (-inf for a state without one: it relaxes nothing either way)
        self._out_max = np.full(hmm.n_states_, -np.inf)
        lt = hmm.log_trans_
        np.maximum.at(self._out_max, np.repeat(np.arange(hmm.n_states_), np.diff(lt.indptr)), lt.data)
        self._scratch = np.full(hmm.n_states_, -np.inf)  # max_product_forward's, kept all -inf between steps
        self._log_stay = float(np.log1p(-self.epsilon))
        self._log_jump = float(np.log(self.epsilon) - np.log(hmm.n_states_))
        self.reset()

    def reset(self) -> None:
        """Forget the stream: the next observation starts from the HMM's start distribution."""
        self._z = None
        # previous steps, oldest first: (scores, jump target, jump route score, {state: predecessor} found so far);
        # a step's scores never change, so a state's predecessor there is found once, not at every backtrack
        self._history: deque = deque(maxlen=max(self.window - 1, 0))
        self.n_steps_ = 0
        self.restarts_ = 0
        self.scored_states_ = 0
        self.scored_edges_ = 0
        self.jumps_ = 0
        self.nearest_spacings_ = float("nan")
        self.single_path_steps_ = 0

    def _log_likelihood(self, observation, category) -> np.ndarray:
        ll = np.asarray(self.hmm._log_likelihood(observation, None), float)
        if self.single_path_radius is not None:  # the nearest template, from the emission just computed
            self.nearest_spacings_ = nearest_template_spacings(ll.max(), self.hmm.feature_scale)
        if not np.any(np.isfinite(ll)):
            ll = np.zeros(len(ll))  # an observation no state can emit carries no information
        if category is not None and self.category_bonus:
            ll = ll + np.where(self.state_category == category, self.category_bonus, 0.0)
        return ll

    def push(self, observation, category=None) -> DecodedPaths:
        """Add one observation and decode the window (as ``WindowedViterbi.push``)."""
        ll = self._log_likelihood(observation, category)
        n = len(ll)
        self.scored_states_ += n
        if self._z is None:
            z = self.hmm.log_start_ + ll
            if not np.any(np.isfinite(z)):
                if self.hmm.start == "first":
                    self.restarts_ += 1
                z = ll.copy()
        else:
            out = self._trans_out if self.prune else None
            best, jump, relaxed = jump_scores(self._z, self._trans_in, self.epsilon, out, self._out_max, self._scratch)
            self.scored_edges_ += relaxed
            z = best + ll
            if self._edge_predecessor(self._z, int(np.argmax(z)))[1] < jump:  # the best state was entered by a jump
                self.jumps_ += 1
            self._history.append((self._z, int(np.argmax(self._z)), float(np.max(self._z)) + self._log_jump, {}))
        z = z - np.max(z)
        self._z = z
        self.n_steps_ += 1
        v = min(self.n_paths, int(np.isfinite(z).sum()))
        top = top_states(z, v)
        paths = self._backtrack(top)
        scores = z[top]
        keep, d = select_paths(scores, self.p_threshold)
        out = DecodedPaths(paths[keep], d, d.copy(), scores[keep])
        if self.single_path_radius is None:
            return out
        gated = gate_paths(out, self.nearest_spacings_, self.single_path_radius)
        self.single_path_steps_ += gated is not out
        return gated

    def _predecessor(self, step: tuple, j: int) -> int:
        """State j's predecessor at ``step`` (an entry of the history): its best graph predecessor when that
        edge route scores at least the jump route (ties: the edge), else the jump's target."""
        z_prev, jump_to, jump, found = step
        if j not in found:
            p, e = self._edge_predecessor(z_prev, j)
            found[j] = p if (p >= 0 and e >= jump) else jump_to
        return found[j]

    def _edge_predecessor(self, z_prev: np.ndarray, j: int) -> tuple[int, float]:
        """Best graph predecessor of j and its route score z(i) + log α_ij + log(1 − ε); (-1, -inf) if none."""
        T = self._trans_in
        a, b = T.indptr[j], T.indptr[j + 1]
        if a == b:
            return -1, -np.inf
        vals = z_prev[T.indices[a:b]] + T.data[a:b]
        k = int(np.argmax(vals))  # first maximum: the lowest predecessor index, as best_predecessors
        return int(T.indices[a + k]), float(vals[k]) + self._log_stay

    def _backtrack(self, final: np.ndarray) -> np.ndarray:
        """Paths (v, m') ending in ``final``, oldest first, following each step's winning route."""
        hist = list(self._history)
        paths = np.empty((len(final), len(hist) + 1), dtype=np.int64)
        for r, j in enumerate(final.tolist()):
            row = [j]
            for step in reversed(hist):
                row.append(self._predecessor(step, row[-1]))
            paths[r] = row[::-1]
        return paths

