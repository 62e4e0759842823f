"""Real-time benchmark of the live graph (issue 6): 4 sites x ~100 Hz in, 60 fps poses out.

Runs ``sim.yaml`` twice AT THE SAME TIME, each on its own private graph with its own
daemon, sim_imu source (looping CMU 02_02 in real time) and probe: once with the decoding
chain as separate processes (``compose:=false``: feature_extractor, hmm_decoder, blender)
and once composed into one container process (``compose:=true``). No visualiser, no ground
truth. Side by side rather than one after the other because the machine is shared: load
from other work comes and goes, and only simultaneous runs see the same load (each also
sees the other's, ~a quarter of a core, the same for both). The two probes are served by
one executor (a :class:`~sparsemocap.graph.container.ComponentContainer` poll loop over
both), so neither waits behind the other's sleep. For ``--duration`` seconds it measures,
from each probe (subscribed to the sensor topics, ``observation`` and ``pose``):

- pose output rate (frames of sensor time per second of wall time);
- end-to-end latency beyond the window's inherent delay: for the newest frame of each
  decoded window (stamp T), receive time minus the publish time of the sample that
  completed frame T (the first sample at or after T of the last site to get there;
  sim_imu publishes each sample when the wall clock reaches its stamp, so its stamp
  stands for its publish time). The inherent part (waiting for that sample, and for
  the hop) is excluded; the rest is transport, filtering, decoding, blending, and any
  lateness of the source (counted: the stamp, not the publish, is the reference).
  Only newest frames are measured: a window's earlier frames (the hop) leave in the
  same burst, just before it, so the newest is the burst's latest. Not counted either
  way: the causal low-pass's group delay (the filtered signal lags the motion by
  ~21 ms at 0.5–3 Hz, reported from the filter's design). It is no time spent
  waiting, and the model is trained on windows filtered the same way paired with
  the unfiltered mocap poses of the same frames, so it learns to map the lagged
  signal to the pose at the window's time;
- the same latency measured from the trigger sample's publish time (its arrival in the
  graph: the transport header's send time, what a real driver's receive-time stamp is; the
  hardware driver stamps samples with the clock at read) instead of its nominal stamp, so
  the source's own lateness is left out;
- the breakdown of that latency: the trigger sample's stamp → its arrival at the probe
  (source + one hop) → the observation's arrival (feature_extractor) → the newest
  pose's arrival (hmm_decoder + blender);
- the machine's own scheduling floor during the run (and the same under SCHED_FIFO, where
  ``chrt`` is permitted): a bare process sleeping to
  absolute 2.5 ms deadlines, and how late it woke (on a shared, loaded machine no
  process can beat this; it puts the pipeline's tail in context);
- CPU of each graph's processes (daemon, feature_extractor, hmm_decoder, blender or the
  one container; and sim_imu separately) from /proc, as a share of one core;
- resident memory of each process over the run and the latency's trend (a growing
  queue would show as growing latency), plus dropped-message counters.

    /tmp/venv/bin/python bench/bench_pipeline.py [--duration 600] [--models DIR] [--decode-prefix 'chrt -f 10']

Results: bench/results/pipeline.json and pipeline.md.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from array import array
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SITES = ["left_wrist", "right_wrist", "left_ankle", "right_ankle"]
CLK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


#: A bare process that sleeps to absolute 2.5 ms deadlines for argv[1] seconds and prints how late it woke (ms).
FLOOR_PROBE = """
import json, sys, time
import numpy as np
end = time.time_ns() + int(float(sys.argv[1]) * 1e9)
due, late = time.time_ns(), []
while due < end:
    due += 2_500_000
    left = due - time.time_ns()
    if left > 0:
        time.sleep(left / 1e9)
    late.append((time.time_ns() - due) / 1e6)
print(json.dumps({p: round(float(np.percentile(late, q)), 2) for p, q in (("p50", 50), ("p99", 99), ("max", 100))}))
"""


def filter_group_delay_ms(rate: float = 60.0, band=(0.5, 3.0)) -> tuple[float, float]:
    """Group delay, ms, of the dataset's causal low-pass at the edges of ``band`` (Hz) at ``rate`` Hz."""
    from scipy.signal import sosfreqz

    from sparsemocap.sensors.dataset import DEFAULT_CUTOFF_HZ, DEFAULT_FILTER_ORDER, lowpass_sos

    f = np.linspace(0.05, rate / 4, 4000)
    _, h = sosfreqz(lowpass_sos(rate, DEFAULT_CUTOFF_HZ, DEFAULT_FILTER_ORDER), worN=f, fs=rate)
    gd = -np.gradient(np.unwrap(np.angle(h)), 2 * np.pi * f)
    return tuple(float(np.interp(b, f, gd) * 1e3) for b in band)


def trigger_samples(frame_ns: np.ndarray, stamps: dict, arrivals: dict) -> tuple[np.ndarray, np.ndarray]:
    """For each frame time, the sample that completed it: its stamp and its arrival time at the probe (ns).

    Frame T is complete once every site has a sample at or after T (the interpolation needs
    it); the trigger is the latest of those first-samples-at-or-after-T over the sites.

    Parameters
    ----------
    frame_ns : ndarray of shape (n,), int64
        Frame stamps, ns.
    stamps, arrivals : dict of str to ndarray of shape (m_s,), int64
        Per site: sample stamps (increasing) and when the probe received each, ns.

    Returns
    -------
    trigger_ns, trigger_arrival_ns : ndarray of shape (n,), int64
        -1 where some site has no sample at or after T.
    """
    trig = np.full(len(frame_ns), -1, dtype=np.int64)
    arr = np.full(len(frame_ns), -1, dtype=np.int64)
    complete = np.ones(len(frame_ns), dtype=bool)
    for s, st in stamps.items():
        i = np.searchsorted(st, frame_ns)
        have = i < len(st)
        complete &= have
        i = np.minimum(i, len(st) - 1)
        later = have & (st[i] > trig)
        trig[later], arr[later] = st[i][later], arrivals[s][i][later]
    trig[~complete], arr[~complete] = -1, -1
    return trig, arr


GRAPH_NODES = {"false": ("feature_extractor", "hmm_decoder", "blender"), "true": ("decoding",)}


class Run:
    """One launched sim graph and its probe's records (compact int64 arrays, not lists of tuples:
    a probe that keeps 10^5..10^6 Python objects pays growing GC pauses, which would show up as
    graph latency)."""

    def __init__(self, compose: str, models: Path, Launch, Probe, private_graph, msgs, prefix: str = ""):
        self.compose = compose
        self.graph = private_graph()
        self.launch = Launch(self.graph, str(ROOT / "launch" / "sim.yaml"), f"models:={models}", "viz:=false",
                             "truth:=false", "loop:=true", f"compose:={compose}", f"decode_prefix:={prefix}",
                             "wait_for_topics:=[observation, paths, pose]")
        self.msgs, self._Probe = msgs, Probe
        self.probe = None
        self.pids: dict[str, int] = {}
        # per message: stamp, probe receive time, publish time (transport header)
        self.recv = {"pose": (array("q"), array("q"), array("q")),
                     "observation": (array("q"), array("q"), array("q"))}
        # per sample: stamp, publish time (transport header), probe receive time
        self.imu = {s: (array("q"), array("q"), array("q")) for s in SITES}

    def start_probe(self) -> None:
        from sparsemocap.graph.transport import HEADER

        Imu, Observation, SkeletonPose, stamp_of = self.msgs
        self.launch.wait_daemon()
        self.probe = self._Probe(self.graph, {"pose": SkeletonPose, "observation": Observation,
                                              **{f"{s}/imu": Imu for s in SITES}}, name="_bench_probe")

        def collect(m, into):
            into[0].append(stamp_of(m))
            into[1].append(time.time_ns())

        def reader(decode, column):
            def read(frame, start):
                # the publisher's send time is in the transport header just before the payload
                column.append(HEADER.unpack_from(frame, start - HEADER.size)[2])
                return decode(frame, start)
            return read

        for sub in list(self.probe._subs.values()):
            t = sub.topic.lstrip("/")
            if t in self.recv:
                sub._decode = reader(sub._decode, self.recv[t][2])
                sub.callback = lambda m, into=self.recv[t]: collect(m, into)
                continue
            into = self.imu[t.split("/")[0]]
            read = reader(sub._decode, into[1])

            def on_imu(m, into=into):
                into[0].append(stamp_of(m))
                into[2].append(time.time_ns())

            sub._decode, sub.callback = read, on_imu
        lines = "\n".join(self.launch.lines)
        for name in ("graph daemon", "'sim_imu'", *(f"'{n}'" for n in GRAPH_NODES[self.compose])):
            m = re.search(rf"started {name} \(pid (\d+)\)", lines) or \
                self.launch.expect(rf"started {name} \(pid (\d+)\)", 60)
            self.pids[name.strip("'").replace("graph ", "")] = int(m.group(1))

    def mark(self) -> None:
        self.n0 = {k: len(v[0]) for k, v in self.recv.items()}
        self.m0 = {s: len(v[0]) for s, v in self.imu.items()}
        self.cpu0 = {k: cpu_seconds(p) for k, p in self.pids.items()}
        self.mem = {k: [] for k in self.pids}

    def sample_memory(self) -> None:
        for k, p in self.pids.items():
            self.mem[k].append(round(rss_mb(p), 1))

    def finish(self, wall: float) -> None:
        self.cpu = {k: (cpu_seconds(p) - self.cpu0[k]) / wall for k, p in self.pids.items()}
        self.counters = self.probe.counters()


def analyse(run: Run, wall: float) -> dict:
    """The figures of one graph from its probe's records."""
    recv, imu, n0, m0 = run.recv, run.imu, run.n0, run.m0
    poses = np.stack([np.asarray(v[n0["pose"]:], dtype=np.int64) for v in recv["pose"]], axis=1)
    obs = np.stack([np.asarray(v[n0["observation"]:], dtype=np.int64) for v in recv["observation"]], axis=1)
    stamps = {s: np.asarray(v[0], dtype=np.int64) for s, v in imu.items()}
    sent = {s: np.asarray(v[1], dtype=np.int64) for s, v in imu.items()}
    arrivals = {s: np.asarray(v[2], dtype=np.int64) for s, v in imu.items()}
    newest = poses[np.isin(poses[:, 0], obs[:, 0])]  # columns: stamp, probe receive, publish
    trig, trig_recv = trigger_samples(newest[:, 0], stamps, arrivals)
    _, trig_sent = trigger_samples(newest[:, 0], stamps, sent)
    obs_trig, obs_trig_recv = trigger_samples(obs[:, 0], stamps, arrivals)
    ok, ok_obs = trig >= 0, obs_trig >= 0
    beyond_ms = (newest[ok, 1] - trig[ok]) / 1e6
    from_sent_ms = (newest[ok, 1] - trig_sent[ok]) / 1e6
    in_graph_ms = (newest[ok, 2] - trig_sent[ok]) / 1e6  # sample published -> its pose published
    # ... split at the observation's publish time: the wake-up and feature_extractor, then decoder + blender
    obs_of = obs[np.searchsorted(obs[:, 0], newest[:, 0])]
    to_obs_pub_ms = (obs_of[ok, 2] - trig_sent[ok]) / 1e6
    obs_pub_to_pose_pub_ms = (newest[:, 2] - obs_of[:, 2]) / 1e6
    pose_hop_ms = (newest[:, 1] - newest[:, 2]) / 1e6
    obs_ms = (obs[ok_obs, 1] - obs_trig[ok_obs]) / 1e6
    # the breakdown: the trigger sample's stamp -> its arrival at the probe (source lateness + one hop),
    # -> the observation's arrival (feature_extractor), -> the newest pose's arrival (decoder + blender)
    source_ms = (obs_trig_recv[ok_obs] - obs_trig[ok_obs]) / 1e6
    extractor_ms = (obs[ok_obs, 1] - obs_trig_recv[ok_obs]) / 1e6
    pose_after_obs_ms = (newest[:, 1] - obs[np.searchsorted(obs[:, 0], newest[:, 0]), 1]) / 1e6
    imu_lag_ms = np.concatenate([(arrivals[s][m0[s]:] - stamps[s][m0[s]:]) / 1e6 for s in SITES])
    send_late_ms = np.concatenate([(sent[s][m0[s]:] - stamps[s][m0[s]:]) / 1e6 for s in SITES])
    raw_ms = (newest[:, 1] - newest[:, 0]) / 1e6
    all_ms = (poses[:, 1] - poses[:, 0]) / 1e6
    sensor_span = (poses[-1, 0] - poses[0, 0]) / 1e9
    q = lambda a, p: round(float(np.percentile(a, p)), 2) if len(a) else float("nan")  # noqa: E731
    pct = lambda a: {"p50": q(a, 50), "p99": q(a, 99), "max": q(a, 100)}  # noqa: E731
    return {
        "processes": list(run.pids),
        "input_rate_hz_per_site": {s: round(float((len(v) - 1) / ((v[-1] - v[0]) / 1e9)), 1)
                                   for s, v in stamps.items() if len(v) > 1},
        "pose_rate_fps_sensor_time": round((len(poses) - 1) / sensor_span, 2),
        "pose_rate_fps_wall": round(len(poses) / wall, 2),
        "poses": int(len(poses)),
        "latency_beyond_inherent_ms": dict(pct(beyond_ms), n=int(ok.sum())),
        "latency_from_trigger_publish_ms": pct(from_sent_ms),
        "trigger_publish_to_pose_publish_ms": pct(in_graph_ms),
        "pose_publish_to_probe_ms": pct(pose_hop_ms),
        "trigger_publish_to_observation_publish_ms": pct(to_obs_pub_ms),
        "observation_publish_to_pose_publish_ms": pct(obs_pub_to_pose_pub_ms),
        "latency_observation_beyond_inherent_ms": pct(obs_ms),
        "breakdown_ms": {"imu_arrival_after_stamp_all_samples": pct(imu_lag_ms),
                         "imu_publish_after_stamp_all_samples": pct(send_late_ms),
                         "trigger_sample_arrival_after_stamp": pct(source_ms),
                         "observation_after_trigger_arrival": pct(extractor_ms),
                         "newest_pose_after_observation": pct(pose_after_obs_ms)},
        "latency_newest_frame_from_stamp_ms": pct(raw_ms),
        "latency_all_frames_from_stamp_ms": pct(all_ms),
        "latency_beyond_p50_by_third_ms": [q(t, 50) for t in np.array_split(beyond_ms, 3)],
        "cpu_share_of_one_core": {k: round(v, 3) for k, v in run.cpu.items()},
        "cpu_graph_without_source_and_visualiser": round(sum(v for k, v in run.cpu.items() if k != "sim_imu"), 3),
        "rss_mb_every_10s": run.mem,
        "probe_counters": run.counters,
    }


def markdown(res: dict, args) -> list[str]:
    sep, comp = res["separate"], res["composed"]
    f1 = lambda d: f"{d['p50']:.1f} / {d['p99']:.1f} / {d['max']:.1f} ms"  # noqa: E731
    f2 = lambda d: f"{d['p50']:.1f} / {d['p99']:.1f} ms"  # noqa: E731
    bd = lambda r, k: f2(r["breakdown_ms"][k])  # noqa: E731
    growth = lambda r: ", ".join(f"{k} {(v[-1] - v[0]) if len(v) > 1 else 0.0:+.1f} MB"  # noqa: E731
                                 for k, v in r["rss_mb_every_10s"].items())
    rows = [
        ("processes of the graph", lambda r: ", ".join(r["processes"])),
        ("input rate per site", lambda r: ", ".join(f"{v:.1f}" for v in r["input_rate_hz_per_site"].values()) + " Hz"),
        ("poses out (sensor time / wall time)", lambda r: f"{r['pose_rate_fps_sensor_time']:.2f} / {r['pose_rate_fps_wall']:.2f} fps"),
        ("**latency beyond the inherent delay, from the trigger's stamp**, p50 / p99 / max", lambda r: f1(r["latency_beyond_inherent_ms"])),
        ("**the same from the trigger's publish time** (its arrival in the graph), p50 / p99 / max", lambda r: f1(r["latency_from_trigger_publish_ms"])),
        ("trigger published → its pose published (inside the graph: no source lateness, no probe hop), p50 / p99 / max", lambda r: f1(r["trigger_publish_to_pose_publish_ms"])),
        ("of which: trigger published → observation published (a hop + feature_extractor), p50 / p99", lambda r: f2(r["trigger_publish_to_observation_publish_ms"])),
        ("of which: observation published → its newest pose published (hmm_decoder + blender, + 2 hops if separate), p50 / p99", lambda r: f2(r["observation_publish_to_pose_publish_ms"])),
        ("pose published → at the probe (the last hop), p50 / p99", lambda r: f2(r["pose_publish_to_probe_ms"])),
        ("of which up to the observation, p50 / p99", lambda r: f2(r["latency_observation_beyond_inherent_ms"])),
        ("sample stamp → published (source lateness), p50 / p99", lambda r: bd(r, "imu_publish_after_stamp_all_samples")),
        ("sample stamp → its arrival at the probe (any sample), p50 / p99", lambda r: bd(r, "imu_arrival_after_stamp_all_samples")),
        ("breakdown: trigger stamp → its arrival at the probe, p50 / p99", lambda r: bd(r, "trigger_sample_arrival_after_stamp")),
        ("breakdown: trigger arrival → observation arrival, p50 / p99", lambda r: bd(r, "observation_after_trigger_arrival")),
        ("breakdown: observation → its newest pose, p50 / p99", lambda r: bd(r, "newest_pose_after_observation")),
        ("latency newest frame from its stamp, p50 / p99", lambda r: f2(r["latency_newest_frame_from_stamp_ms"])),
        ("latency any frame from its stamp (includes the hop), p50 / p99", lambda r: f2(r["latency_all_frames_from_stamp_ms"])),
        ("latency beyond inherent, p50 in each third of the run", lambda r: " / ".join(f"{v:.1f}" for v in r["latency_beyond_p50_by_third_ms"]) + " ms"),
        ("CPU, graph without source and visualiser", lambda r: f"{100 * r['cpu_graph_without_source_and_visualiser']:.1f} % of one core"),
        ("CPU per process", lambda r: ", ".join(f"{k} {100 * v:.1f} %" for k, v in r["cpu_share_of_one_core"].items())),
        ("RSS growth over the run", growth),
        ("probe drops", lambda r: str(sum(c["dropped"] for c in r["probe_counters"].values()))),
    ]
    floor, gd = res["scheduling_floor_bare_sleeper_lateness_ms"], res["lowpass_group_delay_ms_0.5_3hz"]
    fifo = res["scheduling_floor_sched_fifo_lateness_ms"]
    md = [
        "# Live pipeline benchmark (bench/bench_pipeline.py)",
        "",
        f"`/tmp/venv/bin/python bench/bench_pipeline.py --duration {args.duration:g}"
        + (f" --decode-prefix '{args.decode_prefix}'" if args.decode_prefix else "") + "` — two sim graphs running at "
        "the same time, each with its own daemon, sim_imu source (CMU 02_02 looping in real time, 4 sites) and "
        "probe, no visualiser: the decoding chain as three processes (`compose:=false`, the default) and as one "
        f"container (`compose:=true`)"
        + (f", the decoding processes of both run through `{args.decode_prefix}`" if args.decode_prefix else "")
        + f". Shared 2-core machine (other work running), {res['duration_s']:.0f} s "
        f"measured after {args.warmup:g} s warm-up.",
        "",
        "| figure | separate processes | one container |",
        "|---|---|---|",
        *(f"| {name} | {fn(sep)} | {fn(comp)} |" for name, fn in rows),
        "",
        "| shared by both | value |",
        "|---|---|",
        f"| load average at the end (2 cores, shared) | {res['load_average_1min_at_end']:.1f} |",
        f"| scheduling floor: a bare process sleeping to 2.5 ms deadlines woke late by, p50 / p99 / max | "
        f"{floor['p50']:.1f} / {floor['p99']:.1f} / {floor['max']:.1f} ms |",
        f"| the same sleeper under SCHED_FIFO (`chrt -f 10`), p50 / p99 / max | " + (
            f"{fifo['p50']:.1f} / {fifo['p99']:.1f} / {fifo['max']:.1f} ms |" if fifo else "not permitted here |"),
        f"| not in any figure above: the low-pass's group delay at 0.5 / 3 Hz (signal lag, not waiting) | "
        f"{gd[0]:.1f} / {gd[1]:.1f} ms |",
        "",
        "The latency from the stamp counts the source's own lateness (sim_imu wakes late like any process); "
        "from the publish time it starts when the sample entered the graph, as a hardware driver's "
        "receive-time stamp would.",
        "",
    ]
    return md


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=600.0, help="seconds of measurement (default 600)")
    ap.add_argument("--warmup", type=float, default=5.0, help="seconds ignored at the start (default 5)")
    ap.add_argument("--models", default=None, help="folder with ours.smc (default: train/reuse on 02_01)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"), help="results folder")
    ap.add_argument("--decode-prefix", default="", metavar="CMD",
                    help="run both graphs' decoding processes through CMD, e.g. 'chrt -f 10' (default: none)")
    args = ap.parse_args()

    sys.path[:0] = [str(ROOT / "tests" / "pipeline"), str(ROOT / "tests")]
    from helpers import Launch, Probe, private_graph  # the tests' launcher and probe

    from sparsemocap.graph.container import ComponentContainer
    from sparsemocap.pipeline.messages import Imu, Observation, SkeletonPose, stamp_of

    if args.models:
        models = Path(args.models)
    else:
        from sparsemocap.pipeline.training import train_models

        models = train_models(("02_01",), seed=1)["ours"].parent
    msgs = (Imu, Observation, SkeletonPose, stamp_of)
    runs = {"separate": Run("false", models, Launch, Probe, private_graph, msgs, args.decode_prefix),
            "composed": Run("true", models, Launch, Probe, private_graph, msgs, args.decode_prefix)}
    floor = fifo = None
    executor = ComponentContainer("bench_probes")
    try:
        for r in runs.values():
            r.start_probe()
            executor.add_node(r.probe)

        def spin_until(cond, timeout, what):
            deadline = time.monotonic() + timeout
            while not cond():
                if time.monotonic() > deadline:
                    raise AssertionError(f"timed out after {timeout} s waiting for {what}")
                executor.spin_once(0.05)

        spin_until(lambda: all(len(r.recv["pose"][0]) for r in runs.values()), 180, "the first poses")
        t_end_warm = time.monotonic() + args.warmup
        while time.monotonic() < t_end_warm:
            executor.spin_once(0.05)
        gc.collect()
        gc.freeze()  # the probes' start-up objects are never traced again (the graph's nodes do the same)
        for r in runs.values():
            r.mark()
        floor = subprocess.Popen([sys.executable, "-c", FLOOR_PROBE, str(args.duration)], stdout=subprocess.PIPE,
                                 text=True)
        # the same sleeper at real-time priority, where allowed: what priority alone could buy
        chrt = shutil.which("chrt")
        fifo = subprocess.Popen([chrt, "-f", "10", sys.executable, "-c", FLOOR_PROBE, str(args.duration)],
                                stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True) if chrt else None
        t0 = time.monotonic()
        next_sample = t0
        while time.monotonic() - t0 < args.duration:
            executor.spin_once(0.05)
            if time.monotonic() >= next_sample:
                next_sample += 10.0
                for r in runs.values():
                    r.sample_memory()
        wall = time.monotonic() - t0
        for r in runs.values():
            r.finish(wall)
        floor_ms = json.loads(floor.communicate(timeout=60)[0])
        fifo_out = fifo.communicate(timeout=60)[0] if fifo is not None else ""
        fifo_ms = json.loads(fifo_out) if fifo_out.strip() else None  # None: not permitted here
    finally:
        for f in (floor, fifo):
            if f is not None and f.poll() is None:
                f.kill()
                f.wait()
        executor.destroy()
        for r in runs.values():
            r.launch.stop()

    gd = filter_group_delay_ms()
    res = {
        "duration_s": round(wall, 1),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "shared": True},
        "decode_prefix": args.decode_prefix,
        "separate": analyse(runs["separate"], wall),
        "composed": analyse(runs["composed"], wall),
        "load_average_1min_at_end": os.getloadavg()[0],
        "scheduling_floor_bare_sleeper_lateness_ms": floor_ms,
        "scheduling_floor_sched_fifo_lateness_ms": fifo_ms,
        "lowpass_group_delay_ms_0.5_3hz": [round(v, 1) for v in gd],
    }
    outdir = Path(args.out)
    outdir.mkdir(parents=True, exist_ok=True)
    (outdir / "pipeline.json").write_text(json.dumps(res, indent=2))
    md = markdown(res, args)
    (outdir / "pipeline.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
