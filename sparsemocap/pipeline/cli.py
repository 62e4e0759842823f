"""The ``demo`` verb: train (or reuse) the models, run ``compare.yaml`` on a held-out trial, write MP4 + PNG
(and show the window where there is a display).

``sparsemocap demo [--out DIR] [--trial ID] [--train ID ...] [--retrain]``

Training is ``sparsemocap train config/train.yaml`` with the given trials and seed
(cached, :func:`sparsemocap.pipeline.training.train_methods_file`); the test
trial's virtual remotes use ``seed + 1``.
"""

from __future__ import annotations

import argparse
import os
import queue
import signal
import subprocess
import sys
import tempfile
import threading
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
    p.add_argument("--seed", type=_seed, default=1, help="training device seed (default 1; the test uses seed+1)")
    p.add_argument("--cache", default=None, metavar="DIR", help="model cache (default ~/.cache/sparsemocap/models)")
    p.add_argument("--retrain", action="store_true", help="train again even if the cache holds these models")
    p.add_argument("--timeout", type=float, default=600.0, metavar="S",
                   help="give up on the live graph after S seconds (default 600)")
    p.set_defaults(func=_main)


def _seed(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text}")
    return value


def _error(msg: str) -> int:
    print(f"sparsemocap demo: error: {msg}", file=sys.stderr)
    return 2


def _main(args) -> int:
    if args.trial in args.train:
        return _error(f"the test trial {args.trial} is also a training trial; choose a held-out one")
    from sparsemocap.motion.data import find_trial
    from sparsemocap.resources import OutputError, prepare_output

    try:  # every trial located before any training: a missing one is a one-line error, not a late traceback
        for trial in (*args.train, args.trial):
            find_trial(trial)
        out = prepare_output(args.out, directory=True)
    except (OSError, ValueError) as e:  # DataNotFoundError, a malformed trial id, OutputError
        return _error(str(e))
    return run_demo(out, args.trial, tuple(args.train), args.seed, args.cache, args.timeout, args.retrain)


def _lines(stream) -> queue.Queue:
    """The lines of ``stream`` as they come, on a queue (None at EOF): a reader that never blocks the caller."""
    q: queue.Queue = queue.Queue()

    def pump():
        for line in stream:
            q.put(line)
        q.put(None)

    threading.Thread(target=pump, daemon=True).start()
    return q


def _scene_yaw(trial: str) -> tuple[float, float]:
    """Scene yaw turning the trial's walk along the lanes (as ``render_sequence``), and its length, s."""
    from sparsemocap.pipeline.sim import load_trial, truth_frames
    from sparsemocap.viz import travel_yaw

    m = load_trial(trial)
    _, root, _, t = truth_frames(m)
    return float(travel_yaw(root)), float(t[-1])


def run_demo(out: Path, trial: str = "02_02", train=("02_01",), seed: int = 1, cache=None,
             timeout: float = 600.0, retrain: bool = False) -> int:
    """Train/reuse, launch ``compare.yaml`` on its own private graph, wait for the visualiser, print the outputs."""
    from sparsemocap.pipeline.training import train_methods_file
    from sparsemocap.resources import find_resource

    t_start = time.monotonic()
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    methods = train_methods_file(train, seed=seed, cache=Path(cache) if cache else None, retrain=retrain)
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
        done = timed_out = False
        lines = _lines(proc.stdout)
        try:
            deadline = time.monotonic() + timeout
            while True:  # the deadline holds even when the graph falls silent
                try:
                    line = lines.get(timeout=max(0.0, deadline - time.monotonic()))
                except queue.Empty:
                    timed_out = True
                    break
                if line is None:
                    break
                log.write(line)
                if "[visualiser]" in line and ("wrote" in line or "rendered" in line or "first frame" in line
                                               or "Error" in line):
                    print("  " + line.rstrip(), file=sys.stderr, flush=True)
                if "'visualiser' exited" in line:
                    done = True
                    break
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
                try:
                    proc.wait(20)
                except subprocess.TimeoutExpired:
                    os.killpg(proc.pid, signal.SIGKILL)
                    proc.wait()
            try:  # what the graph wrote while stopping (a few seconds at most: a stray child may hold the pipe)
                while (line := lines.get(timeout=5.0)) is not None:
                    log.write(line)
            except queue.Empty:
                pass
    ok = done and mp4.exists() and png.exists()
    took = time.monotonic() - t_start
    if not ok:
        why = f" within --timeout {timeout:g} s" if timed_out else ""
        print(f"sparsemocap demo: error: the graph did not produce {mp4.name} and {png.name}{why} "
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
