"""What does the HMM's lattice add to nearest-template retrieval? A validation-only study (training data only).

`python bench/lattice_validate.py SELECTION_JSON` fits ours as the evaluation chose it (the run's
`selection.json`) on every validation fold of the six single-motion models
(`protocol.single_motion_validation_folds`: no test trial is read) and measures two things:

1. **How often the lattice overrides the emission.** Per observation, the clip ours plays (the best
   decision's heaviest path; with `decision_lag` the decision made one observation later) against the
   state whose template is nearest the observation's features (the emission's own choice, what a
   retrieval without a lattice would take): the share of observations where they differ, and on those
   observations the heading-free RMS of each clip's last hop frames against the truth (as
   `bench/lag_validate.py` scores a clip: no blending or alignment).
2. **What the lattice's parameters change**: the pooled validation score (the selection's: mean over the
   six models of RMS / that model's mean-pose validation RMS, `reference_cm` in selection.json) with the
   Viterbi window m, the jump probability ε, the emission width σ (`feature_scale`) and the kept paths v
   varied one at a time around the choice, and without the lag; beside the pooled scores that
   `selection.json` records for the baselines as chosen.

Writes bench/results/lattice_validate.md; docs/results.md, "What to try next", item 14.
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

# one parameter at a time around the choice (its own value is the first row)
VARIATIONS = ([("window", m) for m in (2, 5, 8)] + [("transition_jump", e) for e in (0.1, 0.9)]
              + [("feature_scale", s) for s in (0.35, 0.7, 1.0)] + [("n_paths", v) for v in (1, 5)]
              + [("decision_lag", 0)])


class PlayedRecorder:
    """A decoder wrapper keeping each pushed window's features and, in the same order, each played decision's
    heaviest state (decisions come out first in, first out, so the k-th played is the k-th pushed)."""

    def __init__(self, decoder):
        self.decoder, self.features, self.played = decoder, [], []

    def reset(self):
        self.features, self.played = [], []
        self.decoder.reset()

    def _record(self, out):
        for p in self.decoder.last_played:
            self.played.append(int(p.states[int(np.argmax(p.weights))]))
        return out

    def push(self, window, prefix=False):
        self.features.append(self.decoder.model._features_one(np.asarray(window, float)))
        return self._record(self.decoder.push(window, prefix=prefix))

    def flush(self):
        return self._record(self.decoder.flush())

    def hold(self, n_frames=None):
        return self.decoder.hold(n_frames)


def overrides(model, take, canon_idx) -> tuple[int, int, list, list]:
    """(observations, overridden, played-clip RMS, nearest-template-clip RMS on the overridden ones) of one take."""
    D, hop = model.length, model.hop_
    clip_pos = model.clips_.positions[:, :, canon_idx]
    templates = model.hmm_.templates_[:, 0]  # (n, r): each state's own window (no history stacked)
    rec = PlayedRecorder(model.decoder())
    run_stream(rec, take.sensors, D, hop)
    n, k, played_err, nearest_err = 0, 0, [], []
    for i, (f, s) in enumerate(zip(rec.features, rec.played)):
        a = hop * i + D - hop
        if i == 0 or a + hop > len(take.canonical):
            continue
        nearest = int(np.argmin(((templates - f) ** 2).sum(axis=1)))
        n += 1
        if nearest == s:
            continue
        k += 1
        truth = take.canonical[a:a + hop]
        for state, errs in ((s, played_err), (nearest, nearest_err)):
            pred = clip_pos[model.graph_.nodes_[state], D - hop:]
            errs.append(metrics.rms_heading_free_per_frame_cm(pred, truth, root=0).mean())
    return n, k, played_err, nearest_err


def main(argv) -> int:
    chosen = selection_arg(argv, "lattice_validate.py")
    if chosen is None:
        return 2
    cfg = load_eval_config()
    over = ["# What the lattice adds on the validation folds (training data only)", "",
            f"`python bench/lattice_validate.py {argv[0]}`, ours as chosen.", "",
            "## 1. Observations whose played clip is not the nearest template's", "",
            "Share of observations (after the first) where the played decision's heaviest state is not the state "
            "whose template is nearest the observation's features; on those, heading-free RMS (cm) of each "
            "clip's last hop frames against the truth, mean over the overridden observations.", "",
            "| model | fold | observations | overridden | played clip | nearest template's clip |",
            "|---|---|---:|---:|---:|---:|"]
    labels = ["as chosen"] + [f"{k} {v}" for k, v in VARIATIONS]
    pooled = {lab: [] for lab in labels}
    for m, train, folds in P.single_motion_validation_folds(cfg):
        params = ours_as_chosen(cfg, m, chosen)
        idx = canonical_indices(P._ref_skeleton(train))
        for tr, va in folds:
            model = P._fit("ours", params, tr)
            n, k, pe, ne = zip(*[overrides(model, v, idx) for v in va])
            n, k = sum(n), sum(k)
            pe, ne = [e for es in pe for e in es], [e for es in ne for e in es]
            over.append(f"| {m['name']} | {P.fold_kind(va)} | {n} | " + (f"{k / n:.1%}" if n else "—") + " | "
                        + (f"{np.mean(pe):.3f} | {np.mean(ne):.3f} |" if k else "— | — |"))
            print(over[-1], flush=True)
        # scored as the selection scores a candidate (protocol._fold_errors: mean validation RMS per fold)
        changes = [{}] + [{k: v} for k, v in VARIATIONS]
        cands = [(lab, "ours", {**params, **change}) for lab, change in zip(labels, changes)]
        err, _ = P._fold_errors(cands, folds, P._ref_skeleton(train), cfg["rate"], cfg["selection"]["metric"],
                                lambda msg: print(msg, file=sys.stderr), m["name"], cfg["heading_alignment"])
        for lab, e in zip(labels, err.mean(axis=1) / chosen[m["name"]]["reference_cm"]["ours"]):
            pooled[lab].append(e)
        print(f"{m['name']}: lattice variations scored", file=sys.stderr, flush=True)
    table = ["", "## 2. Pooled validation score with one lattice parameter changed", "",
             "Mean over the six models of validation RMS / the model's mean-pose validation RMS (the pooled "
             "selection's score; lower is better). The baselines' rows are their choices' pooled scores as "
             "`selection.json` records them.", "", "| ours | pooled |", "|---|---:|"]
    table += [f"| {lab} | {np.mean(v):.4f} |" for lab, v in pooled.items()]
    walking = chosen[next(iter(chosen))]
    for b in ("knn", "pca", "lda", "polynomial"):
        if b in walking.get("pooled_scores", {}):
            table.append(f"| (baseline {b} as chosen) | {walking['pooled_scores'][b][walking['chosen'][b]]:.4f} |")
    write_results("lattice_validate.md", over + table)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
