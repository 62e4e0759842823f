"""Recordings damaged in the middle (bytes overwritten, the summary intact): reading, ``bag play``,
``bag info`` and ``bag recover`` name the file and the damage, never a traceback, never "Complete: yes"."""

from __future__ import annotations

import argparse
import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import make_reader

from graph.graph_helpers import graph_env, private_graph, start_daemon, stop
from sparsemocap.graph.bag import BagDamaged, BagReader, BagWriter, recover_report
from sparsemocap.graph.bag_cli import register
from sparsemocap.msgs import get_message_class

Imu = get_message_class("sensor_msgs/Imu")
T0 = 1_700_000_000_000_000_000


def write_bag(path, n=3000, **kw):
    """n IMU messages at 100 Hz, a chunk every 0.5 s; returns (topic, data, log time) of each."""
    written = []
    with BagWriter(path, chunk_interval_s=0.5, **kw) as bag:
        for i in range(n):
            m = Imu()
            m.header.frame_id = "left_wrist"
            m.linear_acceleration.x = float(i)
            t = T0 + i * 10_000_000
            bag.write("/imu", Imu, m.serialize(), t)
            written.append(("/imu", m.serialize(), t))
    return written


def chunk_offsets(path) -> list[tuple[int, int]]:
    """(start offset, length) of every chunk record, in file order (from the summary)."""
    with open(path, "rb") as f:
        s = make_reader(f).get_summary()
    return sorted((ci.chunk_start_offset, ci.chunk_length) for ci in s.chunk_indexes)


def damage(path, offset: int, size: int, seed: int = 0) -> None:
    """Overwrite ``size`` bytes at ``offset`` with random bytes."""
    data = bytearray(path.read_bytes())
    data[offset:offset + size] = np.random.default_rng(seed).integers(0, 256, size, dtype=np.uint8).tobytes()
    path.write_bytes(bytes(data))


def in_chunk_data(path, k: int) -> int:
    """An offset inside the payload of chunk ``k`` (past its header), for a small overwrite."""
    start, length = chunk_offsets(path)[k]
    return start + length // 2


CASES = {
    "zstd chunk data": dict(compression="zstd", where="chunk", size=64),
    "plain chunk data (only the CRC can tell)": dict(compression="none", where="chunk", size=64),
    "lz4 chunk data": dict(compression="lz4", where="chunk", size=64),
    "8 kB in the middle of the file": dict(compression="zstd", where="middle", size=8192),
}


@pytest.fixture(params=sorted(CASES))
def damaged(request, tmp_path):
    """(path, written, survivors): a recording damaged as the case says (its summary section intact), and the
    messages of the chunks the damage does not touch (by the chunks' byte ranges and times in the summary)."""
    case = CASES[request.param]
    path = tmp_path / "bad.mcap"
    written = write_bag(path, compression=case["compression"])
    offset = in_chunk_data(path, len(chunk_offsets(path)) // 2) if case["where"] == "chunk" else path.stat().st_size // 2
    with open(path, "rb") as f:
        index = make_reader(f).get_summary().chunk_indexes
    hit = [(ci.message_start_time, ci.message_end_time) for ci in index
           if ci.chunk_start_offset < offset + case["size"] and offset < ci.chunk_start_offset + ci.chunk_length]
    assert hit, "the damage must fall in a chunk"
    survivors = [w for w in written if not any(a <= w[2] <= b for a, b in hit)]
    damage(path, offset, case["size"])
    assert BagReader(path).complete  # the summary still reads: only reading the chunks shows the damage
    return path, written, survivors


def read_until_damage(path) -> tuple[list, BagDamaged | None]:
    got, error = [], None
    try:
        for r in BagReader(path):
            got.append((r.topic, r.data, r.log_time_ns))
    except BagDamaged as exc:
        error = exc
    return got, error


def test_reading_stops_at_the_damage_with_a_bag_error_after_the_good_messages(damaged):
    path, written, _ = damaged
    got, error = read_until_damage(path)
    assert error is not None, "damage read without an error"
    assert got == written[:len(got)] and 0 < len(got) < len(written)
    assert str(path) in str(error) and "damaged" in str(error) and "byte" in str(error)


def test_summary_check_finds_the_damaged_chunks(damaged):
    path, _, _ = damaged
    s = BagReader(path).summary(check=True)
    assert not s.complete and s.damaged_chunks >= 1 and s.damage
    assert "Complete:     no (DAMAGED" in s.format()
    assert BagReader(path).summary().complete  # without the check, the summary section alone


def test_an_intact_file_checks_clean(tmp_path):
    path = tmp_path / "good.mcap"
    write_bag(path, n=500)
    reader = BagReader(path)
    assert reader.check_chunks() == [] and reader.summary(check=True).complete
    assert recover_report(path, tmp_path / "copy.mcap").left_out() == ""


def test_recover_copies_every_chunk_the_damage_does_not_touch_and_says_what_it_skipped(damaged, tmp_path):
    path, written, survivors = damaged
    report = recover_report(path, tmp_path / "out.mcap")
    got = [(r.topic, r.data, r.log_time_ns) for r in BagReader(tmp_path / "out.mcap")]
    assert got == survivors and report.messages == len(survivors) < len(written)
    assert got[-1] == written[-1]  # what follows the damage is there too, to the last message
    assert report.damaged and report.expected_messages == len(written)
    line = report.left_out()
    assert str(path) in line and "skipped" in line and f"{len(written) - len(survivors)} of {len(written)} messages" in line


def bag_verb(*argv) -> int:
    """Run a ``bag`` verb in-process."""
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(["bag", *argv])
    return args.func(args)


def test_info_and_recover_verbs_report_the_damage(damaged, tmp_path, capsys):
    path, written, survivors = damaged
    assert bag_verb("info", str(path)) == 1
    out, err = capsys.readouterr()
    assert "Complete:     no (DAMAGED" in out and "Complete:     yes" not in out
    assert err.count("\n") == 1 and str(path) in err and "damaged" in err
    assert bag_verb("info", "--summary-only", str(path)) == 0  # as documented: the summary alone
    capsys.readouterr()
    assert bag_verb("recover", str(path), "-o", str(tmp_path / "r.mcap")) == 1
    out, err = capsys.readouterr()
    n = int(out.split()[1])
    assert n == len(survivors) < len(written)
    assert err.count("\n") == 1 and str(path) in err and "skipped" in err and f"of {len(written)} messages" in err


def test_play_stops_at_the_damage_with_one_line_and_exit_1(tmp_path):
    path = tmp_path / "bad.mcap"
    written = write_bag(path)
    damage(path, path.stat().st_size // 2, 8192)
    good, _ = read_until_damage(path)
    graph = private_graph()
    daemon = start_daemon(graph)
    try:
        proc = subprocess.run([sys.executable, "-m", "sparsemocap", "bag", "play", str(path), "--rate", "1000"],
                              env=graph_env(graph), capture_output=True, text=True, timeout=120)
    finally:
        stop(daemon)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("sparsemocap bag: error:")]
    assert len(errors) == 1 and str(path) in errors[0] and "damaged" in errors[0]
    assert f"after playing {len(good)} of {len(written)} messages" in errors[0]
    assert f"played {len(good)} messages" in proc.stderr


def test_file_without_summary_early_end_is_not_damage_but_bad_bytes_are(tmp_path):
    path = tmp_path / "run.mcap"
    written = write_bag(path)
    data = path.read_bytes()
    last_chunk_start, _ = chunk_offsets(path)[-1]
    killed = tmp_path / "killed.mcap"  # as a killed recorder leaves it: a partial last chunk, no summary
    killed.write_bytes(data[:last_chunk_start + 100])
    got, error = read_until_damage(killed)
    assert error is None and not BagReader(killed).complete and got == written[:len(got)]
    start, length = chunk_offsets(path)[len(chunk_offsets(path)) // 2]
    damage(killed, start + length // 2, 64)  # and bad bytes inside a chunk in the middle
    got, error = read_until_damage(killed)
    assert error is not None and str(killed) in str(error) and got == written[:len(got)]
    s = BagReader(killed).summary()
    assert not s.complete and f"stopped at byte {start}" in s.format()


@pytest.mark.parametrize("where", ["chunk data", "chunk length"])
def test_recover_of_a_killed_recorders_file_goes_on_after_bad_bytes(tmp_path, where):
    """No summary to index the chunks: after a chunk failing its CRC, or a length field that sends the reader
    astray, the copy resumes at the next chunk that reads; only the damaged chunk's messages are lost."""
    path = tmp_path / "run.mcap"
    written = write_bag(path)
    chunks = chunk_offsets(path)
    with open(path, "rb") as f:
        index = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    last_start = chunks[-1][0]
    killed = tmp_path / "killed.mcap"
    killed.write_bytes(path.read_bytes()[:last_start])  # a killed recorder's file: whole chunks, no summary
    k = len(chunks) // 2
    start, length = chunks[k]
    if where == "chunk data":
        damage(killed, start + length // 2, 64)
    else:  # the chunk's own length prefix: the stream cannot find the next record from it
        data = bytearray(killed.read_bytes())
        data[start + 1:start + 9] = (10 ** 9).to_bytes(8, "little")
        killed.write_bytes(bytes(data))
    lost = (index[k].message_start_time, index[k].message_end_time)
    before_last = index[-1].message_start_time  # the partial last chunk was cut off whole
    survivors = [w for w in written if not lost[0] <= w[2] <= lost[1] and w[2] < before_last]
    report = recover_report(killed, tmp_path / "out.mcap")
    got = [(r.topic, r.data, r.log_time_ns) for r in BagReader(tmp_path / "out.mcap")]
    assert got == survivors and report.damaged and len(report.skipped) == 1
    assert report.skipped[0][0] == start and "skipped 1 stretch" in report.left_out()


def test_a_summary_failing_its_crc_is_not_trusted_and_the_data_are_read_linearly(tmp_path, capsys):
    """A bit flipped in the summary's copy of a channel (its topic name): the footer's summary CRC tells; the
    recording is read from its data section, every message under its real topic, and recover loses nothing."""
    path = tmp_path / "run.mcap"
    written = write_bag(path, n=500)
    data = bytearray(path.read_bytes())
    at = data.rfind(b"/imu")  # the last copy of the topic name: the summary's Channel record
    data[at + 2] ^= 0x04  # "/imu" -> "/ium"
    path.write_bytes(bytes(data))
    reader = BagReader(path)
    assert not reader.complete
    assert [(r.topic, r.data, r.log_time_ns) for r in reader] == written
    assert bag_verb("info", str(path)) == 0
    assert "summary section is unusable: it fails its CRC" in capsys.readouterr().out
    report = recover_report(path, tmp_path / "out.mcap")
    assert [(r.topic, r.data, r.log_time_ns) for r in BagReader(tmp_path / "out.mcap")] == written
    assert not report.damaged and report.left_out() == ""
