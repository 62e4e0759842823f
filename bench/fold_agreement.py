"""Which validation folds predict the test? Rank agreement between a fold's errors and the test's, over candidates.

`python bench/fold_agreement.py RESULTS_DIR` reads an evaluation's `selection.json` (per-fold
validation errors of every candidate, training data only) and `table.csv` (each candidate's test
error) and writes `bench/results/fold_agreement.md`: for every model and test row, the Spearman
rank correlation between ours's candidates' validation error on each fold and their test RMS
(the baselines have a test row for their chosen candidate only) (1: the fold orders the candidates as the test does; 0: no relation), and the
same for each model's mean over its folds (what selection used). This reads test figures, so it
is an analysis of a finished evaluation, never an input to a choice.

    python bench/fold_agreement.py /tmp/s5/eval3 [--out bench/results/fold_agreement.md]
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr


def read_test_errors(table_csv: Path) -> dict:
    """(test row, method label) -> RMS cm; ours's candidates are the rows ``ours:<label>``."""
    with open(table_csv, newline="") as f:
        return {(r["motion"], r["method"]): float(r["rms_cm"]) for r in csv.DictReader(f)}


def rows_of_model(model: str, rows: dict) -> list[str]:
    """The test rows of a model: itself, or the mixed model's ``<model>: <motion>`` rows."""
    return [m for m in dict.fromkeys(k[0] for k in rows) if m == model or m.startswith(f"{model}: ")]


def agreement(fold_scores: dict, test: dict, row: str, method: str) -> tuple[list[float], float, int]:
    """Per-fold and mean-of-folds Spearman ρ between ``method``'s candidates' validation and test errors, and n."""
    labels = [lab for lab in fold_scores if (row, f"{method}:{lab}") in test]
    if len(labels) < 3:
        return [], float("nan"), len(labels)
    errs = np.array([[np.nan if x is None else x for x in fold_scores[lab]] for lab in labels], float)
    t = np.array([test[(row, f"{method}:{lab}")] for lab in labels])
    ok = np.isfinite(errs).all(axis=1)
    errs, t = errs[ok], t[ok]
    per_fold = [float(spearmanr(errs[:, f], t).correlation) for f in range(errs.shape[1])]
    return per_fold, float(spearmanr(errs.mean(axis=1), t).correlation), len(t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path, help="an evaluation's output folder (selection.json, table.csv)")
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "fold_agreement.md")
    args = ap.parse_args()
    selection = json.loads((args.results / "selection.json").read_text())
    test = read_test_errors(args.results / "table.csv")
    lines = ["# Which validation folds predict the test", "",
             f"`python bench/fold_agreement.py {args.results}`", "",
             "Spearman ρ between ours's candidates' validation RMS on each fold (training data only) and their "
             "test RMS; `mean` is the mean over the model's folds, which selection used. n: candidates.", "",
             "| model | test row | n | ρ per fold (kind) | ρ of the mean |", "|---|---|---:|---|---:|"]
    by_kind: dict = {}
    for model, rec in selection.items():
        kinds = rec.get("fold_kinds")
        scores = rec.get("fold_scores", {}).get("ours")
        if not kinds or not scores:
            raise SystemExit(f"{args.results / 'selection.json'}: model {model!r} has no fold_kinds / fold_scores "
                             "(an evaluation from before they were recorded: run `sparsemocap eval` again)")
        for row in rows_of_model(model, test):
            per_fold, mean, n = agreement(scores, test, row, "ours")
            if not per_fold:
                continue
            for k, r in zip(kinds, per_fold):
                by_kind.setdefault(k, []).append(r)
            cells = ", ".join(f"{r:+.2f} ({k})" for k, r in zip(kinds, per_fold))
            lines.append(f"| {model} | {row} | {n} | {cells} | {mean:+.2f} |")
    lines += ["", "| fold kind | folds | mean ρ | min | max |", "|---|---:|---:|---:|---:|"]
    for k, rs in by_kind.items():
        lines.append(f"| {k} | {len(rs)} | {np.mean(rs):+.2f} | {min(rs):+.2f} | {max(rs):+.2f} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
