"""Composed nodes (sparsemocap.graph.container): one executor, messages handed over as objects."""

from __future__ import annotations

import threading

import pytest

from sparsemocap.graph.args import NodeOptions
from sparsemocap.graph.container import ComponentContainer, parse_container_args, resolve_node_class
from sparsemocap.graph.names import ConfigurationError
from sparsemocap.graph.node import Node
from sparsemocap.graph.qos import BEST_EFFORT, QoSProfile
from sparsemocap.msgs import get_message_class

from graph_helpers import spin_until

String = get_message_class("std_msgs/msg/String")


class Source(Node):
    def __init__(self, options=None):
        super().__init__("source", options=options)
        self.pub = self.create_publisher(String, "chatter", 10)


class Sink(Node):
    """Keeps every message object it gets; ``fail`` makes the callback raise first."""

    def __init__(self, options=None):
        super().__init__("sink", options=options)
        self.depth = self.declare_parameter("depth", 10)
        self.fail = self.declare_parameter("fail", False)
        self.got = []
        self.sub = self.create_subscription(String, "chatter", self.on_msg,
                                            QoSProfile(depth=self.depth, reliability=BEST_EFFORT))

    def on_msg(self, msg) -> None:
        if self.fail:
            raise RuntimeError(f"boom on {msg.data}")
        self.got.append(msg)


class Relay(Node):
    """chatter -> relayed (same object passed on), as a link of a chain."""

    def __init__(self, options=None):
        super().__init__("relay", options=options)
        self.pub = self.create_publisher(String, "relayed", 10)
        self.create_subscription(String, "chatter", self.pub.publish, 10)


class OwnLoop(Node):
    def spin(self):  # drives its own loop: cannot be composed
        pass


@pytest.fixture
def container(graph):
    c = ComponentContainer("test_container", graph=graph)
    yield c
    c.destroy()


def _spin(c: ComponentContainer, cond, timeout=10.0) -> bool:
    import time
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            return False
        c.spin_once(0.02)
    return True


def test_sibling_gets_the_object_once_and_outside_subscriber_gets_the_bytes(graph, container, make_node):
    src = container.load_node(Source)
    sink = container.load_node(Sink)
    outside_got = []
    outside = make_node("outside")
    outside.create_subscription(String, "/chatter", outside_got.append, 10)
    sent = [String(data=f"m{i}") for i in range(5)]
    for m in sent:
        src.pub.publish(m)
    # the sibling's messages are queued at publish time, before any socket is read
    assert len(sink.sub.queue) == 5 and container.intra.delivered == 5
    container.spin_once(0)
    assert [id(m) for m in sink.got] == [id(m) for m in sent]  # the objects themselves, in order
    assert spin_until([outside], lambda: len(outside_got) == 5)
    assert [m.data for m in outside_got] == [m.data for m in sent]
    assert all(a is not b for a, b in zip(outside_got, sent))  # decoded copies outside
    # Quiescence: every copy on the wire (the one to the sibling's socket too) has been read;
    # the sibling must not have run its callback again for them.
    result = {}
    waiter = threading.Thread(target=lambda: result.update(ok=outside.wait_for_quiescence(10.0)))
    waiter.start()
    while waiter.is_alive():
        container.spin_once(0.02)
    waiter.join()
    assert result["ok"], outside.last_quiescence_reason
    assert len(sink.got) == 5 and sink.sub.received == 5


def test_registry_sees_each_composed_node_under_its_own_name_and_remaps(graph, container, make_node):
    container.load_node(Source, NodeOptions(namespace="/left", remaps={"chatter": "/shared/talk"}))
    container.load_node(Sink, NodeOptions(node_name="ear", remaps={"chatter": "/shared/talk"}))
    g = make_node("probe")._request({"op": "graph"})
    names = {n["name"] for n in g["nodes"]}
    assert {"/left/source", "/ear"} <= names
    info = make_node("probe2")._request({"op": "topic_info", "topic": "/shared/talk"})["info"]
    assert [p["node"] for p in info["publishers"]] == ["/left/source"]
    assert [s["node"] for s in info["subscribers"]] == ["/ear"]


def test_qos_depth_holds_for_objects_handed_over(container):
    src = container.load_node(Source)
    sink = container.load_node(Sink, NodeOptions(parameter_overrides={"depth": 2}))
    for i in range(5):  # published faster than the sink runs: a depth-2 queue keeps the newest two
        src.pub.publish(String(data=f"m{i}"))
    container.spin_once(0)
    assert [m.data for m in sink.got] == ["m3", "m4"]
    assert sink.sub.dropped == 3 and sink.sub.received == 5


def test_a_chain_runs_through_in_one_round(container):
    src = container.load_node(Source)
    container.load_node(Relay)
    sink = container.load_node(Sink, NodeOptions(remaps={"chatter": "relayed"}))
    m = String(data="x")
    src.pub.publish(m)
    container.spin_once(0)  # relay, then sink, within the same round
    assert len(sink.got) == 1 and sink.got[0] is m


def test_a_raising_callback_is_counted_and_spares_its_siblings(container, caplog):
    src = container.load_node(Source)
    bad = container.load_node(Sink, NodeOptions(node_name="bad", parameter_overrides={"fail": True}))
    good = container.load_node(Sink, NodeOptions(node_name="good"))
    for i in range(3):
        src.pub.publish(String(data=f"m{i}"))
        container.spin_once(0)
    assert [m.data for m in good.got] == ["m0", "m1", "m2"]
    assert container.callback_errors["/bad"] == 3
    assert bad in container.nodes and not bad.got
    tracebacks = [r for r in caplog.records if r.exc_info]
    assert len(tracebacks) == 1 and "boom on m0" in str(tracebacks[0].exc_info[1])
    src.pub.publish(String(data="after"))  # the failing node itself is still served
    container.spin_once(0)
    assert container.callback_errors["/bad"] == 4 and good.got[-1].data == "after"


def test_shut_down_node_is_removed_and_container_ends_with_the_last(container):
    a = container.load_node(Sink, NodeOptions(node_name="a"))
    b = container.load_node(Sink, NodeOptions(node_name="b"))
    a.request_shutdown()
    container.spin_once(0)
    assert container.nodes == [b] and a._closed
    b.request_shutdown()
    container.spin()  # returns: no node left
    assert container.nodes == []


def test_nodes_with_their_own_loop_are_refused(container):
    with pytest.raises(ConfigurationError, match="overrides Node.spin"):
        container.load_node(OwnLoop)
    with pytest.raises(ConfigurationError, match="overrides Node.spin"):
        resolve_node_class("sim_imu")
    with pytest.raises(ConfigurationError, match="unknown executable 'nope'"):
        resolve_node_class("nope")


def test_parse_container_args_splits_per_node():
    own, nodes = parse_container_args(
        ["--ros-args", "-r", "__node:=decoding", "--graph", "ipc:///tmp/g",
         "--node", "talker", "--ros-args", "-r", "__ns:=/a", "-p", "rate:=5.0",
         "--node", "listener", "--ros-args", "-r", "chatter:=/a/chatter", "--params-file", "p.yaml"])
    assert own.node_name == "decoding" and own.graph == "ipc:///tmp/g"
    assert [e for e, _ in nodes] == ["talker", "listener"]
    assert nodes[0][1].namespace == "/a" and nodes[0][1].parameter_overrides == {"rate": 5.0}
    assert nodes[1][1].remaps == {"chatter": "/a/chatter"} and nodes[1][1].params_files == ["p.yaml"]
    assert all(o.graph == "ipc:///tmp/g" for _, o in nodes)  # the container's graph is the default
    with pytest.raises(ConfigurationError, match="--node needs an executable"):
        parse_container_args(["--node"])
    with pytest.raises(ConfigurationError, match=r"container node 1 \(talker\): unknown node argument '--bogus'"):
        parse_container_args(["--node", "talker", "--bogus"])


def test_container_process_runs_talker_and_listener_and_exits_when_done(procs):
    p = procs.run("run", "component_container", "--ros-args", "-r", "__node:=pair",
                  "--node", "talker", "--ros-args", "-p", "rate:=50.0", "-p", "count:=4",
                  "--node", "listener", "--ros-args", "-p", "count:=4")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0, err
    heard = [line for line in out.splitlines() if line.startswith("I heard: ")]
    assert heard == [f"I heard: hello world {i}" for i in range(1, 5)]


def test_container_process_configuration_error_exits_78(procs):
    p = procs.run("run", "component_container", "--node", "talker", "--ros-args", "-p", "rate:=fast",
                  "--node", "listener")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 78
    assert "parameter 'rate' must be a float" in err and "Traceback" not in err


def test_container_process_without_daemon_exits_69(procs, tmp_path):
    p = procs.run("run", "component_container", "--ros-args", "--graph", f"ipc://{tmp_path}/none",
                  "--node", "talker", "--node", "listener")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 69
    assert "no graph daemon answers" in err and "Traceback" not in err
