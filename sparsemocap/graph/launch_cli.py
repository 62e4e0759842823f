"""The ``launch`` verb: ``sparsemocap launch FILE.yaml [name:=value ...]``."""

from __future__ import annotations

import argparse
import os
import shlex
import sys

import yaml

from sparsemocap.graph.launch import LaunchError, declared_arguments, parse_cli_arguments, parse_launch_file


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "launch",
        help="start a graph from a YAML launch file",
        description="Start the processes of a YAML launch file (ROS 2 launch_yaml subset), supervise them "
                    "(respawn, required) and stop them all on Ctrl-C/SIGTERM.",
        epilog="Launch arguments are given as name:=value. FILE is a path or the name of a file in the "
               "project's launch/ folder (e.g. 'sim.yaml').",
    )
    p.add_argument("file", metavar="FILE", help="launch file (path or name in launch/)")
    p.add_argument("arguments", nargs="*", metavar="name:=value", help="launch arguments")
    p.set_defaults(intermixed="arguments")  # name:=value pairs may also follow the options
    p.add_argument("--show-args", "-s", action="store_true", help="list the file's launch arguments and exit")
    p.add_argument("--print", "-p", dest="dry_run", action="store_true",
                   help="print the resolved processes (commands, namespaces, parameters) without starting anything")
    p.add_argument("--max-deaths", type=int, default=5, metavar="N",
                   help="a respawning node that dies N times within --death-window is left down (default 5)")
    p.add_argument("--death-window", type=float, default=60.0, metavar="S", help="seconds (default 60)")
    p.add_argument("--sigint-timeout", type=float, default=5.0, metavar="S",
                   help="seconds to wait after SIGINT before SIGTERM at shutdown (default 5)")
    p.add_argument("--sigterm-timeout", type=float, default=5.0, metavar="S",
                   help="seconds to wait after SIGTERM before SIGKILL at shutdown (default 5)")
    p.add_argument("--no-daemon", action="store_true", help="do not start the graph daemon (nor watch it and replace it when it dies)")
    p.set_defaults(func=_main)


def _show_args(file: str) -> int:
    args = declared_arguments(file)
    if not args:
        print("no launch arguments")
        return 0
    for a in args:
        default = "(required)" if a.default is None else f"(default: {a.default!r})"
        print(f"'{a.name}': {a.description or 'no description'}")
        print(f"    {default}" + (f"  choices: {', '.join(a.choices)}" if a.choices else ""))
    return 0


def format_plan(plan) -> str:
    """Human-readable listing of the resolved processes (``--print``)."""
    lines = [f"# {plan.file}: {len(plan.processes)} process(es)"]
    if plan.arguments:
        lines.append("# arguments: " + ", ".join(f"{k}:={v}" for k, v in plan.arguments.items()))
    for a in plan.processes:
        lines.append("")
        if a.kind == "container":
            lines.append(f"{a.fqn}  (container of {', '.join(n.fqn for n in a.nodes)}, {a.where})")
            lines.append("  cmd: " + shlex.join(a.command("<params-file>")))
        elif a.kind == "node":
            lines.append(f"{a.fqn}  (node {a.exec_name!r}, {a.where})")
            lines.append("  cmd: " + shlex.join(a.command("<params-file>")))
        else:
            lines.append(f"{a.label}  (executable, {a.where})")
            lines.append("  cmd: " + shlex.join(a.command()))
        flags = [f"respawn: {'true' if a.respawn else 'false'}"]
        if a.respawn:
            flags.append(f"respawn_delay: {a.respawn_delay:g} s")
        flags.append(f"required: {'true' if a.required else 'false'}")
        flags.append(f"output: {a.output}")
        lines.append("  " + ", ".join(flags))
        if a.remaps:
            lines.append("  remap: " + ", ".join(f"{s}:={d}" for s, d in a.remaps))
        if a.env:
            lines.append("  env: " + ", ".join(f"{k}={v}" for k, v in a.env.items()))
        if a.kind != "executable":
            text = yaml.safe_dump(a.params_document(), sort_keys=False, default_flow_style=False).rstrip()
            lines.append("  params file:")
            lines.extend("    " + line for line in text.splitlines())
    return "\n".join(lines)


def _main(args: argparse.Namespace) -> int:
    try:
        if args.show_args:
            return _show_args(args.file)
        plan = parse_launch_file(args.file, parse_cli_arguments(args.arguments))
    except LaunchError as exc:
        print(f"sparsemocap launch: error: {exc}", file=sys.stderr)
        return 2
    if args.dry_run:
        try:
            print(format_plan(plan), flush=True)
        except BrokenPipeError:  # `--print | head`
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    from sparsemocap.graph.supervisor import Supervisor

    sup = Supervisor(plan.processes, start_daemon=not args.no_daemon, max_deaths=args.max_deaths,
                     death_window=args.death_window, sigint_timeout=args.sigint_timeout,
                     sigterm_timeout=args.sigterm_timeout)
    return sup.run()
