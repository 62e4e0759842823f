"""Helpers for pipeline tests: a launched graph on a private address and an in-process probe node."""

from __future__ import annotations

import os
import signal
import subprocess
import time

from graph.graph_helpers import private_graph, stop  # noqa: F401  (re-exported for the pipeline tests)
from launch_process import LaunchProcess

from sparsemocap.graph.args import NodeOptions
from sparsemocap.graph.daemon import is_running
from sparsemocap.graph.node import Node


class Launch(LaunchProcess):
    """``sparsemocap launch FILE args`` on graph ``graph`` (it starts its own daemon); output lines kept."""

    def __init__(self, graph: str, file: str, *args: str):
        env = dict(os.environ, SPARSEMOCAP_GRAPH=graph, PYTHONUNBUFFERED="1")
        env.pop("SPARSEMOCAP_KEYS", None)
        super().__init__(file, *args, env=env)
        self.graph = graph

    def wait_daemon(self, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while not is_running(self.graph, 0.2):
            if time.monotonic() > deadline or self.proc.poll() is not None:
                raise AssertionError("graph daemon did not come up")
            time.sleep(0.05)

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        return self.proc.returncode


class Probe(Node):
    """Collects every message of some topics: ``probe.msgs[topic]``."""

    def __init__(self, graph: str, topics: dict, name: str = "_probe"):
        super().__init__(name, options=NodeOptions(graph=graph))
        self.msgs: dict[str, list] = {t: [] for t in topics}
        for t, cls in topics.items():
            self.create_subscription(cls, t, lambda m, t=t: self.msgs[t].append(m), 10000)

    def spin_until(self, cond, timeout: float, what: str = "condition") -> None:
        deadline = time.monotonic() + timeout
        while not cond():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout} s waiting for {what}; got "
                                     + ", ".join(f"{t}: {len(v)}" for t, v in self.msgs.items()))
            self.spin_once(0.05)
