"""Real-time benchmark of the live graph (issue 6): 4 sites x ~100 Hz in, 60 fps poses out.

Runs ``sim.yaml`` (sim_imu source looping CMU 02_02 in real time, feature_extractor,
hmm_decoder, blender; no visualiser, no ground truth) on a private graph for
``--duration`` seconds and measures, from a probe node subscribed to the sensor
topics, ``observation`` and ``pose``:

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
- the breakdown of that latency: the trigger sample's stamp → its arrival at the probe
  (source + one hop) → the observation's arrival (feature_extractor) → the newest
  pose's arrival (hmm_decoder + blender);
- the machine's own scheduling floor during the run: a bare process sleeping to
  absolute 2.5 ms deadlines, and how late it woke (on a shared, loaded machine no
  process can beat this; it puts the pipeline's tail in context);
- CPU of the graph's processes (daemon, feature_extractor, hmm_decoder, blender; and
  sim_imu separately) from /proc, as a share of one core;
- resident memory of each process over the run and the latency's trend (a growing
  queue would show as growing latency), plus dropped-message counters.

    /tmp/venv/bin/python bench/bench_pipeline.py [--duration 600] [--models DIR]

Results: bench/results/pipeline.json and pipeline.md.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import re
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=600.0, help="seconds of measurement (default 600)")
    ap.add_argument("--warmup", type=float, default=5.0, help="seconds ignored at the start (default 5)")
    ap.add_argument("--models", default=None, help="folder with ours.smc (default: train/reuse on 02_01)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "results"), help="results folder")
    args = ap.parse_args()

    sys.path[:0] = [str(ROOT / "tests" / "pipeline"), str(ROOT / "tests")]
    from helpers import Launch, Probe, private_graph  # the tests' launcher and probe

    from sparsemocap.pipeline.messages import Imu, Observation, SkeletonPose, stamp_of

    if args.models:
        models = Path(args.models)
    else:
        from sparsemocap.pipeline.training import train_models

        models = train_models(("02_01",), seed=1)["ours"].parent
    g = private_graph()
    run = Launch(g, str(ROOT / "launch" / "sim.yaml"), f"models:={models}", "viz:=false", "truth:=false",
                 "loop:=true", "wait_for_topics:=[observation, paths, pose]")
    pids: dict[str, int] = {}
    floor = None
    try:
        run.wait_daemon()
        probe = Probe(g, {"pose": SkeletonPose, "observation": Observation,
                          **{f"{s}/imu": Imu for s in SITES}}, name="_bench_probe")
        # compact int64 arrays, not lists of tuples: a probe that keeps 10^5..10^6 Python objects
        # pays growing GC pauses, which would show up as graph latency
        recv = {"pose": (array("q"), array("q")), "observation": (array("q"), array("q"))}
        imu = {s: (array("q"), array("q")) for s in SITES}  # (stamp, probe receive time) per sample

        def collect(m, into):
            into[0].append(stamp_of(m))
            into[1].append(time.time_ns())

        for sub in list(probe._subs.values()):
            t = sub.topic.lstrip("/")
            into = recv[t] if t in recv else imu[t.split("/")[0]]
            sub.callback = lambda m, into=into: collect(m, into)
        lines = "\n".join(run.lines)
        for name in ("graph daemon", "'sim_imu'", "'feature_extractor'", "'hmm_decoder'", "'blender'"):
            m = re.search(rf"started {name} \(pid (\d+)\)", lines) or run.expect(rf"started {name} \(pid (\d+)\)", 30)
            pids[name.strip("'").replace("graph ", "")] = int(m.group(1))
        probe.spin_until(lambda: len(recv["pose"][0]) > 0, 120, "the first pose")
        t_end_warm = time.monotonic() + args.warmup
        while time.monotonic() < t_end_warm:
            probe.spin_once(0.05)
        gc.collect()
        gc.freeze()  # the probe's start-up objects are never traced again (the graph's nodes do the same)
        n0 = {k: len(v[0]) for k, v in recv.items()}
        m0 = {s: len(v[0]) for s, v in imu.items()}
        cpu0 = {k: cpu_seconds(p) for k, p in pids.items()}
        mem = {k: [] for k in pids}
        lat_trend = []
        floor = subprocess.Popen([sys.executable, "-c", FLOOR_PROBE, str(args.duration)], stdout=subprocess.PIPE,
                                 text=True)
        t0 = time.monotonic()
        next_sample = t0
        while time.monotonic() - t0 < args.duration:
            probe.spin_once(0.05)
            if time.monotonic() >= next_sample:
                next_sample += 10.0
                for k, p in pids.items():
                    mem[k].append(round(rss_mb(p), 1))
                lat_trend.append(len(recv["pose"][0]))
        wall = time.monotonic() - t0
        cpu = {k: (cpu_seconds(p) - cpu0[k]) / wall for k, p in pids.items()}
        counters = probe.counters()
        probe.destroy_node()
        floor_ms = json.loads(floor.communicate(timeout=60)[0])
    finally:
        if floor is not None and floor.poll() is None:
            floor.kill()
            floor.wait()
        run.stop()

    poses = np.stack([np.asarray(v[n0["pose"]:], dtype=np.int64) for v in recv["pose"]], axis=1)
    obs = np.stack([np.asarray(v[n0["observation"]:], dtype=np.int64) for v in recv["observation"]], axis=1)
    stamps = {s: np.asarray(v[0], dtype=np.int64) for s, v in imu.items()}
    arrivals = {s: np.asarray(v[1], dtype=np.int64) for s, v in imu.items()}
    newest = poses[np.isin(poses[:, 0], obs[:, 0])]
    trig, trig_recv = trigger_samples(newest[:, 0], stamps, arrivals)
    obs_trig, obs_trig_recv = trigger_samples(obs[:, 0], stamps, arrivals)
    ok, ok_obs = trig >= 0, obs_trig >= 0
    beyond_ms = (newest[ok, 1] - trig[ok]) / 1e6
    obs_ms = (obs[ok_obs, 1] - obs_trig[ok_obs]) / 1e6
    # the breakdown: the trigger sample's stamp -> its arrival at the probe (source lateness + one hop),
    # -> the observation's arrival (feature_extractor), -> the newest pose's arrival (decoder + blender)
    source_ms = (obs_trig_recv[ok_obs] - obs_trig[ok_obs]) / 1e6
    extractor_ms = (obs[ok_obs, 1] - obs_trig_recv[ok_obs]) / 1e6
    pose_after_obs_ms = (newest[:, 1] - obs[np.searchsorted(obs[:, 0], newest[:, 0]), 1]) / 1e6
    imu_lag_ms = np.concatenate([(arrivals[s][m0[s]:] - stamps[s][m0[s]:]) / 1e6 for s in SITES])
    raw_ms = (newest[:, 1] - newest[:, 0]) / 1e6
    all_ms = (poses[:, 1] - poses[:, 0]) / 1e6
    sensor_span = (poses[-1, 0] - poses[0, 0]) / 1e9
    rate = (len(poses) - 1) / sensor_span
    wall_rate = len(poses) / wall
    imu_rate = {s: float((len(v) - 1) / ((v[-1] - v[0]) / 1e9)) for s, v in stamps.items() if len(v) > 1}
    gd = filter_group_delay_ms()
    q = lambda a, p: float(np.percentile(a, p)) if len(a) else float("nan")
    thirds = np.array_split(beyond_ms, 3)
    res = {
        "duration_s": round(wall, 1),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "shared": True},
        "input_rate_hz_per_site": {k: round(v, 1) for k, v in imu_rate.items()},
        "pose_rate_fps_sensor_time": round(rate, 2),
        "pose_rate_fps_wall": round(wall_rate, 2),
        "poses": int(len(poses)),
        "latency_beyond_inherent_ms": {"p50": round(q(beyond_ms, 50), 2), "p99": round(q(beyond_ms, 99), 2),
                                       "max": round(q(beyond_ms, 100), 2), "n": int(ok.sum())},
        "latency_observation_beyond_inherent_ms": {"p50": round(q(obs_ms, 50), 2), "p99": round(q(obs_ms, 99), 2)},
        "breakdown_ms": {name: {"p50": round(q(v, 50), 2), "p99": round(q(v, 99), 2), "max": round(q(v, 100), 2)}
                         for name, v in (("imu_arrival_after_stamp_all_samples", imu_lag_ms),
                                         ("trigger_sample_arrival_after_stamp", source_ms),
                                         ("observation_after_trigger_arrival", extractor_ms),
                                         ("newest_pose_after_observation", pose_after_obs_ms))},
        "load_average_1min_at_end": os.getloadavg()[0],
        "scheduling_floor_bare_sleeper_lateness_ms": floor_ms,
        "lowpass_group_delay_ms_0.5_3hz": [round(v, 1) for v in gd],
        "latency_newest_frame_from_stamp_ms": {"p50": round(q(raw_ms, 50), 2), "p99": round(q(raw_ms, 99), 2)},
        "latency_all_frames_from_stamp_ms": {"p50": round(q(all_ms, 50), 2), "p99": round(q(all_ms, 99), 2)},
        "latency_beyond_p50_by_third_ms": [round(q(t, 50), 2) for t in thirds],
        "cpu_share_of_one_core": {k: round(v, 3) for k, v in cpu.items()},
        "cpu_graph_without_source_and_visualiser": round(sum(v for k, v in cpu.items() if k != "sim_imu"), 3),
        "rss_mb_every_10s": mem,
        "probe_counters": counters,
    }
    outdir = Path(args.out)
    outdir.mkdir(parents=True, exist_ok=True)
    (outdir / "pipeline.json").write_text(json.dumps(res, indent=2))
    rss_growth = {k: (v[-1] - v[0]) if len(v) > 1 else 0.0 for k, v in mem.items()}
    md = [
        "# Live pipeline benchmark (bench/bench_pipeline.py)",
        "",
        f"`/tmp/venv/bin/python bench/bench_pipeline.py --duration {args.duration:g}` — sim_imu looping CMU 02_02 in "
        f"real time, 4 sites; graph = daemon + feature_extractor + hmm_decoder + blender (no visualiser). "
        f"Shared 2-core machine (other work running), {wall:.0f} s measured after {args.warmup:g} s warm-up.",
        "",
        "| figure | value |",
        "|---|---|",
        f"| input rate per site | {', '.join(f'{k} {v:.1f} Hz' for k, v in imu_rate.items())} |",
        f"| poses out (sensor time / wall time) | {rate:.2f} fps / {wall_rate:.2f} fps |",
        f"| latency beyond the inherent delay, p50 / p99 / max | {q(beyond_ms, 50):.1f} / {q(beyond_ms, 99):.1f} / {q(beyond_ms, 100):.1f} ms |",
        f"| of which up to the observation (feature_extractor), p50 / p99 | {q(obs_ms, 50):.1f} / {q(obs_ms, 99):.1f} ms |",
        f"| breakdown p50 / p99: sample stamp → its arrival (any sample; the trigger sample) | "
        f"{q(imu_lag_ms, 50):.1f} / {q(imu_lag_ms, 99):.1f} ms; {q(source_ms, 50):.1f} / {q(source_ms, 99):.1f} ms |",
        f"| breakdown p50 / p99: trigger arrival → observation arrival (feature_extractor + a hop) | "
        f"{q(extractor_ms, 50):.1f} / {q(extractor_ms, 99):.1f} ms |",
        f"| breakdown p50 / p99: observation → its newest pose (hmm_decoder + blender + 2 hops) | "
        f"{q(pose_after_obs_ms, 50):.1f} / {q(pose_after_obs_ms, 99):.1f} ms |",
        f"| load average at the end (2 cores, shared) | {os.getloadavg()[0]:.1f} |",
        f"| scheduling floor: a bare process sleeping to 2.5 ms deadlines woke late by, p50 / p99 / max | "
        f"{floor_ms['p50']:.1f} / {floor_ms['p99']:.1f} / {floor_ms['max']:.1f} ms |",
        f"| not in any figure above: the low-pass's group delay at 0.5 / 3 Hz (signal lag, not waiting) | "
        f"{gd[0]:.1f} / {gd[1]:.1f} ms |",
        f"| latency newest frame from its stamp, p50 / p99 | {q(raw_ms, 50):.1f} / {q(raw_ms, 99):.1f} ms |",
        f"| latency any frame from its stamp (includes the hop), p50 / p99 | {q(all_ms, 50):.1f} / {q(all_ms, 99):.1f} ms |",
        f"| latency beyond inherent, p50 in each third of the run | {' / '.join(f'{q(t, 50):.1f}' for t in thirds)} ms |",
        f"| CPU, graph without source and visualiser | {100 * res['cpu_graph_without_source_and_visualiser']:.1f} % of one core |",
        f"| CPU per process | {', '.join(f'{k} {100 * v:.1f} %' for k, v in cpu.items())} |",
        f"| RSS growth over the run | {', '.join(f'{k} {v:+.1f} MB' for k, v in rss_growth.items())} |",
        f"| probe drops | {sum(c['dropped'] for c in counters.values())} |",
        "",
    ]
    (outdir / "pipeline.md").write_text("\n".join(md))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
