"""Decode-step time of the evaluated `ours` (config/train.yaml's model): the mixed model of the five thesis motions, decoding their test takes.

`python bench/bench_decode_ours.py [--passes 3] [--profile]` -> bench/results/decode_ours.{json,md}. One step =
ReconstructionDecoder.push of one sensor window (observation, category, windowed Viterbi, gyro heading,
blending), BLAS on one thread; wall and thread-CPU percentiles.

Side by side in one run: the multi-path blend by `quat.weighted_mean` (closed forms for n <= 3 paths) and
by the previous 4x4 `np.linalg.eigh` (`quat._weighted_mean_eigh`, patched in for the old row), plus, in a
checkout, every public function of quat.py as it was before this work (commit BEFORE, read with `git show`).
Also side by side, tempo-aligned playback (the same model with `playback: aligned`, and the KNN baseline of
config/train.yaml with it): the candidate windows' features transformed at every step (`phase_offsets`, old,
patched in) against the table built once per decoder (`WindowFeatures`, new).
The variants run alternately (ABC CBA per pass) so they see the same machine load; the load average is
recorded before and after. Then each test take is reconstructed with every variant, and the largest
differences from the new one of its group (blend / aligned / KNN aligned) in joint rotations, root positions
and FK joint positions are reported (they must be rounding-level). `--profile` adds the mean CPU time of each
stage of a step (clip and aligned playback).
"""
import argparse
import contextlib
import inspect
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
import sparsemocap.model.baselines as baselines
import sparsemocap.model.pipeline as pipeline
from sparsemocap.model import KNNBaseline, ReconstructionModel
from sparsemocap.model.blend import WindowFeatures, path_frames, phase_offsets
from sparsemocap.model.clips import sensor_windows
from sparsemocap.motion import quat
from sparsemocap.motion.skeleton import fk_positions

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--profile", action="store_true", help="also time the stages of a step (one more pass, new variant)")
ap.add_argument("--passes", type=int, default=3, help="passes (each variant twice, in mirrored order) over the five test takes (default 3)")
args = ap.parse_args()

cfg = load_eval_config(None)
# the evaluated model as config/train.yaml documents it (the variant the evaluation chose), with the
# action-graph threshold of a mixed-motion model (thesis: 0.35); the quaternion-mean rows play clips at
# their own speed (playback: clip), the `aligned` rows the same model with playback: aligned
train_cfg = yaml.safe_load((Path(__file__).parents[1] / "config" / "train.yaml").read_text())
params = dict(train_cfg["model"])
params["threshold"] = 0.35
params["playback"] = "clip"
knn_params = {**train_cfg["baselines"]["knn"], "playback": "aligned"}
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
    # a function whose signature changed since (swing_twist_yaw gained ``heading``) keeps the current one:
    # today's callers pass arguments the old one does not take
    return {k: v for k, v in ns.items() if callable(v) and not k.startswith("_") and hasattr(quat, k)
            and inspect.signature(v) == inspect.signature(getattr(quat, k))}


def _old_play_aligned(self, features, p, prefix, sensed):
    """ReconstructionDecoder._play_aligned before WindowFeatures: every candidate window transformed per step."""
    m, b = self.model, self.blender
    take, start = b.take[p.states], b.start[p.states]
    ends = phase_offsets(m.pca_.transform, self._take_sensors, None, take, start, m.hop_, observed=features)
    n = m.length if (prefix and not b.started) else m.hop_ + 1
    return b.step_at(p.states, p.weights, path_frames(self.clock, take, start, ends, n), prefix=prefix,
                     sensed_dheading=sensed)


def _old_clip_push(self, window, prefix=False):
    """_ClipDecoder.push (playback="aligned") before WindowFeatures."""
    window = np.asarray(window, float)
    sensed = self._sensed(window)
    states, weights = self.method.select(window[None])
    states, weights = states[0], weights[0]
    m, b = self.method, self.blender
    take, start = b.take[states], b.start[states]
    ends = phase_offsets(m._alignment_features, self._take_sensors, window, take, start, m.hop_)
    n = m.length if (prefix and not b.started) else m.hop_ + 1
    return b.step_at(states, weights, path_frames(self.clock, take, start, ends, n), prefix=prefix,
                     sensed_dheading=sensed)


# variant -> (group, model key, patches); the last variant of each group is its reference ("new")
VARIANTS = {"eigh 4x4 (old)": ("blend", "ours", lambda: mock.patch.multiple(quat, weighted_mean=quat._weighted_mean_eigh)),
            "closed form (new)": ("blend", "ours", lambda: mock.patch.multiple(quat, weighted_mean=quat.weighted_mean))}
if (_old := _before_quat()) is not None:
    VARIANTS = {f"quat.py at {BEFORE[:7]} (before)": ("blend", "ours", lambda: mock.patch.multiple(quat, **_old)),
                **VARIANTS}
VARIANTS.update({
    "aligned: phase_offsets per step (old)": ("aligned", "ours aligned",
                                              lambda: mock.patch.object(pipeline.ReconstructionDecoder, "_play_aligned",
                                                                        _old_play_aligned)),
    "aligned: WindowFeatures table (new)": ("aligned", "ours aligned", contextlib.nullcontext),
    "KNN aligned: phase_offsets per step (old)": ("knn aligned", "knn aligned",
                                                  lambda: mock.patch.object(baselines._ClipDecoder, "push", _old_clip_push)),
    "KNN aligned: WindowFeatures (new)": ("knn aligned", "knn aligned", contextlib.nullcontext),
})
GROUPS = {}
for _k, (_g, _, _) in VARIANTS.items():
    GROUPS[_g] = _k  # the group's last variant


def run_pass(model, patch):
    """Per-step wall and thread-CPU ns, and the number of blended paths, over the five test takes."""
    wall, cpu, paths = [], [], []
    with patch():
        for t in tests:
            dec = model.decoder()
            for i, w in enumerate(sensor_windows(t.sensors, model.length, model.hop_)):
                a, b = time.perf_counter_ns(), time.thread_time_ns()
                dec.push(w, prefix=(i == 0))
                cpu.append(time.thread_time_ns() - b); wall.append(time.perf_counter_ns() - a)
                last = getattr(dec, "last_paths", None)
                paths.append(0 if getattr(dec, "stopped", False) else (len(last.states) if last is not None else 1))
    return wall, cpu, paths


def stage_times(model):
    """Mean thread-CPU µs per step of each stage of ReconstructionDecoder.push (new variant, one pass; nested)."""
    import sparsemocap.model.blend as blend
    from sparsemocap.model.blend import AlignedBlender, Blender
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
               timed(pipeline.ReconstructionModel, "_features_one", "observation (PCA)"),
               timed(pipeline, "limb_variation", "category (limb variation)"),
               timed(type(model.viterbi()), "push", "viterbi (push)"),
               timed(Blender, "step", "blend (step)"),
               timed(WindowFeatures, "phase_offsets", "aligned: phase offsets (table)"),
               timed(AlignedBlender, "step_at", "aligned: blend (step_at)"),
               timed(AlignedBlender, "frames_at", "aligned: blend: frames_at (slerp)"),
               timed(blend, "root_motion", "blend: root_motion (per step when aligned)"),
               timed(Blender, "play", "blend: play (transition, root)"),
               timed(quat, "weighted_mean", "blend: weighted_mean")]
    for p in patches:
        p.start()
    try:
        _, cpu, _ = run_pass(model, contextlib.nullcontext)  # the timed wrapper
    finally:
        for p in patches:
            p.stop()
    n = len(cpu)
    return {"step (total)": round(sum(cpu) / n / 1e3, 1), **{k: round(v / n / 1e3, 1) for k, v in acc.items()}}


def offset_times(model, passes):
    """The alignment alone, old against new, on the calls one decode of the test takes makes (same inputs).

    Returns per-call thread-CPU percentiles (µs) of ``phase_offsets`` (transforming the candidate
    windows) and of the table lookup, alternating per call over ``2·passes`` rounds, and their
    largest difference in offset (frames).
    """
    calls = []
    new_offsets = WindowFeatures.phase_offsets

    def record(self, observed, take, start, search):
        calls.append((observed, take, start, search))
        return new_offsets(self, observed, take, start, search)

    with mock.patch.object(WindowFeatures, "phase_offsets", record):
        for t in tests:
            model.reconstruct(t.sensors)
    dec = model.decoder()
    tf, table = dec._take_sensors, dec._window_features
    old_us, new_us, diff = [], [], 0.0
    for rep in range(2 * passes):
        for obs, take, start, search in calls:
            # both given the observation's features: old cuts and transforms the candidates, new looks them up
            a = time.thread_time_ns()
            o = phase_offsets(model.pca_.transform, tf, None, take, start, search, observed=obs)
            b = time.thread_time_ns()
            n = table.phase_offsets(obs, take, start, search)
            c = time.thread_time_ns()
            old_us.append((b - a) / 1e3); new_us.append((c - b) / 1e3)
            diff = max(diff, float(np.abs(o - n).max()))
    return {"calls": len(calls), "mean_paths": round(float(np.mean([len(c[1]) for c in calls])), 2),
            "old_phase_offsets_cpu_us": {"p50": pct(old_us, 50), "p99": pct(old_us, 99)},
            "new_table_cpu_us": {"p50": pct(new_us, 50), "p99": pct(new_us, 99)}, "max_abs_diff_frames": diff}


def pct(x, q):
    return round(float(np.percentile(x, q)), 3) if len(x) else None


with threadpool_limits(1):
    t0 = time.perf_counter()
    model = ReconstructionModel(**params).fit(takes)
    fit_s = time.perf_counter() - t0
    models = {"ours": model, "ours aligned": ReconstructionModel(**{**params, "playback": "aligned"}).fit(takes),
              "knn aligned": KNNBaseline(**knn_params, length=params["length"]).fit(takes)}
    # the once-per-decoder cost the table moves out of the step (thread CPU, best of 5)
    tf = models["ours aligned"].decoder()._take_sensors
    build = []
    for _ in range(5):
        b0 = time.thread_time_ns()
        table = WindowFeatures(tf, models["ours aligned"].pca_.transform)
        build.append(time.thread_time_ns() - b0)
    table_info = {"windows": int(len(table.table)), "features": int(table.table.shape[1]),
                  "bytes": int(table.table.nbytes), "build_cpu_ms": round(min(build) / 1e6, 2)}
    load_before = os.getloadavg()[0]
    runs = {k: ([], [], []) for k in VARIANTS}
    order = list(VARIANTS)
    for rep in range(args.passes):
        for k in (order if rep % 2 == 0 else order[::-1]) + (order[::-1] if rep % 2 == 0 else order):  # ABC CBA / CBA ABC
            g, mk, patch = VARIANTS[k]
            for acc, new in zip(runs[k], run_pass(models[mk], patch)):
                acc.extend(new)
    load_after = os.getloadavg()[0]
    # reconstructions with each variant against its group's new one: rotations, root and FK joint positions
    diffs = {k: {"rotations": 0.0, "root_translation_m": 0.0, "joint_positions_m": 0.0}
             for k in VARIANTS if k not in GROUPS.values()}
    frames = 0
    for t in tests:
        out = {}
        for k, (g, mk, patch) in VARIANTS.items():
            with patch():
                rot, root = models[mk].reconstruct(t.sensors)
            out[k] = rot, root, fk_positions(ref.parents, ref.offsets, root, rot)
        frames += len(out[GROUPS["blend"]][0])
        for k, d in diffs.items():
            for name, a, b in zip(d, out[k], out[GROUPS[VARIANTS[k][0]]]):
                d[name] = max(d[name], float(np.abs(a - b).max()))
    stages = {"clip": stage_times(model), "aligned": stage_times(models["ours aligned"])} if args.profile else None
    offsets = offset_times(models["ours aligned"], args.passes)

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
res = {"params": params, "knn_params": knn_params, "states": int(model.hmm_.n_states_), "passes": args.passes,
       "fit_s": round(fit_s, 2), "window_feature_table": table_info,
       "load_before": round(load_before, 2), "load_after": round(load_after, 2), "variants": rows,
       "reconstruction_max_abs_diff_vs_new": diffs, "reconstructed_frames": frames, "stage_cpu_us_per_step": stages,
       "alignment_alone": offsets}
outdir = Path(__file__).parent / "results"
(outdir / "decode_ours.json").write_text(json.dumps(res, indent=1) + "\n")

cols = ["steps", "multi_path_steps", "wall_p50_ms", "wall_p99_ms", "cpu_p50_ms", "cpu_p99_ms", "best_of_runs_cpu_p99_ms",
        "multi_path_cpu_p50_ms", "multi_path_cpu_p99_ms", "single_path_cpu_p50_ms"]
md = ["# Decode step of the evaluated `ours`: multi-path blend by eigh vs closed form; aligned playback by table", "",
      f"`/tmp/venv/bin/python bench/bench_decode_ours.py --passes {args.passes}{' --profile' if args.profile else ''}`", "",
      f"Mixed model of the five thesis motions (feature emission, gyro heading, v = {params['n_paths']} paths, "
      f"p_threshold {params['p_threshold']}), {res['states']} states; the five test takes, {args.passes} mirrored passes "
      "(each variant twice per pass); one step = `ReconstructionDecoder.push`, BLAS on one thread. CPU = thread time; best of runs = "
      "the p99 over steps of each step's fastest run (the same windows are decoded in every run). "
      f"Load average (1 min) {res['load_before']} before, {res['load_after']} after (2 shared cores).", "",
      "`aligned` rows: the same model with `playback: aligned`; `KNN aligned`: config/train.yaml's KNN baseline "
      f"({knn_params}) with it (KNN counts as one path here). Old = every kept path's 2·hop + 1 candidate windows "
      "cut and transformed at each step (`phase_offsets`); new = a lookup in the table of every training window's "
      f"feature, built once per decoder ({table_info['windows']} windows x {table_info['features']} features, "
      f"{table_info['bytes'] / 1e6:.2f} MB, {table_info['build_cpu_ms']} ms CPU; not stored in the artifact); "
      "KNN's raw windows have no transform to precompute, new = the vectorised lookup alone.", "",
      "| variant | " + " | ".join(c.replace("_", " ") for c in cols) + " |",
      "|---|" + "---:|" * len(cols)]
for k, r in rows.items():
    md.append(f"| {k} | " + " | ".join(str(r[c]) for c in cols) + " |")
md += ["", f"Reconstructions of the five test takes ({frames} frames), max abs difference from the new variant "
       "of the same group (closed-form mean; aligned table; KNN aligned table) (`model.reconstruct`; FK on the "
       "training skeleton):", "",
       "| variant | rotations | root translation m | FK joint positions m |", "|---|---:|---:|---:|"]
md += [f"| {k} | {d['rotations']:.2e} | {d['root_translation_m']:.2e} | {d['joint_positions_m']:.2e} |"
       for k, d in diffs.items()]
o = offsets
md += ["", f"The alignment alone (ours aligned, the {o['calls']} calls one decode of the test takes makes, "
       f"{o['mean_paths']} paths per call on average; old and new alternating per call, {2 * args.passes} rounds; "
       "thread CPU µs per call):", "", "| alignment | p50 µs | p99 µs |", "|---|---:|---:|",
       f"| phase_offsets per step (old) | {o['old_phase_offsets_cpu_us']['p50']} | {o['old_phase_offsets_cpu_us']['p99']} |",
       f"| WindowFeatures table (new) | {o['new_table_cpu_us']['p50']} | {o['new_table_cpu_us']['p99']} |", "",
       f"Largest difference of the offsets, old vs new: {o['max_abs_diff_frames']:.2e} frames."]
if stages:
    md += ["", "Mean thread-CPU µs per step by stage (new variants, one more pass each; nested: the blend rows "
           "are parts of `blend (step)` / `aligned: blend (step_at)`; root_motion is precomputed per clip for clip "
           "playback):", "", "| stage | clip playback µs | aligned µs |", "|---|---:|---:|"]
    md += [f"| {k} | {stages['clip'].get(k, '')} | {stages['aligned'].get(k, '')} |"
           for k in dict.fromkeys([*stages["clip"], *stages["aligned"]])]
(outdir / "decode_ours.md").write_text("\n".join(md) + "\n")
print(json.dumps(res))
