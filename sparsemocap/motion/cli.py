"""CLI verbs: ``motion info FILE``, ``motion convert IN -o OUT.bvh``, ``data fetch TRIAL...``, ``data path``."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np


def _load(args):
    from .io import SkeletonNotFoundError, load_motion
    from .data import find_trial
    import re
    src = args.file
    if not Path(src).exists() and re.match(r"^\d+_\d+$", src):
        src = find_trial(src, getattr(args, "data", None))
    try:
        return load_motion(src, asf=args.asf, fps=args.fps, unit=args.unit)
    except SkeletonNotFoundError as exc:  # on the command line the skeleton is given with --asf
        raise exc.with_option("--asf ASF") from None


def _positive(text: str) -> float:
    """An argparse type: a finite number > 0 (a NaN or 0 unit, a 0 fps would make a broken file).

    argparse prefixes the message with the option ("argument --unit: ...").
    """
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return v


def _info(args) -> int:
    m = _load(args)
    sk = m.skeleton
    pos, _ = m.fk()
    print(f"motion    {m.name}  ({m.source})")
    print(f"format    {m.meta.get('format')}  file units: {m.meta.get('file_units')}")
    if m.meta.get("asf"):
        print(f"skeleton  {m.meta['asf']}")
    print(f"joints    {sk.n_joints} ({sk.kind}): {' '.join(sk.joint_names)}")
    print(f"frames    {m.n_frames} at {m.fps:g} fps = {m.duration:.3f} s")
    lo, hi = pos[..., 1].min(), pos[..., 1].max()
    print(f"height    joints span y = {lo:.3f} .. {hi:.3f} m (Y up); root travels "
          f"{np.linalg.norm(m.root_translation[-1] - m.root_translation[0]):.3f} m")
    return 0


def _convert(args) -> int:
    from sparsemocap.resources import prepare_output

    from .bvh import write_bvh
    prepare_output(args.output)  # an OutputError (a ValueError) is reported like a bad input, before the load
    m = _load(args)
    if args.start is not None or args.stop is not None:
        m = m.cut(args.start or 0, args.stop)
    if args.resample is not None:
        m = m.resample(args.resample)
    if args.mirror:
        m = m.mirror()
    out = write_bvh(m, args.output)
    print(f"wrote {out}: {m.n_frames} frames at {m.fps:g} fps, {m.skeleton.n_joints} joints (centimetres)")
    return 0


def _fetch(args) -> int:
    from .data import FetchError, fetch_trials
    try:
        paths = fetch_trials(args.trials, dest=args.dest, base_url=args.base_url, timeout=args.timeout)
    except FetchError as exc:
        print(f"sparsemocap data fetch: {exc}", file=sys.stderr)
        return 1
    for p in paths:
        print(p)
    return 0


def _path(args) -> int:
    from .data import data_root
    print(data_root(args.data))
    return 0


def _guard(func):
    def run(args):
        from .skeleton import MotionFormatError
        try:
            return func(args)
        except (MotionFormatError, FileNotFoundError, KeyError, ValueError) as exc:
            msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
            print(f"sparsemocap: {msg}", file=sys.stderr)
            return 1
    return run


def register(subparsers) -> None:
    from .data import CMU_BASE_URL
    motion = subparsers.add_parser("motion", help="inspect and convert motion files (ASF/AMC, BVH)")
    msub = motion.add_subparsers(dest="motion_verb", metavar="VERB", required=True)

    def common(p):
        p.add_argument("file", metavar="FILE", help="an .amc or .bvh file, or a CMU trial id such as 02_01")
        p.add_argument("--asf", help="ASF skeleton of an AMC (default: <subject>.asf beside it)")
        p.add_argument("--fps", type=_positive, help="AMC frame rate (default: CMU INDEX.txt, else 120)")
        p.add_argument("--unit", type=_positive, help="metres per file length unit (default: ASF :units / BVH detected)")
        p.add_argument("--data", help="data root for trial ids (default: see 'sparsemocap data path')")

    info = msub.add_parser("info", help="skeleton, frames, rate, duration, units of a motion file")
    common(info)
    info.set_defaults(func=_guard(_info))
    conv = msub.add_parser("convert", help="write a motion as BVH (centimetres), e.g. for Blender")
    common(conv)
    conv.add_argument("-o", "--output", required=True, help="output .bvh path")
    conv.add_argument("--start", type=int, help="first frame to keep (0-based)")
    conv.add_argument("--stop", type=int, help="frame to stop before")
    conv.add_argument("--resample", type=_positive, metavar="FPS", help="resample to this frame rate (slerp)")
    conv.add_argument("--mirror", action="store_true", help="mirror left/right")
    conv.set_defaults(func=_guard(_convert))

    data = subparsers.add_parser("data", help="where the CMU data are; download trials")
    dsub = data.add_subparsers(dest="data_verb", metavar="VERB", required=True)
    fetch = dsub.add_parser("fetch", help="download CMU trials (AMC + ASF) into the cache")
    fetch.add_argument("trials", nargs="+", metavar="TRIAL", help="trial ids such as 02_01")
    fetch.add_argument("--dest", help="folder to download into (default: ~/.cache/sparsemocap/data)")
    fetch.add_argument("--base-url", default=CMU_BASE_URL, help=f"default {CMU_BASE_URL}")
    fetch.add_argument("--timeout", type=float, default=5.0, help="seconds to wait for the server (default 5)")
    fetch.set_defaults(func=_guard(_fetch))
    path = dsub.add_parser("path", help="print the data root in use")
    path.add_argument("--data", help="explicit data root")
    path.set_defaults(func=_guard(_path))
