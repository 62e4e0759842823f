"""What the validation-only studies in bench/ share: their one argument, ours as chosen, their results file.

Each study reads a run's ``selection.json`` (what the evaluation chose on training data), works on the
validation folds of :func:`sparsemocap.eval.protocol.single_motion_validation_folds` only, and writes a
Markdown table to ``bench/results/``.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from sparsemocap.eval import protocol as P


def selection_arg(argv, script: str, extra: str = "") -> dict | None:
    """The ``selection.json`` named by ``argv[0]``, or None after printing the usage line."""
    if not argv:
        print(f"usage: python bench/{script} RESULTS/selection.json{(' ' + extra) if extra else ''}", file=sys.stderr)
        return None
    return json.loads(Path(argv[0]).read_text())


def ours_as_chosen(cfg: dict, motion: dict, selection: dict) -> dict:
    """The parameters of the candidate of ours that ``selection`` chose for single-motion model ``motion``."""
    label = selection[motion["name"]]["chosen"]["ours"]
    return next(p for c, _, p in P.candidates(cfg, motion["params"])["ours"] if c == label)


def write_results(name: str, lines: list[str]) -> Path:
    """``bench/results/<name>``: the study's lines, one per line."""
    out = Path(__file__).resolve().parent / "results" / name
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}", file=sys.stderr)
    return out
