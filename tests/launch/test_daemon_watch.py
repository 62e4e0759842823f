"""The launcher watches the graph daemon, its own or one it found running, and replaces it when it dies;
the nodes register again with the new daemon."""

from __future__ import annotations

import os
import shutil
import signal
import tempfile
import time
from pathlib import Path

import pytest

from graph.graph_helpers import graph_env, start_daemon, stop
from launch_process import alive
from sparsemocap.graph.daemon import request


@pytest.fixture
def graph():
    """A private graph address (short IPC path: socket paths are limited to ~107 bytes)."""
    folder = Path(tempfile.mkdtemp(prefix="spm-watch-"))
    yield f"ipc://{folder / 'g'}"
    shutil.rmtree(folder, ignore_errors=True)


def wait_for_nodes(graph: str, names: set[str], timeout: float = 20.0) -> set[str]:
    """The node names the daemon at ``graph`` lists once it lists all of ``names`` (fails after ``timeout`` s)."""
    deadline = time.monotonic() + timeout
    seen: set[str] = set()
    while time.monotonic() < deadline:
        reply = request(graph, {"op": "graph"}, timeout=0.5)
        seen = {n["name"] for n in reply["nodes"]} if reply else set()
        if names <= seen:
            return seen
        time.sleep(0.1)
    pytest.fail(f"the daemon at {graph} lists {sorted(seen)} after {timeout} s, not {sorted(names)}")


def test_own_daemon_killed_is_replaced_and_nodes_rejoin(launcher, graph):
    lau = launcher("talker_listener.yaml", "rate:=20.0", env={"SPARSEMOCAP_GRAPH": graph}, daemon=True)
    first = int(lau.expect(r"started graph daemon \(pid (\d+)\)").group(1))
    lau.expect(r"^\[listener\] I heard: hello world")
    wait_for_nodes(graph, {"/talker", "/listener"})
    os.kill(first, signal.SIGKILL)
    lau.expect(r"graph daemon stopped unexpectedly \(killed by SIGKILL\).*; starting a new one in", timeout=10)
    second = int(lau.expect(r"started graph daemon \(pid (\d+)\)", timeout=10).group(1))
    assert second != first
    wait_for_nodes(graph, {"/talker", "/listener"})
    lau.signal(signal.SIGINT)
    assert lau.finish() == 0
    assert lau.lines[-1].startswith("[launch] graph daemon stopped")  # the new one, stopped last
    assert not alive(second)


def test_daemon_started_elsewhere_is_watched_and_replaced(launcher, graph):
    hand = start_daemon(graph, env=graph_env(graph))
    try:
        lau = launcher("talker_listener.yaml", "rate:=20.0", env={"SPARSEMOCAP_GRAPH": graph}, daemon=True)
        lau.expect(r"^\[listener\] I heard: hello world")
        assert not any("started graph daemon" in line for line in lau.lines)  # it found the hand-started one
        wait_for_nodes(graph, {"/talker", "/listener"})
        hand.kill()
        hand.wait()
        lau.expect(r"graph daemon \(started elsewhere\) stopped answering .*; starting a new one in", timeout=15)
        new = int(lau.expect(r"started graph daemon \(pid (\d+)\)", timeout=10).group(1))
        wait_for_nodes(graph, {"/talker", "/listener"})
        lau.signal(signal.SIGINT)
        assert lau.finish() == 0
        assert not alive(new)  # the launcher started it, so it stops it
    finally:
        stop(hand)
