"""How far below the whole-body retrieval floor could a retrieval go that picks each limb group on its own?

`python bench/limb_oracle.py SELECTION_JSON` scores, on every validation fold of the six single-motion
models (training data only: no test trial is read), the `oracle` reference row (per frame the nearest
training pose) against the same search done separately for the upper body (spine, chest, neck, head, arms)
and the lower body (hips, knees, ankles, toes), each group taking its root-relative positions from its own
nearest training frame (`sparsemocap.eval.methods.oracle_pose(groups=...)`), scored as the evaluation scores
(`protocol.score`: RMS by eq. 25 and heading-free, cm); ours as chosen (`selection.json`'s fold scores,
RMS) beside them. A floor, not a method: combining halves of two frames by position ignores that their
pelvis turns may differ. Writes bench/results/limb_oracle.md; docs/results.md, "What to try next", item 10.
"""
from __future__ import annotations

import sys

import numpy as np

from sparsemocap.eval import protocol as P
from sparsemocap.eval.config import load_eval_config
from sparsemocap.eval.methods import oracle_pose
from sparsemocap.motion import CANONICAL_NAMES
from sparsemocap.motion.retarget import canonical_rest

from _study import selection_arg, write_results

UPPER = ("spine", "chest", "neck", "head", "left_shoulder", "left_elbow", "left_wrist",
         "right_shoulder", "right_elbow", "right_wrist")


def groups() -> list[np.ndarray]:
    """(upper, lower) canonical joint indices; the root goes with the lower body (it is at 0 either way)."""
    upper = [i for i, n in enumerate(CANONICAL_NAMES) if n in UPPER]
    lower = [i for i, n in enumerate(CANONICAL_NAMES) if n not in UPPER]
    return [np.array(upper), np.array(lower)]


def main(argv) -> int:
    chosen = selection_arg(argv, "limb_oracle.py")
    if chosen is None:
        return 2
    cfg = load_eval_config()
    sh = cfg["heading_alignment"]
    lines = ["# Per-limb retrieval floor on the validation folds (training data only)", "",
             f"`python bench/limb_oracle.py {argv[0]}`: RMS / heading-free RMS (cm) of the whole-body oracle and "
             "of the oracle that picks the upper and lower body separately; ours as chosen (RMS, the fold score "
             "of `selection.json`).", "",
             "| model | fold | ours | oracle | per-limb oracle | per-limb vs oracle |", "|---|---|---:|---:|---:|---:|"]
    for m, train, folds in P.single_motion_validation_folds(cfg):
        sel = chosen[m["name"]]
        ours = sel["fold_scores"]["ours"][sel["chosen"]["ours"]]
        skeleton = P._ref_skeleton(train)
        pred_rest = canonical_rest(skeleton)
        idx = P._canon_idx(skeleton)
        for k, (tr, va) in enumerate(folds):
            canon = [t.take.positions[:, idx] for t in tr]
            whole, limb = [], []
            for v in va:
                rest = canonical_rest(v.truth.skeleton)
                for g, out in ((None, whole), (groups(), limb)):
                    s = P.score(oracle_pose(canon, v.canonical, pred_rest, rest, groups=g), v.canonical, pred_rest, rest, sh)
                    out.append((s["rms_cm"], s["rms_heading_free_cm"]))
            w, lb = np.mean(whole, axis=0), np.mean(limb, axis=0)
            lines.append(f"| {m['name']} | {P.fold_kind(va)} | {ours[k]:.3f} | {w[0]:.3f} / {w[1]:.3f} | "
                         f"{lb[0]:.3f} / {lb[1]:.3f} | {100 * (lb[0] - w[0]) / w[0]:+.0f} % |")
            print(lines[-1], flush=True)
    write_results("limb_oracle.md", lines)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
