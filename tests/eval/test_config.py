"""Config checking: errors name the file, the line and the key."""

import textwrap

import numpy as np
import pytest

from sparsemocap.eval.config import ConfigError, load_eval_config, load_train_config


def _write(tmp_path, text, name="eval.yaml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


GOOD = """\
motions:
  - {name: walking, train: ["02_01"], test: "02_02"}
"""


def test_defaults_are_filled(tmp_path):
    cfg = load_eval_config(_write(tmp_path, GOOD))
    assert cfg["seeds"] == {"train": 1, "test": 2, "validation": 3}
    assert cfg["motions"][0]["category"] == "walking"
    assert cfg["methods"]["ours"]["variants"] == {"thesis": {}}
    assert cfg["selection"]["folds"] == 3


def test_unknown_key_in_a_motion_names_it_with_its_line(tmp_path):
    p = _write(tmp_path, """\
        seeds: {train: 1}
        motions:
          - name: walking
            trian: ["02_01"]
            test: "02_02"
        """)
    with pytest.raises(ConfigError, match=r"eval\.yaml:4: motions\[0\]\.trian: unknown key 'trian'"):
        load_eval_config(p)


# (text appended to / replacing the good config, expected error): each names the key and what was wrong
BAD_EVAL_CONFIGS = [
    ("seeds: {train: one}\n" + GOOD, r"seeds\.train: expected int, got str"),
    (GOOD + "methods:\n  ours:\n    variants:\n      soft: {emision: soft}\n",
     r"methods\.ours\.variants\.soft\.emision: unknown model parameter 'emision'"),
    (GOOD + "methods:\n  knn: {kk: [1, 2]}\n", r"methods\.knn\.kk: unknown knn parameter 'kk'"),
    (GOOD + "mixed: {motions: [walking, swimming]}\n", r"mixed\.motions\[1\]: unknown motion 'swimming'"),
    ("motions:\n  - {name: walking, test: '02_02'}\n", r"motions\[0\]: key 'train' must list at least one trial"),
    (GOOD + "heading_alignment: per-frame\n", r"heading_alignment: must be sequence, start or none, got 'per-frame'"),
    # the poses are filtered at the model rate (60 Hz): the cut-off must stay below its Nyquist frequency
    (GOOD + "pose_cutoff_hz: 30\n", r"pose_cutoff_hz: must be null \(poses as captured\) or a cut-off in \(0, 30\) Hz"),
    (GOOD + "pose_cutoff_hz: 0\n", r"pose_cutoff_hz: must be null"),
    (GOOD + "pose_cutoff_hz: yes\n", r"pose_cutoff_hz: must be null"),
    # valid one by one, not together: refused as the config loads, naming the candidate (no run first)
    (GOOD + "methods:\n  ours:\n    variants:\n      late: {window: [1, 3], decision_lag: 1}\n",
     r"eval\.yaml:6: methods\.ours\.variants\.late: candidate \{'window': 1\} \(with the params of motion 'walking'\): "
     r"decision_lag=1 must be smaller than window=1"),
    (GOOD + "methods:\n  ours:\n    params: {length: 10, hop: 10}\n",
     r"eval\.yaml:5: methods\.ours\.params: hop=10 must be smaller than length=10"),
    (GOOD + "mixed:\n  variants:\n    jump: {transition_jump: 0.5, candidate_clusters: 2}\n",
     r"mixed\.variants\.jump: \(with the mixed model's params\): transition_jump=0\.5 decodes exactly"),
]


@pytest.mark.parametrize("text, error", BAD_EVAL_CONFIGS)
def test_a_bad_eval_config_names_the_key(tmp_path, text, error):
    with pytest.raises(ConfigError, match=error):
        load_eval_config(_write(tmp_path, text))


def test_train_config_bad_key_and_method(tmp_path):
    p = _write(tmp_path, "trials: ['02_01']\nmodel: {n_cluster: 4}\n", "train.yaml")
    with pytest.raises(ConfigError, match=r"train\.yaml:2: model\.n_cluster: unknown model parameter 'n_cluster'"):
        load_train_config(p)
    p = _write(tmp_path, "trials: ['02_01']\nmethods: [ours, svm]\n", "train.yaml")
    with pytest.raises(ConfigError, match=r"methods\[1\]: unknown method 'svm'"):
        load_train_config(p)
    p = _write(tmp_path, "trails: ['02_01']\n", "train.yaml")
    with pytest.raises(ConfigError, match=r"train\.yaml:1: trails: unknown key 'trails'"):
        load_train_config(p)
    p = _write(tmp_path, "trials: ['02_01']\nmodel: {emission: hard, single_path_radius: 1.0}\n", "train.yaml")
    with pytest.raises(ConfigError, match=r"train\.yaml:2: model: single_path_radius=1\.0 gates .* needs emission='feature'"):
        load_train_config(p)


def test_shipped_configs_load():
    cfg = load_eval_config()
    assert {m["name"] for m in cfg["motions"]} >= {"walking", "running", "sword playing", "baseball pitch",
                                                   "basketball free throw"}
    from sparsemocap.eval.config import default_config_path
    assert load_train_config(default_config_path("train.yaml"))["trials"] == ["02_01"]


def test_trial_paths_are_relative_to_the_config_file_as_the_dataset_is(tmp_path, monkeypatch):
    """A config's trial paths and dataset mean the same file whatever folder it is run from; ids stay ids."""
    folder = tmp_path / "configs"
    folder.mkdir()
    f = folder / "train.yaml"
    f.write_text('trials: ["../mocap/02/02_01.amc", "02_02", "/abs/09_06.amc"]\n'
                 'categories: {"../mocap/02/02_01.amc": walking}\n')
    monkeypatch.chdir(tmp_path / "configs")
    cfg = load_train_config(f)
    first = str(folder / "../mocap/02/02_01.amc")
    assert cfg["trials"] == [first, "02_02", "/abs/09_06.amc"]
    assert cfg["categories"][first] == "walking"


def test_train_config_pose_cutoff_is_checked_and_trains_on_filtered_poses(tmp_path, shared_data):
    from sparsemocap.eval.cli import train_models
    from sparsemocap.eval.takes import make_take

    p = _write(tmp_path, "trials: ['02_01']\npose_cutoff_hz: 45\n", "train.yaml")
    with pytest.raises(ConfigError, match=r"train\.yaml:2: pose_cutoff_hz: must be null \(poses as captured\) or a "
                                          r"cut-off in \(0, 30\) Hz"):
        load_train_config(p)
    fitted = {}
    for c in ("null", "8"):
        p = _write(tmp_path, f"trials: ['02_01']\ndata_root: {shared_data}\nframes: 240\nmethods: [knn]\n"
                             f"pose_cutoff_hz: {c}\n", "train.yaml")
        fitted[c] = train_models(load_train_config(p), progress=lambda _: None)[0]["knn"]
    # the clips hold the take's poses as make_take filters them (the sensors, hence the windows, are unchanged)
    take = make_take("02_01", category="walking", seed=1, data_root=shared_data, frames=240, pose_cutoff_hz=8.0).take
    np.testing.assert_allclose(fitted["8"].clips_.rotations[0], take.rotations[:10], atol=1e-12)
    np.testing.assert_array_equal(fitted["8"].clips_.sensors, fitted["null"].clips_.sensors)
    assert not np.allclose(fitted["8"].clips_.rotations, fitted["null"].clips_.rotations, atol=1e-4)
