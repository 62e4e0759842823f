"""Helpers for graph tests: private graphs, daemon and node processes, spinning until a condition."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
import uuid

import pytest

from sparsemocap.graph.daemon import daemon_command, is_running


def private_graph() -> str:
    # Short path: IPC socket paths are limited to ~107 bytes.
    return f"ipc://{tempfile.gettempdir()}/smg-{uuid.uuid4().hex[:10]}"


def graph_env(graph: str, **extra) -> dict:
    env = dict(os.environ, SPARSEMOCAP_GRAPH=graph, PYTHONUNBUFFERED="1")
    env.pop("SPARSEMOCAP_KEYS", None)
    env.update(extra)
    return env


def start_daemon(graph: str, *extra: str, env: dict | None = None, keys=None) -> subprocess.Popen:
    proc = subprocess.Popen(daemon_command(graph) + list(extra), env=env or graph_env(graph),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 15
    while not is_running(graph, 0.2, keys):
        if proc.poll() is not None:
            raise RuntimeError(f"daemon exited with {proc.returncode}: {proc.stdout.read()}")
        if time.monotonic() > deadline:
            proc.kill()
            raise RuntimeError("daemon did not come up within 15 s")
        time.sleep(0.05)
    return proc


def stop(proc: subprocess.Popen, sig=signal.SIGTERM, timeout: float = 10.0) -> int:
    if proc.poll() is None:
        proc.send_signal(sig)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    return proc.returncode


class Procs:
    def __init__(self, graph: str):
        self.graph = graph
        self.procs: list[subprocess.Popen] = []

    def run(self, *argv: str, env: dict | None = None, full_cli: bool = False) -> subprocess.Popen:
        # the graph verbs alone start faster than the full CLI (test_talker_listener uses the full one)
        p = subprocess.Popen([sys.executable, "-m", "sparsemocap" if full_cli else "sparsemocap.graph.cli", *argv], env=env or graph_env(self.graph),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self.procs.append(p)
        return p

    def close(self):
        for p in self.procs:
            stop(p)


def spin_until(nodes, cond, timeout: float = 10.0) -> bool:
    """Spin ``nodes`` round-robin until ``cond()`` is true; False after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            return False
        for n in nodes:
            n.spin_once(0.01)
    return True


def wait_for_line(proc: subprocess.Popen, needle: str, timeout: float = 15.0) -> str:
    """Read ``proc.stdout`` until a line containing ``needle``.

    On timeout or EOF the process is killed and the test fails with what it wrote on stdout and stderr.
    """
    import selectors

    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout
    seen = []
    while time.monotonic() < deadline:
        if sel.select(max(0.0, deadline - time.monotonic())):
            line = proc.stdout.readline()
            if not line:
                break
            seen.append(line)
            if needle in line:
                return line
    proc.kill()
    err = proc.stderr.read() if proc.stderr is not None else ""
    pytest.fail(f"{needle!r} not seen on stdout; got {''.join(seen)!r}; stderr {err!r}")
