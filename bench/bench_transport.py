"""One-hop latency and throughput: our Node API (peer to peer, found through the daemon) vs raw pyzmq PUB/SUB.

Payloads: a ``sensor_msgs/Imu`` (316 B) and a full-skeleton ``SkeletonPose`` (31 joints x
(4 + 3) float64, 1830 B). Every path sends the same CDR bytes: the message serialized
with the send time in its header stamp. ``node`` publishes the message object (serialize,
deserialize in the subscriber, callback gets a message); ``bytes`` sends those bytes with
``publish_raw`` to a raw subscription; ``raw`` sends them straight from a pyzmq PUB to a SUB
(no discovery, no envelope, no (de)serialisation), so it is the ceiling. Publisher and
subscriber are separate processes; latency is CLOCK_MONOTONIC at the subscriber's callback
minus the stamp taken just before sending (the clock is shared by processes on one
machine), with messages sent at ~1 kHz; throughput is messages received over the time
from first to last, the publisher sending back to back.

    python bench/bench_transport.py [--n-lat 2000] [--n-thr 20000] [--reps 3]

writes ``bench/results/transport.json`` and ``bench/results/transport.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import struct
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np
import zmq

HERE = Path(__file__).resolve().parent
N_JOINTS = 31


def build_message(payload: str):
    from sparsemocap.msgs import get_message_class

    if payload == "imu":
        return get_message_class("sensor_msgs/msg/Imu")()
    pose = get_message_class("sparsemocap_msgs/msg/SkeletonPose")()
    pose.skeleton, pose.method = "cmu", "bench"
    pose.rotations = np.zeros(N_JOINTS * 4)
    pose.positions = np.zeros(N_JOINTS * 3)
    return pose


def stamp(msg, ns: int) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)


_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time right after the 4-byte CDR header


def stamped_bytes(data: bytes, ns: int) -> bytes:
    """``data`` (a serialized message) with its header stamp set to ``ns``: what serialize() gives."""
    return data[:4] + _STAMP.pack(*divmod(ns, 1_000_000_000)) + data[12:]


def stamp_of(data) -> int:
    sec, nsec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nsec


# -- publisher process ---------------------------------------------------------------------------
def run_publisher(a) -> None:
    msg = build_message(a.payload)
    data = msg.serialize()
    interval = 0.001 if a.mode == "lat" else 0.0
    if a.transport in ("node", "bytes"):
        from sparsemocap.graph.args import NodeOptions
        from sparsemocap.graph.node import Node

        node = Node("bench_pub", options=NodeOptions(graph=a.graph))
        pub = node.create_publisher(type(msg), "/bench", 10)
        while pub.get_subscription_count() < 1:
            node.spin_once(0.01)
        for _ in range(a.n):
            if a.transport == "node":
                stamp(msg, time.monotonic_ns())
                pub.publish(msg)
            else:
                pub.publish_raw(stamped_bytes(data, time.monotonic_ns()))
            if interval:
                time.sleep(interval)
        node.wait_for_quiescence(30.0)
        node.destroy_node()
        return
    ctx = zmq.Context.instance()
    pub = ctx.socket(zmq.PUB)
    pub.sndhwm = 100_000
    pub.bind(a.raw + "-data")
    sync = ctx.socket(zmq.REP)
    sync.bind(a.raw + "-sync")
    while not sync.poll(10):  # zguide node coordination: hello until the subscriber says ready
        pub.send(b"hello")
    sync.recv()
    sync.send(b"go")
    for _ in range(a.n):
        pub.send(stamped_bytes(data, time.monotonic_ns()))
        if interval:
            time.sleep(interval)
    sync.recv()  # subscriber done
    sync.send(b"bye")
    pub.close(0)
    sync.close(0)


# -- subscriber (this process) ------------------------------------------------------------------
def measure(transport: str, payload: str, mode: str, n: int, graph: str) -> dict:
    raw = f"ipc://{tempfile.gettempdir()}/smbench-{uuid.uuid4().hex[:8]}"
    cmd = [sys.executable, __file__, "--role", "pub", "--transport", transport, "--payload", payload,
           "--mode", mode, "--n", str(n), "--graph", graph, "--raw", raw]
    lat: list[int] = []
    times: list[int] = []
    deadline = time.monotonic() + 120
    if transport in ("node", "bytes"):
        from sparsemocap.graph.args import NodeOptions
        from sparsemocap.graph.node import Node

        cls = type(build_message(payload))
        node = Node("bench_sub", options=NodeOptions(graph=graph))

        def on_msg(m):
            now = time.monotonic_ns()
            times.append(now)
            if mode == "lat":
                lat.append(now - (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec))

        def on_bytes(topic, type_name, schema, data, recv_ns):
            now = time.monotonic_ns()
            times.append(now)
            if mode == "lat":
                lat.append(now - stamp_of(data))

        if transport == "node":
            node.create_subscription(cls, "/bench", on_msg, 10)
        else:
            node.create_raw_subscription("/bench", on_bytes, 10)
        proc = subprocess.Popen(cmd)
        while proc.poll() is None and time.monotonic() < deadline:  # the publisher waits for quiescence
            node.spin_once(0.05)
        proc.wait(60)
        node.destroy_node()
    else:
        proc = subprocess.Popen(cmd)
        ctx = zmq.Context.instance()
        sub = ctx.socket(zmq.SUB)
        sub.rcvhwm = 100_000
        sub.subscribe(b"")
        sync = ctx.socket(zmq.REQ)
        for _ in range(500):
            if os.path.exists(raw[len("ipc://"):] + "-sync"):
                break
            time.sleep(0.01)
        sub.connect(raw + "-data")
        sync.connect(raw + "-sync")
        while sub.recv() != b"hello":
            pass
        sync.send(b"ready")
        sync.recv()
        while len(times) < n and time.monotonic() < deadline:
            if not sub.poll(100):
                continue
            data = sub.recv()
            if data == b"hello":
                continue
            now = time.monotonic_ns()
            times.append(now)
            if mode == "lat":
                lat.append(now - stamp_of(data))
        sync.send(b"done")
        sync.recv()
        proc.wait(60)
        sub.close(0)
        sync.close(0)
        for suffix in ("-data", "-sync"):  # bound by the publisher process, which leaves them behind
            try:
                os.unlink(raw[len("ipc://"):] + suffix)
            except FileNotFoundError:
                pass
    out = {"transport": transport, "payload": payload, "mode": mode, "sent": n, "received": len(times)}
    if mode == "lat":
        us = np.asarray(lat[100:] or lat) / 1e3  # skip warm-up
        out.update(p50_us=float(np.percentile(us, 50)), p99_us=float(np.percentile(us, 99)),
                   max_us=float(us.max()))
    else:
        span = (times[-1] - times[0]) / 1e9 if len(times) > 1 else float("nan")
        out.update(msgs_per_s=(len(times) - 1) / span, MB_per_s=(len(times) - 1) / span * _size(payload) / 1e6)
    return out


TRANSPORTS = ("node", "bytes", "raw")


def aggregate(reps: list[dict], mode: str) -> dict:
    """One row from repeated runs: medians, the best run, and every run's figures."""
    r = dict(reps[0])
    r["received"] = min(x["received"] for x in reps)
    if mode == "lat":
        r["runs"] = [{k: x[k] for k in ("p50_us", "p99_us", "max_us")} for x in reps]
        r["p50_us"] = float(np.median([x["p50_us"] for x in reps]))
        r["p99_us"] = float(np.median([x["p99_us"] for x in reps]))
        r["best_p99_us"] = float(min(x["p99_us"] for x in reps))
    else:
        r["runs"] = [{k: x[k] for k in ("msgs_per_s", "MB_per_s")} for x in reps]
        r["msgs_per_s"] = float(np.median([x["msgs_per_s"] for x in reps]))
        r["MB_per_s"] = float(np.median([x["MB_per_s"] for x in reps]))
    return r


def _size(payload: str) -> int:
    return len(build_message(payload).serialize())


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--role", default="bench")
    p.add_argument("--transport", default="node")
    p.add_argument("--payload", default="imu")
    p.add_argument("--mode", default="lat")
    p.add_argument("--n", type=int, default=0)
    p.add_argument("--graph", default=None)
    p.add_argument("--raw", default=None)
    p.add_argument("--n-lat", type=int, default=2000)
    p.add_argument("--n-thr", type=int, default=20000)
    p.add_argument("--reps", type=int, default=3, help="runs per case, paths interleaved (medians reported)")
    p.add_argument("--out", default=str(HERE / "results"))
    a = p.parse_args()
    if a.role == "pub":
        run_publisher(a)
        return 0
    from sparsemocap.graph.daemon import daemon_command, is_running

    load0 = os.getloadavg()
    graph = f"ipc://{tempfile.gettempdir()}/smbench-g{uuid.uuid4().hex[:8]}"
    daemon = subprocess.Popen(daemon_command(graph) + ["--log-level", "WARNING"])
    try:
        while not is_running(graph, 0.2):
            time.sleep(0.05)
        rows = []
        for payload in ("imu", "pose"):
            for mode, n in (("lat", a.n_lat), ("thr", a.n_thr)):
                # The machine is shared: repeat, and interleave the paths so that each round
                # of node / bytes / raw sees about the same load; medians are reported.
                reps: dict[str, list[dict]] = {t: [] for t in TRANSPORTS}
                for _ in range(a.reps):
                    for transport in TRANSPORTS:
                        r = measure(transport, payload, mode, n, graph)
                        r["bytes"] = _size(payload)
                        print(json.dumps(r), flush=True)
                        reps[transport].append(r)
                for transport in TRANSPORTS:
                    rows.append(aggregate(reps[transport], mode))
    finally:
        daemon.terminate()
        daemon.wait(10)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    meta = {"python": platform.python_version(), "pyzmq": zmq.__version__, "libzmq": zmq.zmq_version(),
            "machine": platform.machine(), "cpus": os.cpu_count(), "load_avg_start": load0,
            "load_avg": os.getloadavg(),
            "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "reps": a.reps,
            "command": " ".join(["python", "bench/bench_transport.py"] + sys.argv[1:])}
    (out / "transport.json").write_text(json.dumps({"meta": meta, "results": rows}, indent=2))
    (out / "transport.md").write_text(markdown(rows, meta))
    print(markdown(rows, meta))
    return 0


def markdown(rows: list[dict], meta: dict) -> str:
    get = {(r["transport"], r["payload"], r["mode"]): r for r in rows}
    lines = [f"# Transport benchmark ({meta['date']}, {meta['cpus']} CPUs, 1-min load {meta['load_avg_start'][0]:.1f} "
             f"-> {meta['load_avg'][0]:.1f}, "
             f"pyzmq {meta['pyzmq']})", "",
             "One hop = publisher process -> subscriber process callback, peer to peer (the daemon only "
             "does discovery). All paths send the same CDR bytes. node = typed messages (serialize + "
             "deserialize); bytes = the same Node API with publish_raw / create_raw_subscription; "
             "raw = pyzmq PUB -> SUB direct, no discovery, no envelope.", "",
             f"Each figure is the median of {meta.get('reps', '?')} runs, the three paths interleaved run by run "
             "(best p99 in brackets); the machine is shared, so p99 mostly measures other jobs' scheduling. "
             "msg/s vs raw = median node (or bytes) msg/s over median raw msg/s.", "",
             "| payload | bytes | path | p50 µs | p99 µs (best) | msg/s | MB/s | msg/s vs raw |",
             "|---|---|---|---|---|---|---|---|"]
    for payload in ("imu", "pose"):
        rt = get[("raw", payload, "thr")]
        for path in ("node", "bytes", "raw"):
            lat, thr = get[(path, payload, "lat")], get[(path, payload, "thr")]
            lines.append(f"| {payload} | {lat['bytes']} | {path} | {lat['p50_us']:.0f} | "
                         f"{lat['p99_us']:.0f} ({lat.get('best_p99_us', lat['p99_us']):.0f}) | "
                         f"{thr['msgs_per_s']:.0f} | {thr['MB_per_s']:.1f} | "
                         f"{thr['msgs_per_s'] / rt['msgs_per_s']:.2f} |")
    lines += ["", "Targets: node p99 < 1000 µs; node throughput >= 0.5 x raw."]
    lost = [r for r in rows if r["received"] != r["sent"]]
    if lost:
        lines.append("Lost messages: " + ", ".join(f"{r['transport']}/{r['payload']}/{r['mode']} "
                                                   f"{r['sent'] - r['received']}" for r in lost))
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(main())
