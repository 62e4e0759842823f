"""Peer-to-peer data: publishers' own endpoints, found through the registry, and their lifecycle."""

from __future__ import annotations

import os
import signal

from sparsemocap.graph.node import Node, NodeOptions
from sparsemocap.graph.transport import endpoints
from sparsemocap.msgs import get_message_class

from graph_helpers import private_graph, spin_until, start_daemon, stop

String = get_message_class("std_msgs/msg/String")


def _endpoint_files(graph: str) -> set[str]:
    return {p.name for p in endpoints(graph).ipc_dir.iterdir() if p.name.startswith("p-")}


def test_data_flows_while_the_daemon_is_stopped():
    """The daemon only does discovery: with its process frozen, messages still arrive."""
    graph = private_graph()
    daemon = start_daemon(graph)
    try:
        sub, pub_node = Node("sub", options=NodeOptions(graph=graph)), Node("pub", options=NodeOptions(graph=graph))
        got, late_got = [], []
        sub.create_subscription(String, "/direct", lambda m: got.append(m.data), 10)
        pub = pub_node.create_publisher(String, "/direct", 10)
        late = Node("late", options=NodeOptions(graph=graph))  # subscribes after the publisher exists
        late.create_subscription(String, "/direct", lambda m: late_got.append(m.data), 10)
        daemon.send_signal(signal.SIGSTOP)
        try:
            for i in range(3):
                pub.publish(String(data=str(i)))
            assert spin_until([sub, late], lambda: len(got) == 3 and len(late_got) == 3, timeout=5)
        finally:
            daemon.send_signal(signal.SIGCONT)
        assert got == late_got == ["0", "1", "2"]
        for n in (sub, pub_node, late):
            n.destroy_node()
    finally:
        stop(daemon)


def test_first_message_after_create_publisher_reaches_a_subscriber_process(procs, make_node):
    listener = procs.run("run", "listener", "--ros-args", "-p", "count:=1")
    probe = make_node("probe")
    assert spin_until([probe], lambda: probe.count_subscribers("/chatter") == 1, timeout=30)
    pub = probe.create_publisher(String, "/chatter", 10)  # returns once the listener has connected
    pub.publish(String(data="only one"))
    out, err = listener.communicate(timeout=30)
    assert listener.returncode == 0, err
    assert out.splitlines() == ["I heard: only one"]


def test_killed_publisher_is_forgotten_and_its_respawn_reconnected(graph, procs, make_node):
    got = []
    sub = make_node("ear")
    sub.create_subscription(String, "/chatter", lambda m: got.append(m.data), 100)
    first = procs.run("run", "talker", "--ros-args", "-p", "rate:=50.0", "-p", "message:=first")
    assert spin_until([sub], lambda: any(g.startswith("first") for g in got), timeout=30)
    assert len(_endpoint_files(graph)) == 1
    os.kill(first.pid, signal.SIGKILL)
    first.wait(10)
    assert len(_endpoint_files(graph)) == 1  # a killed process cannot remove its socket file
    procs.run("run", "talker", "--ros-args", "-p", "rate:=50.0", "-p", "message:=second")
    assert spin_until([sub], lambda: any(g.startswith("second") for g in got), timeout=30)
    # the registry saw the dead pid when the new talker advertised: gone from the graph and the folder
    assert len(_endpoint_files(graph)) == 1
    names = [n["name"] for n in sub._request({"op": "graph"})["nodes"]]
    assert names.count("/talker") == 1
    assert set(sub._peers) == {n["node_id"] for n in sub._request({"op": "graph"})["nodes"]
                               if n["name"] == "/talker"}


def test_node_removes_its_endpoint_file_and_daemon_its_folder(graph, make_node):
    node = make_node("pub")
    node.create_publisher(String, "/x", 10)
    assert len(_endpoint_files(graph)) == 1
    node.destroy_node()
    assert _endpoint_files(graph) == set()


def test_late_subscriber_of_everything_connects_to_every_publisher(make_node):
    a, b = make_node("a"), make_node("b")
    pa, pb = a.create_publisher(String, "/a", 10), b.create_publisher(String, "/b", 10)
    rec = make_node("rec")
    got = []
    rec.create_raw_subscription(None, lambda topic, *rest: got.append(topic), 100)
    pa.publish(String(data="1"))
    pb.publish(String(data="2"))
    c = make_node("c")
    c.create_publisher(String, "/c", 10).publish(String(data="3"))  # a publisher node that came later
    assert spin_until([rec], lambda: sorted(got) == ["/a", "/b", "/c"], timeout=10)


def test_curve_graph_keeps_data_on_the_proxy(tmp_path):
    from sparsemocap.graph.security import generate_keys, load_keys
    from sparsemocap.graph.transport import direct_data

    keys = load_keys(generate_keys(tmp_path / "k"))
    assert direct_data(endpoints("ipc:///tmp/x"), None)
    assert direct_data(endpoints("tcp://127.0.0.1:7000"), None)
    assert not direct_data(endpoints("tcp://127.0.0.1:7000"), keys)


def test_multipart_garbage_does_not_reach_a_subscription_of_everything(graph, make_node):
    import zmq

    from sparsemocap.graph.transport import HEADER

    rec = make_node("recorder")
    got = []
    sub = rec.create_raw_subscription(None, lambda *a: got.append(a), 100)
    rogue = zmq.Context.instance().socket(zmq.PUB)
    rogue.linger = 0
    rogue.connect(endpoints(graph).xsub)
    try:
        def send():  # the old two-frame envelope, and frames that are no envelope at all
            rogue.send_multipart([b"/g", HEADER.pack(5, 1, 0, 0) + b"\xff\x00\xfe"])
            rogue.send(b"\xc3\x28\x00" + bytes(40))
            return False

        assert spin_until([rec], lambda: send() or sum(sub.decode_errors.values()) >= 6)
        src = make_node("src").create_publisher(String, "/ok", 10)
        src.publish(String(data="fine"))
        assert spin_until([rec], lambda: got)
        assert [g[0] for g in got] == ["/ok"]  # nothing else was delivered as a message
    finally:
        rogue.close(0)


def test_busy_subscriber_is_not_waited_for_twice_and_connects_when_it_spins(procs, make_node):
    listener = procs.run("run", "listener", "--ros-args", "-p", "count:=1", "-r", "chatter:=/busy")
    probe = make_node("probe")
    assert spin_until([probe], lambda: probe.count_subscribers("/busy") == 1, timeout=30)
    listener_id = next(n["node_id"] for n in probe._request({"op": "graph"})["nodes"] if n["name"] == "/listener")
    os.kill(listener.pid, signal.SIGSTOP)  # busy: cannot answer the publisher's handshake
    try:
        pub = probe.create_publisher(String, "/busy", 10)
        assert listener_id in probe._slow_peers
    finally:
        os.kill(listener.pid, signal.SIGCONT)
    # it connects when it next spins; keep publishing until it has heard one
    assert spin_until([probe], lambda: pub.publish(String(data="late")) or listener.poll() is not None, timeout=30)
    out, err = listener.communicate(timeout=30)
    assert listener.returncode == 0, err
    assert out.splitlines() == ["I heard: late"]
