"""The decoding chain composed into one process (``compose:=true``), live: a killed container is
respawned with all its nodes, and outside subscribers still get its inner topics. (Lock-step parity
of the composed chain with the separate one is in test_pipeline_graph.py, which shares its run.)"""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest
from helpers import Launch, Probe, private_graph

from sparsemocap.pipeline.messages import DecodedPaths, Observation, SkeletonPose, stamp_of

pytestmark = pytest.mark.timeout(240)


@pytest.fixture(scope="module")
def composed_live(models):
    g = private_graph()
    run = Launch(g, "launch/sim.yaml", f"models:={models}", "viz:=false", "truth:=false", "loop:=true",
                 "compose:=true", "wait_for_topics:=[observation, paths, pose]")
    try:
        run.wait_daemon()
        probe = Probe(g, {"pose": SkeletonPose})
        yield run, probe
        probe.destroy_node()
    finally:
        run.stop()


def test_killed_container_is_respawned_with_all_its_nodes_and_poses_resume(composed_live):
    run, probe = composed_live
    probe.spin_until(lambda: len(probe.msgs["pose"]) >= 30, 90, "poses")
    pid = int(run.expect(r"started 'decoding' \(pid (\d+)\)", timeout=10).group(1))
    os.kill(pid, signal.SIGKILL)
    run.expect(r"'decoding' died \(killed by SIGKILL\).*respawning", timeout=30)
    new_pid = int(run.expect(r"started 'decoding' \(pid (\d+)\)", timeout=30).group(1))
    assert new_pid != pid
    n = len(probe.msgs["pose"])
    probe.spin_until(lambda: len(probe.msgs["pose"]) >= n + 60, 90, "poses after the respawn")
    st = np.array([stamp_of(p) for p in probe.msgs["pose"][n:]])
    assert np.all(np.diff(st) > 0)
    nodes = {x["name"]: x for x in probe._request({"op": "graph"})["nodes"]}
    for name in ("/feature_extractor", "/hmm_decoder", "/blender"):
        assert nodes[name]["pid"] == new_pid, nodes[name]  # all three back, in the new process
    info = probe._request({"op": "topic_info", "topic": "/observation"})["info"]
    assert [x["node"] for x in info["publishers"]] == ["/feature_extractor"]
    assert "/hmm_decoder" in [x["node"] for x in info["subscribers"]]
    # a subscriber attached late, from outside, gets the topics that pass inside the process as objects
    late = Probe(run.graph, {"observation": Observation, "paths": DecodedPaths}, name="_late")
    try:
        late.spin_until(lambda: len(late.msgs["observation"]) >= 5 and len(late.msgs["paths"]) >= 5, 60,
                        "the composed chain's inner topics from outside")
    finally:
        late.destroy_node()
