"""Selection folds on training data (protocol._folds), with stub takes: only lengths matter."""

import pytest

from sparsemocap.eval import protocol


class _Take:
    def __init__(self, n, name="t"):
        self.n_frames = n
        self.name = name
        self.take = self


def _stub_slice(t, a, z):
    return _Take(z - a, f"{t.name}[{a}:{z}]")


@pytest.fixture
def stub_slices(monkeypatch):
    monkeypatch.setattr(protocol, "slice_take", _stub_slice)


def test_time_blocks(stub_slices):
    train, val = [_Take(300, "train")], [_Take(300, "val")]
    folds, how = protocol._folds(train, val, 3, True, reperformed=lambda: ["re-performed"])
    assert how == "3 time blocks" and len(folds) == 3
    # fold b validates on block b of the validation take and trains on the other two of the training take
    assert [v.name for _, v0 in folds for v in v0] == ["val[0:100]", "val[100:200]", "val[200:300]"]
    assert [t.name for t in folds[0][0]] == ["train[100:200]", "train[200:300]"]


def test_blocks_plus_a_reperformance_fold(stub_slices):
    train, val = [_Take(300, "train")], [_Take(300, "val")]
    folds, how = protocol._folds(train, val, 3, True, reperformed=lambda: ["re-performed"], mode="blocks+reperformance")
    assert len(folds) == 4 and folds[-1] == (train, ["re-performed"])
    assert folds[0][1][0].name == "val[0:100]"
    assert how == "3 time blocks + a re-performance of the training trial"


def test_reperformance_only(stub_slices):
    train, val = [_Take(300, "train")], [_Take(300, "val")]
    folds, how = protocol._folds(train, val, 3, True, reperformed=lambda: ["re-performed"], mode="reperformance")
    assert folds == [(train, ["re-performed"])] and how == "re-performance of the training trial"


def test_too_short_for_blocks_falls_back_to_the_reperformance(stub_slices):
    # 80 frames: two blocks of 26-27 frames train a fold = 8 clips of 10 frames at hop 5 < 20
    short = [_Take(80, "short")]
    for mode in protocol.SINGLE_TRIAL_FOLDS:
        folds, how = protocol._folds(short, short, 3, True, reperformed=lambda: ["re-performed"], mode=mode)
        assert folds == [(short, ["re-performed"])] and how.startswith("re-performance"), mode


def test_two_trials_of_one_category_leave_one_out_whatever_the_mode(stub_slices):
    train = [_Take(300, "a"), _Take(300, "b")]
    val = [_Take(300, "va"), _Take(300, "vb")]
    for mode in protocol.SINGLE_TRIAL_FOLDS:
        folds, how = protocol._folds(train, val, 3, True, reperformed=lambda: ["re-performed"], mode=mode)
        assert how == "leave-one-trial-out"
        assert [([t.name for t in tr], [v.name for v in va]) for tr, va in folds] == [(["b"], ["va"]), (["a"], ["vb"])]


def test_unknown_mode_is_refused():
    with pytest.raises(ValueError, match=r"selection.single_trial must be one of blocks, blocks\+reperformance, "
                                         r"reperformance, got 'loo'"):
        protocol._folds([_Take(300)], [_Take(300)], 3, True, mode="loo")


def test_fold_kinds_name_what_each_fold_validates_on(shared_data):
    """selection.json's fold_kinds: real takes through _folds (slice_take marks blocks, the warp re-performances)."""
    from sparsemocap.eval.takes import make_take

    def take(seed, **kw):
        return make_take("02_01", category="walking", seed=seed, data_root=shared_data, **kw)  # whole: 3 blocks fit

    train, val = take(1), take(3)
    again = take(53, warp={"tempo": [0.85, 1.15], "period_s": [1.5, 4.0]})
    folds, _ = protocol._folds([train], [val], 3, True, reperformed=lambda: [again], mode="blocks+reperformance")
    assert [protocol.fold_kind(va) for _, va in folds] == ["time block"] * 3 + ["re-performance"]
    folds, how = protocol._folds([train, take(2)], [val, take(4)], 3, True)
    assert how == "leave-one-trial-out" and [protocol.fold_kind(va) for _, va in folds] == ["held-out trial"] * 2
