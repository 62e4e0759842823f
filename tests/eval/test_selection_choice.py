"""Choosing among candidates on validation scores: pooled over models, gated by category accuracy.

Every expected choice is worked out by hand in the comments.
"""

import math

import numpy as np
import pytest

from sparsemocap.eval.config import ConfigError, load_eval_config
from sparsemocap.eval.protocol import MotionResult, Validation, choose, gated_choice, pooled_choice
from sparsemocap.eval.tables import category_rows, category_table


def test_pooled_choice_averages_relative_errors():
    # model A: errors 1.0, 1.1, 3.0 (reference 2); model B: 5.0, 4.0, 4.1 (reference 8).
    # Alone, A would take candidate 0 and B candidate 1. Relative: c0 (0.5 + 0.625)/2 = 0.5625,
    # c1 (0.55 + 0.5)/2 = 0.525, c2 (1.5 + 0.5125)/2 = 1.00625 -> candidate 1 for both.
    best, s = pooled_choice(np.array([[1.0, 1.1, 3.0], [5.0, 4.0, 4.1]]), np.array([2.0, 8.0]))
    assert best == 1
    np.testing.assert_allclose(s, [0.5625, 0.525, 1.00625])


def test_the_reference_keeps_a_large_error_scale_from_dominating():
    # A (reference 1): 0.5, 0.8; B (reference 10): 9.0, 8.5.
    # raw means: 4.75, 4.65 -> candidate 1 (B's 0.5 cm decides); relative: 0.70, 0.825 -> candidate 0
    E = np.array([[0.5, 0.8], [9.0, 8.5]])
    assert pooled_choice(E)[0] == 1
    assert pooled_choice(E, np.array([1.0, 10.0]))[0] == 0


def test_a_candidate_not_scored_on_every_model_is_not_eligible():
    best, s = pooled_choice(np.array([[0.1, 1.0], [np.nan, 1.0]]))
    assert best == 1 and math.isnan(s[0]) and s[1] == 1.0
    assert pooled_choice(np.array([[np.nan], [1.0]]))[0] == -1


def test_pooled_choice_refuses_bad_references():
    with pytest.raises(ValueError, match=r"reference must have shape \(2,\) \(one per model\), got \(3,\)"):
        pooled_choice(np.ones((2, 3)), np.ones(3))
    with pytest.raises(ValueError, match=r"reference errors must be finite and > 0, got \[1.0, 0.0\]"):
        pooled_choice(np.ones((2, 3)), np.array([1.0, 0.0]))


def test_gated_choice():
    err = np.array([1.0, 2.0, 3.0, 0.5])
    acc = np.array([0.90, 0.96, 0.99, np.nan])
    # gate 0.95: candidates 1 and 2 pass (3's accuracy is unknown), the lower error of the two is 1
    best, ok = gated_choice(err, acc, 0.95)
    assert best == 1 and ok.tolist() == [False, True, True, False]
    # nobody reaches 0.995: the highest accuracy (candidate 2) is what is left
    assert gated_choice(err, acc, 0.995)[0] == 2
    # ... unless a tolerance lets in those within 0.05 of it (0.96 and 0.99; 0.90 is 0.09 below): 1 has the lower error
    best, ok = gated_choice(err, acc, 0.995, tolerance=0.05)
    assert best == 1 and ok.tolist() == [False, True, True, False]
    # the tolerance only acts when nobody reaches the gate
    assert gated_choice(err, acc, 0.98, tolerance=0.05)[0] == 2
    # no gate: the lowest error, accuracy ignored
    assert gated_choice(err, acc, None)[0] == 3


def _validation(name, errors, mean_pose, acc=None, labels=("a", "b")):
    cands = {"ours": [(lab, "ours", {}) for lab in labels], "knn": [("k=1", "knn", {}), ("k=5", "knn", {})],
             "pca": [("default", "pca", {})]}
    return Validation(name, "stub", len(mean_pose), "rms_cm", cands, errors, np.asarray(mean_pose, float),
                      None if acc is None else np.asarray(acc, float))


def test_choose_per_model_and_pooled():
    # walking: ours a 2.0, b 2.2 (mean-pose 8); knn 3.0, 2.0.   sword: ours a 10.0, b 9.0 (mean-pose 10); knn 9.0, 9.5
    walk = _validation("walking", {"ours": np.array([[2.0], [2.2]]), "knn": np.array([[3.0], [2.0]])}, [8.0])
    sword = _validation("sword", {"ours": np.array([[10.0], [9.0]]), "knn": np.array([[9.0], [9.5]])}, [10.0])
    chosen, _ = choose([walk, sword], "per-model")
    assert [c["ours"] for c in chosen] == ["a", "b"] and [c["knn"] for c in chosen] == ["k=5", "k=1"]
    assert [c["pca"] for c in chosen] == ["default", "default"]  # one candidate: nothing to choose
    # pooled, relative to mean-pose: ours a (0.25 + 1.0)/2 = 0.625, b (0.275 + 0.9)/2 = 0.5875 -> b;
    # knn k=1 (0.375 + 0.9)/2 = 0.6375, k=5 (0.25 + 0.95)/2 = 0.6 -> k=5
    chosen, basis = choose([walk, sword], "pooled", "mean-pose")
    assert [c["ours"] for c in chosen] == ["b", "b"] and [c["knn"] for c in chosen] == ["k=5", "k=5"]
    assert basis[0]["ours"] == pytest.approx({"a": 0.625, "b": 0.5875})
    # pooled in raw cm: ours a 6.0, b 5.6 -> b; knn 6.0, 5.75 -> k=5
    chosen, _ = choose([walk, sword], "pooled", "none")
    assert chosen[0]["ours"] == "b" and chosen[1]["knn"] == "k=5"
    # relative to each model's best baseline validation error (walking 2.0, sword 9.0):
    # ours a (1.0 + 1.111)/2 = 1.056, b (1.1 + 1.0)/2 = 1.05 -> b
    chosen, basis = choose([walk, sword], "pooled", "best-baseline")
    assert chosen[0]["ours"] == "b" and basis[0]["ours"]["a"] == pytest.approx((1.0 + 10 / 9) / 2)


def test_each_baseline_is_also_chosen_among_its_thesis_form_candidates():
    # knn candidates: k=1 (thesis form), k=3 (thesis form), k=1 with a heading leak, k=1 with aligned playback.
    # walking errors 3.0, 2.8, 2.0, 1.9 (mean-pose 8); sword 9.0, 9.4, 8.0, 8.5 (mean-pose 10).
    # per model: knn takes the add-on it validates best (walking aligned 1.9, sword leak 8.0), knn:thesis the
    # better of the two plain ones (walking k=3 2.8, sword k=1 9.0).
    # pooled over thesis form: k=1 (0.375 + 0.9)/2 = 0.6375, k=3 (0.35 + 0.94)/2 = 0.645 -> k=1
    knn = [("k=1", "knn", {"k": 1}), ("k=3", "knn", {"k": 3}), ("k=1,tau=1", "knn", {"k": 1, "heading_tau": 1.0}),
           ("k=1,aligned", "knn", {"k": 1, "playback": "aligned", "transition_frames": 8})]

    def val(name, err, mp):
        return Validation(name, "stub", 1, "rms_cm", {"ours": [("a", "ours", {})], "knn": knn},
                          {"knn": np.array(err, float)[:, None]}, np.array([mp], float))

    walk, sword = val("walking", [3.0, 2.8, 2.0, 1.9], 8.0), val("sword", [9.0, 9.4, 8.0, 8.5], 10.0)
    chosen, basis = choose([walk, sword], "per-model")
    assert [c["knn"] for c in chosen] == ["k=1,aligned", "k=1,tau=1"]
    assert [c["knn:thesis"] for c in chosen] == ["k=3", "k=1"]
    assert set(basis[0]["knn:thesis"]) == {"k=1", "k=3"}
    chosen, basis = choose([walk, sword], "pooled", "mean-pose")
    assert [c["knn:thesis"] for c in chosen] == ["k=1", "k=1"]
    assert basis[0]["knn:thesis"] == pytest.approx({"k=1": 0.6375, "k=3": 0.645})
    # ours has no thesis-form twin; a baseline without a thesis-form candidate gets no such row
    assert "ours:thesis" not in chosen[0]
    plain = [c for c in knn if "tau" in c[0] or "aligned" in c[0]]
    v = Validation("walking", "stub", 1, "rms_cm", {"knn": plain}, {"knn": np.array([[2.0], [1.9]])}, np.array([8.0]))
    assert "knn:thesis" not in choose([v], "per-model")[0][0]


def test_a_fold_some_candidate_failed_on_is_left_out_for_all_and_for_the_reference():
    # fold 2 failed for candidate a: both candidates and the mean-pose reference use fold 1 only
    v = _validation("walking", {"ours": np.array([[2.0, np.nan], [3.0, 1.0]])}, [4.0, 100.0])
    np.testing.assert_allclose(v.scores("ours"), [2.0, 3.0])
    assert v.reference("ours") == 4.0


def test_choose_gates_the_mixed_model_by_validation_category_accuracy():
    # a: error 7.3, accuracy 0.60; b: 7.85, 0.97 (folds: (0.96 + 0.98)/2)
    mixed = _validation("mixed", {"ours": np.array([[7.2, 7.4], [7.8, 7.9]])}, [11.0, 11.0],
                        acc=[[0.5, 0.7], [0.96, 0.98]])
    assert choose([mixed], "per-model")[0][0]["ours"] == "a"
    assert choose([mixed], "per-model", min_category_accuracy=0.95)[0][0]["ours"] == "b"
    # gate 0.98: nobody reaches it; within 0.5 of the best (0.97) both are eligible and a's error wins
    assert choose([mixed], "per-model", min_category_accuracy=0.98, category_tolerance=0.5)[0][0]["ours"] == "a"


def test_choose_refuses_unknown_scheme_and_reference():
    v = _validation("w", {"ours": np.ones((2, 1))}, [1.0])
    with pytest.raises(ValueError, match="selection.scheme must be one of per-model, pooled, got 'pool'"):
        choose([v], "pool")
    with pytest.raises(ValueError, match="selection.pool_reference must be one of mean-pose, best-baseline, none"):
        choose([v], "pooled", "oracle")


def test_category_table_marks_the_chosen_candidate_and_the_worst_test():
    res = MotionResult("mixed", [], {"chosen": {"ours": "b"}, "validation_category_accuracy": {"a": 0.5, "b": 0.97}})
    res.category_accuracy = {("mixed: walking", "a"): 1.0, ("mixed: sword", "a"): 0.25,
                             ("mixed: walking", "b"): 1.0, ("mixed: sword", "b"): 0.95}
    rows = category_rows([res])
    assert [(r["variant"], r["test"], r["chosen"]) for r in rows][:2] == [("a", "mixed: walking", False),
                                                                          ("a", "mixed: sword", False)]
    lines = category_table([res])
    assert lines[0] == "| variant | mixed: walking | mixed: sword | min | validation |"
    assert lines[2] == "| ours:a | 100.0 % | 25.0 % | 25.0 % | 50.0 % |"
    assert lines[3] == "| ours:b <- | 100.0 % | 95.0 % | 95.0 % | 97.0 % |"


GOOD = "motions:\n  - {name: walking, train: ['02_01'], test: '02_02'}\n"


def _cfg(tmp_path, text):
    p = tmp_path / "eval.yaml"
    p.write_text(GOOD + text)
    return p


def test_selection_options_are_checked(tmp_path):
    cfg = load_eval_config(_cfg(tmp_path, "selection: {scheme: pooled, single_trial: blocks+reperformance, "
                                           "min_category_accuracy: 0.95}\n"))
    assert cfg["selection"] == {"scheme": "pooled", "pool_reference": "mean-pose", "single_trial": "blocks+reperformance",
                                "folds": 3, "metric": "rms_cm", "min_category_accuracy": 0.95, "category_tolerance": 0.0}
    with pytest.raises(ConfigError, match=r"eval.yaml:4: selection.scheme: must be one of per-model, pooled, got 'pool'"):
        load_eval_config(_cfg(tmp_path, "selection:\n  scheme: pool\n"))
    with pytest.raises(ConfigError, match=r"selection.single_trial: must be one of blocks, blocks\+reperformance, "
                                          r"reperformance, got 'both'"):
        load_eval_config(_cfg(tmp_path, "selection: {single_trial: both}\n"))
    with pytest.raises(ConfigError, match=r"selection.min_category_accuracy: must be null or a share in \[0, 1\] "
                                          r"\(0.95 = 95 %\), got 95"):
        load_eval_config(_cfg(tmp_path, "selection: {min_category_accuracy: 95}\n"))
    with pytest.raises(ConfigError, match=r"selection.category_tolerance: must be a share in \[0, 1\] \(0.03 = 3 percentage "
                                          r"points\), got 3.0"):
        load_eval_config(_cfg(tmp_path, "selection: {category_tolerance: 3}\n"))
    with pytest.raises(ConfigError, match=r"selection.pool_reference: must be one of mean-pose, best-baseline, none"):
        load_eval_config(_cfg(tmp_path, "selection: {pool_reference: oracle}\n"))


def test_the_old_add_reperformance_flag_still_means_blocks_plus_reperformance(tmp_path):
    assert load_eval_config(_cfg(tmp_path, "selection: {add_reperformance: true}\n"))["selection"]["single_trial"] == \
        "blocks+reperformance"
    assert load_eval_config(_cfg(tmp_path, "selection: {add_reperformance: false}\n"))["selection"]["single_trial"] == "blocks"
    with pytest.raises(ConfigError, match="add_reperformance: contradicts single_trial: reperformance"):
        load_eval_config(_cfg(tmp_path, "selection: {add_reperformance: true, single_trial: reperformance}\n"))


def test_baseline_grids_union_and_no_op_gyro_candidates_dropped(tmp_path):
    from sparsemocap.eval.protocol import _candidates

    cfg = load_eval_config(_cfg(tmp_path, "methods:\n  knn:\n    - {k: [1, 3], heading_tau: [null, 0.25]}\n"
                                          "    - {k: 1, heading_tau: [null, 4.0], heading_source: gyro}\n"))
    labels = [c[0] for c in _candidates(cfg, {})["knn"]]
    # 2 x 2 from the first grid; the second gives k=1 with tau 4 s and the gyro source (tau null would be a no-op)
    assert labels == ["k=1,heading_tau=None", "k=1,heading_tau=0.25", "k=3,heading_tau=None", "k=3,heading_tau=0.25",
                      "k=1,heading_tau=4.0,heading_source=gyro"]
    with pytest.raises(ConfigError, match=r"methods.knn\[1\].kk: unknown knn parameter 'kk'"):
        load_eval_config(_cfg(tmp_path, "methods:\n  knn:\n    - {k: 1}\n    - {kk: 2}\n"))
    with pytest.raises(ConfigError, match=r"methods.pca: expected a mapping of pca parameters \(or a list of them\), got int 3"):
        load_eval_config(_cfg(tmp_path, "methods:\n  pca: 3\n"))


def test_docstring_examples_hold():
    import doctest

    from sparsemocap.eval import protocol

    assert doctest.testmod(protocol).failed == 0


@pytest.mark.parametrize("params,thesis", [
    ({"k": 1}, True),
    ({"k": 1, "transition_frames": 4}, True),  # the estimators' default junction, written out
    ({"k": 1, "transition_frames": 8}, False),
    ({"k": 1, "junction_tau": 0.06}, False),  # the spring junction is an add-on too
    ({"k": 1, "heading_tau": 0.1}, False),
    ({"k": 1, "playback": "aligned"}, False),
])
def test_thesis_form_is_the_method_without_any_add_on(params, thesis):
    from sparsemocap.eval.protocol import thesis_form

    assert thesis_form(params) is thesis
