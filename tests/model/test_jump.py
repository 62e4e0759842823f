"""The windowed Viterbi with jumps (sparsemocap.model.jump) against brute force, and its place in the model."""

import itertools

import numpy as np
import pytest
import scipy.sparse as sp

from sparsemocap.model import ReconstructionModel
from sparsemocap.model.artifact import load_model, save_model
from sparsemocap.model.decode import WindowedViterbi
from sparsemocap.model.jump import JumpViterbi, jump_scores

NEG = -np.inf


class _StubHMM:
    """Fixed transition matrix and per-step frame log-likelihoods (the observation is the step index)."""

    def __init__(self, trans, log_obs, log_start=None):
        trans = np.asarray(trans, float)
        n = len(trans)
        self.n_states_ = n
        with np.errstate(divide="ignore"):
            lt = np.log(trans)
        nz = trans > 0
        self.log_trans_ = sp.csr_matrix((lt[nz], np.nonzero(nz)[1], np.r_[0, np.cumsum(nz.sum(1))]), shape=(n, n))
        self.log_trans_in_ = sp.csr_matrix(self.log_trans_.T)
        self.log_trans_in_.sort_indices()
        self.log_obs = np.asarray(log_obs, float)
        self.start = "uniform"
        self.log_start_ = np.full(n, -np.log(n)) if log_start is None else np.asarray(log_start, float)

    def _log_likelihood(self, observation, states=None):
        ll = self.log_obs[int(observation)]
        return ll if states is None else ll[states]


def _brute_force(trans, log_obs, log_start, eps):
    """Best path over every state sequence; each step scores the better of edge (1-eps)a_ij and jump eps/n."""
    n = len(trans)
    with np.errstate(divide="ignore"):
        step = np.maximum(np.log1p(-eps) + np.log(trans), np.log(eps / n))
    best, arg = NEG, None
    for seq in itertools.product(range(n), repeat=len(log_obs)):
        s = log_start[seq[0]] + log_obs[0][seq[0]]
        s += sum(step[a, b] + log_obs[t + 1][b] for t, (a, b) in enumerate(zip(seq, seq[1:])))
        if s > best:
            best, arg = s, seq
    return arg


def test_jump_scores_is_the_better_route_per_state():
    trans = np.array([[0.5, 0.5, 0.0], [0.0, 0.2, 0.8], [0.0, 0.0, 1.0]])
    hmm = _StubHMM(trans, np.zeros((1, 3)))
    z = np.array([0.0, -1.0, -30.0])
    eps = 0.1
    best, jump, relaxed = jump_scores(z, hmm.log_trans_in_, eps)
    assert relaxed == 5  # every edge
    # by hand: into 0 only from 0 (0.5); into 1 from 0 (0.5) or 1 (0.2); into 2 from 1 (0.8) or 2 (1.0)
    edge = np.log(0.9) + np.array([np.log(0.5), max(np.log(0.5), -1 + np.log(0.2)), max(-1 + np.log(0.8), -30.0)])
    assert jump == pytest.approx(np.log(0.1 / 3))
    np.testing.assert_allclose(best, np.maximum(edge, np.log(0.1 / 3)))


def _dense(log_trans):
    """exp of a sparse log-probability matrix, zeros off its edges."""
    d = np.zeros(log_trans.shape)
    rows = np.repeat(np.arange(log_trans.shape[0]), np.diff(log_trans.indptr))  # every stored edge (log 0 too)
    d[rows, log_trans.indices] = np.exp(log_trans.data)
    return d


def _random_graph(rng, n, out_degree):
    """A row-stochastic sparse transition matrix with ``out_degree`` random successors per state (dense array)."""
    trans = np.zeros((n, n))
    for i in range(n):
        succ = rng.choice(n, out_degree, replace=False)
        trans[i, succ] = rng.dirichlet(np.ones(out_degree))
    return trans


@pytest.mark.parametrize("spread", [3.0, 30.0, 300.0])
def test_pruned_step_is_the_full_step_bit_for_bit(spread):
    """Relaxing only the states that can reach the jump floor gives every state the same score as relaxing all edges.

    ``spread`` sets how far below the best the previous scores fall: at 3 log units nothing can be pruned
    (log(n / eps) is about 6 here), at 300 nearly everything is.
    """
    rng = np.random.default_rng(3)
    n, eps = 400, 0.5
    hmm = _StubHMM(_random_graph(rng, n, 6), np.zeros((1, n)))
    z = -spread * rng.random(n)
    z[rng.choice(n, 20, replace=False)] = -np.inf  # impossible states
    z[5] = z[9] = 0.0  # a tie at the top
    full, jump_full, all_edges = jump_scores(z, hmm.log_trans_in_, eps)
    out_max = np.log(_dense(hmm.log_trans_).max(axis=1))
    for bound in (None, out_max):
        pruned, jump, relaxed = jump_scores(z, hmm.log_trans_in_, eps, hmm.log_trans_, bound, np.full(n, -np.inf))
        np.testing.assert_array_equal(pruned, full)
        assert jump == jump_full and all_edges == hmm.log_trans_.nnz
        # the states kept: within log(n / eps) + log(1 - eps) of the best, less their best edge's log a; 6 out-edges each
        kept = np.sum(z + (0.0 if bound is None else out_max) + np.log1p(-eps) >= np.log(eps / n))
        assert relaxed == (6 * kept if 4 * 6 * kept < all_edges else all_edges)
        if spread >= 300:
            assert relaxed < all_edges / 10


def test_top_states_as_a_stable_sort():
    from sparsemocap.model.decode import top_states as _top
    rng = np.random.default_rng(0)
    for _ in range(50):
        z = np.round(rng.normal(size=60), 1)  # many ties
        z[rng.random(60) < 0.2] = -np.inf
        for v in (1, 3, 7, 60, 80):
            np.testing.assert_array_equal(_top(z, v), np.argsort(-z, kind="stable")[:v])


def test_pruned_decoder_decodes_as_the_full_one(fitted, takes):
    """A whole stream with the pruned step equals the same stream relaxing every edge (paths, scores, weights)."""
    params, _ = fitted
    m = ReconstructionModel(**params, transition_jump=0.5).fit(takes)
    a, b = m.viterbi(), m.viterbi()
    b.prune = False  # every edge relaxed
    s = takes[1].sensors
    obs = m.observe(np.stack([s[i : i + m.length] for i in range(0, len(s) - m.length + 1, m.hop_)]))
    for o in obs:
        pa, pb = a.push(o), b.push(o)
        np.testing.assert_array_equal(pa.path_states, pb.path_states)
        np.testing.assert_array_equal(pa.log_scores, pb.log_scores)
        np.testing.assert_array_equal(pa.weights, pb.weights)
    assert a.scored_edges_ < b.scored_edges_  # it did prune


@pytest.mark.parametrize("eps", [1e-3, 0.3, 0.9])
def test_best_path_matches_brute_force(eps):
    rng = np.random.default_rng(7)
    # a sparse chain with one dead end: state 3 is reached from 2 only and leads only to itself
    trans = np.array([[0.6, 0.4, 0.0, 0.0], [0.0, 0.5, 0.5, 0.0], [0.3, 0.0, 0.3, 0.4], [0.0, 0.0, 0.0, 1.0]])
    log_obs = np.log(rng.dirichlet(np.ones(4), size=5))
    hmm = _StubHMM(trans, log_obs)
    dec = JumpViterbi(hmm, eps, window=5, n_paths=1)
    for t in range(5):
        paths = dec.push(t)
    want = _brute_force(trans, log_obs, hmm.log_start_, eps)
    assert tuple(paths.path_states[0]) == want


def test_a_jump_leaves_a_dead_end_only_when_the_observation_pays_for_it():
    # state 2 has no edge out but to itself; the observations say 2, then 0 (unreachable from 2 by edges)
    trans = np.array([[0.5, 0.5, 0.0], [0.5, 0.0, 0.5], [0.0, 0.0, 1.0]])
    strong = np.log(np.array([[0.01, 0.01, 0.98], [0.98, 0.01, 0.01]]))
    dec = JumpViterbi(_StubHMM(trans, strong), 0.1, window=2, n_paths=1)
    dec.push(0)
    p = dec.push(1)
    assert p.path_states[0].tolist() == [2, 0] and dec.jumps_ == 1
    # a weak preference (less than the jump's log(eps/n) - log(1-eps) = 3.3 log units) keeps the edge
    weak = np.log(np.array([[0.01, 0.01, 0.98], [0.6, 0.0, 0.4]]) + 1e-300)
    dec = JumpViterbi(_StubHMM(trans, weak), 0.1, window=2, n_paths=1)
    dec.push(0)
    p = dec.push(1)
    assert p.path_states[0].tolist() == [2, 2] and dec.jumps_ == 0


def test_weights_are_eq23_of_the_top_scores():
    trans = np.full((3, 3), 1 / 3)
    log_obs = np.log(np.array([[0.5, 0.3, 0.2]]))
    p = JumpViterbi(_StubHMM(trans, log_obs), 0.5, n_paths=3, p_threshold=0.0).push(0)
    # uniform start and a single step: the scores are the frame log-likelihoods
    np.testing.assert_allclose(p.weights, [0.5, 0.3, 0.2])
    assert p.states.tolist() == [0, 1, 2]


@pytest.fixture(scope="module")
def fitted(takes):
    params = dict(emission="feature", start="uniform", threshold=0.5, feature_scale=0.5, n_clusters=4)
    return params, ReconstructionModel(**params).fit(takes)


def test_default_decoder_is_unchanged(fitted):
    _, m = fitted
    assert m.get_params()["transition_jump"] is None
    assert type(m.viterbi()) is WindowedViterbi


def test_tiny_jump_decodes_as_the_edge_lattice(fitted, takes):
    """With eps -> 0 a jump never beats an edge that is possible: the thesis lattice's scores and states.

    The synthetic takes repeat whole cycles, so several states tie exactly; only untied states are compared.
    """
    params, m = fitted
    mj = ReconstructionModel(**params, transition_jump=1e-12).fit(takes)
    assert isinstance(mj.viterbi(), JumpViterbi)
    a, b = m.decoder(), mj.decoder()
    sensors = takes[1].sensors[:200]
    for i in range(0, 190, m.hop_):
        a.push(sensors[i : i + m.length], prefix=(i == 0))
        b.push(sensors[i : i + m.length], prefix=(i == 0))
        np.testing.assert_allclose(b.last_paths.log_scores, a.last_paths.log_scores, atol=1e-6)
        z = a.last_paths.log_scores
        alone = np.ones(len(z), bool)  # scores that tie no other kept score
        alone[1:] &= np.diff(z) < -1e-6
        alone[:-1] &= np.diff(z) < -1e-6
        np.testing.assert_array_equal(b.last_paths.states[alone], a.last_paths.states[alone])
    assert b.viterbi.jumps_ == 0


def test_refuses_beams(takes):
    with pytest.raises(ValueError, match="transition_jump=0.5 .*'candidate_clusters'"):
        ReconstructionModel(emission="feature", start="uniform", n_clusters=4, transition_jump=0.5,
                            candidate_clusters=2).fit(takes)
    with pytest.raises(ValueError, match="transition_jump=0.5 .*'prior': 'window'"):
        ReconstructionModel(emission="feature", start="uniform", n_clusters=4, transition_jump=0.5,
                            prior="window").fit(takes)
    with pytest.raises(ValueError, match="transition_jump"):
        ReconstructionModel(transition_jump=1.0).fit(takes)


def _observations(model, sensors):
    s = sensors
    return model.observe(np.stack([s[i : i + model.length] for i in range(0, len(s) - model.length + 1, model.hop_)]))


def test_jumps_with_the_category_filter_are_the_filter_then_the_jump_lattice(takes):
    """FeatureJumpViterbi = a CategoryFilter run on the observations, its category handed to a plain JumpViterbi."""
    from sparsemocap.model.pipeline import FeatureJumpViterbi

    m = ReconstructionModel(emission="feature", start="uniform", n_clusters=4, threshold=0.5, transition_jump=0.5,
                            category_source="filter", category_dwell=1.0, category_bonus=30.0).fit(takes)
    combined = m.viterbi()
    assert isinstance(combined, FeatureJumpViterbi)
    plain = JumpViterbi(m.hmm_, 0.5, m.window, m.n_paths, m.p_threshold, m.category_bonus, m.state_category_)
    filt = m.viterbi().category_filter  # a fresh filter with the model's parameters
    sensors = np.concatenate([takes[0].sensors, takes[2].sensors])  # walk, then the arm motion: a category switch
    cats = []
    for o in _observations(m, sensors):
        c = filt.update(np.asarray(o, float))
        cats.append(c)
        a, b = combined.push(o), plain.push(o, c)
        np.testing.assert_array_equal(a.path_states, b.path_states)
        np.testing.assert_array_equal(a.weights, b.weights)
    assert len({c for c in cats if c is not None}) == 2  # the filter did follow the switch: the bonus moved


def test_jumps_with_feature_history_stack_the_previous_windows(takes):
    m = ReconstructionModel(emission="feature", start="uniform", n_clusters=4, threshold=0.5, transition_jump=0.5,
                            feature_history=1).fit(takes)
    combined = m.viterbi()
    plain = JumpViterbi(m.hmm_, 0.5, m.window, m.n_paths, m.p_threshold)
    obs = _observations(m, takes[1].sensors)
    for t, o in enumerate(obs):
        stacked = np.stack([o, obs[t - 1] if t else np.full(len(o), np.nan)])  # lag 0 first; lag 1 unseen at t = 0
        np.testing.assert_array_equal(combined.push(o).path_states, plain.push(stacked).path_states)


def test_artifact_carries_the_parameter(takes, tmp_path):
    m = ReconstructionModel(emission="feature", start="uniform", n_clusters=4, transition_jump=0.25).fit(takes)
    save_model(tmp_path / "m.smc", m)
    back = load_model(tmp_path / "m.smc")
    back = back[0] if isinstance(back, tuple) else back
    assert back.transition_jump == 0.25 and isinstance(back.viterbi(), JumpViterbi)
    s = takes[0].sensors[:120]
    np.testing.assert_array_equal(back.reconstruct(s)[0], m.reconstruct(s)[0])


def test_a_state_without_out_edges_is_pruned_safely():
    """The last state has no edge out (a hand-made HMM; ClipHMM.fit refuses that): the pruned step still equals the full one."""
    trans = np.array([[0.5, 0.5, 0.0], [0.2, 0.0, 0.8], [0.0, 0.0, 0.0]])
    hmm = _StubHMM(trans, np.log(np.array([[0.2, 0.3, 0.5], [0.6, 0.3, 0.1], [0.1, 0.1, 0.8]])))
    pruned, full = JumpViterbi(hmm, 0.3, window=3, n_paths=2), JumpViterbi(hmm, 0.3, window=3, n_paths=2)
    full.prune = False
    for t in range(3):
        np.testing.assert_array_equal(pruned.push(t).path_states, full.push(t).path_states)
