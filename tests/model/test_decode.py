import numpy as np
import scipy.sparse as sp
from synth import random_hmm as _random_hmm

from sparsemocap.model.decode import WindowedViterbi, select_paths
from sparsemocap.model.hmm import (ClipHMM, best_predecessors, csr_row_positions, max_product_forward, max_product_scores,
                                   max_product_step, viterbi_topk)


def test_select_paths_by_hand():
    # d over the v best = (0.5, 0.3, 0.15, 0.05): keep 1, 2; stop at 0.15 < 0.2
    keep, d = select_paths(np.log([0.5, 0.3, 0.15, 0.05]), 0.2)
    assert list(keep) == [0, 1]
    np.testing.assert_allclose(d, [0.625, 0.375])
    keep, d = select_paths(np.log([0.9, 0.1]), 0.2)
    assert list(keep) == [0] and d[0] == 1.0


def test_windowed_carry_equals_full_viterbi_over_history():
    hmm = _random_hmm()
    rng = np.random.default_rng(9)
    obs = rng.integers(0, 3, 7)
    dec = WindowedViterbi(hmm, window=3, n_paths=8, p_threshold=0.0)
    for t, o in enumerate(obs):
        out = dec.push(int(o))
        log_obs = np.stack([hmm.log_likelihood(int(x)) for x in obs[: t + 1]])
        states, paths, logp = viterbi_topk(hmm.log_start_, hmm.log_trans_, log_obs, k=8)
        m = min(3, t + 1)
        np.testing.assert_array_equal(out.path_states, paths[:, -m:])
        p = np.exp(logp - logp.max())
        np.testing.assert_allclose(out.probabilities, p / p.sum())
        np.testing.assert_allclose(out.weights.sum(), 1.0)


def test_window_prior_equals_viterbi_on_last_m():
    hmm = _random_hmm(seed=10)
    obs = [0, 2, 1, 1, 0, 2]
    dec = WindowedViterbi(hmm, window=3, n_paths=2, p_threshold=0.0, prior="window")
    for t, o in enumerate(obs):
        out = dec.push(o)
        last = obs[max(0, t - 2): t + 1]
        log_obs = np.stack([hmm.log_likelihood(x) for x in last])
        states, paths, _ = viterbi_topk(hmm.log_start_, hmm.log_trans_, log_obs, k=2)
        np.testing.assert_array_equal(out.path_states, paths)


def test_candidate_beam_only_scores_candidates_and_bonus_moves_the_best():
    hmm = _random_hmm(n=12, seed=11)
    dec = WindowedViterbi(hmm, window=3, n_paths=3, p_threshold=0.0, candidate_clusters=1)
    top1 = np.argmax(hmm.log_emission_, axis=1)
    prev = None
    for o in [0, 1, 2, 0]:
        out = dec.push(o)
        allowed = set(np.flatnonzero(top1 == o))
        if prev is not None:  # plus the graph successors of the previous best states
            allowed |= set(hmm.trans_[prev].nonzero()[1])
        assert set(out.states) <= allowed
        prev = out.states
    cats = np.arange(12) % 2
    plain = WindowedViterbi(hmm, n_paths=1).push(0).states[0]
    other = 1 - cats[plain]
    bonus = WindowedViterbi(hmm, n_paths=1, category_bonus=50.0, state_category=cats).push(0, category=other)
    assert cats[bonus.states[0]] == other


def test_max_candidates_keeps_the_most_likely_states():
    hmm = _random_hmm(n=12, seed=12)
    dec = WindowedViterbi(hmm, window=2, n_paths=12, p_threshold=0.0, max_candidates=4)
    out = dec.push(1)
    top4 = np.argsort(-hmm.log_emission_[:, 1])[:4]
    assert set(out.states) <= set(top4) and len(out.states) <= 4


def _dense_max_product(z_prev, log_trans_in, targets):
    """max_x (log α_xj + Z(x)) and the lowest argmax x, from the dense matrix (the definition)."""
    A = np.full(log_trans_in.shape, -np.inf)
    r, c = log_trans_in.nonzero()
    A[r, c] = np.asarray(log_trans_in[r, c]).ravel()
    vals = A[targets] + z_prev[None, :]
    best = vals.max(axis=1)
    arg = np.where(np.isfinite(best), vals.argmax(axis=1), -1)
    return best, arg


def test_max_product_kernels_equal_the_dense_definition():
    rng = np.random.default_rng(13)
    n = 40
    A = rng.random((n, n)) < 0.15
    A[5] = False  # a state without predecessors
    r, c = np.nonzero(A)
    # few distinct values make ties; the lowest predecessor index must win them
    T_in = sp.csr_matrix((np.log(rng.integers(1, 4, len(r)) / 4.0), (r, c)), shape=(n, n))
    T_in.sort_indices()
    z = np.log(rng.integers(1, 4, n) / 4.0)
    z[rng.random(n) < 0.3] = -np.inf
    for targets in (np.arange(n), np.array([5, 3, 3, 39]), np.sort(rng.choice(n, 25, replace=False))):
        want_best, want_arg = _dense_max_product(z, T_in, targets)
        best, pred = max_product_step(z, T_in, targets)
        np.testing.assert_array_equal(best, want_best)
        np.testing.assert_array_equal(pred, want_arg)
        np.testing.assert_array_equal(max_product_scores(z, T_in, targets), want_best)
        np.testing.assert_array_equal(best_predecessors(z, T_in, targets), want_arg)
    np.testing.assert_array_equal(max_product_scores(z, T_in, out=np.empty(T_in.nnz)), _dense_max_product(z, T_in, np.arange(n))[0])
    # the vectorised branch of best_predecessors (more than a few targets)
    many = rng.integers(0, n, 100)
    np.testing.assert_array_equal(best_predecessors(z, T_in, many), _dense_max_product(z, T_in, many)[1])
    # pushed forward from the finite states only: the same maxima on the states they reach
    src = np.flatnonzero(np.isfinite(z))
    scratch = np.full(n, -np.inf)
    reached, best = max_product_forward(src, z[src], sp.csr_matrix(T_in.T), scratch)
    want_best, _ = _dense_max_product(z, T_in, np.arange(n))
    np.testing.assert_array_equal(reached, np.flatnonzero(np.isfinite(want_best)))
    np.testing.assert_array_equal(best, want_best[reached])
    assert np.all(np.isneginf(scratch))  # handed back clean


def test_csr_row_positions_by_hand():
    # rows: 0 -> [a, b], 1 -> [], 2 -> [c]
    indptr = np.array([0, 2, 2, 3])
    pos, starts, counts = csr_row_positions(indptr, np.array([2, 0, 1, 0]))
    assert list(pos) == [2, 0, 1, 0, 1] and list(starts) == [0, 1, 3, 3] and list(counts) == [1, 2, 0, 2]


def _masked_hmm(n=12, M=3, seed=14):
    """Each state emits all clusters but one (β = 0 there): ranks decide the candidate lists."""
    rng = np.random.default_rng(seed)
    A = rng.random((n, n)) < 0.35
    A[np.arange(n), (np.arange(n) + 1) % n] = True
    r, c = np.nonzero(A)
    dist = sp.csr_matrix((rng.random(len(r)) * 0.19, (r, c)), shape=(n, n))
    disc = rng.uniform(0.0, 0.8, (n, M))
    disc[np.arange(n), np.arange(n) % M] = 1.0  # state i cannot emit cluster i mod M
    return ClipHMM(threshold=0.2, start="uniform").fit(dist, disc)


def test_beam_equals_exact_viterbi_when_the_true_paths_are_inside_it():
    # candidate_clusters=2 of 3 keeps exactly the states that can emit the observation;
    # every other state has β = 0, so exact Viterbi's finite paths all lie in the beam
    hmm = _masked_hmm()
    rng = np.random.default_rng(15)
    obs = rng.integers(0, 3, 12)
    exact = WindowedViterbi(hmm, window=3, n_paths=4, p_threshold=0.0)
    beams = [WindowedViterbi(hmm, window=3, n_paths=4, p_threshold=0.0, candidate_clusters=2),
             WindowedViterbi(hmm, window=3, n_paths=4, p_threshold=0.0, max_candidates=8)]
    for o in obs:
        want = exact.push(int(o))
        for beam in beams:
            got = beam.push(int(o))
            np.testing.assert_array_equal(got.path_states, want.path_states)
            np.testing.assert_allclose(got.probabilities, want.probabilities, rtol=1e-12)
    assert exact.scored_states_ == 12 * len(obs)
    for beam in beams:  # the beam really scored fewer states (8 candidates + a few successors)
        assert beam.scored_states_ < exact.scored_states_
        assert beam.restarts_ == exact.restarts_ == 0


def test_restart_repeats_the_oldest_known_state_in_the_window():
    # ring 0→1→…→5→0; states 0,1 emit only cluster 0, 2,3 only cluster 2, 4,5 only cluster 1:
    # cluster 0 then cluster 1 is impossible in one step (only 1 or 2 follow 0 or 1)
    n = 6
    dist = sp.csr_matrix((np.full(n, 0.1), (np.arange(n), (np.arange(n) + 1) % n)), shape=(n, n))
    disc = np.ones((n, 3))
    disc[[0, 1], 0] = disc[[2, 3], 2] = disc[[4, 5], 1] = 0.0
    hmm = ClipHMM(threshold=0.2, start="uniform").fit(dist, disc)
    dec = WindowedViterbi(hmm, window=3, n_paths=1, p_threshold=0.0)
    dec.push(0)
    out = dec.push(1)
    assert dec.restarts_ == 1 and out.states[0] in (4, 5)
    assert out.path_states[0, 0] == out.path_states[0, 1]
    out = dec.push(1)  # 4 → 5 is the only way to stay in cluster 1
    assert list(out.path_states[0]) == [4, 4, 5]


def test_lattice_beam_keeping_every_state_is_exact_bit_for_bit():
    # pushing scores forward over out-edges gives the same sums and maxima as pulling them in
    hmm = _random_hmm(n=10, seed=16)
    obs = np.random.default_rng(17).integers(0, 3, 9)
    exact = WindowedViterbi(hmm, window=3, n_paths=4, p_threshold=0.0)
    wide = WindowedViterbi(hmm, window=3, n_paths=4, p_threshold=0.0, beam_width=np.inf)
    for o in obs:
        want, got = exact.push(int(o)), wide.push(int(o))
        np.testing.assert_array_equal(got.path_states, want.path_states)
        np.testing.assert_array_equal(got.log_scores, want.log_scores)


def test_lattice_beam_prunes_by_score_and_keeps_the_kept_paths():
    hmm = _masked_hmm()
    obs = np.random.default_rng(18).integers(0, 3, 10)
    exact = WindowedViterbi(hmm, window=3, n_paths=3, p_threshold=0.0)
    narrow = WindowedViterbi(hmm, window=3, n_paths=3, p_threshold=0.0, beam_states=1)
    for t, o in enumerate(obs):
        want, got = exact.push(int(o)), narrow.push(int(o))
        states, scores = narrow._carried
        # the best and the v kept paths' states always carry on; nothing else does with S = 1
        assert set(got.states) <= set(states) and len(states) <= 3 and 0.0 in scores
        if t == 0:  # the first step scores the observation's candidates (all states here), as exact
            np.testing.assert_array_equal(got.path_states, want.path_states)
    # the next step scored only the successors of the carried states
    succ = set(hmm.trans_[states].nonzero()[1])
    before = narrow.scored_states_
    narrow.push(0)
    assert narrow.scored_states_ - before == len(succ)
    with np.testing.assert_raises(ValueError):
        WindowedViterbi(hmm, beam_width=-1.0)


def test_blocked_max_product_equals_the_one_pass_kernel_on_a_large_graph():
    # > 2 blocks of edges: row-aligned blocks (and rows without predecessors) give the same maxima
    rng = np.random.default_rng(19)
    n = 3000
    deg = rng.integers(0, 90, n)
    rows = np.repeat(np.arange(n), deg)
    T_in = sp.csr_matrix((np.log(rng.random(len(rows))), (rows, rng.integers(0, n, len(rows)))), shape=(n, n))
    T_in.sum_duplicates()
    T_in.sort_indices()
    assert T_in.nnz > 2 * 65536 and np.any(np.diff(T_in.indptr) == 0)
    z = rng.normal(size=n)
    z[rng.random(n) < 0.2] = -np.inf
    want, _ = max_product_step(z, T_in)
    np.testing.assert_array_equal(max_product_scores(z, T_in), want)
    targets = np.sort(rng.choice(n, 2500, replace=False))
    np.testing.assert_array_equal(max_product_scores(z, T_in, targets), want[targets])


def test_long_stream_backtrack_equals_full_viterbi_over_history():
    # the backtrack reuses the back-pointers it found at earlier observations and takes the newest ones from the
    # step's own edge values: over a long stream with a longer window the paths must still be exact Viterbi's
    hmm = _random_hmm(n=9, seed=21)
    obs = np.random.default_rng(22).integers(0, 3, 25)
    dec = WindowedViterbi(hmm, window=4, n_paths=5, p_threshold=0.0)
    assert dec._one_pass  # every state has a predecessor: the step's one-pass kernel is what is tested
    for t, o in enumerate(obs):
        out = dec.push(int(o))
        log_obs = np.stack([hmm.log_likelihood(int(x)) for x in obs[: t + 1]])
        _, paths, logp = viterbi_topk(hmm.log_start_, hmm.log_trans_, log_obs, k=5)
        np.testing.assert_array_equal(out.path_states, paths[:, -min(4, t + 1):])
        np.testing.assert_allclose(out.log_scores, logp - logp.max(), atol=1e-12)


def test_state_without_predecessors_decodes_exactly():
    # state 0 has no incoming edge (only the start can be in it): the generic kernel, same paths as brute force
    n, M = 7, 3
    rng = np.random.default_rng(23)
    A = rng.random((n, n)) < 0.4
    A[np.arange(1, n), np.r_[np.arange(2, n), 1]] = True  # a ring over 1..n-1
    A[0, 1] = True
    A[:, 0] = False
    r, c = np.nonzero(A)
    dist = sp.csr_matrix((rng.random(len(r)) * 0.19, (r, c)), shape=(n, n))
    disc = rng.random((n, M))
    hmm = ClipHMM(threshold=0.2, start="uniform").fit(dist, disc / disc.max(1, keepdims=True))
    dec = WindowedViterbi(hmm, window=3, n_paths=4, p_threshold=0.0)
    assert not dec._one_pass
    obs = rng.integers(0, M, 8)
    for t, o in enumerate(obs):
        out = dec.push(int(o))
        log_obs = np.stack([hmm.log_likelihood(int(x)) for x in obs[: t + 1]])
        _, paths, _ = viterbi_topk(hmm.log_start_, hmm.log_trans_, log_obs, k=4)
        np.testing.assert_array_equal(out.path_states, paths[:, -min(3, t + 1):])
    assert 0 not in out.path_states[:, 1:]  # never re-entered
