"""Decode-step time of the evaluated `ours` (config/train.yaml's model): HEAD's whole decoder against today's, side by side.

`python bench/bench_decode_ours.py [--passes 3] [--profile] [--base COMMIT] [--out DIR]` -> DIR/decode_ours.{json,md}
(default bench/results). One step = ReconstructionDecoder.push of one sensor window (observation, category,
windowed Viterbi, gyro heading, blending), BLAS on one thread; wall and thread-CPU percentiles.

The mixed model of the five thesis motions decodes their test takes, with clip playback (the thesis) and
with `playback: aligned` (what the evaluated `ours` plays). "old" is the whole `sparsemocap` package at
commit BASE (default 766b073), read with `git archive` into a temporary directory and imported under another
name, so the old rows are that commit's decoder end to end (observation side and blend side), fitted on the
same takes with the same parameters. The four variants run alternately (ABCD DCBA per pass) so they see the
same machine load; the load average is recorded before and after. Then each test take is reconstructed with
old and new, and the largest differences in joint rotations, root positions and FK joint positions are
reported (they must be rounding-level). `--profile` adds the mean thread-CPU time of each stage of a step,
old and new, alternating per pass.
"""
import argparse
import atexit
import importlib.util
import inspect
import io
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path
from unittest import mock

import numpy as np
import yaml
from threadpoolctl import threadpool_limits

import sparsemocap
from sparsemocap.eval.config import load_eval_config
from sparsemocap.eval.protocol import _seed
from sparsemocap.eval.takes import load_trial, make_take
from sparsemocap.model.clips import sensor_windows
from sparsemocap.motion.skeleton import fk_positions

ROOT = Path(__file__).parents[1]
ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--profile", action="store_true", help="also time the stages of a step (old and new, alternating)")
ap.add_argument("--passes", type=int, default=3, help="passes (each variant twice, in mirrored order) over the five test takes (default 3)")
ap.add_argument("--base", default="766b073", help="commit whose decoder is the 'old' rows (default 766b073)")
ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results", help="output directory (default bench/results)")
args = ap.parse_args()


def import_commit(commit: str):
    """The ``sparsemocap`` package of ``commit`` as a separate package (its relative imports stay inside it)."""
    tar = subprocess.run(["git", "archive", commit, "sparsemocap"], cwd=ROOT, capture_output=True, check=True).stdout
    tmp = Path(tempfile.mkdtemp(prefix="bench_decode_"))
    atexit.register(shutil.rmtree, tmp, True)
    with tarfile.open(fileobj=io.BytesIO(tar)) as t:
        t.extractall(tmp, filter="data")
    name = "sparsemocap_" + commit[:7]
    spec = importlib.util.spec_from_file_location(name, tmp / "sparsemocap" / "__init__.py",
                                                  submodule_search_locations=[str(tmp / "sparsemocap")])
    pkg = importlib.util.module_from_spec(spec)
    sys.modules[name] = pkg
    spec.loader.exec_module(pkg)
    sha = subprocess.run(["git", "rev-parse", commit], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
    return importlib.import_module(name + ".model"), sha


def package_of(model_pkg):
    """``{name: module}`` of the model and motion modules the stage profile patches."""
    base = model_pkg.__name__.rsplit(".", 1)[0]
    return {m: importlib.import_module(f"{base}.{m}") for m in
            ("model.blend", "model.pipeline", "model.heading", "motion.quat")}


cfg = load_eval_config(None)
# the evaluated model as config/train.yaml documents it, with the action-graph threshold of a mixed-motion
# model (thesis: 0.35); rows with playback: clip (the thesis) and playback: aligned (the evaluated `ours`)
train_cfg = yaml.safe_load((ROOT / "config" / "train.yaml").read_text())
params = dict(train_cfg["model"])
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

old_model_pkg, base_sha = import_commit(args.base)
new_model_pkg = sparsemocap.model
# old against new on the same decoder: parameters the old commit does not know are left out of both (and
# named in the output); today's models with them are timed on their own rows ("as chosen", below)
old_sig = inspect.signature(old_model_pkg.ReconstructionModel).parameters
dropped = sorted(k for k in params if k not in old_sig)
old_params = {k: v for k, v in params.items() if k in old_sig}
# the mixed model's own choice on training data (docs/results.md): the category filter, aligned playback
mixed_cfg = cfg["mixed"]["variants"]["feature-filter-lag"]
mixed_params = {**{k: v for k, v in mixed_cfg.items() if not isinstance(v, list)}, "heading_tau": 1.0,
                "transition_frames": 8}
chosen = {"aligned: new, as chosen (config/train.yaml)": params} if dropped else {}
chosen["aligned: new, mixed model's choice (feature-filter-lag, tau 1 s, junction 8, lag 1)"] = mixed_params
# the spring junction (offered, not chosen; docs/results.md): its per-step cost beside the linear one
chosen["aligned: new, as chosen with the spring junction (junction_tau 0.06 s)"] = {**params, "junction_tau": 0.06}


def run_pass(model):
    """Per-step wall and thread-CPU ns, and the number of blended paths, over the five test takes."""
    wall, cpu, paths = [], [], []
    for t in tests:
        dec = model.decoder()
        for i, w in enumerate(sensor_windows(t.sensors, model.length, model.hop_)):
            a, b = time.perf_counter_ns(), time.thread_time_ns()
            dec.push(w, prefix=(i == 0))
            cpu.append(time.thread_time_ns() - b); wall.append(time.perf_counter_ns() - a)
            last = getattr(dec, "last_paths", None)
            paths.append(0 if getattr(dec, "stopped", False) else (len(last.states) if last is not None else 1))
    return wall, cpu, paths


def stage_patches(model, mods, acc):
    """Thread-CPU timers around each stage of a step of ``model`` (its package's classes; nested)."""
    blend, pipeline, heading, quat = (mods[k] for k in ("model.blend", "model.pipeline", "model.heading", "motion.quat"))

    def timed(owner, name, key):
        f = getattr(owner, name)

        def g(*a, **kw):
            t = time.thread_time_ns()
            try:
                return f(*a, **kw)
            finally:
                acc[key] = acc.get(key, 0) + time.thread_time_ns() - t
        return mock.patch.object(owner, name, g)

    # the root motion of the played frames: root_motion at the old commit, its root-only helper today
    # (at init both run once per decoder over every clip; per step only with aligned playback)
    rm = (blend, "_root_motion") if hasattr(blend, "_root_motion") else (blend, "root_motion")
    play = "_play" if hasattr(blend.Blender, "_play") else "play"
    return [timed(heading.YawRateTracker, "dheading", "gyro heading (dheading)"),
            timed(pipeline.ReconstructionModel, "_features_one", "observation (PCA)"),
            timed(pipeline, "limb_variation", "category (limb variation)"),
            timed(type(model.viterbi()), "push", "viterbi (push)"),
            timed(blend.Blender, "step", "blend (step, clip playback)"),
            timed(blend.WindowFeatures, "phase_offsets", "aligned: phase offsets (table)"),
            timed(blend.AlignedBlender, "step_at", "blend (step_at, aligned playback)"),
            timed(blend.AlignedBlender, "frames_at", "blend: frames_at (slerp)"),
            timed(*rm, "blend: root_motion"),
            timed(blend.Blender, play, "blend: play (transition, root)"),
            timed(quat, "weighted_mean", "blend: weighted_mean")]


def stage_times(model, mods):
    """Mean thread-CPU µs per step of each stage of ReconstructionDecoder.push (one pass)."""
    acc: dict = {}
    patches = stage_patches(model, mods, acc)
    for p in patches:
        p.start()
    try:
        _, cpu, _ = run_pass(model)  # with the timed wrappers
    finally:
        for p in patches:
            p.stop()
    n = len(cpu)
    return {"step (total)": sum(cpu) / n / 1e3, **{k: v / n / 1e3 for k, v in acc.items()}}


def pct(x, q):
    return round(float(np.percentile(x, q)), 3) if len(x) else None


with threadpool_limits(1):
    models, fit_s = {}, {}
    for playback in ("clip", "aligned"):
        for label, pkg in (("old", old_model_pkg), ("new", new_model_pkg)):
            t0 = time.perf_counter()
            models[f"{playback}: {label}"] = pkg.ReconstructionModel(**{**old_params, "playback": playback}).fit(takes)
            fit_s[f"{playback}: {label}"] = round(time.perf_counter() - t0, 2)
    for label, prm in chosen.items():
        t0 = time.perf_counter()
        models[label] = new_model_pkg.ReconstructionModel(**prm).fit(takes)
        fit_s[label] = round(time.perf_counter() - t0, 2)
    mods = {"old": package_of(old_model_pkg), "new": package_of(new_model_pkg)}
    mods.update({label: mods["new"] for label in chosen})
    order = list(models)
    load_before = os.getloadavg()[0]
    runs = {k: ([], [], []) for k in order}
    for rep in range(args.passes):
        for k in (order if rep % 2 == 0 else order[::-1]) + (order[::-1] if rep % 2 == 0 else order):  # ABCD DCBA
            for acc, new in zip(runs[k], run_pass(models[k])):
                acc.extend(new)
    load_after = os.getloadavg()[0]
    # reconstructions, old against new: rotations, root and FK joint positions
    diffs = {pb: {"rotations": 0.0, "root_translation_m": 0.0, "joint_positions_m": 0.0} for pb in ("clip", "aligned")}
    frames = 0
    for t in tests:
        for pb, d in diffs.items():
            out = []
            for label in ("old", "new"):
                rot, root = models[f"{pb}: {label}"].reconstruct(t.sensors)
                out.append((rot, root, fk_positions(ref.parents, ref.offsets, root, rot)))
            for name, a, b in zip(d, *out):
                d[name] = max(d[name], float(np.abs(a - b).max()))
        frames += len(out[0][0])
    stages = None
    if args.profile:
        acc = {k: [] for k in order}
        for rep in range(max(1, args.passes)):
            for k in (order if rep % 2 == 0 else order[::-1]):
                acc[k].append(stage_times(models[k], mods[k if k in chosen else k.split(": ")[1]]))
        # each stage's smallest mean per step over the passes: the pass least disturbed by other processes
        stages = {k: {s: round(float(np.min([r.get(s, 0.0) for r in v])), 1) for s in dict.fromkeys(x for r in v for x in r)}
                  for k, v in acc.items()}

rows = {}
for k, (wall, cpu, paths) in runs.items():
    w, c, p = np.array(wall) / 1e6, np.array(cpu) / 1e6, np.array(paths)
    multi = p >= 2
    # each step's fastest of its 2·passes runs: the step's own cost with most of the other processes' load removed
    best = c.reshape(2 * args.passes, -1).min(axis=0)
    rows[k] = {"steps": len(w), "multi_path_steps": int(multi.sum()),
               "wall_p50_ms": pct(w, 50), "wall_p99_ms": pct(w, 99), "cpu_p50_ms": pct(c, 50), "cpu_p99_ms": pct(c, 99),
               "best_of_runs_cpu_p99_ms": pct(best, 99),
               "multi_path_cpu_p50_ms": pct(c[multi], 50), "multi_path_cpu_p99_ms": pct(c[multi], 99),
               "single_path_cpu_p50_ms": pct(c[p == 1], 50)}
res = {"base": base_sha, "params": old_params, "params_unknown_to_base": dropped,
       "chosen_params": {k: v for k, v in chosen.items()},
       "states": int(models["clip: new"].hmm_.n_states_), "passes": args.passes, "fit_s": fit_s,
       "load_before": round(load_before, 2), "load_after": round(load_after, 2), "variants": rows,
       "reconstruction_max_abs_diff_old_vs_new": diffs, "reconstructed_frames": frames, "stage_cpu_us_per_step": stages}
args.out.mkdir(parents=True, exist_ok=True)
(args.out / "decode_ours.json").write_text(json.dumps(res, indent=1) + "\n")

cmd = (f"/tmp/venv/bin/python bench/bench_decode_ours.py --passes {args.passes}{' --profile' if args.profile else ''}"
       + (f" --base {args.base}" if args.base != "766b073" else ""))
cols = ["steps", "multi_path_steps", "wall_p50_ms", "wall_p99_ms", "cpu_p50_ms", "cpu_p99_ms", "best_of_runs_cpu_p99_ms",
        "multi_path_cpu_p50_ms", "multi_path_cpu_p99_ms", "single_path_cpu_p50_ms"]
md = [f"# Decode step of the evaluated `ours`: the decoder at {base_sha[:7]} (old) against today's (new)", "",
      f"`{cmd}`", "",
      f"Mixed model of the five thesis motions (feature emission, gyro heading, v = {params['n_paths']} paths, "
      f"p_threshold {params['p_threshold']}), {res['states']} states; the five test takes, {args.passes} mirrored passes "
      "(each variant twice per pass); one step = `ReconstructionDecoder.push`, BLAS on one thread. CPU = thread time; "
      "best of runs = the p99 over steps of each step's fastest run (the same windows are decoded in every run). "
      f"Old = the whole `sparsemocap` package at {base_sha[:7]} (`git archive`, imported under another name), fitted on "
      "the same takes with the same parameters"
      + (f" (config/train.yaml's except {dropped}, which the old commit does not know)" if dropped else "")
      + ". The `as chosen` rows: today's decoder with the parameters each model was chosen with"
      + (f" (config/train.yaml's, with {dropped}; on the mixed data at G 0.35)" if dropped else "")
      + f", and the mixed model's own choice {mixed_params}. Load average (1 min) {res['load_before']} before, {res['load_after']} after (2 shared cores).", "",
      "| variant | " + " | ".join(c.replace("_", " ") for c in cols) + " |",
      "|---|" + "---:|" * len(cols)]
for k, r in rows.items():
    md.append(f"| {k} | " + " | ".join(str(r[c]) for c in cols) + " |")
md += ["", f"Reconstructions of the five test takes ({frames} frames), max abs difference old vs new "
       "(`model.reconstruct`; FK on the training skeleton):", "",
       "| playback | rotations | root translation m | FK joint positions m |", "|---|---:|---:|---:|"]
md += [f"| {k} | {d['rotations']:.2e} | {d['root_translation_m']:.2e} | {d['joint_positions_m']:.2e} |"
       for k, d in diffs.items()]
if stages:
    md += ["", f"Mean thread-CPU µs per step by stage (one more pass per variant and pass, old and new alternating; "
           f"the smallest of {max(1, args.passes)} passes' means; nested: the `blend:` rows are parts of `blend (step…)`; "
           "root_motion runs once per decoder over every clip, and per step only with aligned playback):", "",
           "| stage | " + " | ".join(order) + " |", "|---|" + "---:|" * len(order)]
    for s in dict.fromkeys(x for v in stages.values() for x in v):
        md.append(f"| {s} | " + " | ".join(str(stages[k].get(s, "")) for k in order) + " |")
(args.out / "decode_ours.md").write_text("\n".join(md) + "\n")
print("\n".join(md))
