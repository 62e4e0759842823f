"""The daemon's lifecycle, CURVE security and the introspection verbs against a running graph."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys

import pytest
import zmq
from graph_helpers import graph_env, private_graph, start_daemon, stop, wait_for_line

from sparsemocap.graph.daemon import is_running
from sparsemocap.graph.node import DaemonNotRunning, Node, NodeOptions
from sparsemocap.graph.security import generate_keys, load_keys
from sparsemocap.graph.transport import endpoints
from sparsemocap.msgs import get_message_class

String = get_message_class("std_msgs/msg/String")


def cli(graph: str, *argv: str, env: dict | None = None, timeout: float = 30,
        full: bool = False) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sparsemocap" if full else "sparsemocap.graph.cli", *argv], env=env or graph_env(graph),
                          capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_daemon_removes_its_ipc_files_on_signal(sig):
    graph = private_graph()
    proc = start_daemon(graph)
    folder = endpoints(graph).ipc_dir
    assert sorted(p.name for p in folder.iterdir()) == ["registry", "xpub", "xsub"]
    assert stop(proc, sig) == 0
    assert not folder.exists()
    assert not is_running(graph, 0.2)


def test_a_new_daemon_removes_the_ipc_files_of_a_killed_graph_but_not_of_live_nodes():
    """A graph killed with SIGKILL leaves its nodes' socket files; the next daemon on the address removes those
    nothing listens on, and keeps a live listener's (a node waiting for a replaced daemon) working."""
    graph = private_graph()
    folder = endpoints(graph).ipc_dir
    folder.mkdir(parents=True, mode=0o700)
    dead = socket.socket(socket.AF_UNIX)
    dead.bind(str(folder / "p-dead"))  # bound, then closed without unlinking: what a SIGKILL leaves
    dead.close()
    ctx = zmq.Context()
    live = ctx.socket(zmq.PUB)
    live.bind(f"ipc://{folder / 'p-live'}")
    (folder / "notes.txt").write_text("not a socket of ours")
    proc = start_daemon(graph)
    try:
        names = sorted(p.name for p in folder.iterdir())
        assert names == ["notes.txt", "p-live", "registry", "xpub", "xsub"], names
        sub = ctx.socket(zmq.SUB)  # the live listener still takes connections
        sub.setsockopt(zmq.SUBSCRIBE, b"")
        sub.connect(f"ipc://{folder / 'p-live'}")
        for _ in range(50):
            live.send(b"x")
            if sub.poll(100):
                break
        assert sub.recv(zmq.NOBLOCK) == b"x"
        sub.close(0)
    finally:
        stop(proc)
        live.close(0)
        ctx.term()
        for p in folder.iterdir() if folder.exists() else ():
            p.unlink()
        if folder.exists():
            folder.rmdir()


def test_second_daemon_on_same_graph_is_refused(graph):
    p = cli(graph, "daemon", "--graph", graph, full=True)
    assert p.returncode == 78 and "already running" in p.stderr


def test_non_loopback_bind_needs_keys(tmp_path):
    p = cli("", "daemon", "--bind", "tcp://0.0.0.0:45999", env=graph_env("ipc:///nonexistent"))
    assert p.returncode == 78
    assert "without CURVE keys" in p.stderr and "sparsemocap keys generate" in p.stderr


def _free_port_block() -> int:
    for _ in range(50):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        if port + 2 < 65536 and all(_port_free(port + i) for i in (1, 2)):
            return port
    raise RuntimeError("no free ports")


def _port_free(port: int) -> bool:
    with socket.socket() as s:
        try:
            s.bind(("127.0.0.1", port))
            return True
        except OSError:
            return False


def test_curve_lets_in_only_the_right_key(tmp_path, monkeypatch):
    keys = tmp_path / "keys"
    p = cli("", "keys", "generate", str(keys), env=graph_env("ipc:///x"))
    assert p.returncode == 0, p.stderr
    assert {f.name for f in keys.iterdir()} >= {"server.key", "server.key_secret", "client.key",
                                                  "client.key_secret", "authorized"}
    other = generate_keys(tmp_path / "other")
    graph = f"tcp://127.0.0.1:{_free_port_block()}"
    daemon = start_daemon(graph, "--keys", str(keys), env=graph_env(graph, SPARSEMOCAP_KEYS=str(keys)),
                           keys=load_keys(keys))
    try:
        monkeypatch.setenv("SPARSEMOCAP_KEYS", str(keys))
        good = Node("good", options=NodeOptions(graph=graph))
        got = []
        good.create_subscription(String, "/secure", lambda m: got.append(m.data), 10)
        good.create_publisher(String, "/secure", 10).publish(String(data="ok"))
        for _ in range(200):
            good.spin_once(0.02)
            if got:
                break
        assert got == ["ok"]
        # a client with a key the daemon does not know gets no answer
        monkeypatch.setenv("SPARSEMOCAP_KEYS", str(other))
        with pytest.raises(DaemonNotRunning):
            Node("intruder", options=NodeOptions(graph=graph))
        # and one without CURVE at all neither registers nor receives data
        ctx = zmq.Context.instance()
        plain = ctx.socket(zmq.DEALER)
        plain.linger = 0
        plain.connect(endpoints(graph).registry)
        plain.send(b'{"op":"ping","rid":1}')
        assert plain.poll(1000) == 0
        plain.close(0)
        good.destroy_node()
    finally:
        stop(daemon)


@pytest.fixture
def talker_graph(procs):
    t = procs.run("run", "talker", "--ros-args", "-r", "__ns:=/demo", "-p", "rate:=20.0", "-p", "message:=hi")
    wait_for_line_stderr(t, "Publishing")
    return procs


def wait_for_line_stderr(proc, needle):
    proc.stdout, proc.stderr = proc.stderr, proc.stdout  # talker logs on stderr
    try:
        return wait_for_line(proc, needle)
    finally:
        proc.stdout, proc.stderr = proc.stderr, proc.stdout


def test_introspection_verbs(talker_graph):
    graph = talker_graph.graph
    echo = cli(graph, "topic", "echo", "/demo/chatter", "--once")
    assert echo.returncode == 0, echo.stderr
    assert echo.stdout.startswith("data: hi ") and echo.stdout.rstrip().endswith("---")
    field = cli(graph, "topic", "echo", "/demo/chatter", "--once", "--field", "data")
    assert field.stdout.startswith("hi ")
    assert cli(graph, "topic", "list", "-t").stdout.splitlines() == ["/demo/chatter [std_msgs/msg/String]"]
    assert cli(graph, "node", "list").stdout.splitlines() == ["/demo/talker"]
    info = cli(graph, "topic", "info", "/demo/chatter").stdout
    assert "Type: std_msgs/msg/String" in info and "Publisher count: 1" in info and "/demo/talker" in info
    dot = cli(graph, "graph", "--dot").stdout
    assert dot.startswith("digraph") and '"n:/demo/talker" -> "t:/demo/chatter";' in dot
    text = cli(graph, "graph").stdout
    assert "/demo/talker" in text and "pub  /demo/chatter [std_msgs/msg/String]" in text


def test_node_list_warns_when_two_nodes_share_a_name(talker_graph):
    graph = talker_graph.graph
    assert "share an exact name" not in cli(graph, "node", "list").stderr
    twin = talker_graph.run("run", "talker", "--ros-args", "-r", "__ns:=/demo", "-p", "rate:=20.0")
    wait_for_line_stderr(twin, "Publishing")
    out = cli(graph, "node", "list")
    assert out.stdout.splitlines() == ["/demo/talker", "/demo/talker"]
    assert "warning: nodes in the graph share an exact name: /demo/talker" in out.stderr


def test_topic_pub_reaches_a_listener(procs):
    listener = procs.run("run", "listener", "--ros-args", "-p", "count:=1")
    graph = procs.graph
    # wait until the listener's subscription is registered, via the CLI itself
    for _ in range(300):
        if "/chatter" in cli(graph, "topic", "list").stdout:
            break
    p = cli(graph, "topic", "pub", "/chatter", "std_msgs/msg/String", "{data: from cli}", "--once")
    assert p.returncode == 0, p.stderr
    out, _ = listener.communicate(timeout=30)
    assert out.splitlines() == ["I heard: from cli"]


def test_every_verb_has_help():
    for verb in (["run"], ["daemon"], ["keys", "generate"], ["node", "list"], ["topic", "list"], ["topic", "info"],
                 ["topic", "echo"], ["topic", "hz"], ["topic", "pub"], ["graph"]):
        p = subprocess.run([sys.executable, "-m", "sparsemocap.graph.cli", *verb, "--help"], capture_output=True, text=True,
                           timeout=30)
        assert p.returncode == 0 and "usage:" in p.stdout, verb
