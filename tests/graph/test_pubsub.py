"""Pub/sub through a real daemon: processes, late joiners, latching, types, garbage, QoS, quiescence."""

from __future__ import annotations

import logging
import subprocess
import time

import pytest
import zmq

from sparsemocap.graph.args import parse_ros_args
from sparsemocap.graph.node import DaemonNotRunning, Node, NodeOptions, ParameterError, TypeMismatchError
from sparsemocap.graph.qos import BEST_EFFORT, QoSProfile, qos_profile_latched
from sparsemocap.graph.transport import HEADER, endpoints
from sparsemocap.msgs import MessageFieldError, get_message_class

from graph_helpers import graph_env, private_graph, spin_until

String = get_message_class("std_msgs/msg/String")
Float64 = get_message_class("std_msgs/msg/Float64")


def test_talker_listener_processes(procs):
    listener = procs.run("run", "listener", "--ros-args", "-p", "count:=3", full_cli=True)
    talker = procs.run("run", "talker", "--ros-args", "-p", "rate:=50.0", full_cli=True)
    out, err = listener.communicate(timeout=30)
    assert listener.returncode == 0, err
    heard = [line for line in out.splitlines() if line.startswith("I heard: ")]
    assert len(heard) == 3
    # consecutive numbers: nothing lost or reordered between two processes
    numbers = [int(line.rsplit(" ", 1)[1]) for line in heard]
    assert numbers == list(range(numbers[0], numbers[0] + 3))
    assert talker.poll() is None


def test_late_subscriber_and_late_publisher(make_node):
    pub_node = make_node("early_pub")
    pub = pub_node.create_publisher(String, "/late", 10)
    for i in range(5):  # nobody listens yet: these are gone (volatile)
        pub.publish(String(data=f"early {i}"))
    got = []
    sub_node = make_node("late_sub")
    sub_node.create_subscription(String, "/late", lambda m: got.append(m.data), 10)
    pub.publish(String(data="after"))  # create_subscription returned => the proxy has the subscription
    assert spin_until([sub_node], lambda: got)
    assert got == ["after"]
    # a publisher that starts after the subscriber, in another node
    pub2 = make_node("late_pub").create_publisher(String, "/late", 10)
    pub2.publish(String(data="from late publisher"))
    assert spin_until([sub_node], lambda: len(got) == 2)
    assert got[1] == "from late publisher"


def test_latched_topic_reaches_late_subscriber_process(procs, make_node):
    status = make_node("status")
    pub = status.create_publisher(String, "/chatter", qos_profile_latched)
    pub.publish(String(data="old"))
    pub.publish(String(data="calibrated"))
    listener = procs.run("run", "listener", "--ros-args", "-p", "count:=1", "-p", "latched:=true")
    assert spin_until([status], lambda: listener.poll() is not None, timeout=30)  # the publisher replays
    out, err = listener.communicate(timeout=30)
    assert listener.returncode == 0, err
    assert out.splitlines() == ["I heard: calibrated"]  # depth 1: only the last value


def test_latched_replay_is_not_duplicated_for_existing_subscribers(make_node):
    pub = make_node("p").create_publisher(String, "/status", qos_profile_latched)
    a_node = make_node("a")
    a = []
    a_node.create_subscription(String, "/status", lambda m: a.append(m.data), qos_profile_latched)
    pub.publish(String(data="one"))
    assert spin_until([a_node], lambda: a == ["one"])
    b_node = make_node("b")
    b = []
    b_node.create_subscription(String, "/status", lambda m: b.append(m.data), qos_profile_latched)
    assert spin_until([pub.node, a_node, b_node], lambda: b == ["one"])
    pub.publish(String(data="two"))  # a marker: once a has it, any replayed duplicate came before it
    assert spin_until([pub.node, a_node], lambda: a[-1] == "two")
    assert a == ["one", "two"]


def test_type_mismatch_refused_on_both_sides(make_node, caplog):
    owner = make_node("owner")
    owner.create_publisher(String, "/typed", 10)
    newcomer = make_node("newcomer")
    with pytest.raises(TypeMismatchError) as err:
        newcomer.create_subscription(Float64, "/typed", lambda m: None, 10)
    msg = str(err.value)
    assert "/typed" in msg and "std_msgs/msg/String" in msg and "std_msgs/msg/Float64" in msg
    with pytest.raises(TypeMismatchError, match="std_msgs/msg/Float64"):
        newcomer.create_publisher(Float64, "/typed", 10)
    with caplog.at_level(logging.ERROR, logger="owner"):
        assert spin_until([owner], lambda: any("Float64" in r.getMessage() for r in caplog.records
                                                if r.name == "owner"))
    # the same type is accepted
    newcomer.create_subscription(String, "/typed", lambda m: None, 10)


def test_publish_refuses_bad_values_naming_topic_and_field(make_node):
    pub = make_node().create_publisher(String, "/v", 10)
    with pytest.raises(MessageFieldError) as err:
        pub.publish(String(data=3))
    assert "/v" in str(err.value) and "data" in str(err.value)
    with pytest.raises(TypeError, match="expected std_msgs/msg/String"):
        pub.publish(Float64(data=1.0))


def test_garbage_on_the_wire_is_dropped_counted_and_survived(graph, make_node, caplog):
    node = make_node("victim")
    got = []
    sub = node.create_subscription(String, "/g", lambda m: got.append(m.data), 100)
    ctx = zmq.Context.instance()
    rogue = ctx.socket(zmq.PUB)
    rogue.linger = 0
    rogue.connect(endpoints(graph).xsub)
    try:
        # PUB drops until connected, so keep sending until the victim has counted some.
        seq = iter(range(1, 10**6))

        def send_garbage():
            # one frame: topic, NUL, header, payload (sparsemocap.graph.transport)
            rogue.send(b"/g\x00" + HEADER.pack(77, next(seq), 0, 0) + b"\xff\x00garbage")
            rogue.send(b"/g\x00short")  # malformed envelope: no room for the header
            return False

        with caplog.at_level(logging.WARNING, logger="victim"):
            assert spin_until([node], lambda: send_garbage() or (sub.decode_errors[77] >= 3 and sub.decode_errors[0] >= 3))
        warnings = [r for r in caplog.records if r.name == "victim" and "does not decode" in r.getMessage()]
        assert len(warnings) == 2  # once per peer: publisher 77 and the unknown one
        good = make_node("good").create_publisher(String, "/g", 10)
        good.publish(String(data="still alive"))
        assert spin_until([node], lambda: got == ["still alive"])
        assert node.counters()["/g"]["decode_errors"] == sum(sub.decode_errors.values())
    finally:
        rogue.close(0)


def test_best_effort_slow_subscriber_never_stalls_publisher(make_node):
    n = 300
    slow_node = make_node("slow")
    slow = []

    def on_slow(m):
        slow.append(m.data)
        time.sleep(0.005)  # a slow consumer

    slow_sub = slow_node.create_subscription(String, "/fast", on_slow, QoSProfile(depth=2, reliability=BEST_EFFORT))
    fast_node = make_node("fast")
    fast = []
    fast_node.create_subscription(String, "/fast", lambda m: fast.append(m.data), 10)
    pub_node = make_node("pub")
    pub = pub_node.create_publisher(String, "/fast", 10)
    for i in range(n):  # a burst far faster than the slow consumer's 5 ms per message
        pub.publish(String(data=str(i)))
    assert pub.seq == n  # every publish returned
    assert spin_until([slow_node, fast_node], lambda: slow and slow[-1] == str(n - 1) and len(fast) == n)
    assert fast == [str(i) for i in range(n)]  # the reliable one lost nothing
    assert len(slow) < n and slow_sub.dropped == n - len(slow)  # best effort: latest wins, drops counted


def test_quiescence_on_a_three_node_chain(procs, make_node):
    # /a -> relay r1 (busy 50 ms) -> /b -> relay r2 (busy 50 ms) -> /c -> sink (this node)
    for name, src, dst in (("r1", "/a", "/b"), ("r2", "/b", "/c")):
        procs.run("run", "relay", "--ros-args", "-r", f"__node:={name}", "-r", f"in:={src}", "-r", f"out:={dst}",
                  "-p", "delay_s:=0.05")
    player = make_node("player")
    got = []
    player.create_subscription(String, "/c", lambda m: got.append(m.data), 10)
    pub = player.create_publisher(String, "/a", 10)
    assert spin_until([player], lambda: pub.get_subscription_count() == 1 and
                      len(player._request({"op": "graph"})["topics"].get("/b", {}).get("subscribers", [])) == 1)
    for i in range(4):
        pub.publish(String(data=f"m{i}"))
        assert player.wait_for_quiescence(10.0), player.last_quiescence_reason
        assert got == [f"m{j}" for j in range(i + 1)]  # processed by the whole chain, nothing in flight


def test_remap_and_namespace_of_a_process(procs, make_node):
    got = []
    n = make_node("ear")
    n.create_subscription(String, "/robot/talk", lambda m: got.append(m.data), 10)
    procs.run("run", "talker", "--ros-args", "-r", "__ns:=/robot", "-r", "chatter:=talk", "-p", "rate:=50.0",
              "-p", "message:=remapped")
    assert spin_until([n], lambda: got, timeout=20)
    assert got[0].startswith("remapped ")
    names = [x["name"] for x in n._request({"op": "graph"})["nodes"]]
    assert "/robot/talker" in names


@pytest.mark.parametrize("args, needle", [
    (["-p", "rate:=fast"], "parameter 'rate' must be a float. Got 'fast'"),
    (["-p", "rat:=1.0"], "unknown parameter(s) 'rat' (did you mean 'rate'?)"),
    (["-r", "__node:=bad-name"], "Invalid node name 'bad-name'"),
])
def test_configuration_errors_exit_78_with_one_message(procs, args, needle):
    p = procs.run("run", "talker", "--ros-args", *args)
    out, err = p.communicate(timeout=30)
    assert p.returncode == 78
    assert needle in err and "Traceback" not in err


@pytest.mark.parametrize("executable", ["sim_imu", "ground_truth", "visualiser", "collector"])
def test_a_trial_that_is_not_there_is_a_configuration_error(procs, executable):
    """Exit 78 (not respawned by the launcher) with one line naming the parameter and the trial."""
    p = procs.run("run", executable, "--ros-args", "-p", "trial:=99_99")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 78, err
    assert "parameter 'trial'" in err and "trial 99_99 not found" in err and "Traceback" not in err


def test_a_collector_that_could_not_save_its_take_does_not_start(procs):
    """The output is checked at start-up (exit 78), not after a whole imitation session."""
    p = procs.run("run", "collector", "--ros-args", "-p", "trial:=02_02", "-p", "out:=/proc/no/such/c.npz")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 78, err
    assert "parameter 'out'" in err and "/proc/no/such" in err and "Traceback" not in err


def test_params_file_type_error_exit_78(procs, tmp_path):
    f = tmp_path / "talker.yaml"
    f.write_text("/**:\n  ros__parameters:\n    count: 2.5\n")
    p = procs.run("run", "talker", "--ros-args", "--params-file", str(f))
    _, err = p.communicate(timeout=30)
    assert p.returncode == 78 and "parameter 'count' must be an int. Got 2.5" in err


def test_node_without_daemon_fails_fast():
    graph = private_graph()
    with pytest.raises(DaemonNotRunning, match="sparsemocap daemon"):
        Node("lonely", options=NodeOptions(graph=graph))
    p = subprocess.run([__import__("sys").executable, "-m", "sparsemocap.graph.cli", "run", "listener"],
                       env=graph_env(graph), capture_output=True, text=True, timeout=30)
    assert p.returncode == 69 and "start one with `sparsemocap daemon`" in p.stderr


def test_raw_subscription_of_everything_gets_type_and_schema(make_node):
    rec_node = make_node("recorder")
    got = []
    rec_node.create_raw_subscription(None, lambda *a: got.append(a), 100)
    src = make_node("src")
    src.create_publisher(String, "/one", 10).publish(String(data="x"))
    src.create_publisher(Float64, "/two", 10).publish(Float64(data=2.5))
    assert spin_until([rec_node], lambda: len(got) == 2)
    by_topic = {g[0]: g for g in got}
    topic, type_name, schema, data, recv_ns = by_topic["/two"]
    assert (type_name, schema) == ("std_msgs/msg/Float64", Float64._schema_text)
    assert Float64.deserialize(data).data == 2.5 and recv_ns > 0
    assert String.deserialize(by_topic["/one"][3]).data == "x"


def test_a_subscription_of_everything_counts_as_a_subscriber_of_each_topic(make_node):
    """bag record -a hears every topic: a publisher waiting for a subscriber (sim_imu) must see it."""
    src = make_node("src_all")
    src.create_publisher(String, "/counted", 10)
    assert src.count_subscribers("/counted") == 0
    make_node("recorder_all").create_raw_subscription(None, lambda *a: None, 100)
    assert src.count_subscribers("/counted") == 1
    assert src.count_subscribers("/nobody/names/this") == 0  # a topic nobody names stays unknown


def test_node_rejoins_a_restarted_daemon():
    from graph_helpers import start_daemon, stop

    graph = private_graph()
    daemon = start_daemon(graph)
    try:
        a = Node("a", options=NodeOptions(graph=graph))
        got = []
        a.create_subscription(String, "/r", lambda m: got.append(m.data), 10)
        stop(daemon)
        daemon = start_daemon(graph)
        b = Node("b", options=NodeOptions(graph=graph))
        pub = b.create_publisher(String, "/r", 10)
        # a heartbeats, learns it is unknown, registers again; its SUB reconnects by itself
        assert spin_until([a, b], lambda: pub.get_subscription_count() == 1, timeout=20)
        pub.publish(String(data="after restart"))
        assert spin_until([a], lambda: got == ["after restart"])
        a.destroy_node()
        b.destroy_node()
    finally:
        stop(daemon)


def test_node_names_parameters_and_private_topics(make_node, tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters: {gain: 2}\n/w/calib:\n  ros__parameters: {rate: 50.0}\n")
    n = make_node("calibrator", node_name="calib", namespace="/w", remaps={"raw": "/dev0/raw"},
                  params_files=[str(f)], parameter_overrides={"rate": 100})
    assert n.get_fully_qualified_name() == "/w/calib"
    assert n.resolve_topic_name("~/status") == "/w/calib/status"
    assert n.resolve_topic_name("raw") == "/dev0/raw"
    assert n.declare_parameter("rate", 10.0) == 100.0  # -p wins over the file; int accepted for float
    assert n.declare_parameter("gain", 1.0) == 2.0
    assert n.declare_parameter("name", "x") == "x"
    n.check_parameters()
    with pytest.raises(ParameterError, match="'missing' is not declared"):
        n.get_parameter("missing")
    m = make_node("other", parameter_overrides={"speed": 1})
    with pytest.raises(ParameterError, match="unknown parameter"):
        m.check_parameters()


def test_string_parameter_keeps_the_text_typed_on_the_command_line(make_node):
    # YAML 1.1 reads 02_02 as an octal int (130); a string parameter means the text as typed.
    opts = parse_ros_args(["--ros-args", "-p", "trial:=02_02", "-p", "rate:=100"])
    n = make_node("player", parameter_overrides=opts.parameter_overrides, parameter_texts=opts.parameter_texts)
    assert n.declare_parameter("trial", "02_01") == "02_02"
    assert n.declare_parameter("rate", 10) == 100


def test_count_subscribers_and_publishers(make_node):
    String = get_message_class("std_msgs/String")
    a, b = make_node("a"), make_node("b", namespace="/w")
    assert a.count_subscribers("/w/chatter") == 0
    b.create_subscription(String, "chatter", lambda m: None)
    a.create_publisher(String, "/w/chatter")
    assert a.count_subscribers("/w/chatter") == 1
    assert b.count_publishers("chatter") == 1  # relative name resolved in b's namespace


def test_spin_once_never_polls_for_less_time_than_the_next_timer_needs(make_node, monkeypatch):
    """A timer due in a fraction of a millisecond is waited for with poll(1), not poll(0) (a busy loop)."""
    node = make_node("spinner")
    fired = []
    node.create_timer(0.0004, lambda: fired.append(time.monotonic()))
    polls = []
    serve = node._serve
    monkeypatch.setattr(node, "_serve", lambda ms: (polls.append(ms), serve(ms)))
    deadline = time.monotonic() + 5.0
    while not fired and time.monotonic() < deadline:
        node.spin_once()
    assert fired
    # every wait short of the timer's due time rounds up to a whole millisecond
    assert polls and all(ms >= 1 for ms in polls[:-1]) and polls[0] >= 1


def test_a_backlog_on_several_topics_is_delivered_in_arrival_order(make_node):
    """After a stall, messages of different topics come out interleaved as they were sent, not topic by topic.

    (The feature extractor aligns four sensor topics in time: handing it one topic's whole backlog first
    made that site look seconds ahead of the others.)
    """
    pub_node, sub_node = make_node("stall_pub"), make_node("stall_sub")
    topics = ["/stall/a", "/stall/b", "/stall/c"]
    pubs = [pub_node.create_publisher(String, t, 100) for t in topics]
    got = []
    for t in topics:
        sub_node.create_subscription(String, t, lambda m: got.append(m.data), 100)
    sent = []
    for i in range(20):
        for t, p in zip(topics, pubs):
            p.publish(String(data=f"{t} {i}"))
            sent.append(f"{t} {i}")
    deadline = time.monotonic() + 20.0
    while sum(len(s.queue) for s in sub_node._subs.values()) < len(sent):  # the stall: received, not processed
        assert time.monotonic() < deadline, "the messages did not arrive"
        sub_node._serve(20)
    sub_node._process_queues()
    assert got == sent
