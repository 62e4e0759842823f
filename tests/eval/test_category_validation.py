"""The mixed model's validation category accuracy: which validation takes count, and how folds are averaged."""

from __future__ import annotations

import numpy as np
import pytest

from sparsemocap.eval.protocol import Validation, category_scored
from sparsemocap.eval.takes import EvalTake


def _take(frames=None):
    info = {"trial": "124_01", "seed": 3}
    if frames is not None:
        info["frames"] = list(frames)
    return EvalTake(take=None, truth=None, canonical=None, info=info)


def test_whole_takes_count_and_blocks_only_when_they_last_a_performance():
    assert category_scored(_take(), 60.0)                    # a re-performance or a held-out trial
    assert category_scored(_take((250, 500)), 60.0)          # a third of 02_08: 250 frames = 4.17 s
    assert category_scored(_take((0, 240)), 60.0)            # exactly 4 s
    assert not category_scored(_take((0, 239)), 60.0)
    assert not category_scored(_take((107, 214)), 60.0)      # a third of 124_01: 1.8 s, the wind-up alone
    assert category_scored(_take((0, 120)), 60.0, min_block_s=2.0)
    assert not category_scored(_take((0, 120)), 120.0, min_block_s=2.0)   # 1 s at 120 fps


def _mixed(err, acc):
    err = np.asarray(err, float)
    cands = {"ours": [(lab, "ours", {}) for lab in "ab"[: len(err)]]}
    return Validation("mixed", "test", err.shape[1], "rms_cm", cands, {"ours": err}, np.ones(err.shape[1]),
                      np.asarray(acc, float))


def test_category_scores_leave_out_folds_with_no_scored_take():
    # fold 1: only short blocks (nan for all); folds 2, 3 scored
    v = _mixed([[5.0, 6.0, 7.0], [5.5, 6.5, 7.5]], [[np.nan, 0.9, 1.0], [np.nan, 0.5, 1.0]])
    np.testing.assert_allclose(v.category_scores(), [0.95, 0.75])
    # fold 3 failed for candidate b: left out for both (as the errors are), fold 1 still has no scored take
    v = _mixed([[5.0, 6.0, 7.0], [5.5, 6.5, np.nan]], [[np.nan, 0.9, 1.0], [np.nan, 0.5, np.nan]])
    np.testing.assert_allclose(v.category_scores(), [0.9, 0.5])
    # no fold with a scored take: unknown, which the gate treats as failing
    v = _mixed([[5.0, 6.0]], [[np.nan, np.nan]])
    assert np.isnan(v.category_scores()).all()


def test_the_gate_sees_only_the_scored_folds():
    from sparsemocap.eval.protocol import choose
    # a has the lower error; on the short-block fold (nan) it would have scored 0.2, which no longer counts
    v = _mixed([[5.0, 6.0], [5.5, 6.5]], [[np.nan, 0.96], [np.nan, 0.97]])
    assert choose([v], "per-model", min_category_accuracy=0.95)[0][0]["ours"] == "a"
    v = _mixed([[5.0, 6.0], [5.5, 6.5]], [[np.nan, 0.90], [np.nan, 0.97]])
    assert choose([v], "per-model", min_category_accuracy=0.95)[0][0]["ours"] == "b"
    with pytest.raises(TypeError):
        category_scored(_take((0, 10)))                      # the rate is needed to turn frames into seconds
