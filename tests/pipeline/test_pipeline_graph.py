"""The live graph as real processes: lock-step parity with offline decoding (and of the composed chain
with the separate one), a stopped subject holding its pose, a decoder killed and respawned, a
visualiser attached late."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys

import numpy as np
import pytest
from helpers import Launch, Probe, private_graph, stop

from sparsemocap.pipeline import sim, stream
from sparsemocap.pipeline.messages import Header, SkeletonPose, pose_arrays, stamp_of

pytestmark = pytest.mark.timeout(180)

HOLD_S, DURATION_S = 1.0, 3.0


def run_lockstep(models, compose: str = "false", *args: str):
    """02_02 in lock-step with the subject stopping at 1.0 s (held until 3.0 s): our poses, the start
    stamp, the graph's node names and the launcher's output lines. ``args``: more launch arguments."""
    g = private_graph()
    run = Launch(g, "launch/sim.yaml", f"models:={models}", "viz:=false", "truth:=false", "rate_factor:=0",
                 f"hold_after_s:={HOLD_S}", f"duration_s:={DURATION_S}", f"compose:={compose}",
                 "wait_for_topics:=[observation, paths, pose]", *args)
    try:
        run.wait_daemon()
        probe = Probe(g, {"pose": SkeletonPose, "sim/start": Header})
        n_expected = int(DURATION_S * 60) - 10   # every frame after the first window's start, about
        probe.spin_until(lambda: len(probe.msgs["pose"]) >= n_expected, 150, "the lock-step run")
        run.expect("samples published", timeout=150)
        probe.spin_once(0.5)
        poses, start = list(probe.msgs["pose"]), probe.msgs["sim/start"][0]
        names = {n["name"] for n in probe._request({"op": "graph"})["nodes"]}
        probe.destroy_node()
    finally:
        run.stop()
    return poses, int(start.stamp.to_ns()), names, list(run.lines)


@pytest.fixture(scope="module")
def lockstep_run(models):
    poses, start, _, _ = run_lockstep(models)
    return poses, start


def test_composed_chain_gives_the_same_poses_as_separate_processes_in_lockstep(lockstep_run, models):
    """Bit-identical: the same samples through one container (objects handed over) and three processes
    (CDR over sockets); stamps compared relative to each run's start."""
    sep, t_sep = lockstep_run
    comp, t_comp, names, lines = run_lockstep(models, compose="true")
    assert any("started 'decoding'" in line for line in lines)  # really one process ...
    assert {"/feature_extractor", "/hmm_decoder", "/blender"} <= names  # ... with each node's own registry entry
    n = min(len(sep), len(comp))
    assert n >= int(DURATION_S * 60) - 10
    sep, comp = sep[:n], comp[:n]
    np.testing.assert_array_equal([stamp_of(p) - t_comp for p in comp], [stamp_of(p) - t_sep for p in sep])
    for a, b in zip(sep, comp):
        for x, y in zip(pose_arrays(a), pose_arrays(b)):
            np.testing.assert_array_equal(x, y)
        assert (a.stopped, a.clip, a.category) == (b.stopped, b.clip, b.category)


def test_lockstep_graph_equals_offline_decoding(lockstep_run, models):
    """Bit-identical: the same stamped samples decoded offline (frames_from_samples + model.reconstruct)."""
    from sparsemocap.model import load_model

    poses, t0 = lockstep_run
    motion = sim.hold_after(sim.load_trial("02_02"), HOLD_S, DURATION_S)
    samples = sim.device_samples(motion, seed=2)
    rec = {s: (t0 + np.round(v.times * 1e9).astype(np.int64), v.accel, v.gyro) for s, v in samples.items()}
    origin, frames = stream.frames_from_samples(rec, list(samples))
    rot_off, root_off = load_model(models / "ours.smc").reconstruct(frames)
    rot = np.stack([pose_arrays(p)[0] for p in poses])
    root = np.stack([pose_arrays(p)[1] for p in poses])
    assert len(poses) >= len(frames) - 10
    np.testing.assert_array_equal(rot, rot_off[:len(rot)])
    np.testing.assert_array_equal(root, root_off[:len(root)])
    # stamps: frame k of the clock at origin + k/60 s
    k = np.round((np.array([stamp_of(p) for p in poses]) - origin) * 60 / 1e9)
    np.testing.assert_array_equal(k, np.arange(len(poses)))


def test_a_late_decision_in_the_graph_equals_offline_and_keeps_each_frame_s_stamp(models, tmp_path):
    """decision_lag 1 through the real processes: hmm_decoder publishes each observation's paths one
    observation late with that observation's stamp, so the poses are still offline's frames and stamps."""
    from sparsemocap.model import load_model, save_model

    model = load_model(models / "ours.smc")
    model.set_params(decision_lag=1)
    save_model(tmp_path / "ours.smc", model)
    lagged = {}
    for override in ("-1", "0"):  # the model's own lag, and hmm_decoder's parameter turning it off
        poses, t0, _, _ = run_lockstep(tmp_path, "false", f"decision_lag:={override}")
        motion = sim.hold_after(sim.load_trial("02_02"), HOLD_S, DURATION_S)
        samples = sim.device_samples(motion, seed=2)
        rec = {s: (t0 + np.round(v.times * 1e9).astype(np.int64), v.accel, v.gyro) for s, v in samples.items()}
        origin, frames = stream.frames_from_samples(rec, list(samples))
        rot_off, root_off = (model if override == "-1" else load_model(models / "ours.smc")).reconstruct(frames)
        rot = np.stack([pose_arrays(p)[0] for p in poses])
        lagged[override] = rot
        assert len(poses) >= len(frames) - 10 - model.hop_  # with the lag the last observation waits for one more
        np.testing.assert_array_equal(rot, rot_off[:len(rot)])
        np.testing.assert_array_equal(np.stack([pose_arrays(p)[1] for p in poses]), root_off[:len(rot)])
        k = np.round((np.array([stamp_of(p) for p in poses]) - origin) * 60 / 1e9)
        np.testing.assert_array_equal(k, np.arange(len(poses)))
    n = min(len(r) for r in lagged.values())
    assert not np.array_equal(lagged["-1"][:n], lagged["0"][:n])  # the lag changed what is played


@pytest.mark.parametrize("arg,error", [
    ("decision_lag:=3", r"parameter 'decision_lag': decision_lag=3 must be smaller than window=3"),  # hmm_decoder
    ("junction_tau:=-2", r"parameter 'junction_tau': -2.0 is not a time constant >= 0 s"),  # blender
])
def test_a_decoding_parameter_the_model_cannot_take_stops_its_node_with_the_reason(models, arg, error):
    g = private_graph()
    run = Launch(g, "launch/sim.yaml", f"models:={models}", "viz:=false", "truth:=false", arg)
    try:
        run.expect(error, timeout=60)
    finally:
        run.stop()


def test_the_blender_s_spring_junction_in_the_graph_equals_offline(lockstep_run, models):
    """blender's junction_tau parameter through the real processes: the poses are offline's with the model's
    junction_tau set to it, and differ from the model's own (linear) junction."""
    from sparsemocap.model import load_model

    poses, t0, _, _ = run_lockstep(models, "false", "junction_tau:=0.06")
    motion = sim.hold_after(sim.load_trial("02_02"), HOLD_S, DURATION_S)
    samples = sim.device_samples(motion, seed=2)
    rec = {s: (t0 + np.round(v.times * 1e9).astype(np.int64), v.accel, v.gyro) for s, v in samples.items()}
    _, frames = stream.frames_from_samples(rec, list(samples))
    model = load_model(models / "ours.smc")
    assert model.junction_tau is None  # the fixture's model joins linearly: the parameter is what changes it
    rot_off, root_off = model.set_params(junction_tau=0.06).reconstruct(frames)
    rot = np.stack([pose_arrays(p)[0] for p in poses])
    np.testing.assert_array_equal(rot, rot_off[:len(rot)])
    np.testing.assert_array_equal(np.stack([pose_arrays(p)[1] for p in poses]), root_off[:len(rot)])
    own = np.stack([pose_arrays(p)[0] for p in lockstep_run[0]])
    n = min(len(own), len(rot))
    assert not np.array_equal(own[:n], rot[:n])


def test_stopped_subject_holds_the_pose(lockstep_run):
    poses, t0 = lockstep_run
    late = [p for p in poses if stamp_of(p) > t0 + (HOLD_S + 1.0) * 1e9]   # well after the stop (window + history)
    assert len(late) > 30
    assert all(p.stopped for p in late)
    first = pose_arrays(late[0])[2]
    for p in late:
        np.testing.assert_array_equal(pose_arrays(p)[2], first)
    moving = [p for p in poses if stamp_of(p) < t0 + HOLD_S * 1e9]
    assert not any(p.stopped for p in moving)
    # while moving, the pose changes from frame to frame
    assert np.ptp(np.stack([pose_arrays(p)[2] for p in moving]), axis=0).max() > 0.05


@pytest.fixture(scope="module")
def live_graph(models):
    """A real-time looping sim graph (no visualiser) and a probe on its pose topic."""
    g = private_graph()
    run = Launch(g, "launch/sim.yaml", f"models:={models}", "viz:=false", "loop:=true",
                 "wait_for_topics:=[observation, paths, pose, truth/pose]")
    try:
        run.wait_daemon()
        probe = Probe(g, {"pose": SkeletonPose, "truth/pose": SkeletonPose})
        yield run, probe
        probe.destroy_node()
    finally:
        run.stop()


def test_sim_graph_produces_poses(live_graph):
    run, probe = live_graph
    probe.spin_until(lambda: len(probe.msgs["pose"]) >= 120 and len(probe.msgs["truth/pose"]) >= 120, 90, "poses")
    st = np.array([stamp_of(p) for p in probe.msgs["pose"]])
    assert np.all(np.diff(st) > 0)
    np.testing.assert_allclose(np.median(np.diff(st)), 1e9 / 60, rtol=1e-3)
    rot, root, pos = pose_arrays(probe.msgs["pose"][-1])
    np.testing.assert_allclose(np.linalg.norm(rot, axis=1), 1.0, atol=1e-9)
    assert pos.shape == (31, 3) and np.all(np.isfinite(pos))


def test_late_visualiser_renders_frames(live_graph, tmp_path):
    run, probe = live_graph
    probe.spin_until(lambda: len(probe.msgs["pose"]) >= 30, 90, "poses")
    env = dict(os.environ, SPARSEMOCAP_GRAPH=run.graph, PYTHONUNBUFFERED="1")
    png, mp4 = tmp_path / "late.png", tmp_path / "late.mp4"
    vis = subprocess.Popen([sys.executable, "-m", "sparsemocap", "run", "visualiser", "--ros-args",
                            "-p", "topics:=[truth/pose, pose]", "-p", f"video:={mp4}", "-p", f"png:={png}",
                            "-p", "off_screen:=true", "-p", "width:=320", "-p", "height:=240", "-p", "fps:=10.0"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    try:
        for line in vis.stdout:
            probe.spin_once(0)
            if "first frame rendered" in line:
                break
        else:
            pytest.fail("the late visualiser exited without rendering")
        n = len(probe.msgs["pose"])
        probe.spin_until(lambda: len(probe.msgs["pose"]) >= n + 60, 60, "a second of poses while it renders")
        vis.send_signal(signal.SIGINT)
        out, _ = vis.communicate(timeout=60)
    finally:
        if vis.poll() is None:
            vis.kill()
            vis.wait()
    m = re.search(r"rendered (\d+) frame.*poses received: truth (\d+), ours (\d+)", out)
    assert m and int(m.group(1)) >= 1, out
    assert int(m.group(2)) > 0 and int(m.group(3)) > 0, out   # both avatars fed (truth keeps looping with the source)
    import imageio.v3 as iio

    assert png.exists(), out
    img = iio.imread(png)
    assert img.shape == (240, 320, 3) and img.std() > 5     # not a blank frame
    assert mp4.stat().st_size > 1000


def test_killed_decoder_is_respawned_and_poses_resume(live_graph):
    run, probe = live_graph
    probe.spin_until(lambda: len(probe.msgs["pose"]) >= 30, 90, "poses")
    pid = int(run.expect(r"started 'hmm_decoder' \(pid (\d+)\)", timeout=10).group(1))
    os.kill(pid, signal.SIGKILL)
    run.expect(r"'hmm_decoder' died .*respawning", timeout=30)
    run.expect(r"started 'hmm_decoder' \(pid (\d+)\)", timeout=30)
    n = len(probe.msgs["pose"])
    probe.spin_until(lambda: len(probe.msgs["pose"]) >= n + 60, 90, "poses after the respawn")
    st = np.array([stamp_of(p) for p in probe.msgs["pose"][n:]])
    assert np.all(np.diff(st) > 0)


def test_a_silent_site_is_reported_by_the_feature_extractor(models):
    """A source without the right ankle: the extractor says so (log and ~/status) and makes up nothing."""
    import time

    from sparsemocap.graph.daemon import daemon_command, is_running
    from sparsemocap.pipeline.messages import Observation, String

    g = private_graph()
    env = dict(os.environ, SPARSEMOCAP_GRAPH=g, PYTHONUNBUFFERED="1")
    procs = [subprocess.Popen(daemon_command(g), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 20
        while not is_running(g, 0.2):
            assert time.monotonic() < deadline, "no daemon"
        fe = subprocess.Popen([sys.executable, "-m", "sparsemocap", "run", "feature_extractor", "--ros-args",
                               "-p", f"model:={models / 'ours.smc'}"], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
        procs.append(fe)
        probe = Probe(g, {"/feature_extractor/status": String, "observation": Observation})
        probe.spin_until(lambda: probe.msgs["/feature_extractor/status"], 60, "the extractor's status")
        procs.append(subprocess.Popen([sys.executable, "-m", "sparsemocap", "run", "sim_imu", "--ros-args",
                                       "-p", "sites:=[left_wrist, right_wrist, left_ankle]", "-p", "loop:=true"],
                                      env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        probe.spin_until(lambda: probe.msgs["/feature_extractor/status"][-1].data == "waiting for right_ankle",
                         60, "the report of the silent site")
        assert not probe.msgs["observation"]
        probe.destroy_node()
    finally:
        for p in reversed(procs):
            stop(p, signal.SIGINT)
    out = fe.stdout.read()
    assert "no samples from right_ankle yet" in out, out
