"""Table 5.2 as CSV and Markdown, plus the margins the report quotes."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from .protocol import COLUMNS, THESIS_FORM

__all__ = ["write_csv", "write_markdown", "margins", "BASELINE_NAMES", "THESIS_BASELINE_NAMES", "margin_interval",
           "write_selection", "seed_spread", "category_rows", "category_table", "write_categories"]

BASELINE_NAMES = ("knn", "pca", "lda", "polynomial")
# the same methods as thesis §4 defines them, none of ours's add-ons (protocol.thesis_form)
THESIS_BASELINE_NAMES = tuple(f"{b}{THESIS_FORM}" for b in BASELINE_NAMES)
# Block bootstrap of a margin: 1 s blocks at 60 fps (consecutive frames' errors are far from independent),
# 2000 resamples, a fixed seed so a table is reproduced exactly
MARGIN_BLOCK_FRAMES = 60
MARGIN_RESAMPLES = 2000


def _fmt(v, digits=3):
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if math.isinf(v) else f"{v:.{digits}f}")
    return str(v)


def write_csv(results, path) -> Path:
    """``motion,method,rms_cm,rms_heading_free_cm,mpjpe_cm,jitter_ratio,time_s,frames``, one row per motion and method."""
    path = Path(path)
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for res in results:
            for r in res.rows:
                w.writerow([_fmt(v, 4) if isinstance(v, float) else v for v in (getattr(r, c) for c in COLUMNS)])
    return path


def margin_interval(ours: np.ndarray, base: np.ndarray, block: int = MARGIN_BLOCK_FRAMES,
                    resamples: int = MARGIN_RESAMPLES, level: float = 0.95, seed: int = 0,
                    min_blocks: int = 8) -> tuple[float, float]:
    """Bootstrap interval of the margin (mean(base) − mean(ours)) / mean(base) over a take's frames.

    A moving-block bootstrap: each resample is ⌈F / block⌉ blocks of ``block`` consecutive
    frames starting at random frames (with replacement), cut to F frames, the same frames for
    both methods (their errors are paired); the interval is the resampled margins' central
    ``level`` quantiles. It says how much the margin of one test take could move with another
    stretch of the same performance, not with another seed or trial. A take shorter than
    ``min_blocks`` blocks gets shorter blocks (F // min_blocks frames), so that a resample
    still mixes several stretches of it.

    Parameters
    ----------
    ours, base : ndarray of shape (F,)
        Per-frame errors of ours and of the baseline on the same test frames (cm).

    Returns
    -------
    (low, high) : float
        nan, nan for fewer than two frames.
    """
    ours, base = np.asarray(ours, float), np.asarray(base, float)
    if ours.shape != base.shape or ours.ndim != 1:
        raise ValueError(f"per-frame errors must be two (F,) arrays of one take, got {ours.shape} and {base.shape}")
    F = len(ours)
    if F < 2:
        return float("nan"), float("nan")
    block = max(1, min(int(block), F // min_blocks))
    n_blocks = -(-F // block)
    rng = np.random.default_rng(seed)
    starts = rng.integers(0, F - block + 1, size=(resamples, n_blocks))
    frames = (starts[:, :, None] + np.arange(block)).reshape(resamples, -1)[:, :F]
    o, b = ours[frames].mean(axis=1), base[frames].mean(axis=1)
    m = (b - o) / b
    tail = 100 * (1 - level) / 2
    lo, hi = np.percentile(m, [tail, 100 - tail])
    return float(lo), float(hi)


def margins(rows, baselines=BASELINE_NAMES) -> dict:
    """Per motion: ours, the best baseline and the oracle in both RMS columns, and the relative margins.

    ``baselines`` are the methods compared with (default the four as chosen; ``THESIS_BASELINE_NAMES``:
    each in the thesis's form).

    ``margin_vs_best_baseline`` is (best baseline − ours) / best baseline (positive:
    ours is better); ``margin_interval`` its 95 % block-bootstrap interval over the
    test frames (:func:`margin_interval`; rows with per-frame errors only);
    ``gap_to_oracle`` is (ours − oracle) / oracle.
    """
    out = {}
    by_motion = {}
    for r in rows:
        by_motion.setdefault(r.motion, {})[r.method] = r
    for motion, m in by_motion.items():
        if "ours" not in m:
            continue
        d = {}
        for col in ("rms_cm", "rms_heading_free_cm"):
            ours = getattr(m["ours"], col)
            base = {b: getattr(m[b], col) for b in baselines if b in m}
            best = min(base, key=base.get) if base else None
            e = {"ours": ours}
            if best:
                e.update(best_baseline=best, best_baseline_value=base[best],
                         margin_vs_best_baseline=(base[best] - ours) / base[best] if base[best] else float("nan"),
                         beats_all_baselines=all(ours < v for v in base.values()))
                po, pb = m["ours"].per_frame.get(col), m[best].per_frame.get(col)
                if po is not None and pb is not None and len(po) == len(pb):
                    e.update(margin_interval=margin_interval(po, pb))
            if "oracle" in m:
                o = getattr(m["oracle"], col)
                e.update(oracle=o, gap_to_oracle=(ours - o) / o if o else float("nan"))
            if "mean-pose" in m:
                e.update(below_mean_pose=ours < getattr(m["mean-pose"], col))
            d[col] = e
        out[motion] = d
    return out


def _interval(e: dict) -> str:
    lo, hi = e.get("margin_interval", (float("nan"), float("nan")))
    return "" if math.isnan(lo) else f"{100 * lo:+.1f} … {100 * hi:+.1f} %"


def write_markdown(results, path, command: str = "", config_source: str = "") -> Path:
    """``table.md``: Table 5.2 rows, margins vs the best baseline and the oracle, selection, categories."""
    path = Path(path)
    lines = ["# Table 5.2, held-out evaluation", ""]
    if command:
        lines += [f"Command: `{command}`", ""]
    if config_source:
        lines += [f"Config: `{config_source}`", ""]
    failed = [r for res in results for r in res.rows if _failed(r)]
    if any(":" not in r.method for r in failed):  # a chosen candidate: the table is incomplete, say so first
        lines += ["**Incomplete:** the chosen candidate of "
                  + "; ".join(f"{r.method} on {r.motion}" for r in failed if ":" not in r.method)
                  + " failed on the test (rows marked **FAILED**, reasons under Failures).", ""]
    lines += ["Errors in cm on canonical joints, root-relative, the reconstruction placed on the test body "
              "(RMS: thesis eq. 25; heading-free: after removing the facing-direction difference; MPJPE: "
              "mean per-joint distance). Jitter: mean |third difference| relative to the ground truth. "
              "time_s: decoding time of the whole test take.", ""]
    head = "| motion | method | RMS cm | heading-free RMS cm | MPJPE cm | jitter × | time s | frames | note |"
    lines += [head, "|" + "---|" * 9]
    all_rows = []
    for res in results:
        for r in res.rows:
            all_rows.append(r)
            bold = r.method == "ours"
            note = ("**FAILED** " + r.note.replace("FAILED", "").strip()).strip() if _failed(r) else r.note
            cells = [r.motion, f"**{r.method}**" if bold else r.method, _fmt(r.rms_cm), _fmt(r.rms_heading_free_cm),
                     _fmt(r.mpjpe_cm), _fmt(r.jitter_ratio, 2), _fmt(r.time_s, 2), str(r.frames), note]
            lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "## Ours against the best baseline and the oracle", "",
              "| motion | ours RMS | best baseline | its RMS | margin | 95 % interval | oracle RMS | gap to oracle | ours HF-RMS | best baseline HF | margin HF | 95 % interval HF | beats all (RMS, HF) | below mean-pose |",
              "|" + "---|" * 14]
    for motion, d in margins(all_rows).items():
        a, b = d["rms_cm"], d["rms_heading_free_cm"]
        lines.append("| " + " | ".join([
            motion, _fmt(a["ours"]), a.get("best_baseline", ""), _fmt(a.get("best_baseline_value", float("nan"))),
            f"{100 * a.get('margin_vs_best_baseline', float('nan')):+.1f} %", _interval(a),
            _fmt(a.get("oracle", float("nan"))),
            f"{100 * a.get('gap_to_oracle', float('nan')):+.1f} %", _fmt(b["ours"]),
            f"{b.get('best_baseline', '')} {_fmt(b.get('best_baseline_value', float('nan')))}",
            f"{100 * b.get('margin_vs_best_baseline', float('nan')):+.1f} %", _interval(b),
            f"{'yes' if a.get('beats_all_baselines') else 'no'}, {'yes' if b.get('beats_all_baselines') else 'no'}",
            "yes" if a.get("below_mean_pose") else "no"]) + " |")
    lines += ["", "Margin: (best baseline − ours) / best baseline, positive when ours is better; its 95 % interval "
              f"is a block bootstrap over the test frames ({MARGIN_BLOCK_FRAMES}-frame blocks, at least 8 per take, "
              f"{MARGIN_RESAMPLES} resamples; another stretch of the same take, not another seed or trial). "
              "Gap to oracle: (ours − oracle) / oracle.", ""]
    thesis = {mo: d for mo, d in margins(all_rows, THESIS_BASELINE_NAMES).items() if "best_baseline" in d["rms_cm"]}
    if thesis:
        lines += ["## Ours against the baselines in the thesis's form", "",
                  "Each baseline chosen the same way among its candidates as thesis §4 defines it alone (rows "
                  f"`<baseline>{THESIS_FORM}`: no heading leak, clips at the exemplar's speed, the 4-frame junction); "
                  "the table above offers them ours's add-ons too.", "",
                  "| motion | ours RMS | best thesis-form baseline | its RMS | margin | ours HF-RMS | its HF-RMS | margin HF | beats all (RMS, HF) |",
                  "|" + "---|" * 9]
        for motion, d in thesis.items():
            a, b = d["rms_cm"], d["rms_heading_free_cm"]
            lines.append("| " + " | ".join([
                motion, _fmt(a["ours"]), a["best_baseline"], _fmt(a["best_baseline_value"]),
                f"{100 * a['margin_vs_best_baseline']:+.1f} %", _fmt(b["ours"]),
                f"{b['best_baseline']} {_fmt(b['best_baseline_value'])}", f"{100 * b['margin_vs_best_baseline']:+.1f} %",
                f"{'yes' if a['beats_all_baselines'] else 'no'}, {'yes' if b['beats_all_baselines'] else 'no'}"]) + " |")
        lines.append("")
    lines += ["## Parameter choice (training data only)", ""]
    for res in results:
        sel = res.selection
        chosen = ", ".join(f"{k}: {v}" for k, v in sel["chosen"].items())
        scheme = sel.get("scheme", "per-model")
        how = f"{sel['how']}, {sel['folds']} folds, by {sel['metric']}, {scheme}"
        if scheme == "pooled":
            how += f" relative to {sel.get('pool_reference', 'mean-pose')}"
        if sel.get("min_category_accuracy") is not None:
            how += (f", category accuracy >= {100 * sel['min_category_accuracy']:.0f} % on validation: "
                    f"{sel.get('category_gate', '')}")
        lines.append(f"- **{res.motion}** ({how}): {chosen}")
        if "ours" in sel.get("scores", {}):
            sc = ", ".join(f"{k} {_fmt(v, 2)}" for k, v in sel["scores"]["ours"].items())
            lines.append(f"  - ours candidates, validation {sel['metric']}: {sc}")
        if scheme == "pooled" and "ours" in sel.get("pooled_scores", {}):
            sc = ", ".join(f"{k} {_fmt(v, 3)}" for k, v in sel["pooled_scores"]["ours"].items())
            lines.append(f"  - ours candidates, pooled score (mean over models of validation / reference): {sc}")
    notes = [n for res in results for n in res.notes]
    if failed or notes:
        lines += ["", "## Failures", "", "Methods that could not be fitted or decoded on a test (their rows are nan; "
                  "a candidate that was not chosen costs the table nothing):", ""] + [f"- {n}" for n in notes]
    table = category_table(results)
    if table:
        lines += ["", "## Mixed model: motion category of the best path", "",
                  "Share of test observations whose best Viterbi path is in a clip of the test's category "
                  "(target >= 95 %); validation: the same on the selection folds (training data). "
                  "<- marks the candidate chosen on training data.", ""] + table
    path.write_text("\n".join(lines) + "\n")
    return path


def _failed(row) -> bool:
    """Whether a row's method failed on its test (rows of older results have no flag: their note says so)."""
    return bool(getattr(row, "failed", False)) or row.note.endswith("FAILED")


def category_rows(results) -> list[dict]:
    """One dict per (model, test, candidate of ours) with a recorded category accuracy.

    Keys: ``model``, ``test``, ``variant``, ``chosen`` (bool), ``category_accuracy``
    (test share in [0, 1]), ``validation_category_accuracy`` (the selection
    folds' share, nan if not measured).
    """
    out = []
    for res in results:
        val = res.selection.get("validation_category_accuracy", {})
        best = res.selection.get("chosen", {}).get("ours")
        for (label, variant), acc in res.category_accuracy.items():
            out.append({"model": res.motion, "test": label, "variant": variant, "chosen": variant == best,
                        "category_accuracy": float(acc), "validation_category_accuracy": float(val.get(variant, float("nan")))})
    return out


def category_table(results) -> list[str]:
    """Markdown lines: candidates of ours × tests, test category accuracy, plus the validation figure."""
    rows = category_rows(results)
    if not rows:
        return []
    tests = list(dict.fromkeys(r["test"] for r in rows))
    variants = list(dict.fromkeys((r["model"], r["variant"]) for r in rows))
    by = {(r["model"], r["variant"], r["test"]): r for r in rows}
    lines = ["| variant | " + " | ".join(tests) + " | min | validation |", "|---|" + "---:|" * (len(tests) + 2)]
    for model, variant in variants:
        cells = [by.get((model, variant, t)) for t in tests]
        accs = [c["category_accuracy"] for c in cells if c]
        first = next(c for c in cells if c)
        name = f"ours:{variant}" + (" <-" if first["chosen"] else "")
        va = first["validation_category_accuracy"]
        lines.append("| " + " | ".join([name] + [f"{100 * c['category_accuracy']:.1f} %" if c else "" for c in cells]
                                       + [f"{100 * min(accs):.1f} %", "" if math.isnan(va) else f"{100 * va:.1f} %"]) + " |")
    return lines


def write_categories(results, path) -> Path | None:
    """``categories.csv``: ``model,test,variant,chosen,category_accuracy,validation_category_accuracy`` (shares)."""
    rows = category_rows(results)
    if not rows:
        return None
    path = Path(path)
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        for r in rows:
            w.writerow({k: (_fmt(v, 4) if isinstance(v, float) else v) for k, v in r.items()})
    return path


def write_selection(results, path) -> Path:
    """``selection.json``: how parameters were chosen and every candidate's validation score."""
    data = {res.motion: {**res.selection, "category_accuracy": {f"{k[0]} | ours:{k[1]}": v for k, v in res.category_accuracy.items()},
                         "train_frames": res.train_frames} for res in results}
    Path(path).write_text(json.dumps(data, indent=2, default=float))
    return Path(path)


def seed_spread(csv_paths, methods=("ours", "knn", "pca", "lda", "polynomial", "mean-pose", "oracle")) -> str:
    """Markdown table of mean ± standard deviation (and range) of both RMS columns over several runs' ``table.csv``.

    Parameters
    ----------
    csv_paths : list of path
        ``table.csv`` of runs that differ only in their seeds.
    """
    import numpy as np

    vals: dict = {}
    for p in csv_paths:
        with open(p, newline="") as f:
            for r in csv.DictReader(f):
                if r["method"] in methods:
                    vals.setdefault((r["motion"], r["method"]), []).append((float(r["rms_cm"]), float(r["rms_heading_free_cm"])))
    lines = [f"| motion | method | RMS cm, mean ± sd (min–max) over {len(csv_paths)} seed sets | heading-free RMS cm |",
             "|---|---|---|---|"]
    for (motion, method), v in vals.items():
        a = np.asarray(v)
        cells = [f"{a[:, c].mean():.2f} ± {a[:, c].std(ddof=1) if len(a) > 1 else 0.0:.2f} ({a[:, c].min():.2f}–{a[:, c].max():.2f})"
                 for c in (0, 1)]
        lines.append(f"| {motion} | {'**ours**' if method == 'ours' else method} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"
