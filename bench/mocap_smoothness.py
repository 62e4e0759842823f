"""How smooth each evaluation trial's own mocap is: why jitter ratios differ so much between subjects.

`python bench/mocap_smoothness.py` -> a Markdown table on stdout. Per trial at the model's 60 fps,
after config/eval.yaml's trim_start, on the 19 canonical joints, root-relative (as `sparsemocap.eval.metrics.jitter` measures them):
the mean |third difference| (the jitter_ratio's denominator), the mean per-frame joint speed, and
their ratio — high where marker noise is left in the capture, low where the capture was filtered — and the
jitter left after the evaluation's training-pose low-pass (`pose_cutoff_hz`), with how far it moves the joints.
"""
import numpy as np

from sparsemocap.eval.config import load_eval_config
from sparsemocap.eval.metrics import jitter, root_relative
from sparsemocap.eval.takes import load_trial
from sparsemocap.motion.canonical import canonical_positions
from sparsemocap.sensors.filters import lowpass_motion

TRIALS = {"02_01": "walking train", "02_02": "walking test", "02_03": "running train", "09_06": "running test",
          "02_07": "sword train", "02_08": "sword train", "02_09": "sword test", "124_01": "baseball train",
          "124_02": "baseball test", "124_04": "free throw", "06_14": "basketball (other subject)"}

cfg = load_eval_config(None)
trim = cfg.get("trim_start") or {}
cut = cfg.get("pose_cutoff_hz") or 8.0  # the evaluation's training-pose low-pass
print(f"| trial | role | mean jitter, mm/frame³ | mean joint speed, mm/frame | jitter / speed | jitter low-passed at "
      f"{cut:g} Hz, mm/frame³ | joints moved by it, cm RMS |")
print("|---|---|---:|---:|---:|---:|---:|")
for trial, role in TRIALS.items():
    motion = load_trial(trial, cfg["data_root"])
    if trim.get(trial):  # as the evaluation trims it (the BVH files' reference pose and the jump after it)
        motion = motion.cut(int(trim[trial]))
    at_rate = motion.resample(cfg["rate"])
    p = root_relative(canonical_positions(at_rate), 0)
    j = float(jitter(p, None).mean())
    v = float(np.mean(np.linalg.norm(np.diff(p, axis=0), axis=-1)))
    q = root_relative(canonical_positions(lowpass_motion(at_rate, cut)), 0)  # as make_take(pose_cutoff_hz=) poses it
    moved = float(np.sqrt(np.mean(np.sum((q - p) ** 2, axis=-1))))
    print(f"| {trial} | {role} | {j * 1e3:.2f} | {v * 1e3:.2f} | {j / v:.3f} | {float(jitter(q, None).mean()) * 1e3:.2f} | "
          f"{moved * 100:.2f} |")
