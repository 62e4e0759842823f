"""A ``container:`` launched for real: its nodes talk inside it, it is respawned whole, a bad
parameter of one node stops it for good."""

from __future__ import annotations

import os
import shutil
import signal
import tempfile
from pathlib import Path

import pytest

from launch_process import alive

PAIR = """launch:
- container:
    name: pair
    respawn: true
    respawn_delay: 0.1
    composable_node:
    - {exec: talker, param: [{name: rate, value: 20.0}], remap: [{from: chatter, to: /in_pair}]}
    - {exec: listener, namespace: ears, remap: [{from: chatter, to: /in_pair}]}
"""


@pytest.fixture
def graph():
    folder = Path(tempfile.mkdtemp(prefix="spm-cont-"))
    yield folder / "g"
    shutil.rmtree(folder, ignore_errors=True)


def test_killed_container_comes_back_with_both_nodes(tmp_path, launcher, graph):
    f = tmp_path / "pair.yaml"
    f.write_text(PAIR)
    lau = launcher(f, env={"SPARSEMOCAP_GRAPH": f"ipc://{graph}"}, daemon=True)
    pid = int(lau.expect(r"started 'pair' \(pid (\d+)\)").group(1))
    lau.expect(r"^\[pair\] I heard: hello world 1$")  # listener inside the container hears the talker
    os.kill(pid, signal.SIGKILL)
    lau.expect(r"'pair' died \(killed by SIGKILL\).*; respawning")
    new = int(lau.expect(r"started 'pair' \(pid (\d+)\)").group(1))
    assert new != pid and not alive(pid)
    lau.expect(r"^\[pair\] I heard: hello world 1$")  # a new talker counts from 1: both nodes are back
    lau.signal(signal.SIGINT)
    assert lau.finish() == 0
    assert not alive(new)


def test_a_bad_parameter_of_one_composed_node_stops_the_container_without_respawn(tmp_path, launcher, graph):
    f = tmp_path / "bad.yaml"
    f.write_text(PAIR.replace("name: rate, value: 20.0", "name: rte, value: 1"))
    lau = launcher(f, env={"SPARSEMOCAP_GRAPH": f"ipc://{graph}"}, daemon=True)
    m = lau.expect(r"node 'pair' stopped with a configuration error \(exit code 78\)(.*)")
    assert "'rte'" in m.group(1) and "/talker" in m.group(1)
    assert lau.finish() == 78
    assert sum("started 'pair'" in line for line in lau.lines) == 1
