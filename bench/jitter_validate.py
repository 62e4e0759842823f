"""Where could the output's jitter go, and at what cost? A validation-only study (training data only).

`python bench/jitter_validate.py SELECTION_JSON` fits ours as chosen (`selection.json`) on every validation fold
of the six single-motion models (`protocol.single_motion_validation_folds`: no test trial is read), decodes the
fold's validation takes and scores them as the evaluation does (`protocol.score`: RMS by eq. 25, heading-free RMS,
jitter relative to the truth), under:

- the junction as it is (the offset decays linearly over `transition_frames`, 8 as chosen);
- the junction's offset decaying along a smooth cubic, (1 − u)²(1 + 2u), zero slope at both ends, instead;
- the junction a critically damped spring matching pose and angular velocity (`junction_tau`, the estimators'
  own option), time constants 0.035 and 0.06 s (2.1 and 3.6 frames at 60 fps; the evaluation's grid) and the
  longer 0.1, 0.15 and 0.2 s: how far the spring alone can take the jitter, and at what cost;
- a causal first-order low-pass of the output's canonical positions, time constant 1, 2, 3 and 5 frames;
- a causal alpha-beta (position and velocity) filter of them, α 0.7, 0.5, 0.35, 0.25, β = α² / (2 − α)
  (Benedict–Bordner), which follows a constant velocity without lag.

A second table places the jitter in the hop: the mean third difference starting at each place in an
observation's frames, relative to the truth's mean (the differences starting at the hop's last three places span
the junction into the next observation's first frame). A third pools each setting over the six models as the
selection does, beside the worst model's jitter: what a jitter gate at 2× would cost.

The filters act on positions, what the jitter metric measures; a player would filter rotations, with the same
latency (the first-order filter lags by its time constant). Writes bench/results/jitter_validate.md;
docs/results.md, "What to try next", items 11 and 13.
"""
from __future__ import annotations

import copy
import sys

import numpy as np

import sparsemocap.model.blend as blend
from sparsemocap.eval import protocol as P
from sparsemocap.eval.config import load_eval_config
from sparsemocap.eval.methods import reconstruct_canonical
from sparsemocap.eval.metrics import jitter
from sparsemocap.motion.retarget import canonical_rest

from _study import ours_as_chosen, selection_arg, write_results

LOW_PASS_FRAMES = (1, 2, 3, 5)
ALPHAS = (0.7, 0.5, 0.35, 0.25)
SPRING_TAUS_S = (0.035, 0.06, 0.1, 0.15, 0.2)


def smooth_offset_weights(n_frames: int, transition_frames: int) -> np.ndarray:
    """The junction offset's share at each played frame along (1 − u)²(1 + 2u), u = (t + 1) / (T + 1)."""
    u = np.clip((np.arange(n_frames) + 1) / (transition_frames + 1), 0.0, 1.0)
    return (1 - u) ** 2 * (1 + 2 * u)


def low_pass(x: np.ndarray, frames: float) -> np.ndarray:
    """Causal first-order low-pass along axis 0, time constant ``frames``."""
    a = 1 - np.exp(-1 / frames)
    y = np.empty_like(x)
    y[0] = x[0]
    for i in range(1, len(x)):
        y[i] = y[i - 1] + a * (x[i] - y[i - 1])
    return y


def alpha_beta(x: np.ndarray, alpha: float) -> np.ndarray:
    """Causal alpha-beta filter along axis 0 (per frame), β = α² / (2 − α)."""
    beta = alpha * alpha / (2 - alpha)
    y, v = np.empty_like(x), np.zeros_like(x[0])
    y[0] = x[0]
    for i in range(1, len(x)):
        r = x[i] - (y[i - 1] + v)
        y[i] = y[i - 1] + v + alpha * r
        v = v + beta * r
    return y


def jitter_by_hop_place(pred: np.ndarray, truth: np.ndarray, length: int, hop: int) -> np.ndarray:
    """Mean third difference of ``pred`` starting at each place in an observation's frames, / the truth's mean.

    The stream's first observation emits ``length`` frames, each later one ``hop``: frame f is at place
    (f − length) mod hop.
    """
    jp, jt = jitter(pred), jitter(truth)
    place = (np.arange(len(jp)) - length) % hop
    return np.array([jp[place == k].mean() for k in range(hop)]) / jt.mean()


def main(argv) -> int:
    chosen = selection_arg(argv, "jitter_validate.py")
    if chosen is None:
        return 2
    cfg = load_eval_config()
    sh, fps = cfg["heading_alignment"], cfg["rate"]
    # (label, output filter, decode-only parameters set on the fitted estimator)
    settings = ([("as chosen", None, {}), ("smooth junction", None, {})]
                + [(f"spring junction τ {t} s", None, {"junction_tau": t}) for t in SPRING_TAUS_S]
                + [(f"low-pass {f} frames", lambda c, f=f: low_pass(c, f), {}) for f in LOW_PASS_FRAMES]
                + [(f"alpha-beta α {a}", lambda c, a=a: alpha_beta(c, a), {}) for a in ALPHAS])
    lines = ["# Output jitter on the validation folds (training data only)", "",
             f"`python bench/jitter_validate.py {argv[0]}`: ours as chosen, mean over the validation takes of RMS / "
             "heading-free RMS (cm) and of the jitter ratio (its largest over the takes in brackets), and the "
             "jitter ratio of the re-performance fold alone (—: the model has none).", "",
             "| model | setting | RMS | heading-free | jitter × (max) | re-performance jitter × |",
             "|---|---|---:|---:|---:|---:|"]
    by_place = ["", "## Where in the hop (ours as chosen and the springs)", "",
                "Mean over the validation takes of the mean third difference starting at each place in an "
                "observation's frames / the truth's mean (canonical joints, root-relative).", "",
                "| model | setting | place 0 | 1 | 2 | 3 | 4 |", "|---|---|---:|---:|---:|---:|---:|"]
    linear = blend.transition_offset_weights
    pooled = {label: [] for label, _, _ in settings}  # per model: (RMS / its mean-pose validation RMS, jitter ×)
    for m, train, folds in P.single_motion_validation_folds(cfg):
        params = ours_as_chosen(cfg, m, chosen)
        skeleton = P._ref_skeleton(train)
        pred_rest = canonical_rest(skeleton)
        fits = [P._fit("ours", params, tr) for tr, _ in folds]
        for label, post, decode in settings:
            blend.transition_offset_weights = smooth_offset_weights if label == "smooth junction" else linear
            scores, places = [], []
            try:
                for fitted, (_, va) in zip(fits, folds):
                    kind = P.fold_kind(va)
                    est = copy.copy(fitted).set_params(**decode)  # decode-only: the same fit
                    for v in va:
                        c = reconstruct_canonical(est, v.sensors, skeleton, fps).canonical
                        s = P.score(c if post is None else post(c), v.canonical, pred_rest,
                                    canonical_rest(v.truth.skeleton), sh)
                        scores.append((s["rms_cm"], s["rms_heading_free_cm"], s["jitter_ratio"],
                                       kind == "re-performance"))
                        places.append(jitter_by_hop_place(c, v.canonical, est.length, est.hop_))
            finally:
                blend.transition_offset_weights = linear
            a = np.array(scores)
            pooled[label].append((a[:, 0].mean() / chosen[m["name"]]["reference_cm"]["ours"], a[:, 2].mean()))
            lines.append(f"| {m['name']} | {label} | {a[:, 0].mean():.3f} | {a[:, 1].mean():.3f} | "
                         f"{a[:, 2].mean():.2f} ({a[:, 2].max():.2f}) | "
                         + (f"{a[a[:, 3] > 0, 2].mean():.2f} |" if (a[:, 3] > 0).any() else "— |"))
            print(lines[-1], flush=True)
            if label == "as chosen" or decode:
                by_place.append(f"| {m['name']} | {label} | " + " | ".join(f"{x:.2f}" for x in np.mean(places, 0))
                                + " |")
    frontier = ["", "## Pooled (the selection's score) against the worst model's jitter", "",
                "Mean over the six models of RMS / that model's mean-pose validation RMS (`reference_cm` in "
                "selection.json: the pooled selection's score) and the largest of the six models' mean jitter ratio; "
                "a jitter gate at 2× would admit only the settings whose largest is ≤ 2.", "",
                "| setting | pooled | worst model's jitter × |", "|---|---:|---:|"]
    for label, per_model in pooled.items():
        a = np.array(per_model)
        frontier.append(f"| {label} | {a[:, 0].mean():.4f} | {a[:, 1].max():.2f} |")
    write_results("jitter_validate.md", lines + by_place + frontier)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
