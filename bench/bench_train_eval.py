"""Training and evaluation time (issue 4: "training all five motions < 30 s; full evaluation < 3 minutes").

1. Training: for each of the five thesis motions of ``config/eval.yaml``, the
   training takes are built (virtual Wii Remotes, timed separately) and ours is
   fitted with the thesis parameters; the four baselines are fitted too and
   reported apart.
2. Evaluation: the whole protocol of ``config/eval.yaml`` (selection on
   training data, every method, reference rows, mixed model), without plots.

BLAS is limited to one thread (as ``sparsemocap eval`` does by default). Results
go to ``bench/results/train_eval.json``.

    /tmp/venv/bin/python bench/bench_train_eval.py [--config config/eval.yaml] [--skip-eval]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

from sparsemocap.eval.cli import default_jobs
from sparsemocap.eval.config import load_eval_config
from sparsemocap.eval.methods import BASELINES, make_method
from sparsemocap.eval.protocol import Progress, _seed, candidates, evaluate
from sparsemocap.eval.takes import load_trial, make_take

THESIS = ["walking", "running", "sword playing", "baseball pitch", "basketball free throw"]


OURS = "feature-aligned[heading_tau=0.1]"  # the candidate the evaluation chose (docs/results.md)


def bench_training(cfg) -> dict:
    out = {"motions": {}, "synth_s": 0.0, "ours_fit_s": 0.0, "baselines_fit_s": 0.0}
    cands = candidates(cfg)
    # ours as the candidate the evaluation chose, each baseline as its first candidate
    chosen = [c for c in cands["ours"] if c[0] == OURS]
    if not chosen:
        raise SystemExit(f"bench_train_eval: no candidate {OURS!r} in the eval config; it has {[c[0] for c in cands['ours']]}")
    ours_params = dict(chosen[0][2])
    for m in cfg["motions"]:
        if m["name"] not in THESIS:
            continue
        t0 = time.perf_counter()
        ref = load_trial(m["train"][0], cfg["data_root"]).skeleton
        takes = [make_take(t, category=m["category"], seed=_seed(cfg["seeds"]["train"], i), skeleton=ref,
                           rate=cfg["rate"], data_root=cfg["data_root"], start=cfg["trim_start"].get(t, 0)).take
                 for i, t in enumerate(m["train"])]
        t1 = time.perf_counter()
        make_method("ours", {**ours_params, **m["params"]}).fit(takes)
        t2 = time.perf_counter()
        for name, cls in BASELINES.items():
            make_method(name, dict(cands[name][0][2])).fit(takes)
        t3 = time.perf_counter()
        out["motions"][m["name"]] = {"frames": int(sum(t.n_frames for t in takes)), "synth_s": t1 - t0,
                                     "ours_fit_s": t2 - t1, "baselines_fit_s": t3 - t2}
        out["synth_s"] += t1 - t0
        out["ours_fit_s"] += t2 - t1
        out["baselines_fit_s"] += t3 - t2
        print(f"{m['name']:24s} synth {t1 - t0:6.2f} s  ours fit {t2 - t1:6.2f} s  baselines fit {t3 - t2:6.2f} s")
    out["ours_total_with_synth_s"] = out["synth_s"] + out["ours_fit_s"]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=None, help="eval config (default config/eval.yaml)")
    ap.add_argument("--skip-eval", action="store_true", help="only time training")
    ap.add_argument("--jobs", type=int, default=0, help="evaluation worker processes (default 0: as `sparsemocap eval`)")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "train_eval.json"))
    args = ap.parse_args(argv)
    cfg = load_eval_config(args.config)
    res = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                       "load_avg_1min_at_start": os.getloadavg()[0]},
           "config": cfg["_source"]}
    with threadpool_limits(1):
        res["training"] = bench_training(cfg)
        print(f"training all five: ours {res['training']['ours_fit_s']:.1f} s fit "
              f"(+ {res['training']['synth_s']:.1f} s sensor synthesis), baselines {res['training']['baselines_fit_s']:.1f} s")
        if not args.skip_eval:
            t0 = time.perf_counter()
            results = evaluate(cfg, Progress(quiet=True), threads=1, jobs=args.jobs or default_jobs())
            res["evaluation"] = {"seconds": time.perf_counter() - t0, "rows": sum(len(r.rows) for r in results),
                                 "jobs": args.jobs or default_jobs()}
            print(f"full evaluation: {res['evaluation']['seconds']:.1f} s, {res['evaluation']['rows']} rows")
    res["machine"]["load_avg_1min_at_end"] = os.getloadavg()[0]
    res["targets"] = {"training_all_five_s": 30.0, "full_evaluation_s": 180.0}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(res, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
