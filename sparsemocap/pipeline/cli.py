"""The ``demo`` verb: train (or reuse) the models, run ``compare.yaml`` on a held-out trial, write MP4 + PNG
(and show the window where there is a display).

``sparsemocap demo [--out DIR] [--trial ID] [--train ID ...]``

Training is ``sparsemocap train config/train.yaml`` with the given trials and seed
(cached); the test trial's virtual remotes use ``seed + 1``.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

__all__ = ["register", "run_demo"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "demo", help="train on CMU walking, run the live comparison graph on a held-out trial, write MP4 + PNG",
        description="Train (or reuse a cached) model and the four baselines on the shared CMU data, run "
                    "compare.yaml on a held-out trial (truth + ours + KNN, PCA, LDA, polynomial) and "
                    "write DIR/compare.mp4 and DIR/compare.png; where there is a display (DISPLAY set) the "
                    "visualiser also shows its window (SPARSEMOCAP_OFF_SCREEN=1 forces off-screen).")
    p.add_argument("--out", default="demo_out", metavar="DIR", help="output folder (default ./demo_out)")
    p.add_argument("--trial", default="02_02", metavar="ID", help="held-out test trial (default 02_02, walking)")
    p.add_argument("--train", nargs="+", default=["02_01"], metavar="ID",
                   help="training trials (default 02_01; never the test trial)")
    p.add_argument("--seed", type=int, default=1, help="training device seed (the test uses seed+1)")
    p.add_argument("--cache", default=None, metavar="DIR", help="model cache (default ~/.cache/sparsemocap/models)")
    p.add_argument("--timeout", type=float, default=600.0, metavar="S", help="give up after S seconds (default 600)")
    p.set_defaults(func=_main)


def _main(args) -> int:
    if args.trial in args.train:
        print(f"sparsemocap demo: error: the test trial {args.trial} is also a training trial; "
              f"choose a held-out one", file=sys.stderr)
        return 2
    from sparsemocap.resources import OutputError, prepare_output

    try:
        out = prepare_output(args.out, directory=True)
    except OutputError as e:
        print(f"sparsemocap demo: error: {e}", file=sys.stderr)
        return 2
    return run_demo(out, args.trial, tuple(args.train), args.seed, args.cache, args.timeout)


def _scene_yaw(trial: str) -> tuple[float, float]:
    """Scene yaw turning the trial's walk along the lanes (as ``render_sequence``), and its length, s."""
    from sparsemocap.pipeline.sim import load_trial, truth_frames
    from sparsemocap.viz import travel_yaw

    m = load_trial(trial)
    _, root, _, t = truth_frames(m)
    return float(travel_yaw(root)), float(t[-1])


def run_demo(out: Path, trial: str = "02_02", train=("02_01",), seed: int = 1, cache=None,
             timeout: float = 600.0) -> int:
    """Train/reuse, launch ``compare.yaml`` on its own private graph, wait for the visualiser, print the outputs."""
    from sparsemocap.pipeline.training import train_methods_file
    from sparsemocap.resources import find_resource

    t_start = time.monotonic()
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    methods = train_methods_file(train, seed=seed, cache=Path(cache) if cache else None)
    yaw, length_s = _scene_yaw(trial)
    mp4, png = out / "compare.mp4", out / "compare.png"
    for f in (mp4, png):
        if f.exists():
            f.unlink()
    graph = f"ipc://{tempfile.gettempdir()}/smd-{uuid.uuid4().hex[:10]}"
    env = dict(os.environ, SPARSEMOCAP_GRAPH=graph, PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", "sparsemocap", "launch", str(find_resource("launch", "compare.yaml")),
           f"trial:={trial}", *[f"{k}:={methods}" for k in ("model", "knn_model", "pca_model", "lda_model",
                                                             "polynomial_model")],
           f"video:={mp4}", f"png:={png}",
           f"png_at_s:={length_s / 2:.3f}", f"yaw:={yaw:.6f}", "exit_idle_s:=3.0", f"seed:={seed + 1}"]
    print(f"running the live graph (compare.yaml) on held-out trial {trial} ...", file=sys.stderr, flush=True)
    log_path = out / "demo_launch.log"
    with open(log_path, "w") as log:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                                start_new_session=True)
        done = False
        try:
            deadline = time.monotonic() + timeout
            for line in proc.stdout:
                log.write(line)
                if "[visualiser]" in line and ("wrote" in line or "rendered" in line or "first frame" in line
                                               or "Error" in line):
                    print("  " + line.rstrip(), file=sys.stderr, flush=True)
                if "'visualiser' exited" in line:
                    done = True
                    break
                if time.monotonic() > deadline:
                    break
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(20)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
            for line in proc.stdout or []:
                log.write(line)
    ok = done and mp4.exists() and png.exists()
    took = time.monotonic() - t_start
    if not ok:
        print(f"sparsemocap demo: error: the graph did not produce {mp4.name} and {png.name} "
              f"(see {log_path})", file=sys.stderr)
        return 1
    print(f"demo done in {took:.0f} s: truth (blue), ours (red), KNN (purple), PCA (orange), LDA (pink), "
          f"polynomial (yellow) on held-out trial {trial}, trained on {', '.join(train)}")
    print(f"video:    {mp4}")
    print(f"snapshot: {png}")
    print(f"log:      {log_path}")
    print(f"live again (window where there is a display): sparsemocap launch compare.yaml trial:={trial} "
          + " ".join(f"{k}:={methods}" for k in ("model", "knn_model", "pca_model", "lda_model", "polynomial_model")))
    return 0
