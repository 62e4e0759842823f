"""Sensed (gyro) vs clips-integrated heading against the ground-truth root heading, on real CMU trials.

`python bench/heading_validate.py gyro` (the gyro estimators per trial) and `... clips` (the heading ours
plays from its clips, reconstructing the test trials); the tables of docs/results.md, "Heading from the gyros".
"""
import sys, json, time
import numpy as np
from sparsemocap.eval.config import load_eval_config
from sparsemocap.eval.takes import make_take, load_trial
from sparsemocap.motion import quat
from sparsemocap.model.heading import sensed_yaw_rate, sensed_heading, site_weights, YawRateTracker
from sparsemocap.model import ReconstructionModel

FPS = 60.0
TRIM = load_eval_config()["trim_start"]  # frames cut at the start of a trial, as the evaluation cuts them
CAT = {"02_01": "walking", "02_02": "walking", "02_07": "sword playing", "02_08": "sword playing", "02_09": "sword playing",
       "124_01": "baseball pitch", "124_02": "baseball pitch", "06_14": "basketball free throw", "124_04": "basketball free throw"}

def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi

def lag_rms(h, gt, lag_s):
    """RMS over start frames t0 of the heading-change error over lag frames (deg); lag None: from frame 0 to every frame."""
    if lag_s is None:
        e = wrap((h - h[0]) - (gt - gt[0]))
        return float(np.degrees(np.sqrt(np.mean(e ** 2))))
    L = int(round(lag_s * FPS))
    if L >= len(h):
        return float("nan")
    e = wrap((h[L:] - h[:-L]) - (gt[L:] - gt[:-L]))
    return float(np.degrees(np.sqrt(np.mean(e ** 2))))

def take(trial, seed, skeleton=None):
    return make_take(trial, category=CAT[trial], seed=seed, skeleton=skeleton, start=TRIM.get(trial, 0))

LAGS = (1.0, 5.0, 20.0, None)
mode = sys.argv[1] if len(sys.argv) > 1 else "gyro"
rows = []
if mode == "gyro":
    for trial in ["02_01", "02_02", "02_07", "02_08", "02_09", "124_01", "124_02", "06_14", "124_04"]:
        et = take(trial, seed=2)
        gt = np.unwrap(quat.yaw(et.truth.rotations[:, 0]))
        s = et.sensors  # (F, W, 6)
        out = {"trial": trial, "seconds": round(len(s) / FPS, 2), "gt_range_deg": round(float(np.degrees(gt.max() - gt.min())), 1)}
        out["zero"] = [lag_rms(np.zeros_like(gt), gt, L) for L in LAGS]
        for name in ("ankles", "wrists", "all"):
            r = sensed_yaw_rate(s, site_weights(s.shape[1], name))  # omega . a/|a|, the plain approximation
            out[name + "/plain"] = [lag_rms(sensed_heading(r, FPS), gt, L) for L in LAGS]
            r = YawRateTracker(FPS, site_weights(s.shape[1], name)).update(s)  # tracked tilt, +X axis heading
            out[name] = [lag_rms(sensed_heading(r, FPS), gt, L) for L in LAGS]
        rows.append(out)
        print(json.dumps(out), flush=True)
else:
    base = dict(length=10, n_clusters=10, threshold=0.5, window=3, n_paths=3, p_threshold=0.2, emission="feature",
                start="uniform", feature_scale=0.5)
    pairs = [(["02_01"], "02_02"), (["02_07", "02_08"], "02_09"), (["124_01"], "124_02"), (["06_14"], "124_04"),
             (["02_08"], "02_07")]
    for train, test in pairs:
        ref = load_trial(train[0]).skeleton
        tr = [take(t, seed=1 + i, skeleton=ref) for i, t in enumerate(train)]
        te = take(test, seed=2, skeleton=ref)
        gt = np.unwrap(quat.yaw(te.truth.rotations[:, 0]))
        out = {"train": train, "test": test}
        for label, extra in [("clips", {}), ("clips+leak1s", {"heading_tau": 1.0}),
                             ("clips+gyro1s", {"heading_tau": 1.0, "heading_source": "gyro"}),
                             ("clips+gyro0.25s", {"heading_tau": 0.25, "heading_source": "gyro"})]:
            try:
                m = ReconstructionModel(**base, **extra).fit([t.take for t in tr])
            except TypeError:
                continue
            rot, root = m.reconstruct(te.sensors)
            h = np.unwrap(quat.yaw(rot[:, 0]))
            out[label] = [lag_rms(h, gt, L) for L in LAGS]
        rows.append(out)
        print(json.dumps(out), flush=True)
