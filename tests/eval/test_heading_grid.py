"""The gyro heading grid of config/eval.yaml: its τ → 0 end, and the same options for every method.

The grid stands in for the limit τ → 0 with 0.001 s (the estimators refuse 0):
the played heading must then be the start heading plus the integrated sensed
heading, whatever the clips turn. And fairness: every baseline and both
`feature-gyro` variants (single-motion and mixed) are offered the same gyro
time constants, and the same start-heading leaks as ours's `feature` /
`feature-heading`.
"""

import numpy as np
import pytest

from sparsemocap.eval.config import load_eval_config
from sparsemocap.eval.protocol import candidates
from sparsemocap.model.blend import Blender
from sparsemocap.motion import quat

FPS = 60.0


def _turning_clips(n=2, D=10, J=2, rate=0.05):
    """Clips whose root turns about +Y by ``rate`` rad per frame (the clips' own yaw change), not moving."""
    yaw = rate * np.arange(D)
    rot = quat.identity((n, D, J))
    rot[:, :, 0] = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), yaw)[None]
    return rot, np.zeros((n, D, 3))


def test_tau_to_zero_plays_the_start_heading_plus_the_sensed_heading():
    rot, root = _turning_clips()
    D, hop = rot.shape[1], 5
    b = Blender(rot, root, hop, heading_tau=0.001 * FPS)  # the grid's smallest value, in frames
    rng = np.random.default_rng(0)
    s1, s2 = rng.normal(0, 0.02, D), rng.normal(0, 0.02, D)  # sensed heading changes into each frame, rad
    r1, _ = b.step(np.array([0]), np.array([1.0]), prefix=True, sensed_dheading=s1)
    r2, _ = b.step(np.array([0]), np.array([1.0]), sensed_dheading=s2)
    played = np.concatenate([quat.yaw(r1[:, 0]), quat.yaw(r2[:, 0])])
    # start heading 0 (clip 0's first frame); the first call plays frames 0..D-1 with changes s1[1:],
    # the second the last hop frames with s2's last hop changes
    sensed = np.concatenate([[0.0], np.cumsum(s1[1:])])
    sensed = np.concatenate([sensed, sensed[-1] + np.cumsum(s2[D - hop:])])
    np.testing.assert_allclose(played, sensed, atol=1e-6)
    # the clips turn 0.05 rad per frame: integrated as the thesis does, the heading would be far off
    thesis = Blender(rot, root, hop)
    t1, _ = thesis.step(np.array([0]), np.array([1.0]), prefix=True)
    assert abs(quat.yaw(t1[-1, 0]) - sensed[D - 1]) > 0.3


def _heading_options(cands):
    """{(heading_source, heading_tau, playback)} offered by a list of (label, method, params)."""
    return {(p.get("heading_source", "start") if p.get("heading_tau") is not None else "none", p.get("heading_tau"),
             p.get("playback", "clip")) for _, _, p in cands}


def test_every_method_is_offered_the_same_heading_options():
    cfg = load_eval_config()
    cands = candidates(cfg)
    ours = _heading_options([c for c in cands["ours"] if c[0].split("[")[0] in ("feature", "feature-heading",
                                                                                 "feature-gyro", "feature-aligned")])
    gyro = {t for s, t, _ in ours if s == "gyro"}
    assert len(gyro) >= 3 and min(gyro) <= 0.001  # a grid, and its τ -> 0 end
    for name in ("knn", "pca", "lda"):  # the clip players: heading and playback options alike
        assert _heading_options(cands[name]) == ours, name
    # the polynomial predicts frames (no clip to re-time): the same heading options with clip playback
    assert _heading_options(cands["polynomial"]) == {o for o in ours if o[2] == "clip"}
    mixed = cfg["mixed"]["variants"]["feature-gyro"]["heading_tau"]
    assert set(mixed) == gyro | {None}  # the mixed model has no plain `feature`: its τ -> ∞ end is feature-gyro's null


def test_the_tau_to_infinity_end_runs_once(tmp_path):
    """`heading_tau: null` in a gyro grid is the no-leak candidate: dropped where a twin with the same
    effective parameters exists (a baseline's start grid, ours's `feature`), kept where it does not."""
    from sparsemocap.eval.protocol import _candidates

    (tmp_path / "e.yaml").write_text(
        "methods:\n"
        "  ours:\n"
        "    variants:\n"
        "      feature: {emission: feature, threshold: 0.5}\n"
        "      feature-gyro: {emission: feature, threshold: [0.5, 0.2], heading_tau: [0.1, null], heading_source: gyro}\n"
        "  pca: [{heading_tau: [null, 1.0]}, {heading_tau: [0.1, null], heading_source: gyro}]\n"
        "motions:\n  - {name: walking, train: ['02_01'], test: '02_02'}\n")
    cfg = load_eval_config(tmp_path / "e.yaml")
    c = _candidates(cfg, {})
    assert [x[0] for x in c["pca"]] == ["heading_tau=None", "heading_tau=1.0", "heading_tau=0.1,heading_source=gyro"]
    # G 0.5 without a leak is `feature`; G 0.2 without a leak has no twin and is kept
    assert [x[0] for x in c["ours"]] == ["feature", "feature-gyro[threshold=0.5,heading_tau=0.1]",
                                         "feature-gyro[threshold=0.2,heading_tau=0.1]",
                                         "feature-gyro[threshold=0.2,heading_tau=None]"]


@pytest.mark.parametrize("tau", [0.0, -1.0])
def test_tau_zero_itself_is_refused(tau):
    rot, root = _turning_clips()
    with pytest.raises(ValueError, match="heading_tau must be > 0"):
        Blender(rot, root, 5, heading_tau=tau)
