"""Parity: an MCAP recording played in lock-step through playback.yaml gives the offline decoding's poses exactly."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import Launch, Probe, private_graph

from sparsemocap.pipeline import offline, sim
from sparsemocap.pipeline.messages import SkeletonPose, pose_arrays, stamp_of

pytestmark = pytest.mark.timeout(180)


def test_lockstep_playback_equals_offline_reconstruction(models, tmp_path):
    from sparsemocap.model import load_model

    samples = sim.device_samples(sim.load_trial("02_02"), seed=5)
    bag = tmp_path / "walk.mcap"
    n = offline.write_samples_bag(bag, samples, t0_ns=1_750_000_000_000_000_000)
    origin, rot_off, root_off = offline.reconstruct_recording(load_model(models / "ours.smc"), bag, list(samples))

    g = private_graph()
    run = Launch(g, "launch/playback.yaml", f"models:={models}", f"bag:={bag}", "viz:=false", "player:=false")
    try:
        run.wait_daemon()
        probe = Probe(g, {"pose": SkeletonPose})
        # the decoding graph is up once its inputs have subscribers; then play from "another terminal"
        def up():
            return all(probe.count_subscribers(t) for t in ["/observation", "/paths"] + [f"/{s}/imu" for s in samples])
        probe.spin_until(up, 90, "the decoding nodes")
        env = dict(os.environ, SPARSEMOCAP_GRAPH=g)
        player = subprocess.Popen([sys.executable, "-m", "sparsemocap", "bag", "play", str(bag), "--lockstep"],
                                  env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        deadline = time.monotonic() + 150
        while player.poll() is None:
            probe.spin_once(0.05)
            assert time.monotonic() < deadline, "playback did not finish"
        out = player.stdout.read()
        assert player.returncode == 0, out
        probe.spin_once(0.5)
        poses = probe.msgs["pose"]
        probe.destroy_node()
    finally:
        run.stop()
    assert n == sum(len(s.times) for s in samples.values())
    assert len(poses) >= len(rot_off) - 10
    rot = np.stack([pose_arrays(p)[0] for p in poses])
    root = np.stack([pose_arrays(p)[1] for p in poses])
    np.testing.assert_array_equal(rot, rot_off[:len(rot)])      # bit-identical
    np.testing.assert_array_equal(root, root_off[:len(root)])
    k = np.round((np.array([stamp_of(p) for p in poses]) - origin) * 60 / 1e9)
    np.testing.assert_array_equal(k, np.arange(len(poses)))
