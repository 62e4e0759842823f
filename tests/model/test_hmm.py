import itertools

import numpy as np
import pytest
import scipy.sparse as sp

from sparsemocap.model.hmm import ClipHMM, viterbi_topk


def _brute_force(start, trans, obs):
    """Best log-probability path ending in each state, by enumerating all paths."""
    m, n = obs.shape
    best = {}
    for path in itertools.product(range(n), repeat=m):
        p = start[path[0]] * obs[0, path[0]]
        for t in range(1, m):
            p *= trans[path[t - 1], path[t]] * obs[t, path[t]]
        if p > 0 and (path[-1] not in best or p > best[path[-1]][0]):
            best[path[-1]] = (p, path)
    return best


def test_viterbi_topk_matches_brute_force_on_3_states_4_frames():
    rng = np.random.default_rng(6)
    trans = rng.random((3, 3))
    trans[0, 2] = trans[2, 1] = 0.0  # two impossible transitions
    trans /= trans.sum(1, keepdims=True)
    start = np.array([0.5, 0.3, 0.2])
    obs = rng.random((4, 3))
    with np.errstate(divide="ignore"):
        log_trans = sp.csr_matrix(np.where(trans > 0, np.log(np.where(trans > 0, trans, 1)), 0.0))
        # explicit entries only where the transition exists
        r, c = np.nonzero(trans)
        log_trans = sp.csr_matrix((np.log(trans[r, c]), (r, c)), shape=(3, 3))
    states, paths, logp = viterbi_topk(np.log(start), log_trans, np.log(obs), k=3)
    ref = _brute_force(start, trans, obs)
    ranked = sorted(ref, key=lambda s: -ref[s][0])
    assert list(states) == ranked
    for s, path, lp in zip(states, paths, logp):
        assert tuple(path) == ref[s][1]
        assert np.isclose(lp, np.log(ref[s][0]))
    # dense input gives the same
    dense = np.full((3, 3), -np.inf)
    dense[r, c] = np.log(trans[r, c])
    s2, p2, l2 = viterbi_topk(np.log(start), dense, np.log(obs), k=2)
    assert np.array_equal(s2, states[:2]) and np.array_equal(p2, paths[:2]) and np.allclose(l2, logp[:2])


def test_uniform_transitions_reduce_to_per_frame_argmax():
    rng = np.random.default_rng(7)
    n, m = 5, 6
    log_obs = np.log(rng.random((m, n)))
    log_trans = np.full((n, n), -np.log(n))
    _, paths, _ = viterbi_topk(np.full(n, -np.log(n)), log_trans, log_obs, k=1)
    np.testing.assert_array_equal(paths[0], log_obs.argmax(1))


def test_eq16_eq17_by_hand_and_row_sums():
    G = 0.2
    # edges: 0->1 (0.0), 0->2 (0.1), 1->2 (0.05), 2->0 (0.15)
    dist = sp.csr_matrix((np.array([0.0, 0.1, 0.05, 0.15]), np.array([1, 2, 2, 0]), np.array([0, 2, 3, 4])), shape=(3, 3))
    disc = np.array([[0.0, 0.5, 1.0], [1.0, 0.0, 0.25], [0.5, 0.5, 0.5]])
    hmm = ClipHMM(threshold=G, start="first").fit(dist, disc)
    T = hmm.trans_.toarray()
    # α_01 = 0.2/(0.2+0.1), α_02 = 0.1/0.3; single edges get 1
    np.testing.assert_allclose(T, [[0, 2 / 3, 1 / 3], [0, 0, 1], [1, 0, 0]])
    # β_0 = (1, 0.5, 0)/1.5; β_1 = (0, 1, 0.75)/1.75; β_2 = uniform
    np.testing.assert_allclose(hmm.emission_, [[2 / 3, 1 / 3, 0], [0, 4 / 7, 3 / 7], [1 / 3, 1 / 3, 1 / 3]])
    np.testing.assert_allclose(hmm.trans_.sum(1), 1)
    np.testing.assert_allclose(hmm.emission_.sum(1), 1)
    assert hmm.log_start_[0] == 0 and np.all(np.isneginf(hmm.log_start_[1:]))
    np.testing.assert_allclose(np.exp(ClipHMM(G, start="uniform").fit(dist, disc).log_start_), 1 / 3)
    # soft emission: Σ_k p(k) β_i(k)
    p = np.array([0.5, 0.5, 0.0])
    np.testing.assert_allclose(np.exp(ClipHMM(G, emission="soft").fit(dist, disc).log_likelihood(p)),
                               hmm.emission_ @ p)


def test_hmm_refuses_dead_end():
    dist = sp.csr_matrix((np.array([0.1]), np.array([1]), np.array([0, 1, 1])), shape=(2, 2))
    with pytest.raises(ValueError, match="state 1 has no outgoing edge"):
        ClipHMM().fit(dist, np.zeros((2, 2)))


def _ring(n):
    """A cycle 0 -> 1 -> ... -> n-1 -> 0, every edge at distance 0."""
    return sp.csr_matrix((np.zeros(n), (np.arange(n), (np.arange(n) + 1) % n)), shape=(n, n))


def test_feature_emission_on_three_clips_by_hand():
    # three clips on a line at x = 0, 3, 7 (one feature): nearest-neighbour distances 3, 3, 4 -> median 3
    templates = np.array([[[0.0]], [[3.0]], [[7.0]]])
    hmm = ClipHMM(emission="feature", feature_scale=2.0, start="uniform").fit(
        _ring(3), np.zeros((3, 2)), templates=templates, feature_means=np.array([[1.0], [7.0]]))
    assert hmm.sigma_ == pytest.approx(6.0)  # feature_scale 2 x median 3
    # observation x = 1: squared distances 1, 4, 36 -> -d² / (2 · 36)
    np.testing.assert_allclose(hmm.log_likelihood(np.array([1.0])), [-1 / 72, -4 / 72, -36 / 72])
    np.testing.assert_allclose(hmm.log_likelihood(np.array([1.0]), np.array([2])), [-36 / 72])
    # candidate clusters: the nearest k-means centre first (|1 - 1| < |1 - 7|), the other is 36x farther
    assert list(hmm.observation_clusters(np.array([1.0]))) == [0]


def test_feature_emission_with_history_sums_lags_and_skips_unobserved_ones():
    # two states, two lags of one feature: template rows (lag 0, lag 1)
    templates = np.array([[[1.0], [0.0]], [[1.0], [5.0]]])
    hmm = ClipHMM(emission="feature", feature_history=1, feature_scale=1.0, start="uniform").fit(
        _ring(2), np.zeros((2, 2)), templates=templates, feature_means=np.array([[0.0], [1.0]]))
    # the two stacked templates are sqrt(0² + 5²) = 5 apart: σ = 5
    assert hmm.sigma_ == pytest.approx(5.0)
    obs = np.array([[2.0], [1.0]])  # current window 2, previous 1
    # state 0: (2-1)² + (1-0)² = 2; state 1: (2-1)² + (1-5)² = 17
    np.testing.assert_allclose(hmm.log_likelihood(obs), [-2 / 50, -17 / 50])
    # the previous window not seen yet (stream start): only lag 0 counts, alike for both
    np.testing.assert_allclose(hmm.log_likelihood(np.array([[2.0], [np.nan]])), [-1 / 50, -1 / 50])
    with pytest.raises(ValueError, match=r"shape \(2, 1\)"):
        hmm.log_likelihood(np.array([[2.0], [1.0], [0.0]]))


def test_feature_emission_needs_templates_with_the_right_lags():
    with pytest.raises(ValueError, match="needs templates"):
        ClipHMM(emission="feature").fit(_ring(2), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="feature_history=1 needs 2"):
        ClipHMM(emission="feature", feature_history=1).fit(_ring(2), np.zeros((2, 2)), templates=np.zeros((2, 1, 3)),
                                                           feature_means=np.zeros((2, 3)))


def test_median_nn_distance_against_brute_force():
    from sparsemocap.model.hmm import median_nn_distance
    rng = np.random.default_rng(3)
    X = rng.normal(size=(40, 3))
    D = np.sqrt(((X[:, None] - X[None]) ** 2).sum(-1))
    np.fill_diagonal(D, np.inf)
    assert median_nn_distance(X) == pytest.approx(np.median(D.min(1)))
    assert median_nn_distance(X[:1]) == 0.0


def test_category_switch_scales_cross_category_edges_then_renormalises():
    G = 0.2
    # 0 -> 1 (0.0, same category), 0 -> 2 (0.1, other category); 1 -> 0; 2 -> 0
    dist = sp.csr_matrix((np.array([0.0, 0.1, 0.05, 0.05]), np.array([1, 2, 0, 0]), np.array([0, 2, 3, 4])), shape=(3, 3))
    cat = np.array([0, 0, 1])
    c = np.log(4.0)
    T = ClipHMM(G, category_switch=c).fit(dist, np.zeros((3, 2)), state_category=cat).trans_.toarray()
    # numerators 0.2 and 0.1 · e^(−c) = 0.025: row 0 = (0, 0.2, 0.025) / 0.225; single edges stay 1
    np.testing.assert_allclose(T, [[0, 0.2 / 0.225, 0.025 / 0.225], [1, 0, 0], [1, 0, 0]])
    with pytest.raises(ValueError, match="needs state_category"):
        ClipHMM(G, category_switch=1.0).fit(dist, np.zeros((3, 2)))


def test_feature_emission_equals_the_summed_squared_differences():
    # the emission is computed as ‖x‖² − 2 T·x + ‖T‖²: check it against Σ (T − x)² done directly, with templates
    # off the origin, unobserved lags, state subsets, an observation on a template (distance 0) and a refit
    rng = np.random.default_rng(3)
    n, L, r = 40, 3, 5
    templates = rng.normal(2.0, 1.5, size=(n, L, r))
    hmm = ClipHMM(emission="feature", feature_history=L - 1, start="uniform").fit(
        _ring(n), np.zeros((n, 2)), templates=templates, feature_means=rng.normal(size=(2, r)))

    def direct(x, T):
        ok = np.all(np.isfinite(x), axis=1)
        return -((T[:, ok] - x[ok]) ** 2).sum(axis=(1, 2)) / (2.0 * hmm.sigma_**2)

    states = np.array([5, 0, 17, 17])
    for x in [rng.normal(2.0, 1.5, size=(L, r)), templates[7].copy(), np.vstack([rng.normal(size=(1, r)),
                                                                                 np.full((L - 1, r), np.nan)])]:
        got = hmm.log_likelihood(x)
        np.testing.assert_allclose(got, direct(x, templates), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(hmm.log_likelihood(x, states), direct(x, templates[states]), rtol=1e-12, atol=1e-12)
        assert np.all(got <= 0.0)  # a squared distance never rounds below 0
    assert hmm.log_likelihood(templates[7])[7] == pytest.approx(0.0, abs=1e-12)
    # refit on other templates: nothing of the first fit's is reused
    other = templates[::-1].copy()
    hmm.fit(_ring(n), np.zeros((n, 2)), templates=other, feature_means=rng.normal(size=(2, r)))
    x = rng.normal(size=(L, r))
    np.testing.assert_allclose(hmm.log_likelihood(x), direct(x, other), rtol=1e-12, atol=1e-12)
