"""End to end: `sparsemocap eval` on a tiny config writes every row; train → reconstruct writes aligned BVH."""

import csv
import json
import math
import textwrap

import numpy as np
import pytest

from sparsemocap.cli import main
from sparsemocap.motion import load_motion

TINY = """\
seeds: {{train: 1, test: 2, validation: 3}}
data_root: {data}
frames: 200
selection: {{folds: 2}}
methods:
  ours:
    params: {{n_clusters: 4}}
    variants: {{thesis: {{}}, soft: {{emission: soft, start: uniform}}}}
  knn: [{{k: [1, 3]}}, {{k: 1, heading_tau: 1.0}}]
  polynomial: {{degree: 1}}
motions:
  - {{name: walking, train: ["02_01"], test: "02_02"}}
"""

EXPECTED = {"ours", "ours:thesis", "ours:soft", "knn", "knn:thesis", "pca", "lda", "polynomial", "mean-pose", "oracle"}


@pytest.fixture
def tiny_config(tmp_path, shared_data):
    p = tmp_path / "tiny.yaml"
    p.write_text(TINY.format(data=shared_data))
    return p


def test_eval_writes_table_with_every_method_row(tiny_config, tmp_path):
    out = tmp_path / "out"
    assert main(["eval", str(tiny_config), "--out", str(out), "-q"]) == 0
    with (out / "table.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == ["motion", "method", "rms_cm", "rms_heading_free_cm", "mpjpe_cm", "jitter_ratio", "time_s", "frames"]
    assert {r["method"] for r in rows} == EXPECTED
    by = {r["method"]: r for r in rows}
    for r in rows:
        assert r["motion"] == "walking"
        assert int(r["frames"]) == 100  # 200 mocap frames at 120 fps -> 100 model frames at 60
        for col in ("rms_cm", "rms_heading_free_cm", "mpjpe_cm"):
            v = float(r[col])
            assert math.isfinite(v) and 0 < v < 100, (r["method"], col, v)
    # the retrieval floor looks at the answer: nothing that only sees sensors may beat it by much, and the
    # mean pose (no sensor information) is worse than the floor
    assert float(by["oracle"]["rms_cm"]) < float(by["mean-pose"]["rms_cm"])
    # a constant pose on the test body: only the (slightly non-rigid) neck-head length moves
    assert float(by["mean-pose"]["jitter_ratio"]) < 0.02
    # ours duplicates the variant chosen on training data
    chosen = [m for m in ("ours:thesis", "ours:soft") if by[m]["rms_cm"] == by["ours"]["rms_cm"]]
    assert chosen
    # knn is also chosen among its thesis-form candidates alone (k = 1 or 3, no heading leak); where its own
    # choice is one of those, the two rows are the same decode
    thesis = by["knn:thesis"]
    md = (out / "table.md").read_text()
    assert "| walking | **ours** |" in md and "Parameter choice" in md
    assert "| walking | knn:thesis |" in md and "= knn[k=" in md and "in the thesis's form" in md
    sel = json.loads((out / "selection.json").read_text())["walking"]["chosen"]
    assert sel["knn:thesis"] in ("k=1", "k=3")
    if sel["knn"] in ("k=1", "k=3"):
        assert sel["knn"] == sel["knn:thesis"] and by["knn"]["rms_cm"] == thesis["rms_cm"]
    for png in ("rms_bars.png", "distance_grid_walking.png", "pca_variance_walking.png", "action_graph_walking.png",
                "error_curve_walking.png"):
        assert (out / png).stat().st_size > 1000, png
    assert (out / "selection.json").exists()


def test_eval_refuses_unknown_motion_filter(tiny_config, tmp_path, capsys):
    assert main(["eval", str(tiny_config), "--out", str(tmp_path / "o"), "--only", "swimming", "-q"]) == 2
    assert "unknown motion(s) swimming" in capsys.readouterr().err


def test_train_bad_key_is_named(tmp_path, capsys):
    p = tmp_path / "train.yaml"
    p.write_text("trials: ['02_01']\nmodel: {windw: 3}\n")
    assert main(["train", str(p), "-o", str(tmp_path / "m.smc"), "-q"]) == 2
    assert "model.windw: unknown model parameter 'windw'" in capsys.readouterr().err


def test_train_then_reconstruct_writes_frame_aligned_bvh(tmp_path, shared_data, capsys):
    cfg = tmp_path / "train.yaml"
    cfg.write_text(textwrap.dedent(f"""\
        name: tiny-walk
        trials: ["02_01"]
        data_root: {shared_data}
        frames: 240
        methods: [ours, knn]
        model: {{n_clusters: 4}}
        """))
    model = tmp_path / "model.smc"
    assert main(["train", str(cfg), "-o", str(model), "-q"]) == 0
    out = tmp_path / "rec.bvh"
    trial = shared_data / "cmu/02/02_02.amc"
    assert main(["reconstruct", "--model", str(model), "--motion", str(trial), "--method", "knn", "-o", str(out), "-q"]) == 0
    truth = load_motion(trial)
    rec = load_motion(out)
    assert rec.n_frames == truth.n_frames and rec.fps == pytest.approx(truth.fps)
    assert np.all(np.isfinite(rec.rotations))
    # on the input's own skeleton (subject 02 here too, so same joints) when asked
    out2 = tmp_path / "rec_on_input.bvh"
    assert main(["reconstruct", "--model", str(model), "--motion", str(trial), "--on-input-skeleton", "-o", str(out2), "-q"]) == 0
    rec2 = load_motion(out2)
    assert rec2.n_frames == truth.n_frames
    idx = [rec2.skeleton.index(n) for n in truth.skeleton.joint_names]  # BVH adds end sites; the joints are all there
    np.testing.assert_allclose(rec2.skeleton.offsets[idx[1:]], truth.skeleton.offsets[1:], atol=1e-6)
    # a method the model does not hold, and a file that is not a model, are refused clearly
    assert main(["reconstruct", "--model", str(model), "--motion", str(trial), "--method", "lda", "-o", str(out)]) == 2
    assert "method 'lda' is not in the model" in capsys.readouterr().err
    bad = tmp_path / "bad.smc"
    bad.write_text("not a model")
    assert main(["reconstruct", "--model", str(bad), "--motion", str(trial), "-o", str(out)]) == 2
    assert "not a sparsemocap model" in capsys.readouterr().err


def test_train_from_a_saved_dataset(tmp_path, shared_data):
    from sparsemocap.model import load_model
    from sparsemocap.sensors.dataset import synth_dataset

    ds = synth_dataset(["02_01"], categories="walking", seed=4, data_root=shared_data, frames=(0, 240))
    ds.save(tmp_path / "train.npz")
    cfg = tmp_path / "train.yaml"
    cfg.write_text("dataset: train.npz\nmethods: [ours, pca]\nmodel: {n_clusters: 4}\n")
    assert main(["train", str(cfg), "-o", str(tmp_path / "m.smc"), "-q"]) == 0
    methods = load_model(tmp_path / "m.smc")
    assert set(methods) == {"ours", "pca"}
    assert methods["ours"].provenance_["takes"][0]["frames"] == 120


def test_reconstruct_from_a_recording(tmp_path, shared_data):
    from sparsemocap.pipeline.offline import write_samples_bag
    from sparsemocap.pipeline.sim import device_samples

    cfg = tmp_path / "train.yaml"
    cfg.write_text(f"trials: ['02_01']\ndata_root: {shared_data}\nframes: 240\nmethods: [pca]\n")
    model = tmp_path / "m.smc"
    assert main(["train", str(cfg), "-o", str(model), "-q"]) == 0
    walk = load_motion(shared_data / "cmu/02/02_02.amc").cut(0, 120)  # 1 s
    bag = tmp_path / "run.mcap"
    assert write_samples_bag(bag, device_samples(walk, seed=5), t0_ns=10**9) > 0
    out = tmp_path / "rec.bvh"
    assert main(["reconstruct", "--model", str(model), "--recording", str(bag), "--method", "pca", "-o", str(out), "-q"]) == 0
    rec = load_motion(out)
    assert rec.fps == pytest.approx(60.0) and 50 <= rec.n_frames <= 61  # about 1 s on the 60 fps frame clock
    assert main(["reconstruct", "--model", str(model), "-o", str(out)]) == 2  # neither --motion nor --recording


POOLED = """\
seeds: {{train: 1, test: 2, validation: 3}}
data_root: {data}
frames: 240
selection: {{scheme: pooled, single_trial: blocks+reperformance, folds: 2, min_category_accuracy: 0.95,
             category_tolerance: 0.03}}
methods:
  ours:
    params: {{n_clusters: 4}}
    variants: {{thesis: {{}}, feature: {{emission: feature, start: uniform, threshold: 0.5, feature_scale: [0.25, 1.0]}}}}
  knn: {{k: [1, 3]}}
motions:
  - {{name: walking, train: ["02_01"], test: "02_02"}}
  - {{name: running, train: ["02_03"], test: "09_06"}}
mixed: {{motions: [walking, running], variants: {{thesis: {{}}, feature: {{emission: feature, start: uniform}}}}}}
"""


def test_eval_pooled_selection_and_the_category_gate_end_to_end(tmp_path, shared_data):
    import json

    cfg = tmp_path / "pooled.yaml"
    cfg.write_text(POOLED.format(data=shared_data))
    out = tmp_path / "out"
    assert main(["eval", str(cfg), "--out", str(out), "-q", "--no-plots"]) == 0
    sel = json.loads((out / "selection.json").read_text())
    walk, run, mixed = sel["walking"], sel["running"], sel["mixed"]
    # one candidate per method for both single-motion models, the lowest pooled score
    assert walk["scheme"] == run["scheme"] == "pooled" and walk["chosen"] == run["chosen"]
    pooled = walk["pooled_scores"]["ours"]
    assert walk["chosen"]["ours"] == min(pooled, key=pooled.get)
    # the pooled score is the mean over the two models of validation / mean-pose validation (recomputed here)
    for lab, p in pooled.items():
        want = np.mean([m["scores"]["ours"][lab] / m["reference_cm"]["ours"] for m in (walk, run)])
        assert p == pytest.approx(want)
    # 120 model frames are too few for two blocks of >= 20 clips: a re-performance of the trial validates
    assert walk["how"] == "re-performance of the training trial (too short for time blocks)" and walk["folds"] == 1
    # the mixed model: chosen on its own, among candidates that pass the category gate (or its tolerance band)
    assert mixed["scheme"] == "per-model"
    acc, err = mixed["validation_category_accuracy"], mixed["scores"]["ours"]
    best = max(acc.values())
    ok = [k for k, a in acc.items() if a >= 0.95] or [k for k, a in acc.items() if a >= best - 0.03 - 1e-12]
    assert mixed["chosen"]["ours"] == min(ok, key=err.get)
    with (out / "categories.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert {r["test"] for r in rows} == {"mixed: walking", "mixed: running"}
    assert sum(r["chosen"] == "True" for r in rows) == 2  # the chosen candidate, once per test
    assert "| ours:" + mixed["chosen"]["ours"] + " <- |" in (out / "table.md").read_text()


def test_eval_in_worker_processes_gives_the_same_tables(tmp_path, shared_data):
    """--jobs 2 runs the models' validations and tests side by side; every figure but the timing is -j 1's."""
    import json

    cfg = tmp_path / "pooled.yaml"
    cfg.write_text(POOLED.format(data=shared_data))
    tables = {}
    for jobs in (1, 2):
        out = tmp_path / f"j{jobs}"
        assert main(["eval", str(cfg), "--out", str(out), "-q", "--no-plots", "--jobs", str(jobs)]) == 0
        with (out / "table.csv").open() as f:
            rows = [{k: v for k, v in r.items() if k != "time_s"} for r in csv.DictReader(f)]
        tables[jobs] = (rows, json.loads((out / "selection.json").read_text()),
                        (out / "categories.csv").read_text())
    assert len(tables[1][0]) > 20 and {r["motion"] for r in tables[1][0]} >= {"walking", "running", "mixed: walking"}
    assert tables[2] == tables[1]


def test_worker_progress_lines_count_from_the_parents_start(capsys):
    """A worker's progress lines carry the time since the evaluation began, not since the worker began."""
    import time

    from sparsemocap.eval.protocol import _in_worker

    started = time.monotonic() - 100.0  # an evaluation that began 100 s ago

    def task(progress):
        progress("validating")
        return 7

    assert _in_worker(task, 1, False, started) == 7
    line = capsys.readouterr().err.strip()
    elapsed = float(line.split("]")[0].strip("[ s"))
    assert 100.0 <= elapsed < 160.0 and line.endswith("validating")
