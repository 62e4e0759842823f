"""`sparsemocap bag record/play/info/recover` with real processes on a private graph."""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import tempfile
import time
import uuid

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from sparsemocap.graph.args import NodeOptions
from sparsemocap.graph.bag import BagReader, BagWriter
from sparsemocap.graph.bag_cli import parse_remaps, play_schedule, register
from sparsemocap.graph.node import Node
from sparsemocap.msgs import get_message_class

from sparsemocap.graph.daemon import daemon_command, is_running

# tests/ is on sys.path (its conftest.py, pytest's rootdir layout), so tests/graph is the
# namespace package `graph`: one copy of the graph test helpers.
from graph.graph_helpers import graph_env, stop, wait_for_line

Imu = get_message_class("sensor_msgs/Imu")
Pose = get_message_class("sparsemocap_msgs/SkeletonPose")


@pytest.fixture
def graph():
    address = f"ipc://{tempfile.gettempdir()}/smb-{uuid.uuid4().hex[:10]}"  # short: IPC path limit
    proc = subprocess.Popen(daemon_command(address), env=graph_env(address),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 15
    while not is_running(address, 0.2):
        if proc.poll() is not None or time.monotonic() > deadline:
            stop(proc)
            pytest.fail("graph daemon did not start")
        time.sleep(0.05)  # polling a readiness check, not waiting for an effect
    yield address
    stop(proc)


def imu(i: int):
    m = Imu()
    m.header.stamp.sec, m.header.stamp.nanosec = 100 + i // 100, (i % 100) * 10_000_000
    m.header.frame_id = "left_wrist"
    m.angular_velocity.x = 0.1 * i
    return m


def cli(graph, *argv):
    return subprocess.Popen([sys.executable, "-m", "sparsemocap", "bag", *argv], env=graph_env(graph),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def spin_until(node, cond, timeout=60.0):
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            return False
        node.spin_once(0.02)
    return True


@pytest.fixture
def nodes(graph):
    made = []

    def make(name):
        n = Node(name, options=NodeOptions(graph=graph))
        made.append(n)
        return n

    yield make
    for n in made:
        n.destroy_node()


def test_record_then_play_in_lockstep_gives_identical_bytes(graph, nodes, tmp_path):
    out = tmp_path / "run.mcap"
    rec = cli(graph, "record", "-o", str(out), "-a")
    try:
        wait_for_line(rec, "recording to", timeout=20.0)
        talker = nodes("talker")
        pub_imu = talker.create_publisher(Imu, "/left_wrist/imu", 10)
        pub_pose = talker.create_publisher(Pose, "/pose", 10)
        sent = []
        for i in range(60):
            m = imu(i)
            pub_imu.publish(m)
            sent.append(("/left_wrist/imu", m.serialize()))
            if i % 10 == 0:
                p = Pose(skeleton="cmu", clip=i, rotations=[1.0, 0.0, 0.0, 0.0])
                pub_pose.publish(p)
                sent.append(("/pose", p.serialize()))
        assert talker.wait_for_quiescence(30), talker.last_quiescence_reason
    finally:
        code = stop(rec, signal.SIGINT)
    assert code == 0, rec.stderr.read()
    records = list(BagReader(out))
    assert [(r.topic, r.data) for r in records] == sent
    imu_recs = [r for r in records if r.topic == "/left_wrist/imu"]
    assert [r.publish_time_ns for r in imu_recs] == [
        (100 + i // 100) * 10**9 + (i % 100) * 10_000_000 for i in range(60)]  # publish time = header stamp
    assert all(a.log_time_ns <= b.log_time_ns for a, b in zip(records, records[1:]))
    assert records[0].type == "sensor_msgs/msg/Imu"
    with open(out, "rb") as f:  # the recording as the official reader and mcap_ros2 see it
        decoded = list(make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages())
    assert [round(d.angular_velocity.x, 9) for _, c, _, d in decoded if c.topic == "/left_wrist/imu"] == [
        round(0.1 * i, 9) for i in range(60)]

    # play it back, remapped, in lock-step; a typed subscription checks the advertised type.
    # The talker leaves first: lock-step waits for every node of the graph, and this
    # in-process one would not be spun while the listener is.
    talker.destroy_node()
    listener = nodes("listener")
    got = []
    listener.create_raw_subscription("/replay/imu", lambda t, ty, s, data, ns: got.append(data), 1000,
                                     msg_class=Imu)
    player = cli(graph, "play", str(out), "--lockstep", "--topics", "/left_wrist/imu",
                 "--remap", "/left_wrist/imu:=/replay/imu")
    try:
        assert spin_until(listener, lambda: player.poll() is not None and len(got) >= 60), (got, player.poll())
    finally:
        code = stop(player)
    assert code == 0, player.stderr.read()
    assert got == [d for t, d in sent if t == "/left_wrist/imu"]


def test_play_with_rate_and_start_offset(graph, nodes, tmp_path):
    path = tmp_path / "synthetic.mcap"
    with BagWriter(path) as bag:
        for i in range(100):  # 1 s at 100 Hz
            bag.write_message("/imu", imu(i), 5 * 10**9 + i * 10_000_000)
    listener = nodes("listener")
    got = []
    listener.create_subscription(Imu, "/imu", lambda m: got.append(m), 1000)
    player = cli(graph, "play", str(path), "--rate", "10", "--start-offset", "0.5")
    try:
        assert spin_until(listener, lambda: player.poll() is not None and len(got) >= 50)
    finally:
        code = stop(player)
    assert code == 0, player.stderr.read()
    assert got == [imu(i) for i in range(50, 100)]


def test_play_loop_repeats_until_stopped(graph, nodes, tmp_path):
    path = tmp_path / "three.mcap"
    with BagWriter(path) as bag:
        for i in range(3):
            bag.write_message("/imu", imu(i), 10**9 + i * 1_000_000)
    listener = nodes("listener")
    got = []
    listener.create_subscription(Imu, "/imu", lambda m: got.append(m.header.stamp.nanosec), 1000)
    player = cli(graph, "play", str(path), "--loop", "--rate", "5")
    try:
        assert spin_until(listener, lambda: len(got) >= 9)
    finally:
        code = stop(player)
    assert code == 0, player.stderr.read()
    assert got[:9] == [0, 10_000_000, 20_000_000] * 3


def bag_verb(*argv) -> int:
    """Run a ``bag`` verb in-process (the subprocess tests above cover the real command)."""
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(["bag", *argv])
    return args.func(args)


def test_play_refuses_unknown_topic(tmp_path, capsys):
    path = tmp_path / "s.mcap"
    with BagWriter(path) as bag:
        bag.write_message("/imu", imu(0), 1)
    assert bag_verb("play", str(path), "--topics", "/nope") == 2
    err = capsys.readouterr().err
    assert "topic(s) /nope not in" in err and "/imu" in err


def test_play_takes_a_comma_separated_topic_list_as_one_argument(graph, nodes, tmp_path):
    """playback.yaml passes its topics as one argument: "/a,/b" plays /a and /b, and nothing else."""
    path = tmp_path / "three_topics.mcap"
    with BagWriter(path) as bag:
        for i in range(10):
            for t in ("/a/imu", "/b/imu", "/pose_like"):
                bag.write_message(t, imu(i), 10**9 + i * 1_000_000)
    listener = nodes("listener")
    got = []
    for t in ("/a/imu", "/b/imu", "/pose_like"):
        listener.create_subscription(Imu, t, lambda m, t=t: got.append(t), 1000)
    player = cli(graph, "play", str(path), "--topics", "/a/imu,/b/imu", "--rate", "5")
    try:
        assert spin_until(listener, lambda: player.poll() is not None and len(got) >= 20)
    finally:
        code = stop(player)
    assert code == 0, player.stderr.read()
    assert sorted(got) == ["/a/imu"] * 10 + ["/b/imu"] * 10


def test_info_and_recover_verbs(tmp_path, capsys):
    path = tmp_path / "s.mcap"
    with BagWriter(path, chunk_size=512) as bag:
        for i in range(200):
            bag.write_message("/imu", imu(i), 10**9 + i)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    assert bag_verb("info", str(path)) == 0
    out = capsys.readouterr().out
    assert "/imu" in out and "200 msgs" in out and "Complete:     yes" in out
    assert bag_verb("info", str(cut)) == 0
    assert "Complete:     no" in capsys.readouterr().out
    assert bag_verb("recover", str(cut)) == 0
    n = int(capsys.readouterr().out.split()[1])
    fixed = tmp_path / "cut.recovered.mcap"
    assert 0 < n < 200 and BagReader(fixed).complete and BagReader(fixed).summary().message_count == n
    assert bag_verb("info", str(tmp_path / "missing.mcap")) == 1


def test_play_schedule_and_remaps():
    assert play_schedule([10, 10 + 2 * 10**9, 10 + 3 * 10**9], 10, 2.0) == [0.0, 1.0, 1.5]
    assert play_schedule([5], 10, 1.0) == [0.0]
    assert parse_remaps(["/a:=/b", "c:=/d/e"]) == {"/a": "/b", "c": "/d/e"}
    with pytest.raises(ValueError, match="from:=to"):
        parse_remaps(["/a=/b"])


def test_play_waits_for_a_late_subscriber(graph, nodes, tmp_path):
    path = tmp_path / "early.mcap"
    with BagWriter(path) as bag:
        for i in range(20):
            bag.write_message("/imu", imu(i), 10**9 + i * 1_000_000)
    player = cli(graph, "play", str(path), "--rate", "5", "--wait-for-subscribers", "60")
    try:
        listener = nodes("listener")
        # subscribe only once the player's publisher is in the graph: without waiting it
        # would have sent everything by the time the subscription is installed
        assert spin_until(listener, lambda: listener.count_publishers("/imu") == 1)
        got = []
        listener.create_subscription(Imu, "/imu", lambda m: got.append(m), 1000)
        assert spin_until(listener, lambda: player.poll() is not None and len(got) >= 20)
    finally:
        code = stop(player)
    assert code == 0, player.stderr.read()
    assert got == [imu(i) for i in range(20)]


def test_recorded_qos_is_offered_again_by_play(graph, nodes, tmp_path):
    from sparsemocap.graph.qos import BEST_EFFORT, QoSProfile, qos_profile_latched

    out = tmp_path / "qos.mcap"
    rec = cli(graph, "record", "-o", str(out), "-a")
    try:
        wait_for_line(rec, "recording to", timeout=20.0)
        talker = nodes("talker")
        status = talker.create_publisher(Imu, "/status", qos_profile_latched)
        sensor = talker.create_publisher(Imu, "/imu", QoSProfile(depth=5, reliability=BEST_EFFORT))
        status.publish(imu(0))
        sensor.publish(imu(1))
        assert talker.wait_for_quiescence(30), talker.last_quiescence_reason
    finally:
        code = stop(rec, signal.SIGINT)
    assert code == 0, rec.stderr.read()
    talker.destroy_node()
    reader = BagReader(out)
    assert reader.qos_of("/status") == [qos_profile_latched]
    assert reader.qos_of("/imu") == [QoSProfile(depth=5, reliability=BEST_EFFORT)]

    # the player's publishers offer the recorded QoS: a latched one replays to a late subscriber
    listener = nodes("listener")
    player = cli(graph, "play", str(out), "--loop", "--rate", "0.5")
    try:
        def offered():
            info = listener._request({"op": "topic_info", "topic": "/status"})["info"] or {}
            return [p["qos"] for p in info.get("publishers", [])]

        assert spin_until(listener, lambda: offered() == [qos_profile_latched.to_dict()], timeout=30)
        got = []
        listener.create_subscription(Imu, "/status", lambda m: got.append(m.header.stamp.sec), qos_profile_latched)
        assert spin_until(listener, lambda: got, timeout=30)
        assert got[0] == 100
    finally:
        code = stop(player)
    assert code == 0, player.stderr.read()
