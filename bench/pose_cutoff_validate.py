"""Training poses low-passed (marker jitter removed) vs as captured: a validation-only study (training data only).

`python bench/pose_cutoff_validate.py SELECTION_JSON [CUTOFFS_HZ]` builds the validation folds of the six
single-motion models (`protocol.single_motion_validation_folds`: no test trial is read) with the evaluation's
`pose_cutoff_hz` unset and at each cut-off (default 8, the virtual sensors' trajectory filter, and 6 Hz): the
poses every method retrieves and plays are low-passed, the truth they are scored against stays as captured.
It fits ours and KNN as chosen (`selection.json`) on each fold and scores them as the evaluation does (RMS by
eq. 25, cm; jitter relative to the truth). Writes bench/results/pose_cutoff_validate.md.
"""
from __future__ import annotations

import sys

import numpy as np

from sparsemocap.eval import protocol as P
from sparsemocap.eval.config import load_eval_config
from sparsemocap.eval.methods import reconstruct_canonical
from sparsemocap.motion.retarget import canonical_rest

from _study import selection_arg, write_results

METHODS = ("ours", "knn")


def main(argv) -> int:
    chosen = selection_arg(argv, "pose_cutoff_validate.py", "[8,6]")
    if chosen is None:
        return 2
    cutoffs = [None] + [float(x) for x in (argv[1] if len(argv) > 1 else "8,6").split(",")]
    base = load_eval_config()
    lines = ["# Training poses low-passed, on the validation folds (training data only)", "",
             f"`python bench/pose_cutoff_validate.py {' '.join(argv)}`: ours and KNN as chosen; mean over the folds "
             "of RMS (cm) and of the jitter ratio, per pose cut-off (none: as captured).", "",
             "| model | method | cut-off | RMS | vs none | jitter × |", "|---|---|---|---:|---:|---:|"]
    results = {}
    for c in cutoffs:
        cfg = {**base, "pose_cutoff_hz": c}
        for m, train, folds in P.single_motion_validation_folds(cfg):
            cands = P.candidates(cfg, m["params"])
            skeleton = P._ref_skeleton(train)
            pred_rest = canonical_rest(skeleton)
            for meth in METHODS:
                params = next(p for lab, _, p in cands[meth] if lab == chosen[m["name"]]["chosen"][meth])
                rms, jit = [], []
                for tr, va in folds:
                    est = P._fit(meth, params, tr)
                    s = [P.score(reconstruct_canonical(est, v.sensors, skeleton, cfg["rate"]).canonical, v.canonical,
                                 pred_rest, canonical_rest(v.truth.skeleton), cfg["heading_alignment"]) for v in va]
                    rms.append(np.mean([x["rms_cm"] for x in s]))
                    jit.append(np.mean([x["jitter_ratio"] for x in s]))
                results[(m["name"], meth, c)] = (float(np.mean(rms)), float(np.mean(jit)))
    for name, meth in dict.fromkeys((n, me) for n, me, _ in results):
        ref = results[(name, meth, None)][0]
        for c in cutoffs:
            rms, jit = results[(name, meth, c)]
            lines.append(f"| {name} | {meth} | {'none' if c is None else f'{c:g} Hz'} | {rms:.3f} | "
                         f"{100 * (rms / ref - 1):+.1f} % | {jit:.2f} |")
    write_results("pose_cutoff_validate.md", lines)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
