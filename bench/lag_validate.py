"""Would a decision one or two hops late (fixed-lag smoothing) pick better clips? Validation folds only.

`python bench/lag_validate.py SELECTION_JSON` decodes every validation fold of the six single-motion
models with ours as the evaluation chose it (the `selection.json` of a `sparsemocap eval` run, which
records that choice) and scores, per observation, the
clip of the state the best path ends in (lag 0, what is played) against the state one or two steps back on
the best path of the next observations (lag 1, 2): that clip's last hop frames against the truth,
heading-free RMS, no blending or alignment. Training data only: no test trial is read.
Writes bench/results/lag_validate.md; docs/results.md, "What to try next", item 8.
"""
from __future__ import annotations

import sys

import numpy as np

from sparsemocap.eval import metrics
from sparsemocap.eval import protocol as P
from sparsemocap.eval.config import load_eval_config
from sparsemocap.model.pipeline import run_stream
from sparsemocap.motion import canonical_indices

from _study import ours_as_chosen, selection_arg, write_results

LAGS = (0, 1, 2)


class BestPathRecorder:
    """A decoder wrapper keeping the best path's states after every observation."""

    def __init__(self, decoder):
        self.decoder, self.paths = decoder, []

    def reset(self):
        self.paths = []
        self.decoder.reset()

    def push(self, window, prefix=False):
        out = self.decoder.push(window, prefix=prefix)
        p = self.decoder.last_paths
        self.paths.append(None if p is None else p.path_states[0].copy())
        return out

    def flush(self):
        return self.decoder.flush()

    def hold(self, n_frames=None):
        return self.decoder.hold(n_frames)


def lagged_errors(model, take, canon_idx) -> dict[int, float]:
    """Mean heading-free RMS (cm) of the best path's clip at each lag over one validation take."""
    D, hop = model.length, model.hop_
    clip_pos = model.clips_.positions[:, :, canon_idx]
    rec = BestPathRecorder(model.decoder())
    run_stream(rec, take.sensors, D, hop)
    out = {}
    for lag in LAGS:
        errs = []
        for i in range(2, len(rec.paths) - max(LAGS)):  # the same windows for every lag
            path = rec.paths[i + lag]
            a = hop * i + D - hop
            if path is None or len(path) <= lag or a + hop > len(take.canonical):
                continue
            pred = clip_pos[model.graph_.nodes_[path[-1 - lag]], D - hop:]
            errs.append(metrics.rms_heading_free_per_frame_cm(pred, take.canonical[a:a + hop], root=0).mean())
        out[lag] = float(np.mean(errs))
    return out


def main(argv) -> int:
    chosen = selection_arg(argv, "lag_validate.py")
    if chosen is None:
        return 2
    cfg = load_eval_config()
    lines = ["# Fixed-lag decision on the validation folds (training data only)", "",
             f"`python bench/lag_validate.py {argv[0]}`: heading-free RMS (cm) of the best path's clip, last hop "
             "frames, at lag 0 (played now), 1 and 2 observations; per fold.", "",
             "| model | fold | " + " | ".join(f"lag {k}" for k in LAGS) + " |", "|---|---|" + "---:|" * len(LAGS)]
    for m, train, folds in P.single_motion_validation_folds(cfg):
        params = ours_as_chosen(cfg, m, chosen)
        idx = canonical_indices(P._ref_skeleton(train))
        for tr, va in folds:
            model = P._fit("ours", params, tr)
            errs = [lagged_errors(model, v, idx) for v in va]
            mean = {k: np.mean([e[k] for e in errs]) for k in LAGS}
            lines.append(f"| {m['name']} | {P.fold_kind(va)} | " + " | ".join(f"{mean[k]:.3f}" for k in LAGS) + " |")
            print(lines[-1], flush=True)
    write_results("lag_validate.md", lines)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
