"""The ``sparsemocap`` command: one verb per area, each registered by its own module.

Every area module below exposes ``register(subparsers)``, which adds its verbs and
sets ``func`` on each parser to a callable taking the parsed ``args`` and returning an
exit code. Only the module owning the verb being run is imported, so starting a node
(``sparsemocap run ...``, many at once under ``launch``) does not pay for scipy,
scikit-learn or VTK; ``--help`` imports them all.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# module -> the verbs it registers, in the order shown by --help.
VERB_MODULES: dict[str, tuple[str, ...]] = {
    "sparsemocap.graph.cli": ("run", "daemon", "keys", "node", "topic", "graph"),
    "sparsemocap.graph.launch_cli": ("launch",),
    "sparsemocap.graph.bag_cli": ("bag",),
    "sparsemocap.motion.cli": ("motion", "data"),
    "sparsemocap.sensors.cli": ("dataset",),
    "sparsemocap.sensors.wiimote_cli": ("wiimote",),
    "sparsemocap.eval.cli": ("train", "eval", "reconstruct"),
    "sparsemocap.pipeline.cli": ("demo",),
}


def build_parser(verb: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; with ``verb`` given, only that verb's module is loaded."""
    parser = argparse.ArgumentParser(
        prog="sparsemocap",
        description="Drive a full-body 3D character from a few Wii Remotes: a ROS 2-style node graph over ZeroMQ.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {importlib.import_module('sparsemocap').__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    modules = [m for m, verbs in VERB_MODULES.items() if verb in verbs] or list(VERB_MODULES)
    for name in modules:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv[0] if argv else None)
    args, extra = parser.parse_known_args(argv)
    # a verb whose positional list may be interleaved with options (launch FILE --print a:=1) names it;
    # argparse would have matched that list before the option and refused what follows it
    into = getattr(args, "intermixed", None)
    if extra and into and not any(e.startswith("-") for e in extra):
        getattr(args, into).extend(extra)
    elif extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `sparsemocap topic echo ... | head`
        sys.stderr.close()
        return 0


if __name__ == "__main__":
    sys.exit(main())
