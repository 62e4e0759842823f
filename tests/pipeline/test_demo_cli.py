"""The demo verb's checks before work, its model cache key and its deadline (no graph is launched here)."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from sparsemocap.cli import main
from sparsemocap.pipeline.cli import _lines
from sparsemocap.pipeline.training import _inputs


def test_a_missing_trial_is_named_before_any_training(tmp_path, monkeypatch, capsys, shared_data):
    monkeypatch.setenv("SPARSEMOCAP_DATA", str(shared_data))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    t0 = time.monotonic()
    assert main(["demo", "--out", str(tmp_path / "out"), "--trial", "99_99"]) == 2
    err = capsys.readouterr().err
    assert "trial 99_99 not found" in err and "Traceback" not in err
    assert time.monotonic() - t0 < 10.0  # refused up front: training 02_01 alone takes longer than that
    assert not (tmp_path / "cache").exists() and not (tmp_path / "out").exists()


def test_a_missing_data_folder_is_named(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("SPARSEMOCAP_DATA", str(tmp_path / "nope"))
    assert main(["demo", "--out", str(tmp_path / "out")]) == 2
    assert f"data folder {tmp_path / 'nope'}" in capsys.readouterr().err


def test_a_negative_seed_is_refused_by_the_parser(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["demo", "--out", str(tmp_path / "out"), "--seed", "-1"])
    assert exc.value.code == 2 and "--seed" in capsys.readouterr().err


def test_the_model_cache_key_follows_the_data_files(tmp_path, monkeypatch, shared_data):
    """The same trial read from another data folder is another input: the cached model is not reused for it."""
    copy = tmp_path / "data" / "cmu" / "02"
    copy.mkdir(parents=True)
    for name in ("02.asf", "02_01.amc"):
        (copy / name).write_bytes((shared_data / "cmu" / "02" / name).read_bytes())
    monkeypatch.setenv("SPARSEMOCAP_DATA", str(shared_data))
    a = _inputs(["02_01"])
    monkeypatch.setenv("SPARSEMOCAP_DATA", str(tmp_path / "data"))
    b = _inputs(["02_01"])
    assert a["trial_files"]["02_01"][0] != b["trial_files"]["02_01"][0]
    assert b["trial_files"]["02_01"][0] == str((copy / "02_01.amc").resolve())
    assert a["sensors"] == b["sensors"] and "sites" in a["sensors"]


def test_the_deadline_holds_when_the_graph_falls_silent():
    """A child that writes nothing: the line queue times out instead of blocking the demo for ever."""
    import queue

    proc = subprocess.Popen([sys.executable, "-c", "import time; print('up', flush=True); time.sleep(30)"],
                            stdout=subprocess.PIPE, text=True)
    try:
        lines = _lines(proc.stdout)
        assert lines.get(timeout=20.0) == "up\n"
        t0 = time.monotonic()
        with pytest.raises(queue.Empty):
            lines.get(timeout=0.5)
        assert time.monotonic() - t0 < 5.0
    finally:
        proc.kill()
        proc.wait()
    assert lines.get(timeout=10.0) is None  # EOF once the child is gone


class _ParamNode:
    """What load_node_model asks of a node: its name and one declared parameter."""

    def __init__(self, value):
        self.value = value

    def get_fully_qualified_name(self):
        return "/probe"

    def declare_parameter(self, name, default, description=""):
        return self.value


def test_a_methods_file_stands_in_for_a_models_folder(models, tmp_path):
    """models:=m.smc gives the nodes m.smc/ours.smc, m.smc/knn.smc, ...: each its method of the one file."""
    from sparsemocap.graph.params import ParameterError
    from sparsemocap.model import KNNBaseline, ReconstructionModel, load_model, save_model
    from sparsemocap.nodes.feature_extractor import load_node_model

    methods = tmp_path / "m.smc"
    save_model(methods, {"ours": load_model(models / "ours.smc"), "knn": load_model(models / "knn.smc")})
    assert isinstance(load_node_model(_ParamNode(str(methods / "ours.smc"))), ReconstructionModel)
    assert isinstance(load_node_model(_ParamNode(str(methods / "knn.smc")), method="knn"), KNNBaseline)
    with pytest.raises(ParameterError, match=r"holds the methods \['knn', 'ours'\], not 'lda'"):
        load_node_model(_ParamNode(str(methods / "lda.smc")), method="lda")
    with pytest.raises(ParameterError, match="no such model file.*models:=DIR or models:=FILE"):
        load_node_model(_ParamNode(str(tmp_path / "nowhere" / "ours.smc")))
