"""The bootstrap interval of ours's margin over the best baseline (tables.margin_interval), and where it is shown."""

import numpy as np
import pytest

from sparsemocap.eval.protocol import MotionResult, Row
from sparsemocap.eval.tables import margin_interval, margins, write_markdown


def test_a_constant_difference_has_no_spread():
    # every frame: ours 2 cm, the baseline 2.5 cm -> every resample's margin is 0.5 / 2.5 = 0.2
    lo, hi = margin_interval(np.full(300, 2.0), np.full(300, 2.5))
    assert lo == pytest.approx(0.2) and hi == pytest.approx(0.2)


def test_independent_frames_give_the_normal_interval():
    """One-frame blocks on independent differences: margin = mean(d) / mu, sd = s / (sqrt(n) mu), 95 % at 1.96 sd."""
    rng = np.random.default_rng(1)
    n, mu, s = 4000, 10.0, 1.0
    base = np.full(n, mu)
    ours = base - rng.normal(0.3, s, n)  # ours better by 0.3 cm on average
    lo, hi = margin_interval(ours, base, block=1, resamples=4000)
    centre = (base.mean() - ours.mean()) / mu
    half = 1.96 * s / (np.sqrt(n) * mu)
    assert (lo + hi) / 2 == pytest.approx(centre, abs=0.15 * half)
    assert (hi - lo) / 2 == pytest.approx(half, rel=0.1)


def test_correlated_frames_widen_the_interval():
    """Errors that stay high or low for a second at a time: 1 s blocks see that, one-frame blocks do not."""
    rng = np.random.default_rng(2)
    n = 3000
    d = np.repeat(rng.normal(0.0, 1.0, n // 60), 60)  # constant within each 60-frame stretch
    base = np.full(n, 10.0)
    iid = margin_interval(base - d, base, block=1)
    blocks = margin_interval(base - d, base, block=60)
    assert (blocks[1] - blocks[0]) > 4 * (iid[1] - iid[0])  # about sqrt(60) = 7.7 times wider


def test_the_interval_is_reproducible_and_checks_its_input():
    a, b = np.linspace(1, 2, 200), np.linspace(1.1, 2.3, 200)
    assert margin_interval(a, b) == margin_interval(a, b)
    with pytest.raises(ValueError, match="two \\(F,\\) arrays of one take"):
        margin_interval(a, b[:-1])
    assert all(np.isnan(margin_interval(a[:1], b[:1])))


def test_the_table_shows_the_interval_of_the_best_baseline(tmp_path):
    n = 240
    frames = {"ours": np.full(n, 2.0), "knn": np.full(n, 2.5), "pca": np.full(n, 3.0)}
    rows = [Row("walking", m, float(v.mean()), float(v.mean()), 0.0, 1.0, 0.0, n, "",
                {"rms_cm": v, "rms_heading_free_cm": v}) for m, v in frames.items()]
    d = margins(rows)["walking"]["rms_cm"]
    assert d["best_baseline"] == "knn" and d["margin_interval"] == pytest.approx((0.2, 0.2))
    result = MotionResult("walking", rows, {"chosen": {}, "how": "stub", "folds": 1, "metric": "rms_cm"})
    text = write_markdown([result], tmp_path / "table.md").read_text()
    assert "| walking | 2.000 | knn | 2.500 | +20.0 % | +20.0 … +20.0 % |" in text


def test_a_short_take_gets_shorter_blocks():
    """71 frames (the running test): 60-frame blocks would resample one or two stretches; 8-frame ones mix nine."""
    rng = np.random.default_rng(3)
    base = np.full(71, 5.0)
    ours = base - rng.normal(0.1, 0.5, 71)
    assert margin_interval(ours, base) == margin_interval(ours, base, block=71 // 8)
    assert margin_interval(ours, base) != margin_interval(ours, base, min_blocks=1)
