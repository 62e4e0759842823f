"""Parse a node's command line (the ROS 2 ``--ros-args`` subset) into :class:`NodeOptions`.

``sparsemocap run EXEC --ros-args -r __node:=left -r __ns:=/left_wrist -r imu:=/x/imu
-p rate:=100.0 --params-file config/calibrator.yaml``

- ``-r/--remap from:=to``: topic remap; ``__node:=name`` renames the node, ``__ns:=/ns`` sets its namespace;
- ``-p/--param name:=value``: a parameter override, the value parsed as YAML;
- ``--params-file FILE``: a ROS 2 parameter file (see :mod:`sparsemocap.graph.params`);
- ``--graph ADDRESS``: the graph to join (else ``$SPARSEMOCAP_GRAPH`` or the default).

Anything else after ``--ros-args`` is a :class:`~sparsemocap.graph.names.ConfigurationError`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from sparsemocap.graph.names import ConfigurationError, validate_namespace, validate_node_name, validate_topic_name
from sparsemocap.graph.params import parse_param_value

__all__ = ["NodeOptions", "parse_ros_args"]


@dataclass
class NodeOptions:
    """How to configure a node from outside its code (what rclpy reads from ``--ros-args``).

    Parameters
    ----------
    graph : str or None
        Graph address (``ipc:///dir`` or ``tcp://host:port``); None means
        ``$SPARSEMOCAP_GRAPH`` or the per-user default.
    node_name, namespace : str or None
        Overrides of the name and namespace the node's code passes to ``Node``.
    remaps : dict of str to str
        Topic remap rules ``{from: to}``.
    parameter_overrides : dict
        ``-p`` values (highest precedence), parsed as YAML.
    parameter_texts : dict of str to str
        The same ``-p`` values as typed, so a string parameter given ``-p trial:=02_02``
        gets ``"02_02"`` rather than what YAML makes of it (the int 130).
    params_files : list of str
        Parameter files, later ones winning.
    intra_process : sparsemocap.graph.node.IntraProcess or None
        The table shared by the nodes of one container (set by
        :class:`~sparsemocap.graph.container.ComponentContainer`): messages between them are
        handed over as objects. None: every message goes through the sockets.
    """

    graph: str | None = None
    node_name: str | None = None
    namespace: str | None = None
    remaps: dict[str, str] = field(default_factory=dict)
    parameter_overrides: dict[str, Any] = field(default_factory=dict)
    parameter_texts: dict[str, str] = field(default_factory=dict)
    params_files: list[str] = field(default_factory=list)
    intra_process: Any = None

    @classmethod
    def from_args(cls, argv: list[str]) -> "NodeOptions":
        return parse_ros_args(argv)


def _split_rule(flag: str, text: str) -> tuple[str, str]:
    if ":=" not in text:
        raise ConfigurationError(f"{flag} expects 'name:=value', got {text!r}")
    key, value = text.split(":=", 1)
    if not key:
        raise ConfigurationError(f"{flag} expects 'name:=value', got {text!r} (empty name)")
    return key, value


def parse_ros_args(argv: list[str]) -> NodeOptions:
    """Parse ``[--ros-args] (-r R | -p P | --params-file F | --graph G)...`` into :class:`NodeOptions`.

    Arguments before ``--ros-args`` (if it is present) are not allowed: nodes take
    their configuration as parameters only.
    """
    args = list(argv)
    if "--ros-args" in args:
        i = args.index("--ros-args")
        if i:
            raise ConfigurationError(f"unexpected argument(s) before --ros-args: {' '.join(args[:i])}")
        args = args[i + 1:]
    opts = NodeOptions()
    it = iter(args)
    for arg in it:
        if arg == "--ros-args":
            continue
        if arg in ("-r", "--remap", "-p", "--param", "--params-file", "--graph"):
            try:
                value = next(it)
            except StopIteration:
                raise ConfigurationError(f"{arg} needs a value") from None
        elif arg.startswith("--params-file="):
            arg, value = "--params-file", arg.split("=", 1)[1]
        elif arg.startswith("--graph="):
            arg, value = "--graph", arg.split("=", 1)[1]
        else:
            raise ConfigurationError(f"unknown node argument {arg!r} (expected -r from:=to, -p name:=value, "
                                     "--params-file FILE or --graph ADDRESS)")
        if arg in ("-r", "--remap"):
            key, val = _split_rule(arg, value)
            if key == "__node" or key == "__name":
                opts.node_name = validate_node_name(val)
            elif key == "__ns":
                opts.namespace = validate_namespace(val)
            else:
                opts.remaps[validate_topic_name(key)] = validate_topic_name(val)
        elif arg in ("-p", "--param"):
            key, val = _split_rule(arg, value)
            opts.parameter_overrides[key] = parse_param_value(val)
            opts.parameter_texts[key] = val
        elif arg == "--params-file":
            opts.params_files.append(value)
        else:
            opts.graph = value
    return opts
