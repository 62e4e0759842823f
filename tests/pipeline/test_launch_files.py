"""Every pipeline launch file resolves, and swapping the source changes only the sensor half."""

from __future__ import annotations

import pytest

from sparsemocap.graph.launch import parse_launch_file

DECODE = {"/feature_extractor", "/hmm_decoder", "/blender"}
BASELINES = {"/knn_decoder", "/pca_decoder", "/lda_decoder", "/polynomial_decoder"}


def _names(file, **args):
    plan = parse_launch_file(f"launch/{file}", {k: str(v) for k, v in args.items()})
    return {p.fqn if p.kind == "node" else p.label for p in plan.processes}, plan


def test_sim_graph_and_source_swap():
    sim, plan = _names("sim.yaml", models="/m")
    assert DECODE | {"/sim_imu", "/ground_truth", "/visualiser"} == sim
    virt, _ = _names("sim.yaml", models="/m", source="virtual_wiimote")
    assert virt - sim == {f"/{s}/{n}" for s in ("left_wrist", "right_wrist", "left_ankle", "right_ankle")
                          for n in ("wiimote_driver", "calibrator")}
    assert sim - virt == {"/sim_imu"}
    fe = next(p for p in plan.processes if p.kind == "node" and p.fqn == "/feature_extractor")
    assert fe.params["model"] == "/m/ours.smc" and fe.respawn


def test_compare_runs_truth_ours_and_four_baselines():
    names, plan = _names("compare.yaml", models="/m", video="/o/c.mp4")
    assert DECODE | BASELINES | {"/sim_imu", "/ground_truth", "/visualiser"} == names
    vis = next(p for p in plan.processes if p.kind == "node" and p.fqn == "/visualiser")
    assert "knn/pose" in vis.params["topics"] and vis.params["video"] == "/o/c.mp4"
    methods = {p.params["method"]: p.params["model"] for p in plan.processes if p.fqn in BASELINES}
    assert methods == {m: f"/m/{m}.smc" for m in ("knn", "pca", "lda", "polynomial")}


def test_the_junction_argument_reaches_ours_and_every_baseline_alike():
    _, plan = _names("compare.yaml", models="/m", junction_tau="0.06")
    nodes = {p.fqn: p.params for p in plan.processes if p.kind == "node"}
    assert {fqn: nodes[fqn]["junction_tau"] for fqn in BASELINES | {"/blender"}} == \
        {fqn: 0.06 for fqn in BASELINES | {"/blender"}}
    _, plan = _names("compare.yaml", models="/m")  # default: every model's own junction
    assert {p.params["junction_tau"] for p in plan.processes if p.kind == "node" and p.fqn in BASELINES} == {-1}


@pytest.mark.parametrize("file,args,expect", [
    ("pipeline.yaml", {"models": "/m"}, DECODE | {"/visualiser", "/right_wrist/wiimote_driver"}),
    ("playback.yaml", {"models": "/m", "bag": "/b.mcap"}, DECODE | {"/visualiser", "player"}),
    ("record.yaml", {"out": "/r.mcap", "source": "sim_imu"}, {"/sim_imu", "recorder"}),
    ("collect.yaml", {"source": "virtual_wiimote"}, {"/collector", "/visualiser", "/left_wrist/calibrator"}),
])
def test_other_launch_files(file, args, expect):
    names, _ = _names(file, **args)
    assert expect <= names


def test_recording_stops_when_the_recorder_cannot_record():
    """record.yaml's recorder is required: if it exits (an unwritable out:=) the sensors are not left running."""
    _, plan = _names("record.yaml", out="/r.mcap", source="sim_imu")
    assert next(p for p in plan.processes if p.label == "recorder").required


def test_an_extra_visualiser_gets_its_own_name_and_topics():
    names, plan = _names("visualiser.yaml", name="viz2", topics="[pose, truth/pose]", video="/o/v.mp4")
    assert names == {"/viz2"}
    vis = plan.processes[0]
    assert vis.params["video"] == "/o/v.mp4" and "truth/pose" in vis.params["topics"]
