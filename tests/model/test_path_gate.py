"""The confidence gate on eq. 23's blend (``single_path_radius``): by hand on a tiny HMM, in the model, in the artifact."""

import json
import math
import zipfile

import numpy as np
import pytest
import scipy.sparse as sp

from sparsemocap.model import ReconstructionModel
from sparsemocap.model.artifact import load_model, save_model
from sparsemocap.model.decode import WindowedViterbi, gate_paths, nearest_template_spacings, select_paths
from sparsemocap.model.hmm import ClipHMM
from sparsemocap.model.jump import JumpViterbi

# three states with 2-D feature templates; nearest-other distances 1, 1 and 3: median spacing s = 1
TEMPLATES = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 3.0]])
SCALE = 0.5  # feature_scale: sigma = 0.5 s = 0.5


def _tiny_hmm() -> ClipHMM:
    n = len(TEMPLATES)
    dist = sp.csr_matrix(np.full((n, n), 0.1))  # every edge, all equal: uniform transitions
    disc = np.zeros((n, 2))
    return ClipHMM(threshold=0.2, start="uniform", emission="feature", feature_scale=SCALE).fit(
        dist, disc, templates=TEMPLATES[:, None, :], feature_means=TEMPLATES[:2])


def _eq23_weights(x, p_threshold=0.2):
    """First step, uniform start: d_i ∝ exp(−‖x − x_i‖² / 2σ²) sorted, cut at p_threshold (path 1 always kept)."""
    sigma = SCALE * 1.0
    p = np.exp(-((TEMPLATES - x) ** 2).sum(1) / (2 * sigma**2))
    p = np.sort(p / p.sum())[::-1]
    n = 1
    while n < len(p) and p[n] >= p_threshold:
        n += 1
    return p[:n] / p[:n].sum()


@pytest.mark.parametrize("make", [
    lambda hmm, r: WindowedViterbi(hmm, window=2, n_paths=3, single_path_radius=r),
    lambda hmm, r: JumpViterbi(hmm, 0.5, window=2, n_paths=3, single_path_radius=r),
], ids=["windowed", "jump"])
def test_gate_by_hand(make):
    hmm = _tiny_hmm()
    assert hmm.sigma_ == pytest.approx(0.5)
    x = np.array([0.2, 0.0])  # 0.2 spacings from template 0, 0.8 from template 1
    want = _eq23_weights(x)
    assert len(want) == 2  # eq. 23 would blend two paths here
    # below the radius: the best path alone
    dec = make(hmm, 0.5)
    p = dec.push(x)
    assert dec.nearest_spacings_ == pytest.approx(0.2)
    assert p.path_states.tolist() == [[0]] and p.weights.tolist() == [1.0] and p.probabilities.tolist() == [1.0]
    assert dec.single_path_steps_ == 1
    # above it: eq. 23 unchanged
    dec = make(hmm, 0.1)
    p = dec.push(x)
    np.testing.assert_allclose(p.weights, want)
    assert p.states.tolist() == [0, 1] and dec.single_path_steps_ == 0
    # a far observation (1.49 spacings from templates 0 and 1 alike) is blended even by the 0.5 gate
    dec = make(hmm, 0.5)
    dec.push(x)
    far = np.array([0.5, -1.4])
    p = dec.push(far)
    assert dec.nearest_spacings_ == pytest.approx(np.sqrt(0.25 + 1.96))
    assert len(p.weights) > 1 and p.path_states.shape[1] == 2


def test_nearest_template_spacings_inverts_the_emission():
    hmm = _tiny_hmm()
    rng = np.random.default_rng(3)
    for x in rng.normal(0, 2, size=(20, 2)):
        ll = hmm.log_likelihood(x)
        brute = np.min(np.linalg.norm(TEMPLATES - x, axis=1)) / 1.0  # s = 1
        assert nearest_template_spacings(ll.max(), hmm.feature_scale) == pytest.approx(brute, rel=1e-9, abs=1e-9)
    assert nearest_template_spacings(0.0, 0.5) == 0.0
    assert nearest_template_spacings(-np.inf, 0.5) == np.inf
    assert math.isnan(nearest_template_spacings(np.nan, 0.5))


def test_gate_paths_leaves_the_paths_alone_when_off_or_far():
    from sparsemocap.model.decode import DecodedPaths

    keep, d = select_paths(np.array([0.0, -0.5, -1.0]), 0.2)
    paths = DecodedPaths(np.array([[0, 1], [2, 2], [1, 0]])[keep], d, d.copy(), np.array([0.0, -0.5, -1.0])[keep])
    assert gate_paths(paths, 0.1, None) is paths
    assert gate_paths(paths, 2.0, 1.5) is paths
    assert gate_paths(paths, 1.5, 1.5) is paths  # strictly below the radius
    assert gate_paths(paths, np.nan, 1.5) is paths
    one = gate_paths(paths, 1.0, 1.5)
    assert one.path_states.tolist() == [[0, 1]] and one.weights.tolist() == [1.0] and one.log_scores.tolist() == [0.0]


def test_refused_where_it_cannot_apply(takes):
    with pytest.raises(ValueError, match=r"single_path_radius=1.5 .*emission='feature', got emission='clip'"):
        ReconstructionModel(emission="clip", n_clusters=4, single_path_radius=1.5).fit(takes)
    with pytest.raises(ValueError, match="single_path_radius"):
        ReconstructionModel(emission="feature", start="uniform", n_clusters=4, single_path_radius=0.0).fit(takes)
    hard = ClipHMM(threshold=0.2, start="uniform").fit(sp.csr_matrix(np.full((2, 2), 0.1)), np.zeros((2, 2)))
    for cls in (lambda r: WindowedViterbi(hard, single_path_radius=r), lambda r: JumpViterbi(hard, 0.5, single_path_radius=r)):
        with pytest.raises(ValueError, match="emission='feature', got emission='hard'"):
            cls(1.0)
    with pytest.raises(ValueError, match="must be > 0"):
        WindowedViterbi(_tiny_hmm(), single_path_radius=-1.0)


PARAMS = dict(emission="feature", start="uniform", threshold=0.5, feature_scale=0.5, n_clusters=4)


@pytest.fixture(scope="module")
def gate_takes():
    """Two synthetic walks whose periods are no multiple of the hop: no two clips' templates coincide
    (the shared ``takes`` repeat exactly, which makes the median neighbour spacing 0)."""
    from synth import make_take

    return [make_take("a", "walk", 240, 0.93), make_take("b", "walk", 240, 1.37, amps=(0.5, 0.3))]


@pytest.fixture(scope="module")
def plain(gate_takes):
    return ReconstructionModel(**PARAMS).fit(gate_takes)


def _brute_spacings(model, window):
    """Distance of the window's features to the nearest state template / the median nearest-other distance."""
    T = model.hmm_.templates_[:, 0]
    D = np.linalg.norm(T[:, None] - T[None], axis=2)
    np.fill_diagonal(D, np.inf)
    s = np.median(D.min(axis=1))
    x = model.observe(window[None])[0]
    return np.min(np.linalg.norm(T - x, axis=1)) / s


@pytest.mark.parametrize("jump", [None, 0.5])
def test_model_gate_step_by_step(plain, gate_takes, jump):
    """Each step of the gated model's Viterbi is the ungated one's, cut to its best path exactly when near."""
    takes = gate_takes
    base = plain if jump is None else ReconstructionModel(**PARAMS, transition_jump=jump).fit(takes)
    # sensor noise puts the windows about 1.1-1.7 spacings from their nearest template: ρ₀ = 1.4 splits them
    gated = ReconstructionModel(**PARAMS, transition_jump=jump, single_path_radius=1.4).fit(takes)
    assert gated.get_params()["single_path_radius"] == 1.4
    a, b = base.viterbi(), gated.viterbi()
    assert type(a) is type(b)
    sensors = takes[1].sensors + np.random.default_rng(0).normal(0, 1.0, takes[1].sensors.shape)
    near = far = 0
    for i in range(0, len(sensors) - base.length + 1, base.hop_):
        w = sensors[i : i + base.length]
        obs = base.observe(w[None])[0]
        pa, pb = a.push(obs), b.push(obs)
        rho = _brute_spacings(base, w)
        assert b.nearest_spacings_ == pytest.approx(rho, rel=1e-6, abs=1e-9)
        if rho < 1.4:
            near += 1
            np.testing.assert_array_equal(pb.path_states, pa.path_states[:1])
            assert pb.weights.tolist() == [1.0]
        else:
            far += 1
            for f in ("path_states", "weights", "probabilities", "log_scores"):
                np.testing.assert_array_equal(getattr(pb, f), getattr(pa, f))
    assert near and far, (near, far)  # both branches exercised
    assert b.single_path_steps_ == near


def test_none_is_the_ungated_decode_and_a_huge_radius_is_one_path(plain, gate_takes):
    takes = gate_takes
    assert plain.get_params()["single_path_radius"] is None and plain.viterbi().single_path_radius is None
    s = takes[0].sensors[:150]
    never = ReconstructionModel(**PARAMS, single_path_radius=1e-12).fit(takes)
    always = ReconstructionModel(**PARAMS, single_path_radius=1e12).fit(takes)
    one_path = ReconstructionModel(**{**PARAMS, "n_paths": 1}).fit(takes)
    for m, ref in ((never, plain), (always, one_path)):
        r, t = m.reconstruct(s)
        r0, t0 = ref.reconstruct(s)
        np.testing.assert_array_equal(r, r0)
        np.testing.assert_array_equal(t, t0)


def test_artifact_round_trip_and_old_artifacts(plain, gate_takes, tmp_path):
    takes = gate_takes
    m = ReconstructionModel(**PARAMS, transition_jump=0.5, single_path_radius=1.5).fit(takes)
    save_model(tmp_path / "m.smc", m)
    back = load_model(tmp_path / "m.smc")
    back = back[0] if isinstance(back, tuple) else back
    assert back.single_path_radius == 1.5 and back.viterbi().single_path_radius == 1.5
    s = takes[0].sensors[:120]
    np.testing.assert_array_equal(back.reconstruct(s)[0], m.reconstruct(s)[0])
    # a file written before the parameter existed: its params lack the key, and the model loads ungated
    save_model(tmp_path / "p.smc", plain)
    with zipfile.ZipFile(tmp_path / "p.smc") as z:
        entries = {n: z.read(n) for n in z.namelist()}
    meta = json.loads(entries["meta.json"])
    del meta["model"]["params"]["__dict__"]["single_path_radius"]
    entries["meta.json"] = json.dumps(meta).encode()
    with zipfile.ZipFile(tmp_path / "old.smc", "w") as z:
        for n, data in entries.items():
            z.writestr(n, data)
    old = load_model(tmp_path / "old.smc")
    old = old[0] if isinstance(old, tuple) else old
    assert old.single_path_radius is None
    np.testing.assert_array_equal(old.reconstruct(s)[0], plain.reconstruct(s)[0])
