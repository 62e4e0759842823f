"""Decode-step time of the evaluated `ours` (feature-gyro): the mixed model of the five thesis motions, decoding their test takes.

`python bench/bench_decode_ours.py [--passes 3] [--profile]` -> bench/results/decode_ours.{json,md}. One step =
ReconstructionDecoder.push of one sensor window (observation, category, windowed Viterbi, gyro heading,
blending), BLAS on one thread; wall and thread-CPU percentiles.

Side by side in one run: the multi-path blend by `quat.weighted_mean` (closed forms for n <= 3 paths) and
by the previous 4x4 `np.linalg.eigh` (`quat._weighted_mean_eigh`, patched in for the old row), plus, in a
checkout, every public function of quat.py as it was before this work (commit BEFORE, read with `git show`).
The variants run alternately (ABC CBA per pass) so they see the same machine load; the load average is
recorded before and after. Then each test take is reconstructed with every variant, and the largest
differences from the new one's joint rotations, root positions and FK joint positions are reported (they
must be rounding-level). `--profile` adds the mean CPU time of each stage of a step.
"""
import argparse
import json
import os
import subprocess
import time
from pathlib import Path
from unittest import mock

import numpy as np
import yaml
from threadpoolctl import threadpool_limits
from sparsemocap.eval.config import load_eval_config
from sparsemocap.eval.protocol import _seed
from sparsemocap.eval.takes import load_trial, make_take
from sparsemocap.model import ReconstructionModel
from sparsemocap.model.clips import sensor_windows
from sparsemocap.motion import quat
from sparsemocap.motion.skeleton import fk_positions

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--profile", action="store_true", help="also time the stages of a step (one more pass, new variant)")
ap.add_argument("--passes", type=int, default=3, help="passes (each variant twice, in mirrored order) over the five test takes (default 3)")
args = ap.parse_args()

cfg = load_eval_config(None)
# the evaluated model as config/train.yaml documents it (the variant the evaluation chose, `feature-gyro`),
# with the action-graph threshold of a mixed-motion model (thesis: 0.35)
params = dict(yaml.safe_load((Path(__file__).parents[1] / "config" / "train.yaml").read_text())["model"])
params["threshold"] = 0.35
mot = {m["name"]: m for m in cfg["motions"]}
names = ["walking", "running", "sword playing", "baseball pitch", "basketball free throw"]
ref = load_trial("02_01", cfg["data_root"]).skeleton
takes, tests = [], []
for k, n in enumerate(names):
    m = mot[n]
    for i, t in enumerate(m["train"]):
        takes.append(make_take(t, category=n, seed=_seed(1, 10 * k + i), skeleton=ref, rate=60.0, data_root=cfg["data_root"],
                               start=cfg["trim_start"].get(t, 0)).take)
    tests.append(make_take(m["test"], category=n, seed=_seed(2, k), skeleton=None, rate=60.0, data_root=cfg["data_root"],
                           start=cfg["trim_start"].get(m["test"], 0)).take)

# quat.py before the closed-form mean (and before to_matrix/rotate/slerp/conj lost their temporaries), for a
# "before" row: its public functions are patched over the current ones (callers look them up at call time)
BEFORE = "b6a689ed3b3147f782ba6d4cd95ab04d07cb0616"


def _before_quat():
    try:
        src = subprocess.run(["git", "show", f"{BEFORE}:sparsemocap/motion/quat.py"], cwd=Path(__file__).parents[1],
                             capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None  # not a checkout: no "before" row
    ns: dict = {}
    exec(compile(src, f"quat.py@{BEFORE[:7]}", "exec"), ns)
    return {k: v for k, v in ns.items() if callable(v) and not k.startswith("_") and hasattr(quat, k)}


VARIANTS = {"eigh 4x4 (old)": {"weighted_mean": quat._weighted_mean_eigh},
            "closed form (new)": {"weighted_mean": quat.weighted_mean}}
if (_old := _before_quat()) is not None:
    VARIANTS = {f"quat.py at {BEFORE[:7]} (before)": _old, **VARIANTS}


def run_pass(model, funcs):
    """Per-step wall and thread-CPU ns, and the number of blended paths, over the five test takes."""
    wall, cpu, paths = [], [], []
    with mock.patch.multiple(quat, **funcs):
        for t in tests:
            dec = model.decoder()
            for i, w in enumerate(sensor_windows(t.sensors, model.length, model.hop_)):
                a, b = time.perf_counter_ns(), time.thread_time_ns()
                dec.push(w, prefix=(i == 0))
                cpu.append(time.thread_time_ns() - b); wall.append(time.perf_counter_ns() - a)
                paths.append(0 if dec.stopped else len(dec.last_paths.states))
    return wall, cpu, paths


def stage_times(model):
    """Mean thread-CPU µs per step of each stage of ReconstructionDecoder.push (new variant, one pass; nested)."""
    import sparsemocap.model.pipeline as pipeline
    from sparsemocap.model.blend import Blender
    from sparsemocap.model.heading import YawRateTracker
    acc: dict = {}

    def timed(owner, name, key):
        f = getattr(owner, name)

        def g(*a, **kw):
            t = time.thread_time_ns()
            try:
                return f(*a, **kw)
            finally:
                acc[key] = acc.get(key, 0) + time.thread_time_ns() - t
        return mock.patch.object(owner, name, g)

    patches = [timed(YawRateTracker, "dheading", "gyro heading (dheading)"),
               timed(pipeline.ReconstructionModel, "_observe_one", "observation (PCA)"),
               timed(pipeline, "limb_variation", "category (limb variation)"),
               timed(type(model.viterbi()), "push", "viterbi (push)"),
               timed(Blender, "step", "blend (step)"),
               timed(Blender, "play", "blend: play (transition, root)"),
               timed(quat, "weighted_mean", "blend: weighted_mean")]
    for p in patches:
        p.start()
    try:
        _, cpu, _ = run_pass(model, {"weighted_mean": quat.weighted_mean})  # the timed wrapper
    finally:
        for p in patches:
            p.stop()
    n = len(cpu)
    return {"step (total)": round(sum(cpu) / n / 1e3, 1), **{k: round(v / n / 1e3, 1) for k, v in acc.items()}}


def pct(x, q):
    return round(float(np.percentile(x, q)), 3)


with threadpool_limits(1):
    t0 = time.perf_counter()
    model = ReconstructionModel(**params).fit(takes)
    fit_s = time.perf_counter() - t0
    load_before = os.getloadavg()[0]
    runs = {k: ([], [], []) for k in VARIANTS}
    order = list(VARIANTS)
    for rep in range(args.passes):
        for k in (order if rep % 2 == 0 else order[::-1]) + (order[::-1] if rep % 2 == 0 else order):  # ABC CBA / CBA ABC
            for acc, new in zip(runs[k], run_pass(model, VARIANTS[k])):
                acc.extend(new)
    load_after = os.getloadavg()[0]
    # reconstructions with each variant against the new one: rotations, root and FK joint positions
    new_key = list(VARIANTS)[-1]
    diffs = {k: {"rotations": 0.0, "root_translation_m": 0.0, "joint_positions_m": 0.0} for k in list(VARIANTS)[:-1]}
    frames = 0
    for t in tests:
        out = {}
        for k, funcs in VARIANTS.items():
            with mock.patch.multiple(quat, **funcs):
                rot, root = model.reconstruct(t.sensors)
            out[k] = rot, root, fk_positions(ref.parents, ref.offsets, root, rot)
        frames += len(out[new_key][0])
        for k, d in diffs.items():
            for name, a, b in zip(d, out[k], out[new_key]):
                d[name] = max(d[name], float(np.abs(a - b).max()))
    stages = stage_times(model) if args.profile else None

rows = {}
for k, (wall, cpu, paths) in runs.items():
    w, c, p = np.array(wall) / 1e6, np.array(cpu) / 1e6, np.array(paths)
    multi = p >= 2
    # each step's fastest of its 2·passes runs: the step's own cost with most of the other engineers' load removed
    best = c.reshape(2 * args.passes, -1).min(axis=0)
    rows[k] = {"steps": len(w), "multi_path_steps": int(multi.sum()),
               "wall_p50_ms": pct(w, 50), "wall_p99_ms": pct(w, 99), "cpu_p50_ms": pct(c, 50), "cpu_p99_ms": pct(c, 99),
               "best_of_runs_cpu_p99_ms": pct(best, 99),
               "multi_path_cpu_p50_ms": pct(c[multi], 50), "multi_path_cpu_p99_ms": pct(c[multi], 99),
               "single_path_cpu_p50_ms": pct(c[p == 1], 50)}
res = {"params": params, "states": int(model.hmm_.n_states_), "passes": args.passes, "fit_s": round(fit_s, 2),
       "load_before": round(load_before, 2), "load_after": round(load_after, 2), "variants": rows,
       "reconstruction_max_abs_diff_vs_new": diffs, "reconstructed_frames": frames, "stage_cpu_us_per_step": stages}
outdir = Path(__file__).parent / "results"
(outdir / "decode_ours.json").write_text(json.dumps(res, indent=1) + "\n")

cols = ["steps", "multi_path_steps", "wall_p50_ms", "wall_p99_ms", "cpu_p50_ms", "cpu_p99_ms", "best_of_runs_cpu_p99_ms",
        "multi_path_cpu_p50_ms", "multi_path_cpu_p99_ms", "single_path_cpu_p50_ms"]
md = ["# Decode step of the evaluated `ours`: multi-path blend by eigh vs closed form", "",
      f"`/tmp/venv/bin/python bench/bench_decode_ours.py --passes {args.passes}{' --profile' if args.profile else ''}`", "",
      f"Mixed model of the five thesis motions (feature emission, gyro heading, v = {params['n_paths']} paths, "
      f"p_threshold {params['p_threshold']}), {res['states']} states; the five test takes, {args.passes} mirrored passes "
      "(each variant twice per pass); one step = `ReconstructionDecoder.push`, BLAS on one thread. CPU = thread time; best of runs = "
      "the p99 over steps of each step's fastest run (the same windows are decoded in every run). "
      f"Load average (1 min) {res['load_before']} before, {res['load_after']} after (2 shared cores).", "",
      "| blend | " + " | ".join(c.replace("_", " ") for c in cols) + " |",
      "|---|" + "---:|" * len(cols)]
for k, r in rows.items():
    md.append(f"| {k} | " + " | ".join(str(r[c]) for c in cols) + " |")
md += ["", f"Reconstructions of the five test takes ({frames} frames), max abs difference from the closed-form "
       "mean's (`model.reconstruct`; FK on the training skeleton):", "",
       "| variant | rotations | root translation m | FK joint positions m |", "|---|---:|---:|---:|"]
md += [f"| {k} | {d['rotations']:.2e} | {d['root_translation_m']:.2e} | {d['joint_positions_m']:.2e} |"
       for k, d in diffs.items()]
if stages:
    md += ["", "Mean thread-CPU µs per step by stage (closed-form mean, one more pass; nested: the blend rows "
           "are parts of `blend (step)`):", "", "| stage | µs |", "|---|---:|"]
    md += [f"| {k} | {v} |" for k, v in stages.items()]
(outdir / "decode_ours.md").write_text("\n".join(md) + "\n")
print(json.dumps(res))
