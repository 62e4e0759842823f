"""Decoding speed against database size (issue 4: "one decoding step < 2 ms p99; real time at 100,000 clips").

Fits the full model on CMU mocap with virtual Wii Remotes (the trials of the
shared data README: the larger scaling set plus the thesis training trials;
smaller sizes take the first trials of that list), replicates the largest fitted
database for 10k–100k clips (:func:`replicate`), then times one live decoding
step — sensor window in, blended pose frames out (PCA + LDA observation,
category, windowed Viterbi, blending; no FK: the consumer does it) — over the
thesis test trials (other subjects' and other seeds' data). Per row: wall-clock
p50/p99 (p99 per run, median over ``--repeats`` runs), CPU time per step
(``thread_time``, less sensitive to other processes), states scored and edges
relaxed per step, and for the beams the fraction of steps whose best state is
the exact decoder's (modulo the replica). ``--profile`` adds the CPU time per
sub-stage. Results: bench/results/decode.json and decode.md.

    /tmp/venv/bin/python bench/bench_decode.py [--sizes 1000 2000 4000 12000 40000 100000] [--steps 300] [--repeats 3] [--profile]
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import re
import time
from pathlib import Path

import numpy as np

from sparsemocap.model import ReconstructionModel, Take
from sparsemocap.model.clips import sensor_windows
from sparsemocap.model.decode import WindowedViterbi
from sparsemocap.motion import quat

FPS = 60.0


# --------------------------------------------------------------------------- databases

def cmu_trials(data_root: Path) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    """(trial, category) lists from the data README's table: training (all but thesis test) and test trials."""
    text = (data_root / "README.md").read_text()
    rows = re.findall(r"^\| (\d+_\d+) \| [^|]* \| ([^|]*) \| ([^|]*) \| [\d,]+ \|", text, re.M)
    if not rows:
        raise ValueError(f"{data_root / 'README.md'}: no trial table found (expected rows '| 02_01 | ... |')")
    train = [(t, c.strip()) for t, c, s in rows if not s.strip().startswith("thesis: test")]
    test = [(t, c.strip()) for t, c, s in rows if s.strip().startswith("thesis: test")]
    return train, test


def cmu_takes(data_root: Path, seed: int = 1) -> tuple[list[Take], list[Take]]:
    """Training and test takes (virtual Wii Remotes; test noise seeds differ from training's)."""
    from sparsemocap.eval.config import load_eval_config
    from sparsemocap.eval.takes import load_trial, make_take

    train, test = cmu_trials(data_root)
    ref = load_trial(train[0][0], data_root).skeleton
    trim = load_eval_config()["trim_start"]  # the BVH conversions' arm swing in their first frames
    mk = lambda t, c, s: make_take(t, category=c, seed=s, skeleton=ref, data_root=data_root,  # noqa: E731
                                   start=trim.get(t, 0)).take
    return ([mk(t, c, seed + i) for i, (t, c) in enumerate(train)],
            [mk(t, c, seed + 1000 + i) for i, (t, c) in enumerate(test)])


J = 31
PARENTS = np.array([-1] + [max(0, (j - 1) // 2 * 2 - 1) if j > 2 else 0 for j in range(1, J)])
SITES = [J - 4, J - 3, J - 2, J - 1]


def _fk(rot, root, offsets):
    glob = np.empty_like(rot)
    pos = np.empty(rot.shape[:2] + (3,))
    for j in range(J):
        p = PARENTS[j]
        if p < 0:
            glob[:, j], pos[:, j] = rot[:, j], root
        else:
            glob[:, j] = quat.mul(glob[:, p], rot[:, j])
            pos[:, j] = pos[:, p] + quat.rotate(glob[:, p], offsets[j])
    return pos, glob


def synthetic_take(i: int, n_frames: int, rng: np.random.Generator) -> Take:
    """A random sinusoidal 31-joint motion with matching finite-difference sensors (``--database synthetic``)."""
    t = np.arange(n_frames) / FPS
    offsets = np.tile([0.0, -0.15, 0.0], (J, 1))
    freq = rng.uniform(0.5, 2.0)
    axes = rng.normal(size=(J, 3))
    amp = rng.uniform(0.1, 0.8, J)
    phase = rng.uniform(0, 2 * np.pi, J)
    ang = amp * np.sin(2 * np.pi * freq * t[:, None] + phase)
    rot = quat.from_axis_angle(np.broadcast_to(axes, (n_frames, J, 3)), ang)
    head = rng.uniform(-0.3, 0.3) * t
    rot[:, 0] = quat.from_axis_angle(np.array([0.0, 1, 0]), head)
    fwd = quat.rotate(rot[:, 0], np.array([0.0, 0, 1]))
    root = np.cumsum(rng.uniform(0, 2) / FPS * fwd, 0) + [0, 1, 0]
    pos, glob = _fk(rot, root, offsets)
    sp_, sr = pos[:, SITES], glob[:, SITES]
    acc = quat.rotate(quat.conj(sr), np.gradient(np.gradient(sp_, 1 / FPS, axis=0), 1 / FPS, axis=0) + [0, 9.81, 0])
    dq = quat.mul(quat.conj(sr[:-1]), sr[1:])
    gyro = np.concatenate([quat.to_rotvec(dq) * FPS, quat.to_rotvec(dq[-1:]) * FPS])
    return Take(f"syn{i}", f"cat{i % 5}", FPS, rot, root, pos, acc, gyro, PARENTS)


def synthetic_takes(n_clips: int, steps: int) -> tuple[list[Take], list[Take]]:
    rng = np.random.default_rng(n_clips)
    per_take = (600 - 10) // 5 + 1
    train = [synthetic_take(i, 600, rng) for i in range(max(2, -(-n_clips // per_take)))]
    return train, [synthetic_take(10**6, 60 + 5 * steps, np.random.default_rng(99))]


def replicate(model: ReconstructionModel, r: int) -> ReconstructionModel:
    """The model's database repeated r times, for decoding-time scaling only.

    Clips, emissions and categories are tiled; every edge i → j of the base graph
    is kept inside each replica and also links replica a to replica a+1 (mod r),
    so the big graph stays strongly connected with twice the base out-degree.
    The HMM is rebuilt from that graph (eqs. 16–17), as ``fit`` would. State
    ``a·n + i`` is replica a of base state i.
    """
    import scipy.sparse as sp

    from sparsemocap.model.hmm import ClipHMM

    big = ReconstructionModel(**model.get_params())
    nodes = model.graph_.nodes_
    n = len(nodes)
    c = model.clips_.subset(nodes)
    tile = lambda a: np.concatenate([a] * r)  # noqa: E731
    big.clips_ = type(c)(tile(c.rotations), tile(c.root_translation), tile(c.positions), tile(c.sensors),
                         tile(c.take), tile(c.start), tile(c.category), np.full(n * r, -1), c.take_names,
                         c.categories, c.parents, c.fps, c.hop)
    coo = model.graph_.dist_.tocoo()
    rows, cols, data = [], [], []
    for a in range(r):
        for b in (a, (a + 1) % r):
            rows.append(coo.row + a * n)
            cols.append(coo.col + b * n)
            data.append(coo.data)
    dist = sp.coo_matrix((np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))), shape=(n * r, n * r))
    dist = sp.csr_matrix(dist)
    dist.sum_duplicates()
    graph = model.graph_.__class__(**model.graph_.get_params())
    graph.__dict__.update({k: v for k, v in model.graph_.__dict__.items() if k.endswith("_")})
    graph.nodes_, graph.dist_ = np.arange(n * r), dist
    big.graph_ = graph
    disc = model.lda_.discriminant(model.features_[nodes])
    proj = model.lda_.transform(model.features_[nodes])
    feature = model.hmm_.emission == "feature"
    big.hmm_ = ClipHMM(**model.hmm_.get_params()).fit(
        dist, tile(disc), tile(proj), model.lda_.projected_means_,
        templates=tile(model.hmm_.templates_) if feature else None,
        feature_means=model.hmm_.feature_means_ if feature else None)
    if feature:
        # replicas are exact copies (nearest-neighbour distance 0): keep the base database's σ, so the emission
        # of a replica is its base state's
        big.hmm_.sigma_ = model.hmm_.sigma_
    big.state_category_ = tile(model.state_category_)
    for k in ("pca_", "kmeans_", "lda_", "categories_", "provenance_"):
        setattr(big, k, getattr(model, k))
    big.features_ = tile(model.features_[nodes])
    return big


# --------------------------------------------------------------------------- measuring

def decode_stream(dec, streams: list[np.ndarray], steps: int):
    """Push up to ``steps`` windows (the decoder is reset per test take).

    Returns wall and CPU ns per step, the best state per step and the decoder's
    counters (states scored, edges relaxed) summed over the takes.
    """
    wall, cpu, best = [], [], []
    scored = edges = 0
    left = steps
    for windows in streams:
        if left <= 0:
            break
        dec.reset()
        for w in windows[:left]:
            t0, c0 = time.perf_counter_ns(), time.thread_time_ns()
            dec.push(w)
            cpu.append(time.thread_time_ns() - c0)
            wall.append(time.perf_counter_ns() - t0)
            best.append(int(dec.last_paths.states[0]))
        left -= len(windows[:left])
        scored += dec.viterbi.scored_states_
        edges += dec.viterbi.scored_edges_
    return np.asarray(wall) / 1e6, np.asarray(cpu) / 1e6, np.asarray(best), scored, edges


STAGES = [  # (label, object attribute path, function name)
    ("observe: PCA", "model", "_features_one"),
    ("observe: emission (LDA)", "model", "_emission_of"),
    ("category (eq. 24)", "pipeline", "limb_variation"),
    ("candidates", "viterbi", "_candidates"),
    ("likelihood", "hmm", "_log_likelihood"),
    ("successors", "viterbi", "_successors_not_in"),
    ("max-product (eq. 20)", "decode", "max_product_scores"),
    ("max-product, gathered lists", "viterbi", "_scores_of"),
    ("max-product, forward", "decode", "max_product_forward"),
    ("backtrack (eq. 21)", "viterbi", "_backtrack"),
    ("viterbi total", "viterbi", "push"),
    ("blend total", "blender", "step"),
    ("blend total (aligned)", "blender", "step_at"),
]


def profile_stages(dec, streams, steps: int) -> dict:
    """CPU µs per step of each sub-stage (wrapping the functions; nested stages overlap)."""
    import sparsemocap.model.decode as decode_mod
    import sparsemocap.model.pipeline as pipeline_mod

    owners = {"model": dec.model, "pipeline": pipeline_mod, "viterbi": dec.viterbi, "hmm": dec.viterbi.hmm,
              "decode": decode_mod, "blender": dec.blender}
    acc: dict = {}
    saved = []
    for label, owner, name in STAGES:
        obj = owners[owner]
        if not hasattr(obj, name):
            continue
        f = getattr(obj, name)
        saved.append((obj, name, obj.__dict__.get(name) if hasattr(obj, "__dict__") else None))

        def timed(*a, _f=f, _label=label, **k):
            c0 = time.thread_time_ns()
            try:
                return _f(*a, **k)
            finally:
                acc[_label] = acc.get(_label, 0) + time.thread_time_ns() - c0
        setattr(obj, name, timed)
    try:
        _, cpu, _, _, _ = decode_stream(dec, streams, steps)
    finally:
        for obj, name, old in saved:
            if old is None and not isinstance(obj, type(pipeline_mod)):
                delattr(obj, name)  # an instance attribute shadowing the method
            else:
                setattr(obj, name, old)
    out = {label: round(ns / len(cpu) / 1e3, 1) for label, ns in acc.items()}
    out["step (profiled)"] = round(float(cpu.mean()) * 1e3, 1)
    return out


LATTICE = dict(beam_width=10.0, beam_states=2000)  # the lattice beam (WindowedViterbi only, not a model parameter)
CONFIGS = [  # (name, emission, model decoder parameters, extra WindowedViterbi parameters); beams follow their exact row
    ("hard, exact", "hard", {}, {}),
    ("hard, cluster beam", "hard", dict(candidate_clusters=1), {}),
    ("hard, lattice beam 10 / 2000", "hard", dict(candidate_clusters=3), LATTICE),
    ("clip, exact", "clip", {}, {}),
    ("clip, cluster beam", "clip", dict(candidate_clusters=1), {}),
    ("clip, lattice beam 10 / 2000", "clip", dict(candidate_clusters=3), LATTICE),
    # the evaluated decoder (config/train.yaml: feature emission, jumps, aligned playback, gated blend): exact,
    # with the jump floor's lossless pruning (sparsemocap/model/jump.py), then the same relaxing every edge
    ("as chosen (feature, jumps), exact", "feature", {}, {}),
    ("as chosen, every edge relaxed", "feature", {}, {"relax_all": True}),
]


def bench_size(models: dict, size_label: str, r: int, n_base: int, streams, args, fit_s: dict) -> list[dict]:
    """Every config on the fitted models (replicated r times, one emission at a time to bound memory)."""
    rows = []
    exact_best: dict = {}
    big: dict = {}
    for name, emission, dec_cfg, beam in CONFIGS:
        if emission not in big:
            big.clear()
            gc.collect()
            big[emission] = models[emission] if r == 1 else replicate(models[emission], r)
        model = big[emission]
        model.set_params(**{"candidate_clusters": None, "max_candidates": None, **dec_cfg})
        dec = model.decoder()
        if beam.get("relax_all"):
            dec.viterbi.prune = False  # JumpViterbi without its pruning: every edge relaxed each step
        elif beam:
            m = model
            dec.viterbi = WindowedViterbi(m.hmm_, m.window, m.n_paths, m.p_threshold, m.category_bonus, m.state_category_,
                                          m.candidate_clusters, m.prior, m.max_candidates, **beam)
        decode_stream(dec, streams, 10)  # warm up (caches, first-use unions)
        runs = []
        gc.collect()
        for _ in range(args.repeats):
            runs.append(decode_stream(dec, streams, args.steps))
        wall = np.concatenate([x[0] for x in runs])
        cpu = np.concatenate([x[1] for x in runs])
        best, scored, edges = runs[0][2], runs[0][3], runs[0][4]
        n_steps = len(runs[0][0])
        row = {
            "config": name, "database": size_label, "clips": int(len(model.clips_)), "states": int(model.hmm_.n_states_),
            "edges": int(model.hmm_.log_trans_.nnz), "fit_s": fit_s[emission], "steps": n_steps, "repeats": args.repeats,
            "p50_ms": round(float(np.percentile(wall, 50)), 3),
            "p99_ms": round(float(np.median([np.percentile(x[0], 99) for x in runs])), 3),
            "p99_best_run_ms": round(float(min(np.percentile(x[0], 99) for x in runs)), 3),
            "max_ms": round(float(wall.max()), 3),
            "cpu_mean_ms": round(float(cpu.mean()), 3),
            "cpu_p99_ms": round(float(np.median([np.percentile(x[1], 99) for x in runs])), 3),
            "states_per_step": round(scored / n_steps, 1), "edges_per_step": round(edges / n_steps, 1),
            "restarts": int(dec.viterbi.restarts_), "load_avg": round(os.getloadavg()[0], 2),
        }
        if not dec_cfg and not beam:
            exact_best[emission] = best
        elif emission in exact_best:
            # replicas of one base state are interchangeable (tied) for the exact decoder
            row["same_best_as_exact"] = round(float(np.mean(best % n_base == exact_best[emission] % n_base)), 4)
        if args.profile:
            row["profile_cpu_us"] = profile_stages(dec, streams, min(args.steps, 200))
        print(json.dumps(row), flush=True)
        rows.append(row)
    return rows


def chosen_params() -> dict:
    """The model section of config/train.yaml (the decoder the evaluation chose), as ReconstructionModel parameters."""
    from sparsemocap.eval.config import load_train_config

    return dict(load_train_config(Path(__file__).resolve().parents[1] / "config" / "train.yaml")["model"])


def fit_models(takes, n_clusters: int) -> tuple[dict, dict]:
    models, fit_s = {}, {}
    for emission in ("hard", "clip", "feature"):
        t0 = time.perf_counter()
        params = {**chosen_params(), "n_clusters": n_clusters} if emission == "feature" else \
            dict(start="uniform", emission=emission, n_clusters=n_clusters)
        models[emission] = ReconstructionModel(**params).fit(takes)
        fit_s[emission] = round(time.perf_counter() - t0, 2)
    return models, fit_s


def clips_of(takes) -> int:
    return sum(max(0, (t.n_frames - 10) // 5 + 1) for t in takes)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 2000, 4000, 12000, 40000, 100000],
                    help="clips; sizes above the fitted database replicate the whole fitted one (see replicate())")
    ap.add_argument("--steps", type=int, default=300, help="decoding steps per run")
    ap.add_argument("--repeats", type=int, default=3, help="runs per row (p99 is the median over runs)")
    ap.add_argument("--database", choices=["cmu", "synthetic"], default="cmu")
    ap.add_argument("--data", type=Path, default=None, help="shared data folder (default: the motion package's setting)")
    ap.add_argument("--n-clusters", type=int, default=10)
    ap.add_argument("--profile", action="store_true", help="also time each sub-stage (CPU µs per step)")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results")
    ap.add_argument("--merge", action="store_true", help="replace only the measured sizes' rows in an existing decode.json")
    args = ap.parse_args()

    from sparsemocap.motion.data import data_root

    t0 = time.perf_counter()
    if args.database == "cmu":
        root = data_root(args.data)
        train, test = cmu_takes(root)
    else:
        train, test = synthetic_takes(min(max(args.sizes), 10000), args.steps)
    # one stream of the test takes one after another (one stream start per run, as live)
    streams = [np.concatenate([sensor_windows(t.sensors, 10, 5) for t in test])]
    print(f"{len(train)} training takes ({clips_of(train)} clips), {sum(map(len, streams))} test windows, "
          f"{time.perf_counter() - t0:.1f} s", flush=True)
    full = clips_of(train)
    rows = []
    fitted = {}
    for size in sorted(args.sizes):
        # sizes near or above the whole training set use all of it (and replicate it when larger)
        key = len(train) if size >= 0.9 * full else next(i for i in range(1, len(train) + 1) if clips_of(train[:i]) >= size)
        if key not in fitted:
            fitted[key] = fit_models(train[:key], args.n_clusters)
        models, fit_s = fitted[key]
        n_base = models["hard"].hmm_.n_states_
        r = max(1, -(-size // n_base)) if key == len(train) and size > 1.1 * n_base else 1
        label = f"{args.database} fitted x{r} replicated" if r > 1 else f"{args.database} fitted ({key} takes)"
        rows += bench_size(models, label, r, n_base, streams, args, fit_s)
    args.out.mkdir(parents=True, exist_ok=True)
    old = args.out / "decode.json"
    if args.merge and old.exists():
        new_sizes = {r["clips"] for r in rows}
        kept = [r for r in json.loads(old.read_text())["rows"] if r["clips"] not in new_sizes]
        names = [c[0] for c in CONFIGS]
        rows = sorted(kept + rows, key=lambda r: (r["clips"], names.index(r["config"]) if r["config"] in names else 99))
    meta = {"machine": platform.processor() or platform.machine(), "python": platform.python_version(),
            "cpus": os.cpu_count(),
            "note": ("one step = PCA+LDA observation, category (eq. 24), windowed Viterbi (m=3, v=3), blending of one "
                     "hop (5 frames), 31 joints, 4 sites, M=%d clusters" % args.n_clusters)}
    (args.out / "decode.json").write_text(json.dumps({"meta": meta, "rows": rows}, indent=1))
    cmd = (f"/tmp/venv/bin/python bench/bench_decode.py --sizes {' '.join(map(str, args.sizes))} --steps {args.steps} "
           f"--repeats {args.repeats} --database {args.database}" + (" --profile" if args.profile else ""))
    lines = ["# Decoding step time vs database size", "", f"`{cmd}`" + (" (merged into earlier rows)" if args.merge else ""), "",
             f"{meta['note']}. Test stream: the thesis test trials (02_02, 09_06, 02_09, 124_02; other noise seeds). "
             "p99 is the median over the runs of each run's p99; CPU is thread time per step (less sensitive to the "
             "other processes on this shared 2-core machine); `load` is the 1-minute load average when the row was "
             "measured. `same best` is the fraction of steps whose best state equals the exact decoder's (modulo the "
             "replica). Beams: `cluster beam` scores the states whose most likely cluster is the observation's "
             "(plus the successors of the kept paths); `lattice beam B / S` carries only the states within B (log) of "
             "the best, at most S, and scores their successors (first step: the observation's 3 most likely clusters).",
             "",
             "| config | database | clips | states | edges | states/step | edges/step | p50 ms | p99 ms | p99 best run | "
             "CPU mean ms | CPU p99 ms | same best | load |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        same = r.get("same_best_as_exact")
        lines.append(f"| {r['config']} | {r['database']} | {r['clips']} | {r['states']} | {r['edges']} | {r['states_per_step']} "
                     f"| {r['edges_per_step']} | {r['p50_ms']} | {r['p99_ms']} | {r['p99_best_run_ms']} | {r['cpu_mean_ms']} "
                     f"| {r['cpu_p99_ms']} | {'' if same is None else f'{100 * same:.1f} %'} | {r['load_avg']} |")
    prof = [r for r in rows if "profile_cpu_us" in r]
    if prof:
        seen = {k for r in prof for k in r["profile_cpu_us"]}
        labels = [label for label, _, _ in STAGES if label in seen] + ["step (profiled)"]
        lines += ["", "## CPU µs per step by sub-stage (`--profile`; nested: viterbi total contains candidates … "
                  "backtrack; max-product is the pulled kernel (exact, or the successors added to a beam), the "
                  "gathered-lists kernel (cluster beam) or the forward kernel (lattice beam); blend total is the "
                  "quaternion mean and the root integration)", "",
                  "| config | states | " + " | ".join(labels) + " |", "|---|---:|" + "---:|" * len(labels)]
        for r in prof:
            lines.append(f"| {r['config']} | {r['states']} | " + " | ".join(str(r['profile_cpu_us'].get(k, '')) for k in labels) + " |")
    (args.out / "decode.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
