"""Decode-step time of the evaluated `ours` (feature-gyro): the mixed model of the five thesis motions, decoding their test takes.

`python bench/bench_decode_ours.py` -> bench/results/decode_ours.json. One step = ReconstructionDecoder.push of
one sensor window (observation, category, windowed Viterbi, gyro heading, blending), BLAS on one thread;
three passes over the five test takes; wall and thread-CPU percentiles.
"""
import json
import os
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits
from sparsemocap.eval.config import load_eval_config
from sparsemocap.eval.protocol import candidates, _seed
from sparsemocap.eval.takes import load_trial, make_take
from sparsemocap.model import ReconstructionModel
from sparsemocap.model.clips import sensor_windows

cfg = load_eval_config(None)
params = dict(next(c for c in candidates(cfg)["ours"] if c[0] == "feature-gyro")[2])
params["threshold"] = 0.35
mot = {m["name"]: m for m in cfg["motions"]}
names = ["walking", "running", "sword playing", "baseball pitch", "basketball free throw"]
ref = load_trial("02_01", cfg["data_root"]).skeleton
takes, tests = [], []
for k, n in enumerate(names):
    m = mot[n]
    for i, t in enumerate(m["train"]):
        takes.append(make_take(t, category=n, seed=_seed(1, 10 * k + i), skeleton=ref, rate=60.0, data_root=cfg["data_root"],
                               start=cfg["trim_start"].get(t, 0)).take)
    tests.append(make_take(m["test"], category=n, seed=_seed(2, k), skeleton=None, rate=60.0, data_root=cfg["data_root"],
                           start=cfg["trim_start"].get(m["test"], 0)).take)
with threadpool_limits(1):
    model = ReconstructionModel(**params).fit(takes)
    wall, cpu = [], []
    for rep in range(3):
        for t in tests:
            dec = model.decoder()
            for i, w in enumerate(sensor_windows(t.sensors, model.length, model.hop_)):
                a, b = time.perf_counter_ns(), time.thread_time_ns()
                dec.push(w, prefix=(i == 0))
                cpu.append(time.thread_time_ns() - b); wall.append(time.perf_counter_ns() - a)
w, c = np.array(wall) / 1e6, np.array(cpu) / 1e6
res = {"params": params, "states": int(model.hmm_.n_states_), "steps": len(w), "load": os.getloadavg()[0],
                  "wall_p50_ms": round(float(np.percentile(w, 50)), 3), "wall_p99_ms": round(float(np.percentile(w, 99)), 3),
                  "cpu_p50_ms": round(float(np.percentile(c, 50)), 3), "cpu_p99_ms": round(float(np.percentile(c, 99)), 3)}
out = Path(__file__).parent / "results" / "decode_ours.json"
out.write_text(json.dumps(res, indent=1) + "\n")
print(json.dumps(res))
