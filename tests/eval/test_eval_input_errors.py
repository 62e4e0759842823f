"""Bad input to `train`, `eval` and `reconstruct`: one line naming what and where, a non-zero exit, no traceback.

Each test drives the verb as a user does (``main([...])``) and checks the exit
status, the message (file, key or option named) and that nothing was started
or lost: no output folder made for a refused run, every file written for a run
whose chosen candidate failed.
"""

import textwrap
from pathlib import Path

import pytest

from sparsemocap.cli import main
from sparsemocap.eval.config import ConfigError, load_eval_config, load_train_config

REPO = Path(__file__).resolve().parents[2]
WALK = 'motions:\n  - {name: walking, train: ["02_01"], test: "02_02"}\n'


def _write(tmp_path, text, name="c.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def _err(capsys) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    return err


# ------------------------------------------------------------------ 1a: parameter values checked as the config loads

BAD_VALUES = [
    # (config text, the key and the estimator's own message expected)
    ("methods:\n  ours:\n    params: {n_clusters: ten}\n",
     r"c\.yaml:3: methods\.ours\.params\.n_clusters: The 'n_clusters' parameter of ReconstructionModel must be "
     r"an int in the range \[2, inf\)\. Got 'ten' instead"),
    # a list inside a variant is a list of candidates: the bad one is named by its index
    ("methods:\n  ours:\n    variants:\n      f: {emission: feature, threshold: [0.2, 5]}\n",
     r"c\.yaml:4: methods\.ours\.variants\.f\.threshold\[1\]: The 'threshold' parameter .* Got 5 instead"),
    ("methods:\n  ours:\n    variants:\n      f: {emission: fancy}\n",
     r"methods\.ours\.variants\.f\.emission: The 'emission' parameter of ReconstructionModel must be a str among"),
    ("methods:\n  ours:\n    variants:\n      f: {threshold: []}\n",
     r"methods\.ours\.variants\.f\.threshold: an empty list of candidates"),
    ("methods:\n  knn:\n    - {k: [1, 3]}\n    - {k: 1, heading_tau: [0.1, -1.0]}\n",
     r"c\.yaml:4: methods\.knn\[1\]\.heading_tau\[1\]: The 'heading_tau' parameter of KNNBaseline must be a float"),
    ("methods:\n  polynomial: {degree: two}\n", r"methods\.polynomial\.degree: The 'degree' parameter of PolynomialBaseline"),
    ("mixed:\n  motions: [walking]\n  params: {threshold: 0}\n", r"mixed\.params\.threshold: The 'threshold' parameter"),
    ("frames: 0\n", r"c\.yaml:1: frames: must be null \(every frame\) or a number of mocap frames >= 1, got 0"),
]


@pytest.mark.parametrize("text, error", BAD_VALUES)
def test_an_eval_parameter_value_the_estimator_refuses_is_named_at_load(tmp_path, text, error):
    with pytest.raises(ConfigError, match=error):
        load_eval_config(_write(tmp_path, text + WALK))


def test_eval_refuses_a_bad_parameter_before_making_the_output_folder(tmp_path, capsys):
    """The reported case: `n_clusters: ten` used to run every candidate, fail them all and exit 0."""
    text = (REPO / "config" / "eval.yaml").read_text()
    assert "n_clusters: 10," in text
    cfg = _write(tmp_path, text.replace("n_clusters: 10,", "n_clusters: ten,"), "e9.yaml")
    out = tmp_path / "ev"
    assert main(["eval", str(cfg), "--only", "walking", "--frames", "100", "--out", str(out)]) == 2
    err = _err(capsys)
    assert "e9.yaml:" in err and "methods.ours.params.n_clusters" in err and "Got 'ten'" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()


# ------------------------------------------------------------------ 1b, 5: --frames

@pytest.mark.parametrize("value", ["0", "-5", "many"])
def test_eval_frames_must_be_a_positive_count(tmp_path, capsys, value):
    with pytest.raises(SystemExit) as e:
        main(["eval", "--only", "walking", "--frames", value, "--out", str(tmp_path / "o")])
    assert e.value.code == 2
    err = _err(capsys)
    assert "argument --frames:" in err and ("must be >= 1" in err or "expected an integer" in err)
    assert not (tmp_path / "o").exists()


def test_eval_frames_too_few_for_one_window_are_refused_up_front(tmp_path, shared_data, capsys):
    out = tmp_path / "o"
    # 5 mocap frames at 120 fps are 3 model frames at 60 Hz; a window is 10
    assert main(["eval", "--only", "walking", "--frames", "5", "--data", str(shared_data), "--out", str(out)]) == 2
    err = _err(capsys)
    assert "--frames 5: trial 02_01 (120 fps) keeps 3 frame(s)" in err and "fewer than one window (10 frames)" in err
    assert "at least 19 are needed" in err and not out.exists()


def test_the_config_frames_key_is_named_when_it_is_too_small(tmp_path, shared_data, capsys):
    cfg = _write(tmp_path, WALK + f"data_root: {shared_data}\nframes: 12\n", "short.yaml")
    assert main(["eval", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = _err(capsys)
    assert f"{cfg}: frames 12: trial 02_01 (120 fps) keeps 6 frame(s)" in err and "fewer than one window" in err


# ------------------------------------------------------------------ 1c: a chosen candidate that fails on the test

FAILING = """\
data_root: {data}
frames: 200
selection: {{folds: 2}}
methods:
  ours:
    params: {{n_clusters: 4}}
    # valid in itself, but a mean dwell shorter than one observation at the data's frame rate: only fit can
    # tell, so every fold and the test fail (parameters that conflict among themselves are refused as the
    # config loads: test_config.py)
    variants: {{short-dwell: {{emission: feature, category_source: filter, category_dwell: 0.05}}}}
  knn: {{k: 1}}
  polynomial: {{degree: 1}}
motions:
  - {{name: walking, train: ["02_01"], test: "02_02"}}
"""


def test_eval_exits_non_zero_when_a_chosen_candidate_failed_and_still_writes_everything(tmp_path, shared_data, capsys):
    cfg = _write(tmp_path, FAILING.format(data=shared_data), "fail.yaml")
    out = tmp_path / "out"
    out.mkdir()
    (out / "earlier.txt").write_text("from an earlier run")  # left alone
    assert main(["eval", str(cfg), "--out", str(out), "-q", "--no-plots", "-j", "1"]) == 1
    err = _err(capsys)
    assert "eval: the chosen candidate failed on the test: walking: ours" in err and "table.md" in err
    assert "knn" not in err.split("failed on the test:")[1].split("(")[0]  # the baselines worked
    for name in ("table.md", "table.csv", "selection.json", "run.json"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "earlier.txt").read_text() == "from an earlier run"
    md = (out / "table.md").read_text()
    assert "**Incomplete:** the chosen candidate of ours on walking failed" in md
    assert "| walking | **ours** | nan | nan | nan | nan |" in md
    ours_row = next(line for line in md.splitlines() if line.startswith("| walking | **ours** |"))
    assert ours_row.endswith("| **FAILED** = ours:short-dwell |")
    knn_row = next(line for line in md.splitlines() if line.startswith("| walking | knn |"))
    assert "FAILED" not in knn_row and "nan" not in knn_row
    failures = md.split("## Failures")[1]
    assert "walking: ours[short-dwell] failed: ValueError: a mean dwell of 0.05 s must be longer than one observation" in failures


def test_a_failed_variant_that_was_not_chosen_does_not_fail_the_run():
    from sparsemocap.eval.cli import _failed_choices
    from sparsemocap.eval.protocol import MotionResult, _row

    ok = {"rms_cm": 1.0, "rms_heading_free_cm": 1.0, "mpjpe_cm": 1.0, "jitter_ratio": 1.0, "per_frame": {}}
    res = MotionResult("walking", [_row("walking", "ours", ok, 0.1, 10), _row("walking", "ours:soft", None, 0.0, 10),
                                   _row("walking", "knn", None, 0.0, 10)], {})
    assert res.rows[1].failed and res.rows[1].note == "FAILED"
    assert _failed_choices([res]) == ["walking: knn"]


# ------------------------------------------------------------------ 2, 6: training configs

@pytest.mark.parametrize("model, key, message", [
    ("length: 1", "model.length", "The 'length' parameter of ReconstructionModel must be an int in the range [2, inf). Got 1"),
    ("length: 0", "model.length", "The 'length' parameter of ReconstructionModel must be an int in the range [2, inf). Got 0"),
    ("hop: 0", "model.hop", "The 'hop' parameter of ReconstructionModel must be an int in the range [1, inf) or None. Got 0"),
])
def test_train_refuses_a_length_or_hop_without_clips_by_key(tmp_path, capsys, model, key, message):
    """These used to end in a ZeroDivisionError traceback (eval/methods.py n_clips_of)."""
    cfg = _write(tmp_path, f'name: a\ntrials: ["02_01"]\nmodel:\n  {model}\n', "l.yaml")
    assert main(["train", str(cfg), "-o", str(tmp_path / "x.smc")]) == 2
    err = _err(capsys)
    assert f"l.yaml:4: {key}: {message}" in err
    assert not (tmp_path / "x.smc").exists()


def test_n_clips_of_refuses_a_bad_length_or_hop_with_a_value_error():
    from sparsemocap.eval.methods import n_clips_of

    for length, hop in ((1, None), (10, 0), (0, None)):
        with pytest.raises(ValueError, match=f"length={length}, hop="):
            n_clips_of([], length, hop)


@pytest.mark.parametrize("text, error", [
    ('trials: ["02_01"]\nmethods: []\n', r"t\.yaml:2: methods: list at least one method"),
    ('trials: ["02_01"]\nmethods: [ours, knn, ours]\n', r"methods\[2\]: method 'ours' is listed twice"),
    ('trials: ["02_01"]\ncategories: {"02_03": running}\n',
     r"t\.yaml:2: categories\.02_03: names no trial of 'trials' \(trials are 02_01\)"),
    ('trials: ["02_01"]\nbaselines: {knn: {k: 0}}\n', r"baselines\.knn\.k: The 'k' parameter of KNNBaseline must be an int"),
    ('trials: ["02_01"]\nframes: -5\n', r"t\.yaml:2: frames: must be null"),
])
def test_a_training_config_that_makes_no_sense_is_refused_by_key(tmp_path, text, error):
    with pytest.raises(ConfigError, match=error):
        load_train_config(_write(tmp_path, text, "t.yaml"))


def test_train_with_no_methods_writes_no_model(tmp_path, capsys):
    cfg = _write(tmp_path, 'trials: ["02_01"]\nmethods: []\n', "t.yaml")
    assert main(["train", str(cfg), "-o", str(tmp_path / "m.smc")]) == 2
    assert "methods: list at least one method" in _err(capsys) and not (tmp_path / "m.smc").exists()


# ------------------------------------------------------------------ 7: not a config file

@pytest.mark.parametrize("verb", ["train", "eval"])
@pytest.mark.parametrize("kind", ["folder", "binary"])
def test_a_folder_or_binary_file_given_as_config_is_named(tmp_path, capsys, verb, kind):
    path = tmp_path / "adir"
    if kind == "folder":
        path.mkdir()
    else:
        path.write_bytes(b"SMC\x00\x89\xff\xfe binary model bytes")
    out = ["-o", str(tmp_path / "m.smc")] if verb == "train" else ["--out", str(tmp_path / "e")]
    assert main([verb, str(path), *out]) == 2
    err = _err(capsys)
    want = "is a folder, not a config file" if kind == "folder" else "not a text (UTF-8) config file"
    assert f"{path}: {want}" in err and len(err.strip().splitlines()) == 1


# ------------------------------------------------------------------ 4: missing data

def test_eval_with_a_missing_data_folder_fails_before_any_work(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("SPARSEMOCAP_DATA", str(tmp_path / "nonexistent"))
    out = tmp_path / "evb"
    assert main(["eval", "--only", "walking", "--frames", "100", "--out", str(out)]) == 2
    err = _err(capsys)
    assert "motions 'walking'.train[0]" in err and f"data folder {tmp_path / 'nonexistent'}" in err
    assert "does not exist" in err and not out.exists()


def test_eval_names_the_config_key_of_a_trial_that_is_not_there(tmp_path, shared_data, capsys):
    cfg = _write(tmp_path, f'data_root: {shared_data}\nmotions:\n  - {{name: walking, train: ["02_01"], test: "02_99"}}\n',
                 "e.yaml")
    assert main(["eval", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = _err(capsys)
    assert "e.yaml: motions 'walking'.test: trial 02_99 not found" in err and not (tmp_path / "o").exists()


# ------------------------------------------------------------------ 8: an output that only a real write finds bad

@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_prepare_output_probes_with_a_real_file(monkeypatch):
    """``os.access`` says yes to root in /proc; creating a file there fails for everyone."""
    import os

    from sparsemocap.resources import OutputError, prepare_output

    monkeypatch.setattr(os, "access", lambda *a, **k: True)  # as for root
    with pytest.raises(OutputError, match=r"/proc/m\.smc: the folder /proc is not writable"):
        prepare_output("/proc/m.smc")


def test_prepare_output_leaves_no_probe_file(tmp_path):
    from sparsemocap.resources import prepare_output

    prepare_output(tmp_path / "m.smc")
    prepare_output(tmp_path / "d", directory=True)
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["d"]


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_train_refuses_an_output_in_proc_before_training(capsys):
    assert main(["train", str(REPO / "config" / "train.yaml"), "-o", "/proc/m.smc"]) == 2
    err = _err(capsys)
    assert "/proc/m.smc: the folder /proc is not writable" in err and "train:" not in err  # no progress: no work


def test_train_reports_a_failed_save_in_one_line(tmp_path, capsys, monkeypatch):
    import sparsemocap.eval.cli as cli
    import sparsemocap.model as model

    def full_disk(path, *a, **k):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(cli, "train_models", lambda cfg, progress=None: ({}, {}))  # the training is not the point
    monkeypatch.setattr(model, "save_model", full_disk)
    out = tmp_path / "m.smc"
    assert main(["train", str(REPO / "config" / "train.yaml"), "-o", str(out), "-q"]) == 1
    assert f"{out}: cannot write the model: No space left on device" in _err(capsys)


# ------------------------------------------------------------------ 3, 9: reconstruct

@pytest.fixture(scope="module")
def small_model(tmp_path_factory, shared_data):
    tmp = tmp_path_factory.mktemp("model")
    cfg = tmp / "train.yaml"
    cfg.write_text(f"trials: ['02_01']\ndata_root: {shared_data}\nframes: 240\nmethods: [ours, knn]\n"
                   "model: {n_clusters: 4}\n")
    assert main(["train", str(cfg), "-o", str(tmp / "m.smc"), "-q"]) == 0
    return tmp / "m.smc"


@pytest.mark.parametrize("stop, frames_at_rate", [(18, 9), (1, 1)])
def test_reconstruct_refuses_a_take_shorter_than_one_window(tmp_path, shared_data, small_model, capsys, stop,
                                                            frames_at_rate):
    from sparsemocap.motion import load_motion, write_bvh

    short = tmp_path / "t.bvh"
    write_bvh(load_motion(shared_data / "cmu/02/02_02.amc").cut(0, stop), short)
    out = tmp_path / "o.bvh"
    assert main(["reconstruct", "--model", str(small_model), "--motion", str(short), "-o", str(out)]) == 2
    err = _err(capsys)
    assert f"{short}: {stop} frame(s) at 120 fps are {frames_at_rate} at the model rate of 60 Hz" in err
    assert "shorter than one window of ours (10 frames); give at least 19 frames" in err and not out.exists()


def test_reconstruct_refuses_a_negative_seed_by_option(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["reconstruct", "--model", "m.smc", "--motion", "02_02", "--seed", "-1", "-o", str(tmp_path / "o.bvh")])
    assert e.value.code == 2
    assert "argument --seed: must be >= 0, got -1" in _err(capsys)


def test_reconstruct_help_states_every_option(capsys):
    with pytest.raises(SystemExit):
        main(["reconstruct", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--method {ours,knn,pca,lda,polynomial} which of the model's methods reconstructs (default ours" in text
    assert "-q, --quiet no summary line" in text and "--recording RECORDING recorded MCAP" in text


# ------------------------------------------------------------------ 9, 10: the README says what the verbs do

def test_readme_documents_recording_and_when_categories_csv_is_written():
    readme = (REPO / "README.md").read_text()
    line = next(x for x in readme.splitlines() if x.startswith("- `sparsemocap reconstruct "))
    assert "--recording run.mcap" in line and "default `ours`" in line
    line = next(x for x in readme.splitlines() if x.startswith("- `sparsemocap eval "))
    assert "`DIR/categories.csv` (mixed-model category accuracy, when the mixed model is evaluated)" in line
    assert "files already in `DIR` that a run does not write are left as they are" in line


def test_eval_help_says_when_categories_csv_is_written(capsys):
    with pytest.raises(SystemExit):
        main(["eval", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "when the mixed model is evaluated, DIR/categories.csv" in text
    assert "Files already in DIR that this run does not write are left as they are" in text
