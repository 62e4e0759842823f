"""How smooth each evaluation trial's own mocap is: why jitter ratios differ so much between subjects.

`python bench/mocap_smoothness.py` -> a Markdown table on stdout. Per trial at the model's 60 fps,
after config/eval.yaml's trim_start, on the 19 canonical joints, root-relative (as `sparsemocap.eval.metrics.jitter` measures them):
the mean |third difference| (the jitter_ratio's denominator), the mean per-frame joint speed, and
their ratio — high where marker noise is left in the capture, low where the capture was filtered.
"""
import numpy as np

from sparsemocap.eval.config import load_eval_config
from sparsemocap.eval.metrics import jitter, root_relative
from sparsemocap.eval.takes import load_trial
from sparsemocap.motion.canonical import canonical_positions

TRIALS = {"02_01": "walking train", "02_02": "walking test", "02_03": "running train", "09_06": "running test",
          "02_07": "sword train", "02_08": "sword train", "02_09": "sword test", "124_01": "baseball train",
          "124_02": "baseball test", "124_04": "free throw", "06_14": "basketball (other subject)"}

cfg = load_eval_config(None)
trim = cfg.get("trim_start") or {}
print("| trial | role | mean jitter, mm/frame³ | mean joint speed, mm/frame | jitter / speed |")
print("|---|---|---:|---:|---:|")
for trial, role in TRIALS.items():
    motion = load_trial(trial, cfg["data_root"])
    if trim.get(trial):  # as the evaluation trims it (the BVH files' reference pose and the jump after it)
        motion = motion.cut(int(trim[trial]))
    p = root_relative(canonical_positions(motion.resample(cfg["rate"])), 0)
    j = float(jitter(p, None).mean())
    v = float(np.mean(np.linalg.norm(np.diff(p, axis=0), axis=-1)))
    print(f"| {trial} | {role} | {j * 1e3:.2f} | {v * 1e3:.2f} | {j / v:.3f} |")
