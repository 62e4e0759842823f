"""CLI verbs of the sensors area: ``dataset synth|simulate-collect|info`` (and, later, ``wiimote``).

``sparsemocap dataset synth 02_01 02_02 -o train.npz --seed 1`` builds a training
dataset from CMU trials and virtual Wii Remotes (see
:func:`sparsemocap.sensors.dataset.synth_dataset`);
``sparsemocap dataset simulate-collect 02_07 -o mine.npz`` runs the thesis's
collection state machine with a simulated user and prints the alignment error
(:func:`sparsemocap.sensors.collection.simulate_collection`);
``sparsemocap dataset info train.npz`` describes a dataset file.
"""

from __future__ import annotations

import argparse
import sys


def _progress(done: int, total: int, message: str) -> None:
    sys.stderr.write(f"[{done}/{total}] {message}\n")
    sys.stderr.flush()


def _parse_frames(text: str) -> tuple[int, int]:
    try:
        a, b = (int(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--frames must look like START:STOP (frame numbers), got {text!r}") from None
    if not 0 <= a < b:
        raise argparse.ArgumentTypeError(f"--frames needs 0 <= START < STOP, got {text!r}")
    return a, b


def _checked_output(path) -> str | None:
    """The error message if ``path`` cannot be written (checked before any synthesis), else None."""
    from sparsemocap.resources import OutputError, prepare_output

    try:
        prepare_output(path)
    except OutputError as exc:
        return str(exc)
    return None


def _cmd_synth(args) -> int:
    from sparsemocap.motion.data import DataNotFoundError
    from sparsemocap.sensors.dataset import DEFAULT_CUTOFF_HZ, DatasetError, synth_dataset

    bad = _checked_output(args.output)
    if bad:
        sys.stderr.write(f"error: {bad}\n")
        return 2

    sites, params, traj = None, None, None
    if args.config:
        from sparsemocap.sensors.config import load_sensor_config

        try:
            cfg = load_sensor_config(args.config)
        except (OSError, ValueError) as exc:
            sys.stderr.write(f"error: {exc}\n")
            return 2
        sites, params, traj = cfg["sites"], cfg["wiimote"], cfg["filter"]
    if args.sites:
        from sparsemocap.sensors.sites import DEFAULT_SITES

        by_name = {s.name: s for s in (sites or DEFAULT_SITES)}
        names = [n.strip() for n in args.sites.split(",") if n.strip()]
        unknown = [n for n in names if n not in by_name]
        if unknown:
            sys.stderr.write(f"error: --sites: unknown site(s) {unknown}; known: {sorted(by_name)}\n")
            return 2
        sites = [by_name[n] for n in names]
    try:
        ds = synth_dataset(
            args.trials,
            categories=args.category,
            sites=sites,
            rate=args.rate,
            seed=args.seed,
            noise=not args.no_noise,
            data_root=args.data,
            cutoff_hz=DEFAULT_CUTOFF_HZ if args.cutoff is None else (None if args.cutoff <= 0 else args.cutoff),
            frames=args.frames,
            device_params=params,
            trajectory_filter=traj,
            mirror=args.mirror,
            progress=None if args.quiet else _progress,
        )
        ds.meta["cli"] = {k: v for k, v in vars(args).items() if k not in ("func", "verb", "dataset_verb")}
        path = ds.save(args.output)
    except (DataNotFoundError, FileNotFoundError, DatasetError, ValueError) as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 1
    if not args.quiet:
        sys.stderr.write(f"wrote {path}: {len(ds)} take(s), {ds.n_frames} frames at {ds.fps:g} fps\n")
    return 0


def _cmd_info(args) -> int:
    from sparsemocap.sensors.dataset import DatasetError, TrainingDataset

    status = 0
    for path in args.files:
        try:
            ds = TrainingDataset.load(path)
        except DatasetError as exc:
            sys.stderr.write(f"error: {exc}\n")
            status = 1
            continue
        try:
            print(f"{path}:")
            print(ds.summary(), flush=True)
        except BrokenPipeError:  # `dataset info x | head`: the reader left, not an error
            import os

            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return status
    return status


def _cmd_simulate_collect(args) -> int:
    import numpy as np

    from sparsemocap.motion.data import DataNotFoundError, load_trial
    from sparsemocap.sensors.collection import SimulatedUser, simulate_collection
    from sparsemocap.sensors.dataset import THESIS_CATEGORIES, DatasetError, TrainingDataset

    bad = _checked_output(args.output)
    if bad:
        sys.stderr.write(f"error: {bad}\n")
        return 2
    try:
        motion = load_trial(args.trial, args.data, args.frames)  # a BVH conversion's reference pose dropped
        take, run = simulate_collection(
            motion, rate=args.rate, boundaries=args.segment, warp=args.warp,
            user=SimulatedUser(seed=args.seed), device_seed=args.seed * 100,
            category=args.category or THESIS_CATEGORIES.get(motion.name, "unknown"),
        )
        TrainingDataset([take]).save(args.output)
    except (DataNotFoundError, FileNotFoundError, DatasetError, ValueError) as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 1
    for method in ("machine", "buttons", "none"):
        e = run.frame_errors(method)
        label = {"machine": f"warp={args.warp}", "buttons": "button times", "none": "no warping"}[method]
        print(f"{label:<16} alignment error median {np.median(e):5.2f}  max {e.max():5.2f} frames ({len(e)} samples)")
    sys.stderr.write(f"wrote {args.output}: {take.name}, {take.n_frames} frames, {len(run.session.segments)} segments\n")
    return 0


def register(subparsers) -> None:
    """Add this area's verbs: ``dataset`` (``synth``, ``simulate-collect``, ``info``)."""
    _register_dataset(subparsers)


def _register_dataset(subparsers) -> None:
    p = subparsers.add_parser("dataset", help="build and inspect training datasets (mocap + aligned sensor data)")
    sub = p.add_subparsers(dest="dataset_verb", metavar="ACTION")
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])

    s = sub.add_parser("synth", help="build a training dataset from CMU trials and virtual Wii Remotes")
    s.add_argument("trials", nargs="+", metavar="TRIAL", help="trial ids (02_01) or motion files (.amc/.bvh)")
    s.add_argument("-o", "--output", required=True, help="output file (.npz)")
    s.add_argument("--category", help="category of all trials (default: the thesis category of known trials, else 'unknown')")
    s.add_argument("--seed", type=int, default=0, help="seed of the virtual devices and their noise (default 0)")
    s.add_argument("--rate", type=float, default=60.0, help="model frame rate, Hz (default 60)")
    s.add_argument("--data", help="data root holding cmu/ and cmu_bvh/ (default: see sparsemocap.motion.data)")
    s.add_argument("--config", help="sensor config YAML (sites, trajectory filter, Wii Remote parameters; "
                                    "default: the built-in defaults, as in config/sensors.yaml)")
    s.add_argument("--sites", help="comma-separated subset of the sites (default: all four)")
    s.add_argument("--frames", type=_parse_frames,
                   help="only frames START:STOP of each trial, counted from its first captured frame "
                        "(a BVH conversion's frame-0 reference pose is always dropped)")
    s.add_argument("--cutoff", type=float, default=None, help="sensor low-pass cut-off, Hz (0 disables; default 10)")
    s.add_argument("--mirror", action="store_true", help="also add each trial's left/right mirror image")
    s.add_argument("--no-noise", action="store_true", help="ideal sensors: skip the Wii Remote model")
    s.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    s.set_defaults(func=_cmd_synth)

    c = sub.add_parser("simulate-collect", help="collect a take from a simulated user imitating a trial "
                                                "(the thesis §3.1 state machine, virtual Wii Remotes)")
    c.add_argument("trial", metavar="TRIAL", help="trial id (02_07) or motion file")
    c.add_argument("-o", "--output", required=True, help="output dataset file (.npz)")
    c.add_argument("--seed", type=int, default=0,
                   help="seed of the simulated user's lags/tempos and of the remotes (default 0)")
    c.add_argument("--segment", type=float, default=1.0, help="segment boundary spacing, s (default 1)")
    c.add_argument("--warp", choices=["activity", "buttons", "none"], default="activity",
                   help="how each recording is mapped onto its segment: activity = trim the still ends, then "
                        "stretch linearly; buttons = stretch press to press (the thesis as written); "
                        "none = real time, no warping (a baseline) (default activity)")
    c.add_argument("--rate", type=float, default=60.0, help="model frame rate, Hz (default 60)")
    c.add_argument("--frames", type=_parse_frames,
                   help="only frames START:STOP, counted from the first captured frame "
                        "(a BVH conversion's frame-0 reference pose is always dropped)")
    c.add_argument("--category", help="category (default: the thesis category, else 'unknown')")
    c.add_argument("--data", help="data root (default: see sparsemocap.motion.data)")
    c.set_defaults(func=_cmd_simulate_collect)

    i = sub.add_parser("info", help="describe training dataset files")
    i.add_argument("files", nargs="+", metavar="FILE",
                   help="dataset files (.npz) written by 'dataset synth' or 'dataset simulate-collect'")
    i.set_defaults(func=_cmd_info)


# --------------------------------------------------------------------------- wiimote verbs (to come)
