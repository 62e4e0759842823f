"""The §3.4 weights of the feature space: would weighting the gyro block more help ours? Validation folds only.

`python bench/feature_weight_validate.py SELECTION_JSON [GYRO_WEIGHTS]` fits ours as chosen (`selection.json`)
with `gyro_weight` w ∈ GYRO_WEIGHTS (default 1,2,3,5; accel_weight 1) on every validation fold of the six
single-motion models (`protocol.single_motion_validation_folds`: training data only, no test trial read) and
scores each fold's validation takes by RMS (eq. 25, cm) as the evaluation does. In the feature space the
accelerometer block (m/s²) carries 5–10× the variance of the gyro block (rad/s) on these trials, so w = 1 lets
the accelerometer decide nearly every distance. Writes bench/results/feature_weight_validate.md;
docs/results.md, "What to try next", item 12.
"""
from __future__ import annotations

import sys

import numpy as np

from sparsemocap.eval import protocol as P
from sparsemocap.eval.config import load_eval_config
from sparsemocap.eval.methods import reconstruct_canonical
from sparsemocap.model.clips import make_clips
from sparsemocap.model.reduce import SensorPCA
from sparsemocap.motion.retarget import canonical_rest

from _study import ours_as_chosen, selection_arg, write_results


def main(argv) -> int:
    chosen = selection_arg(argv, "feature_weight_validate.py", "[1,2,3,5]")
    if chosen is None:
        return 2
    weights = [float(x) for x in (argv[1] if len(argv) > 1 else "1,2,3,5").split(",")]
    cfg = load_eval_config()
    sh, fps = cfg["heading_alignment"], cfg["rate"]
    lines = ["# Gyro weight of the feature space on the validation folds (training data only)", "",
             f"`python bench/feature_weight_validate.py {' '.join(argv)}`: ours as chosen with `gyro_weight` w; "
             "RMS (cm) per fold (its kind: time block, re-performance, held-out trial), the mean over the folds and "
             "its change against w = 1. Accel/gyro: the two blocks' total variance in the training take's feature "
             "space at w = 1.", "",
             "| model | accel/gyro variance | w | folds | mean | vs w = 1 |", "|---|---:|---:|---|---:|---:|"]
    ratios = {w: [] for w in weights}
    for m, train, folds in P.single_motion_validation_folds(cfg):
        params = ours_as_chosen(cfg, m, chosen)
        skeleton = P._ref_skeleton(train)
        pred_rest = canonical_rest(skeleton)
        length = params.get("length", 10)
        pca = SensorPCA(params.get("variance", 0.99)).fit(make_clips([t.take for t in train], length, params.get("hop")).sensors)
        share = pca.accel_explained_variance_.sum() / pca.gyro_explained_variance_.sum()
        base = None
        for w in weights:
            errs = []
            for tr, va in folds:
                est = P._fit("ours", {**params, "gyro_weight": w}, tr)
                errs.append(np.mean([P.score(reconstruct_canonical(est, v.sensors, skeleton, fps).canonical, v.canonical,
                                             pred_rest, canonical_rest(v.truth.skeleton), sh)["rms_cm"] for v in va]))
            mean = float(np.mean(errs))
            base = mean if base is None else base
            ratios[w].append(mean / base)
            kinds = " ".join(f"{P.fold_kind(va)} {e:.3f};" for (_, va), e in zip(folds, errs)).rstrip(";")
            lines.append(f"| {m['name']} | {share:.1f} | {w:g} | {kinds} | {mean:.3f} | {100 * (mean / base - 1):+.1f} % |")
            print(lines[-1], flush=True)
    lines += ["", "Mean over the six models of (mean fold RMS at w) / (at w = 1): "
              + ", ".join(f"w {w:g}: {np.mean(ratios[w]):.4f}" for w in weights)]
    write_results("feature_weight_validate.md", lines)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
