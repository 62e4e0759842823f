"""MCAP layer: files readable by the plain mcap reader + mcap_ros2, summaries,
recovery of truncated files (including a writer killed with SIGKILL)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from sparsemocap.graph.bag import BagError, BagReader, BagWriter, recover
from sparsemocap.msgs import get_message_class

Imu = get_message_class("sensor_msgs/Imu")
Pose = get_message_class("sparsemocap_msgs/SkeletonPose")
T0 = 1_700_000_000_000_000_000


def imu(i: int):
    m = Imu()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(T0 + i * 10_000_000 - 5_000, 1_000_000_000)
    m.header.frame_id = "left_wrist"
    m.linear_acceleration.y = 9.81 + i
    return m


def pose(i: int):
    return Pose(skeleton="cmu", method="hmm", rotations=[1.0, 0.0, 0.0, 0.0] * 3, clip=i)


def write_sample(path, n=300, **kw):
    """n IMU messages at 100 Hz and a pose every third one; returns what was written."""
    written = []
    with BagWriter(path, **kw) as bag:
        for i in range(n):
            t = T0 + i * 10_000_000
            m = imu(i)
            bag.write("/left_wrist/imu", Imu, m.serialize(), t, T0 + i * 10_000_000 - 5_000)
            written.append(("/left_wrist/imu", m.serialize(), t))
            if i % 3 == 0:
                p = pose(i)
                bag.write_message("/pose", p, t + 1)
                written.append(("/pose", p.serialize(), t + 1))
    return written


def test_plain_mcap_reader_and_mcap_ros2_decode_our_file(tmp_path):
    path = tmp_path / "run.mcap"
    written = write_sample(path, n=50)
    # No project code below: the official reader and the third-party ROS 2 decoder.
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert {c.topic for c in summary.channels.values()} == {"/left_wrist/imu", "/pose"}
        assert {s.name: s.encoding for s in summary.schemas.values()} == {
            "sensor_msgs/msg/Imu": "ros2msg", "sparsemocap_msgs/msg/SkeletonPose": "ros2msg"}
        assert all(c.message_encoding == "cdr" for c in summary.channels.values())
        assert summary.chunk_indexes and all(ci.compression == "zstd" for ci in summary.chunk_indexes)
        decoded = list(reader.iter_decoded_messages())
    assert len(decoded) == len(written)
    imus = [(m, d) for _, c, m, d in decoded if c.topic == "/left_wrist/imu"]
    assert [d.linear_acceleration.y for _, d in imus] == [9.81 + i for i in range(50)]
    assert imus[3][1].header.frame_id == "left_wrist"
    assert imus[3][0].publish_time == T0 + 3 * 10_000_000 - 5_000
    poses = [d for _, c, _, d in decoded if c.topic == "/pose"]
    assert [p.clip for p in poses] == list(range(0, 50, 3)) and list(poses[0].rotations) == [1.0, 0, 0, 0] * 3


def test_reader_returns_the_exact_payloads_in_log_time_order(tmp_path):
    path = tmp_path / "run.mcap"
    written = write_sample(path, n=120, chunk_size=2048)
    got = [(r.topic, r.data, r.log_time_ns) for r in BagReader(path)]
    assert got == written  # written in time order already
    recs = list(BagReader(path).messages(topics=["/pose"], start_ns=T0 + 30 * 10_000_000))
    assert [Pose.deserialize(r.data).clip for r in recs] == list(range(30, 120, 3))
    assert all(r.type == "sparsemocap_msgs/msg/SkeletonPose" for r in recs)
    # write_message takes the publish time from the header stamp
    r0 = next(iter(BagReader(path).messages(topics=["/pose"])))
    assert r0.publish_time_ns == 0


def test_summary(tmp_path):
    path = tmp_path / "run.mcap"
    write_sample(path, n=300)
    s = BagReader(path).summary()
    assert s.complete and s.message_count == 400
    assert s.topics["/left_wrist/imu"].count == 300 and s.topics["/pose"].count == 100
    assert s.topics["/left_wrist/imu"].type == "sensor_msgs/msg/Imu"
    assert s.start_ns == T0 and s.end_ns == T0 + 299 * 10_000_000  # last pose is at i=297
    assert s.duration_s == pytest.approx(2.99, abs=1e-6)
    text = s.format()
    assert "/left_wrist/imu" in text and "300 msgs" in text and "sensor_msgs/msg/Imu" in text


def test_topic_with_two_types_is_refused(tmp_path):
    with BagWriter(tmp_path / "x.mcap") as bag:
        bag.write("/a", Imu, Imu().serialize(), 1)
        with pytest.raises(BagError, match=r"topic '/a' is recorded as sensor_msgs/msg/Imu, got a sparsemocap_msgs/msg/SkeletonPose"):
            bag.write_message("/a", Pose(), 2)


def test_not_an_mcap_file(tmp_path):
    p = tmp_path / "junk.mcap"
    p.write_bytes(b"hello world, not mcap")
    with pytest.raises(BagError, match="not an MCAP file"):
        BagReader(p)
    with pytest.raises(BagError, match="cannot open"):
        BagReader(tmp_path / "missing.mcap")


def test_chunks_close_by_log_time(tmp_path):
    path = tmp_path / "run.mcap"
    write_sample(path, n=300, chunk_interval_s=0.5)  # 3 s of data
    assert BagReader(path).summary().chunk_count >= 5


def test_truncated_files_recover_a_prefix_at_every_cut(tmp_path):
    path = tmp_path / "run.mcap"
    written = write_sample(path, n=200, chunk_size=1500)
    data = path.read_bytes()
    full = len(written)
    prev, seen = 0, set()
    cuts = sorted(set(range(0, len(data), max(1, len(data) // 97))) | {len(data) - 1, 8, 9})
    for cut in cuts:
        cut_path = tmp_path / "cut.mcap"
        cut_path.write_bytes(data[:cut])
        out = tmp_path / "rec.mcap"
        try:
            reader = BagReader(cut_path)
        except BagError:
            assert cut < 8  # only a file without the magic is refused
            continue
        got = [(r.topic, r.data, r.log_time_ns) for r in reader]
        assert got == written[:len(got)], f"cut at {cut}: not a prefix"
        n = recover(cut_path, out)
        assert n == len(got)
        assert [(r.topic, r.data, r.log_time_ns) for r in BagReader(out)] == got
        assert BagReader(out).complete
        assert n >= prev, f"cut at {cut}: fewer messages than a shorter cut"
        prev = n
        seen.add(n)
    assert prev == full  # the last cut only loses the end magic: everything is there
    assert len(seen) > 5  # many distinct partial prefixes, chunk by chunk


def _in_order_within(got: list, written: list) -> bool:
    """Whether ``got`` is ``written`` with some messages left out (none changed, none reordered)."""
    it = iter(written)
    return all(any(g == w for w in it) for g in got)


def test_corrupted_bytes_recover_every_good_message_without_crashing(tmp_path):
    path = tmp_path / "run.mcap"
    written = write_sample(path, n=100, chunk_size=1000)
    data = path.read_bytes()
    rng = np.random.default_rng(0)
    past = 0
    for case in range(40):
        bad = bytearray(data)
        for pos in rng.integers(8, len(data), size=1 + case % 3):
            bad[pos] ^= 1 << int(rng.integers(0, 8))
        src = tmp_path / "bad.mcap"
        src.write_bytes(bytes(bad))
        try:  # what a reader that stops at the first damage gets: recover must get at least that
            prefix = sum(1 for _ in BagReader(src))
        except BagError:
            prefix = 0
        n = recover(src, tmp_path / "out.mcap")
        got = [(r.topic, r.data, r.log_time_ns) for r in BagReader(tmp_path / "out.mcap")]
        assert len(got) == n >= prefix, f"case {case}: fewer messages than before the damage"
        assert _in_order_within(got, written), f"case {case}: a message changed or out of order"
        past += n > prefix
    assert past > 5  # in many cases the copy went on after the damage


def test_recover_refuses_to_overwrite_its_input(tmp_path):
    path = tmp_path / "run.mcap"
    write_sample(path, n=5)
    with pytest.raises(BagError, match="new output file"):
        recover(path, path)


def test_writer_killed_with_sigkill_keeps_completed_chunks(tmp_path):
    path = tmp_path / "killed.mcap"
    script = textwrap.dedent(f"""
        import sys, time
        from sparsemocap.graph.bag import BagWriter
        from sparsemocap.msgs import get_message_class
        Imu = get_message_class("sensor_msgs/Imu")
        bag = BagWriter({str(path)!r}, chunk_interval_s=None)
        for i in range(1000):
            m = Imu(); m.header.stamp.sec = i
            bag.write_message("/imu", m, 1_000_000_000 + i)
            if i % 100 == 99:
                bag.flush()
                print(i + 1, flush=True)
        while True:          # keep going without closing; the parent kills us
            m = Imu(); bag.write_message("/imu", m, 2_000_000_000); time.sleep(0.001)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        flushed = 0
        while flushed < 1000:
            line = proc.stdout.readline()
            assert line, "writer died early"
            flushed = int(line)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    reader = BagReader(path)
    assert not reader.complete
    secs = [Imu.deserialize(r.data).header.stamp.sec for r in reader]
    assert secs[:1000] == list(range(1000))
    assert recover(path, tmp_path / "fixed.mcap") == len(secs)


def test_qos_is_stored_as_rosbag2_offered_qos_profiles(tmp_path):
    import yaml

    from sparsemocap.graph.qos import BEST_EFFORT, TRANSIENT_LOCAL, QoSProfile

    path = tmp_path / "qos.mcap"
    latched, sensor = QoSProfile(depth=1, durability=TRANSIENT_LOCAL), QoSProfile(depth=5, reliability=BEST_EFFORT)
    with BagWriter(path) as bag:
        bag.write_message("/status", imu(0), T0, qos=[latched])
        bag.write_message("/imu", imu(1), T0 + 1, qos=[sensor.to_dict(), sensor.to_dict()])  # one entry per distinct profile
        bag.write_message("/imu", imu(2), T0 + 2, qos=[latched])  # only the first write of a topic counts
        bag.write_message("/plain", imu(3), T0 + 3)
    with open(path, "rb") as f:  # what other tools see: the channel metadata, as rosbag2 writes it
        meta = {c.topic: c.metadata for c in make_reader(f).get_summary().channels.values()}
    assert yaml.safe_load(meta["/status"]["offered_qos_profiles"]) == [
        {"history": "keep_last", "depth": 1, "reliability": "reliable", "durability": "transient_local"}]
    assert yaml.safe_load(meta["/imu"]["offered_qos_profiles"]) == [
        {"history": "keep_last", "depth": 5, "reliability": "best_effort", "durability": "volatile"}]
    assert "offered_qos_profiles" not in meta["/plain"]
    reader = BagReader(path)
    assert reader.qos_of("/status") == [latched] and reader.qos_of("/imu") == [sensor]
    assert reader.qos_of("/plain") == []
    recover(path, tmp_path / "copy.mcap")  # survives recovery (read by the linear scan)
    assert BagReader(tmp_path / "copy.mcap").qos_of("/status") == [latched]


def test_qos_of_older_rosbag2_numbers_and_bad_values(tmp_path):
    from sparsemocap.graph.bag import parse_qos_metadata
    from sparsemocap.graph.qos import BEST_EFFORT, TRANSIENT_LOCAL, QoSProfile

    # rosbag2 (Humble) writes rmw enum numbers: reliability 2 = best effort, durability 1 = transient local
    text = "- history: 1\n  depth: 7\n  reliability: 2\n  durability: 1\n  deadline: {sec: 0, nsec: 0}\n"
    assert parse_qos_metadata(text) == [QoSProfile(depth=7, reliability=BEST_EFFORT, durability=TRANSIENT_LOCAL)]
    assert parse_qos_metadata("- {depth: 0, reliability: 0, durability: 0}\n") == [QoSProfile()]  # system defaults
    with pytest.raises(BagError, match=r"x.mcap: entry 0: reliability must be one of .*got 'sometimes'"):
        parse_qos_metadata("- {reliability: sometimes}\n", "x.mcap")
    with pytest.raises(BagError, match="expected a list"):
        parse_qos_metadata("depth: 3\n")
