import copy
import json
import zipfile

import numpy as np
import pytest

from sparsemocap.model import (ArtifactError, KNNBaseline, LDABaseline, PCABaseline, PolynomialBaseline,
                               ReconstructionModel, load_model, save_model)


@pytest.fixture(scope="module")
def model(takes):
    return ReconstructionModel(start="uniform").fit(takes)


def _check_reproduces(model, take, a, b, settle=0):
    rot, root = model.reconstruct(take.sensors[a:b])
    assert rot.shape == (b - a, 5, 4) and root.shape == (b - a, 3)
    np.testing.assert_allclose(rot[settle:], take.rotations[a + settle : b], atol=1e-9)
    # the sensors carry no absolute position: compare the trajectory from its start
    np.testing.assert_allclose(root[settle:] - root[settle],
                               take.root_translation[a + settle : b] - take.root_translation[a + settle], atol=1e-9)


@pytest.mark.parametrize("name", ["a", "b"])
def test_decoder_reproduces_a_window_of_its_training_data(model, takes, name):
    # cluster-id observations (the thesis) cannot tell apart clips of one cluster
    # from a single window: the lattice needs a few observations to lock on
    take = {t.name: t for t in takes}[name]
    _check_reproduces(model, take, 40, 140, settle=40)


@pytest.mark.parametrize("name", ["a", "b"])
def test_clip_emission_variant_reproduces_from_the_first_frame(takes, name):
    m = ReconstructionModel(start="uniform", emission="clip", candidate_clusters=2).fit(takes)
    _check_reproduces(m, {t.name: t for t in takes}[name], 40, 140)


def test_live_decoder_steps_and_paths(model, takes):
    dec = model.decoder()
    w = model.clips_.sensors
    rot, root = dec.push(w[10])
    assert rot.shape == (5, 5, 4) and root.shape == (5, 3)
    p = dec.last_paths
    assert np.isclose(p.weights.sum(), 1.0) and np.all(np.diff(p.probabilities) <= 1e-12)
    assert p.path_states.shape[0] == len(p.weights) <= model.n_paths


def test_stop_holds_the_pose(model, takes):
    dec = model.decoder()
    rot, root = dec.push(model.clips_.sensors[5])
    still = np.zeros_like(model.clips_.sensors[6])
    still[..., 1] = 9.81
    for _ in range(8):  # enough windows to flush the moving frames from the gyro history
        hr, ht = dec.push(still)
    assert dec.stopped
    assert np.allclose(hr, hr[0]) and np.allclose(ht, ht[0])


def test_config_refuses_unknown_key_by_name():
    with pytest.raises(ValueError, match="unknown model parameter 'windw'"):
        ReconstructionModel.from_config({"window": 3, "windw": 4})
    with pytest.raises(ValueError, match="The 'n_clusters' parameter of ReconstructionModel must be"):
        ReconstructionModel(n_clusters=0).fit([])


@pytest.mark.parametrize("make", [lambda: ReconstructionModel(start="uniform", emission="clip"), KNNBaseline,
                                  lambda: ReconstructionModel(start="uniform", emission="feature", feature_history=1,
                                                              category_source="features", category_bonus=1.0),
                                  lambda: KNNBaseline(heading_tau=1.0), PCABaseline, LDABaseline, PolynomialBaseline])
def test_artifact_round_trip(tmp_path, takes, make):
    m = make().fit(takes)
    path = save_model(tmp_path / "m.smc", m, provenance={"config": "x.yaml"})
    back = load_model(path)
    assert type(back) is type(m) and back.get_params() == m.get_params()
    s = takes[2].sensors[:90]
    for a, b in zip(m.reconstruct(s), back.reconstruct(s)):
        np.testing.assert_array_equal(a, b)
    with zipfile.ZipFile(path) as z:
        assert not any(n.endswith(".pkl") for n in z.namelist())
        meta = json.loads(z.read("meta.json"))
    assert meta["provenance"]["config"] == "x.yaml"


def _rewrite(src, dst, edit_meta=None, drop=None):
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for n in zi.namelist():
            if n == drop:
                continue
            data = zi.read(n)
            if n == "meta.json" and edit_meta:
                meta = json.loads(data)
                edit_meta(meta)
                data = json.dumps(meta)
            zo.writestr(n, data)


def test_artifact_refuses_bad_files(tmp_path, takes):
    good = save_model(tmp_path / "good.smc", KNNBaseline().fit(takes))
    old = tmp_path / "old.smc"
    _rewrite(good, old, edit_meta=lambda m: m.update(version=0))
    with pytest.raises(ArtifactError, match="version 0, expected 1, 2, 3, 4 or 5"):
        load_model(old)
    missing = tmp_path / "missing.smc"
    _rewrite(good, missing, drop="arrays/model.X_.npy")
    with pytest.raises(ArtifactError, match=r"missing array 'arrays/model.X_.npy'"):
        load_model(missing)
    junk = tmp_path / "junk.smc"
    junk.write_bytes(b"not a zip at all")
    with pytest.raises(ArtifactError, match="not a zip archive"):
        load_model(junk)
    alien = tmp_path / "alien.smc"
    _rewrite(good, alien, edit_meta=lambda m: m.update(format="other"))
    with pytest.raises(ArtifactError, match="format 'other'"):
        load_model(alien)


def test_given_start_root_gives_the_absolute_trajectory(takes):
    from sparsemocap.motion import quat
    m = ReconstructionModel(start="uniform", emission="clip").fit(takes)
    t = takes[1]
    rot, root = m.reconstruct(t.sensors[40:140], position0=t.root_translation[40], heading0=quat.yaw(t.rotations[40, 0]))
    np.testing.assert_allclose(root, t.root_translation[40:140], atol=1e-9)
    np.testing.assert_allclose(rot, t.rotations[40:140], atol=1e-9)


def test_category_follows_a_switch_of_motion(takes):
    from sparsemocap.model.clips import sensor_windows
    m = ReconstructionModel(start="uniform", category_bonus=2.0).fit(takes)
    walk, sword = m.clips_.categories.index("walk"), m.clips_.categories.index("sword")
    # training shares differ: the sword take moves the second site more (Table 5.1's idea)
    assert abs(m.categories_.category_shares_[sword, 1] - m.categories_.category_shares_[walk, 1]) > 5
    d = m.decoder()
    s = np.concatenate([takes[0].sensors[:120], takes[2].sensors[:120]])
    cats = []
    for i, w in enumerate(sensor_windows(s, 10, 5)):
        d.push(w, prefix=i == 0)
        cats.append(d.last_category)
    cats = np.array(cats)
    # the shares come from the last category_frames of gyro: allow twice that lag after the switch
    switch = 120 // 5 + 2 * (m.category_frames // 5)
    assert np.mean(cats[:22] == walk) == 1.0
    assert np.mean(cats[switch:] == sword) >= 0.8


def test_heading_tau_changes_only_the_root_heading(takes):
    from sparsemocap.motion import quat
    from synth import make_take
    turning = [make_take("t", "walk", 240, 1.0, turn=0.5)]
    thesis = ReconstructionModel(start="uniform", emission="clip").fit(turning)
    held = ReconstructionModel(start="uniform", emission="clip", heading_tau=0.5).fit(turning)
    assert thesis.blender().heading_tau is None
    assert held.blender().heading_tau == pytest.approx(0.5 * 60.0)  # s -> frames at 60 fps
    s = turning[0].sensors[40:200]
    r0, _ = thesis.reconstruct(s)
    r1, _ = held.reconstruct(s)
    np.testing.assert_allclose(r1[:, 1:], r0[:, 1:], atol=1e-12)  # joint poses untouched
    turn0 = np.unwrap(quat.yaw(r0[:, 0]))
    turn1 = np.unwrap(quat.yaw(r1[:, 0]))
    # the thesis follows the take's 0.5 rad/s turn (160 frames: 1.33 rad); the leak holds
    # it near ω τ = 0.25 rad of the start heading
    assert turn0[-1] - turn0[0] == pytest.approx(0.5 * 159 / 60, abs=0.05)
    assert 0.2 < turn1[-1] - turn1[0] < 0.25 + 1e-9


def test_history_clips_walks_natural_predecessors_by_hand():
    from sparsemocap.model.pipeline import history_clips
    # take A: clips 0 -> 1 -> 2; take B: clips 3 -> 4
    successor = np.array([1, 2, -1, 4, -1])
    np.testing.assert_array_equal(history_clips(successor, np.array([2, 4, 0]), 2),
                                  [[2, 1, 0], [4, 3, 3], [0, 0, 0]])
    np.testing.assert_array_equal(history_clips(successor, np.array([1]), 0), [[1]])


@pytest.mark.parametrize("history, beam", [(0, {}), (1, {}), (0, {"max_candidates": 8}), (1, {"candidate_clusters": 2})])
@pytest.mark.parametrize("name", ["a", "b"])
def test_feature_emission_reproduces_from_the_first_frame(takes, name, history, beam):
    # with a beam: the K clips nearest the window in feature space, or those of its two nearest k-means centres
    m = ReconstructionModel(start="uniform", emission="feature", feature_history=history, feature_scale=0.5,
                            **beam).fit(takes)
    _check_reproduces(m, {t.name: t for t in takes}[name], 40, 140)


def test_feature_viterbi_stacks_previous_windows(takes):
    from sparsemocap.model.pipeline import FeatureViterbi
    m = ReconstructionModel(start="uniform", emission="feature", feature_history=2).fit(takes)
    v = m.viterbi()
    assert isinstance(v, FeatureViterbi)
    seen = []
    orig = v.hmm._log_likelihood
    v.hmm._log_likelihood = lambda o, s=None: (seen.append(np.array(o)), orig(o, s))[1]
    try:
        x = m.observe(m.clips_.sensors[[7, 8, 9]])
        for row in x:
            v.push(row)
    finally:
        v.hmm._log_likelihood = orig
    last = seen[-1]
    np.testing.assert_array_equal(last, x[::-1])  # lag 0 (newest) first
    first = seen[0]
    np.testing.assert_array_equal(first[0], x[0])
    assert np.all(np.isnan(first[1:]))
    v.reset()
    assert len(v._recent) == 0
    assert type(ReconstructionModel(emission="feature").fit(takes).viterbi()).__name__ == "WindowedViterbi"


def test_feature_category_vote_follows_a_switch_of_motion(takes):
    from sparsemocap.model.clips import sensor_windows
    m = ReconstructionModel(start="uniform", emission="feature", category_source="features",
                            category_bonus=5.0).fit(takes)
    walk, sword = m.clips_.categories.index("walk"), m.clips_.categories.index("sword")
    d = m.decoder()
    s = np.concatenate([takes[0].sensors[:120], takes[2].sensors[:120]])
    cats = []
    for i, w in enumerate(sensor_windows(s, 10, 5)):
        d.push(w, prefix=i == 0)
        cats.append(int(m.state_category_[d.last_paths.states[0]]))
    cats = np.array(cats)
    # 23 windows lie in the walk; the vote remembers 6 observations after the switch
    assert np.all(cats[:22] == walk)
    assert np.all(cats[24 + m.category_memory:] == sword)
    with pytest.raises(ValueError, match="category_source='features'.*emission='feature'"):
        ReconstructionModel(category_source="features").fit(takes)


def test_artifact_of_version_1_still_loads(tmp_path, takes):
    # a version-1 file (written before the feature emission) has no new parameters or state
    m = ReconstructionModel(start="uniform", emission="clip").fit(takes)
    v2 = save_model(tmp_path / "v2.smc", m)

    def as_v1(meta):
        meta["version"] = 1
        params = meta["model"]["params"]["__dict__"]
        for k in ("feature_scale", "feature_history", "category_source", "category_neighbors", "category_memory",
                  "category_switch"):
            params.pop(k)
        meta["model"]["state"].pop("category_vote_")
        hmm_params = meta["model"]["state"]["hmm_"]["params"]["__dict__"]
        for k in ("feature_scale", "feature_history", "category_switch"):
            hmm_params.pop(k)

    v1 = tmp_path / "v1.smc"
    _rewrite(v2, v1, edit_meta=as_v1)
    back = load_model(v1)
    assert back.emission == "clip" and back.feature_history == 0 and back.category_source == "variation"
    s = takes[0].sensors[:60]
    for a, b in zip(m.reconstruct(s), back.reconstruct(s)):
        np.testing.assert_array_equal(a, b)


def test_artifact_of_version_4_loads_with_the_lag_and_the_spring_off(tmp_path, takes):
    # a version-4 file (before decision_lag and junction_tau) decodes each decision as made, with the linear junction
    ours = ReconstructionModel(start="uniform", emission="feature", decision_lag=1, junction_tau=0.06).fit(takes)
    knn = KNNBaseline(k=1, junction_tau=0.06).fit(takes)
    v5 = save_model(tmp_path / "v5.smc", {"ours": ours, "knn": knn})

    def as_v4(meta):
        assert meta["version"] == 5
        meta["version"] = 4
        meta["model"]["__dict__"]["ours"]["params"]["__dict__"].pop("decision_lag")
        for name in ("ours", "knn"):
            meta["model"]["__dict__"][name]["params"]["__dict__"].pop("junction_tau")

    v4 = tmp_path / "v4.smc"
    _rewrite(v5, v4, edit_meta=as_v4)
    back = load_model(v4)
    assert back["ours"].decision_lag == 0 and back["ours"].junction_tau is None and back["knn"].junction_tau is None
    s = takes[0].sensors[:60]
    for name, fitted in (("ours", ours), ("knn", knn)):
        off = copy.copy(fitted).set_params(junction_tau=None, **({"decision_lag": 0} if name == "ours" else {}))
        assert not np.array_equal(fitted.reconstruct(s)[0], off.reconstruct(s)[0])  # the two settings differ here
        for a, b in zip(off.reconstruct(s), back[name].reconstruct(s)):
            np.testing.assert_array_equal(a, b)


def test_artifact_of_version_3_loads_with_jumps_and_the_gate_off(tmp_path, takes):
    # a version-3 file (before transition_jump and single_path_radius) decodes as the edges-only, ungated model
    m = ReconstructionModel(start="uniform", emission="feature").fit(takes)
    v5 = save_model(tmp_path / "v5.smc", m)

    def as_v3(meta):
        assert meta["version"] == 5
        meta["version"] = 3
        for k in ("transition_jump", "single_path_radius", "decision_lag", "junction_tau"):
            meta["model"]["params"]["__dict__"].pop(k)

    v3 = tmp_path / "v3.smc"
    _rewrite(v5, v3, edit_meta=as_v3)
    back = load_model(v3)
    assert back.transition_jump is None and back.single_path_radius is None
    s = takes[0].sensors[:60]
    for a, b in zip(m.reconstruct(s), back.reconstruct(s)):
        np.testing.assert_array_equal(a, b)
