"""Verbs ``train``, ``eval`` and ``reconstruct``.

- ``sparsemocap train CONFIG -o model.smc`` — fit ours and the baselines on the
  trials of a training config (``config/train.yaml``) and write one artifact;
- ``sparsemocap eval [CONFIG] --out DIR`` — the held-out protocol of
  ``config/eval.yaml``: ``DIR/table.md``, ``DIR/table.csv``, ``DIR/selection.json``,
  ``DIR/categories.csv`` (when the mixed model is evaluated: its category accuracy), PNG plots;
  non-zero exit status when a method's chosen candidate failed on a test (the files are still written);
- ``sparsemocap reconstruct --model model.smc --motion TRIAL -o out.bvh`` — drive
  virtual Wii Remotes with a trial and write the reconstruction as BVH at the
  mocap frame rate, frame-aligned with the input (or ``--recording run.mcap``:
  the recorded ``/<site>/imu`` topics, decoded as the live graph does).
"""

from __future__ import annotations

import json
import shlex
import sys
import time

import numpy as np

from sparsemocap.resources import OutputError, prepare_output

__all__ = ["register", "train_models", "reconstruct_motion"]

ARTIFACT_KIND = "sparsemocap-methods"


def default_jobs() -> int:
    """One evaluation worker per CPU this process may run on."""
    import os

    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def _err(msg: str, code: int = 2) -> int:
    print(f"sparsemocap: error: {msg}", file=sys.stderr)
    return code


def _int_at_least(low: int):
    """An argparse type: an int >= ``low`` (a bad value is refused with the option's name, as argparse does)."""
    import argparse

    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if v < low:
            raise argparse.ArgumentTypeError(f"must be >= {low}, got {v}")
        return v
    parse.__name__ = f"int >= {low}"
    return parse


# --------------------------------------------------------------------------- train


def train_models(cfg: dict, progress=None) -> tuple[dict, dict]:
    """Fit the methods of a checked training config.

    Returns
    -------
    methods : dict of name -> fitted estimator
    provenance : dict (JSON-able): skeleton, sites, rate, trials, seeds, config
    """
    from sparsemocap.model import SHARED_PARAMS
    from sparsemocap.sensors.dataset import THESIS_CATEGORIES

    from .methods import make_method, n_clips_of
    from .protocol import Progress, _seed, _sites
    from .takes import load_trial, make_take, skeleton_to_record

    progress = progress or Progress()
    takes = []
    if cfg["dataset"]:
        from sparsemocap.sensors.dataset import TrainingDataset
        from sparsemocap.sensors.filters import lowpass_motion

        from .takes import EvalTake, model_take

        ds = TrainingDataset.load(cfg["dataset"])
        progress(f"train: {cfg['dataset']}: {len(ds)} takes")
        ref = None
        for t in ds:
            m = t.load_motion()
            ref = m.skeleton if ref is None else ref
            posed = lowpass_motion(m, cfg["pose_cutoff_hz"])  # the poses trained on, as make_take filters them
            takes.append(EvalTake(model_take(t, posed, ref), m, None, {"take": t.name, "provenance": t.provenance}, ref))
    else:
        ref = load_trial(cfg["trials"][0], cfg["data_root"]).skeleton
    for i, trial in enumerate(cfg["trials"]):
        cat = cfg["categories"].get(trial) or THESIS_CATEGORIES.get(trial.split("/")[-1].split(".")[0], "unknown")
        progress(f"train: {trial} ({cat}): synthesising virtual Wii Remotes ({i + 1}/{len(cfg['trials'])})")
        takes.append(make_take(trial, category=cat, seed=_seed(cfg["seed"], i), skeleton=ref, sites=_sites(cfg),
                               rate=cfg["rate"], data_root=cfg["data_root"], frames=cfg["frames"],
                               pose_cutoff_hz=cfg["pose_cutoff_hz"]))
    model_takes = [t.take for t in takes]
    shared = {k: cfg["model"][k] for k in SHARED_PARAMS if k in cfg["model"]}
    n_clips = n_clips_of(model_takes, cfg["model"].get("length", 10), cfg["model"].get("hop"))
    methods = {}
    for name in cfg["methods"]:
        params = dict(cfg["model"]) if name == "ours" else {**shared, **cfg["baselines"].get(name, {})}
        t0 = time.perf_counter()
        progress(f"train: fitting {name} on {n_clips} clips")
        methods[name] = make_method(name, params).fit(model_takes)
        progress(f"train: {name} fitted in {time.perf_counter() - t0:.2f} s")
    prov = {
        "kind": ARTIFACT_KIND,
        "name": cfg["name"],
        "skeleton": skeleton_to_record(ref),
        "sites": cfg["sites"],
        "rate": cfg["rate"],
        "trials": [t.info for t in takes],
        "config": {k: v for k, v in cfg.items() if not k.startswith("_")},
        "config_file": cfg.get("_source"),
    }
    return methods, prov


def _cmd_train(args) -> int:
    from sparsemocap.model import save_model

    from .config import ConfigError, load_train_config
    from .protocol import Progress

    from .takes import trial_path

    try:
        cfg = load_train_config(args.config)
        if args.data:
            cfg["data_root"] = args.data
        for t in cfg.get("trials") or []:  # found before any work (and before the output folder is made)
            trial_path(t, cfg.get("data_root"))
        prepare_output(args.output)
    except (ConfigError, OutputError) as e:
        return _err(str(e))
    except (FileNotFoundError, ValueError) as e:  # DataNotFoundError, a malformed trial id
        return _err(f"{args.config}: trials: {e}")
    progress = Progress(args.quiet)
    t0 = time.perf_counter()
    try:
        from threadpoolctl import threadpool_limits
        with threadpool_limits(1):
            methods, prov = train_models(cfg, progress)
    except (FileNotFoundError, ValueError, KeyError) as e:
        return _err(f"{args.config}: {e}")
    prov["command"] = "sparsemocap " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else ""
    try:
        path = save_model(args.output, methods, provenance=prov)
    except OSError as e:  # checked before training, but the folder can go or fill up meanwhile
        return _err(f"{args.output}: cannot write the model: {e.strerror or e}", 1)
    progress(f"train: wrote {path} ({', '.join(methods)}) in {time.perf_counter() - t0:.1f} s")
    return 0


# --------------------------------------------------------------------------- eval


def _cmd_eval(args) -> int:
    from .config import ConfigError, load_eval_config
    from .protocol import Progress, check_frames, evaluate, locate_trials

    overrides = {}
    if args.frames is not None:
        overrides["frames"] = args.frames
    if args.seeds:
        overrides["seeds"] = dict(zip(("train", "test", "validation"), args.seeds))
    try:
        cfg = load_eval_config(args.config, overrides)
    except ConfigError as e:
        return _err(str(e))
    if args.data:
        cfg["data_root"] = args.data
    if args.only:
        keep = set(args.only)
        unknown = keep - {m["name"] for m in cfg["motions"]} - {cfg["mixed"]["name"]}
        if unknown:
            return _err(f"--only: unknown motion(s) {', '.join(sorted(unknown))}; config has "
                        f"{', '.join(m['name'] for m in cfg['motions'])}, {cfg['mixed']['name']}")
        if cfg["mixed"]["name"] not in keep:
            cfg["mixed"]["motions"] = []
        else:
            keep |= set(cfg["mixed"]["motions"])
        cfg["motions"] = [m for m in cfg["motions"] if m["name"] in keep]
    try:  # every trial found, and long enough, before the output folder is made or any work done
        check_frames(cfg, locate_trials(cfg), "--frames" if args.frames is not None else f"{cfg['_source']}: frames")
        out = prepare_output(args.out, directory=True)
    except (OSError, ValueError) as e:  # DataNotFoundError is an OSError, OutputError a ValueError
        return _err(str(e))
    progress = Progress(args.quiet)
    t0 = time.perf_counter()
    try:
        results = evaluate(cfg, progress, threads=args.threads or None, jobs=args.jobs or default_jobs())
    except (OSError, ValueError) as e:  # a trial that cannot be read (malformed, unreadable); candidates' own
        return _err(f"eval: {e}", 1)    # failures are rows, not errors
    command = "sparsemocap " + " ".join(shlex.quote(a) for a in (args.argv or sys.argv[1:]))
    try:
        elapsed = _write_eval(results, out, cfg, command, plots=cfg["plots"] and not args.no_plots, t0=t0)
    except OSError as e:
        return _err(f"{out}: cannot write the results: {e.strerror or e} ({getattr(e, 'filename', '') or out})", 1)
    progress(f"eval: wrote {out / 'table.md'}, {out / 'table.csv'} in {elapsed:.1f} s")
    if not args.quiet:
        print((out / "table.md").read_text())
    failed = _failed_choices(results)
    if failed:
        return _err(f"eval: the chosen candidate failed on the test: {'; '.join(failed)} (rows marked FAILED in "
                    f"{out / 'table.md'}, reasons under its Failures)", 1)
    return 0


def _write_eval(results, out, cfg, command, plots: bool, t0: float) -> float:
    """Every output file of ``eval`` in ``out`` (others already there are left alone); the seconds since ``t0``."""
    from .tables import write_categories, write_csv, write_markdown, write_selection

    write_csv(results, out / "table.csv")
    write_markdown(results, out / "table.md", command=command, config_source=cfg["_source"])
    write_selection(results, out / "selection.json")
    write_categories(results, out / "categories.csv")  # mixed model only
    if plots:
        from .plots import plot_all
        plot_all(results, out, cfg["rate"])
    elapsed = time.perf_counter() - t0
    (out / "run.json").write_text(json.dumps({"command": command, "seconds": elapsed, "config": cfg["_source"],
                                              "notes": [n for r in results for n in r.notes]}, indent=2))
    return elapsed


def _failed_choices(results) -> list[str]:
    """``"motion: method, ..."`` for each test whose row of a method's chosen candidate failed.

    Only the chosen rows count (``ours``, each baseline, the reference rows):
    a failed ``ours:<variant>`` row that was not chosen costs the table nothing.
    """
    by_test = {}
    for res in results:
        for r in res.rows:
            if getattr(r, "failed", False) and ":" not in r.method:
                by_test.setdefault(r.motion, []).append(r.method)
    return [f"{motion}: {', '.join(methods)}" for motion, methods in by_test.items()]


# --------------------------------------------------------------------------- reconstruct


def _load_methods(path):
    from sparsemocap.model import load_model
    from sparsemocap.model.artifact import ArtifactError, read_meta

    meta = read_meta(path)
    prov = meta.get("provenance", {})
    if prov.get("kind") != ARTIFACT_KIND or "skeleton" not in prov:
        raise ArtifactError(f"{path}: not written by `sparsemocap train` (provenance kind {prov.get('kind')!r}, "
                            f"expected {ARTIFACT_KIND!r} with a skeleton)")
    methods = load_model(path)
    if not isinstance(methods, dict):
        raise ArtifactError(f"{path}: expected a set of methods, got a single {type(methods).__name__}")
    return methods, prov


def reconstruct_motion(methods: dict, prov: dict, motion, method: str = "ours", seed: int = 2):
    """Reconstruct ``motion`` (the performance) from its virtual sensors with a trained method.

    Returns
    -------
    Motion
        On the model's skeleton, at ``motion.fps``, exactly ``motion.n_frames``
        frames (frame ``i`` is the reconstruction of input frame ``i``).

    Raises
    ------
    KeyError
        ``method`` is not in the model.
    ValueError
        ``motion`` is shorter than one window of the method at the model rate.
    """
    from sparsemocap.motion import Motion
    from sparsemocap.sensors.dataset import THESIS_CATEGORIES

    from .protocol import _sites
    from .takes import sensor_take, skeleton_from_record

    if method not in methods:
        raise KeyError(f"method {method!r} is not in the model (has {', '.join(methods)})")
    sk = skeleton_from_record(prov["skeleton"])
    rate = float(prov.get("rate", 60.0))
    _check_long_enough(motion, rate, getattr(methods[method], "length", None), method)
    ds = sensor_take(motion, category=THESIS_CATEGORIES.get(motion.name, "unknown"), seed=seed,
                     sites=_sites({"sites": prov.get("sites")}), rate=rate)
    rot, root = methods[method].reconstruct(np.concatenate([ds.accel, ds.gyro], axis=-1))
    rec = Motion(sk, root, rot, rate, name=f"{motion.name}-{method}")
    if rec.fps != motion.fps:
        rec = rec.resample(motion.fps)
    n = motion.n_frames
    if rec.n_frames < n:  # the last input frames fall after the last model frame: hold the pose
        pad = n - rec.n_frames
        rec = Motion(sk, np.concatenate([rec.root_translation, np.repeat(rec.root_translation[-1:], pad, 0)]),
                     np.concatenate([rec.rotations, np.repeat(rec.rotations[-1:], pad, 0)]), motion.fps, name=rec.name)
    elif rec.n_frames > n:
        rec = rec.cut(0, n)
    return rec


def _check_long_enough(motion, rate: float, length, method: str) -> None:
    """Refuse a motion shorter than one window of ``length`` frames at the model ``rate`` (no observation to decode)."""
    if length is None:
        return
    kept = int(np.floor((motion.n_frames - 1) * rate / motion.fps + 1e-4)) + 1  # Motion.resample's frame count
    if kept < length:
        need = int(np.ceil((length - 1) * motion.fps / rate - 1e-4)) + 1
        raise ValueError(f"{motion.n_frames} frame(s) at {motion.fps:g} fps are {kept} at the model rate of "
                         f"{rate:g} Hz, shorter than one window of {method} ({length} frames); "
                         f"give at least {need} frames")


def _cmd_reconstruct(args) -> int:
    from sparsemocap.model.artifact import ArtifactError
    from sparsemocap.motion import MotionFormatError, load_motion, write_bvh

    if bool(args.recording) == bool(args.motion):
        return _err("give either --motion TRIAL (a trial id such as 02_02, an .amc or a .bvh) or --recording run.mcap")
    try:
        prepare_output(args.output)
        methods, prov = _load_methods(args.model)
    except (ArtifactError, OutputError) as e:
        return _err(str(e))
    if args.recording:
        return _reconstruct_recording(args, methods, prov)
    from sparsemocap.motion.io import SkeletonNotFoundError

    try:
        motion = load_motion(args.motion, args.asf)
    except SkeletonNotFoundError as e:
        return _err(str(e.with_option("--asf ASF")))
    except (FileNotFoundError, MotionFormatError) as e:
        return _err(str(e))
    try:
        rec = reconstruct_motion(methods, prov, motion, args.method, args.seed)
    except KeyError as e:
        return _err(str(e.args[0]))
    except ValueError as e:  # too short, or a motion the virtual remotes cannot be driven with
        return _err(f"{args.motion}: {e}")
    if args.on_input_skeleton:
        from sparsemocap.motion.retarget import retarget
        rec = retarget(rec, motion.skeleton, name=rec.name)
    try:
        path = write_bvh(rec, args.output)
    except OSError as e:  # checked before decoding, but the folder can go or fill up meanwhile
        return _err(f"{args.output}: cannot write the BVH: {e.strerror or e}", 1)
    if not args.quiet:
        print(f"reconstruct: {motion.name} ({motion.n_frames} frames at {motion.fps:g} fps) with {args.method} -> {path}",
              file=sys.stderr)
    return 0


def _reconstruct_recording(args, methods, prov) -> int:
    """``--recording``: decode the ``/<site>/imu`` topics of an MCAP as the live graph does; BVH at the model rate."""
    from sparsemocap.graph.bag import BagError
    from sparsemocap.motion import Motion, write_bvh
    from sparsemocap.pipeline.offline import reconstruct_recording
    from sparsemocap.sensors.sites import DEFAULT_SITES

    from .protocol import _sites
    from .takes import skeleton_from_record

    if args.method not in methods:
        return _err(f"method {args.method!r} is not in the model (has {', '.join(methods)})")
    sites = [s.name for s in (_sites({"sites": prov.get("sites")}) or DEFAULT_SITES)]
    try:
        _, rot, root = reconstruct_recording(methods[args.method], args.recording, sites)
    except (BagError, ValueError) as e:
        return _err(str(e))
    rate = float(prov.get("rate", 60.0))
    rec = Motion(skeleton_from_record(prov["skeleton"]), root, rot, rate, name=f"recording-{args.method}")
    try:
        path = write_bvh(rec, args.output)
    except OSError as e:
        return _err(f"{args.output}: cannot write the BVH: {e.strerror or e}", 1)
    if not args.quiet:
        print(f"reconstruct: {args.recording} ({rec.n_frames} frames at {rate:g} fps, frame 0 = the recording's "
              f"first instant with every site) with {args.method} -> {path}", file=sys.stderr)
    return 0


# --------------------------------------------------------------------------- registration


def register(sub) -> None:
    p = sub.add_parser("train", help="fit ours and the four baselines from a training config, write a model file",
                       description="Fit the thesis's method and the four baselines on the trials of CONFIG "
                                   "(see config/train.yaml) and write one versioned model file.")
    p.add_argument("config", help="training config YAML (e.g. config/train.yaml)")
    p.add_argument("-o", "--output", required=True, help="model file to write (e.g. model.smc)")
    p.add_argument("--data", help="CMU data folder (default: $SPARSEMOCAP_DATA / config/data.yaml / ../shared/data)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("eval", help="held-out evaluation of ours, the baselines and reference rows (Table 5.2)",
                       description="Run the evaluation protocol of CONFIG (default config/eval.yaml) and write "
                                   "DIR/table.md, DIR/table.csv, DIR/selection.json, DIR/run.json, PNG plots and, "
                                   "when the mixed model is evaluated, DIR/categories.csv. Files already in DIR "
                                   "that this run does not write are left as they are. Every trial is found "
                                   "before any work. Exit status 1 if a method's chosen candidate failed on a test "
                                   "(the files are still written, its rows marked FAILED).")
    p.add_argument("config", nargs="?", default=None, help="evaluation config YAML (default config/eval.yaml)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--only", nargs="+", metavar="MOTION", help="evaluate only these motions (names in the config)")
    p.add_argument("--frames", type=_int_at_least(1), metavar="N",
                   help="use only the first N mocap frames of every trial (quick runs; at least one window)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--seeds", type=_int_at_least(0), nargs=3, metavar=("TRAIN", "TEST", "VALIDATION"),
                   help="noise seeds overriding the config's seeds (for seed-sensitivity runs)")
    p.add_argument("--data", help="CMU data folder")
    p.add_argument("--threads", type=_int_at_least(0), default=1, help="BLAS threads (default 1: fastest on a shared machine; 0 = library default)")
    p.add_argument("-j", "--jobs", type=_int_at_least(0), default=0, metavar="N",
                   help="worker processes for the models' validations and tests (default 0: one per CPU; 1 = none); "
                        "the results do not depend on it")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines, no table on stdout")
    p.set_defaults(func=_cmd_eval, argv=None)

    p = sub.add_parser("reconstruct", help="reconstruct a trial from its virtual Wii Remotes, write BVH",
                       description="Drive virtual Wii Remotes with a mocap trial and write what a trained method "
                                   "reconstructs as BVH at the mocap frame rate, one output frame per input frame.")
    p.add_argument("--model", required=True, help="model file from `sparsemocap train`")
    p.add_argument("--motion", help="trial id (02_02), .amc or .bvh file")
    p.add_argument("--asf", help="skeleton of an .amc (default: <subject>.asf beside it)")
    p.add_argument("--recording", help="recorded MCAP with /<site>/imu topics (instead of --motion); BVH at the model rate")
    p.add_argument("--method", default="ours", choices=["ours", "knn", "pca", "lda", "polynomial"],
                   help="which of the model's methods reconstructs (default ours; the model must hold it)")
    p.add_argument("--seed", type=_int_at_least(0), default=2,
                   help="noise seed of the virtual remotes, >= 0 (default 2, the test seed)")
    p.add_argument("--on-input-skeleton", action="store_true",
                   help="retarget the result onto the input motion's skeleton (default: the model's skeleton)")
    p.add_argument("-o", "--output", required=True, help="BVH file to write")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary line on stderr")
    p.set_defaults(func=_cmd_reconstruct)
