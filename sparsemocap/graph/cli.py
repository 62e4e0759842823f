"""Graph verbs: ``run``, ``daemon``, ``keys``, ``node``, ``topic`` and ``graph``.

Every verb joins the graph given by ``--graph`` or ``$SPARSEMOCAP_GRAPH`` (default: the
per-user IPC graph). Introspection asks the daemon's registry; ``topic echo/hz/pub``
join the running graph as a hidden node (name starting with ``_``), no restart needed.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import signal
import sys
import time

__all__ = ["register", "run_node", "node_command", "node_help", "declared_parameters", "load_executable", "EXIT_CONFIG", "EXIT_NO_DAEMON"]

EXIT_CONFIG = 78       # EX_CONFIG: the launcher does not respawn these
EXIT_NO_DAEMON = 69    # EX_UNAVAILABLE


def _sigterm_as_interrupt() -> None:
    def handler(signum, frame):
        raise KeyboardInterrupt
    signal.signal(signal.SIGTERM, handler)


def _setup_logging(level: str = "INFO") -> None:
    logging.basicConfig(level=getattr(logging, level.upper(), logging.INFO), stream=sys.stderr,
                        format="[%(levelname)s] [%(name)s]: %(message)s")


def _err(msg: str) -> None:
    print(f"sparsemocap: error: {msg}", file=sys.stderr, flush=True)


# -- run -------------------------------------------------------------------------------------
def node_command(executable: str, ros_args: list[str] | None = None) -> list[str]:
    """argv that runs a node executable: ``sparsemocap run EXEC --ros-args ...`` with this Python."""
    args = list(ros_args or [])
    if args and args[0] != "--ros-args":
        args = ["--ros-args", *args]
    return [sys.executable, "-m", "sparsemocap", "run", executable, *args]


def load_executable(name: str):
    """The node class registered as ``name`` in :data:`sparsemocap.nodes.EXECUTABLES`."""
    from sparsemocap.graph.names import ConfigurationError
    from sparsemocap.nodes import EXECUTABLES

    if name not in EXECUTABLES:
        raise ConfigurationError(f"unknown executable {name!r}; known: {', '.join(sorted(EXECUTABLES))}")
    module, _, attr = EXECUTABLES[name].partition(":")
    return getattr(importlib.import_module(module), attr)


def run_node(name: str, argv: list[str]) -> int:
    """Build executable ``name`` from ROS-style ``argv``, check its parameters, spin it; return the exit code."""
    from sparsemocap.graph.args import parse_ros_args
    from sparsemocap.graph.names import ConfigurationError
    from sparsemocap.graph.node import DaemonNotRunning, GraphError, live_nodes

    _sigterm_as_interrupt()
    node = None
    try:
        from sparsemocap.graph.container import CONTAINER_EXECUTABLE

        if name == CONTAINER_EXECUTABLE:
            return _run_container(argv)
        options = parse_ros_args(argv)
        cls = load_executable(name)
        node = cls(options=options)
        node.check_parameters()
        node.spin()
        return 0
    except KeyboardInterrupt:
        return 0
    except ConfigurationError as exc:
        _err(str(exc))
        return EXIT_CONFIG
    except DaemonNotRunning as exc:
        _err(str(exc))
        return EXIT_NO_DAEMON
    except GraphError as exc:
        _err(str(exc))
        return 1
    finally:
        for n in list(live_nodes):  # includes a node whose own __init__ raised after Node.__init__
            try:
                n.destroy_node()
            except Exception:
                pass


def _run_container(argv: list[str]) -> int:
    """``run component_container``: load every ``--node`` into one container and spin it.

    A node's configuration error stops the whole container before it spins (exit 78, as a
    single node's would); the caller's ``finally`` destroys the nodes already built.
    """
    from sparsemocap.graph.container import ComponentContainer, parse_container_args, resolve_node_class
    from sparsemocap.graph.names import ConfigurationError

    own, specs = parse_container_args(argv)
    if not specs:
        raise ConfigurationError("component_container: no nodes to load (give --node EXEC [--ros-args ...] per node)")
    container = ComponentContainer(own.node_name or "component_container", graph=own.graph)
    for exe, opts in specs:
        node = container.load_node(resolve_node_class(exe), opts)
        node.check_parameters()
    container.spin()
    return 0


def declared_parameters(cls) -> list[tuple[str, str, str]]:
    """``(name, default source, description)`` of each ``declare_parameter("name", ...)`` in ``cls``'s code.

    Read from the class's source (and its bases' up to :class:`Node`), so ``--help`` can list
    a node's parameters without joining a graph; names that are not literals are skipped.
    """
    import ast
    import inspect
    import textwrap

    from sparsemocap.graph.node import Node

    found: dict[str, tuple[str, str, str]] = {}
    for klass in reversed([k for k in cls.__mro__ if issubclass(k, Node) and k is not Node]):
        try:
            src = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        for call in ast.walk(ast.parse(src)):
            if not (isinstance(call, ast.Call) and isinstance(call.func, ast.Attribute)
                    and call.func.attr == "declare_parameter" and call.args
                    and isinstance(call.args[0], ast.Constant) and isinstance(call.args[0].value, str)):
                continue
            args = call.args + [kw.value for kw in call.keywords]
            default = _default_text(ast.get_source_segment(src, args[1]), inspect.getmodule(klass)) if len(args) > 1 else "?"
            desc = args[2].value if len(args) > 2 and isinstance(args[2], ast.Constant) else ""
            found[call.args[0].value] = (call.lineno, call.args[0].value, default, str(desc))
    return [row[1:] for row in sorted(found.values())]


def _default_text(expr: str, module) -> str:
    """A default's value as ``repr`` where it depends only on module names (``float(DEFAULT_X)``), else its code."""
    try:  # our own source, module-level names only: a local or ``self`` raises and keeps the code text
        return repr(eval(expr, dict(vars(module))))  # noqa: S307
    except Exception:
        return expr


def node_help(name: str) -> str:
    """``run EXEC --help``: how to pass ROS arguments, the executable's documentation and its parameters.

    A node's module docstring is its manual (topics, behaviour), as ``ros2 run PKG EXEC --help``
    shows the executable's own help; the parameter list comes from the code that declares them.
    """
    import inspect

    from sparsemocap.graph.container import CONTAINER_EXECUTABLE, ComponentContainer

    cls = ComponentContainer if name == CONTAINER_EXECUTABLE else load_executable(name)
    doc = inspect.getdoc(inspect.getmodule(cls)) or inspect.getdoc(cls) or f"{name}: (no documentation)"
    usage = (f"usage: sparsemocap run {name} [--ros-args] [-r __node:=NAME] [-r __ns:=/NS] [-r FROM:=TO] "
             "[-p NAME:=VALUE] [--params-file FILE] [--graph ADDRESS]")
    if name == CONTAINER_EXECUTABLE:
        usage += " --node EXEC [--ros-args ...] [--node EXEC [--ros-args ...]] ..."
    text = f"{usage}\n\n{doc}\n"
    params = declared_parameters(cls) if name != CONTAINER_EXECUTABLE else []
    if params:
        width = max(len(f"{n} = {d}") for n, d, _ in params)
        rows = "\n".join(f"  {f'{n} = {d}':<{width}}  {desc}".rstrip() for n, d, desc in params)
        text += f"\nparameters (-p NAME:=VALUE, default):\n{rows}\n"
    return text


def _cmd_run(args) -> int:
    _setup_logging(args.log_level)
    argv = list(args.node_args)
    if any(a in ("-h", "--help") for a in argv):  # values are name:=value, never a bare -h
        from sparsemocap.graph.names import ConfigurationError

        try:
            sys.stdout.write(node_help(args.executable))
        except ConfigurationError as exc:
            _err(str(exc))
            return EXIT_CONFIG
        return 0
    if args.graph:
        argv += ["--graph", args.graph]
    return run_node(args.executable, argv)


# -- daemon and keys -------------------------------------------------------------------------
def _cmd_daemon(args) -> int:
    from sparsemocap.graph.daemon import DaemonError, GraphDaemon
    from sparsemocap.graph.security import KeyError_, keys_from_env, load_keys

    _setup_logging(args.log_level)
    try:
        keys = load_keys(args.keys) if args.keys else keys_from_env()
        GraphDaemon(args.bind or args.graph, keys).run()
    except (DaemonError, KeyError_, ValueError) as exc:
        _err(str(exc))
        return EXIT_CONFIG
    except KeyboardInterrupt:
        pass
    return 0


def _cmd_keys(args) -> int:
    from sparsemocap.graph.security import KeyError_, generate_keys

    try:
        d = generate_keys(args.directory, force=args.force)
    except KeyError_ as exc:
        _err(str(exc))
        return 1
    print(f"wrote CURVE keys to {d}: server.key(_secret), client.key(_secret), authorized/")
    print(f"daemon: sparsemocap daemon --bind tcp://0.0.0.0:PORT --keys {d}")
    print(f"nodes:  export SPARSEMOCAP_KEYS={d} SPARSEMOCAP_GRAPH=tcp://DAEMON_HOST:PORT")
    return 0


# -- introspection ---------------------------------------------------------------------------
def _graph(args) -> dict | None:
    from sparsemocap.graph.daemon import request
    from sparsemocap.graph.transport import graph_address

    reply = request(args.graph, {"op": "graph"}, timeout=args.timeout)
    if reply is None:
        _err(f"no graph daemon answers at {graph_address(args.graph)}; start one with `sparsemocap daemon`")
    return reply


def _visible(name: str, show_all: bool) -> bool:
    return show_all or not name.rsplit("/", 1)[-1].startswith("_")


def _cmd_node_list(args) -> int:
    g = _graph(args)
    if g is None:
        return EXIT_NO_DAEMON
    names = sorted(n["name"] for n in g["nodes"] if _visible(n["name"], args.all))
    for name in names:
        print(name)
    shared = sorted({n for n in names if names.count(n) > 1})
    if shared:  # as ros2 node list: two nodes of one name make remaps, parameters and echo ambiguous
        print(f"sparsemocap: warning: nodes in the graph share an exact name: {', '.join(shared)} "
              "(give one another name, e.g. launch visualiser.yaml name:=viz2)", file=sys.stderr)
    return 0


def _cmd_topic_list(args) -> int:
    g = _graph(args)
    if g is None:
        return EXIT_NO_DAEMON
    for topic, info in sorted(g["topics"].items()):
        if not topic:
            continue
        print(f"{topic} [{info['type'] or '?'}]" if args.show_types else topic)
    return 0


def _cmd_topic_info(args) -> int:
    from sparsemocap.graph.daemon import request

    reply = request(args.graph, {"op": "topic_info", "topic": args.topic}, timeout=args.timeout)
    if reply is None:
        return _graph(args) and 1 or EXIT_NO_DAEMON
    info = reply.get("info")
    if info is None:
        _err(f"unknown topic {args.topic!r} (no publisher or subscriber registered)")
        return 1
    print(f"Type: {info['type'] or '?'}")
    for role in ("publishers", "subscribers"):
        print(f"{role.capitalize()[:-1]} count: {len(info[role])}")
        for e in info[role]:
            q = e.get("qos") or {}
            print(f"  {e['node']}  ({q.get('reliability', '?').lower()}, {q.get('durability', '?').lower()}, "
                  f"depth {q.get('depth', '?')}){'  [all topics]' if e.get('all') else ''}")
    return 0


def _join(args, role: str):
    from sparsemocap.graph.args import NodeOptions
    from sparsemocap.graph.node import Node

    _sigterm_as_interrupt()
    return Node(f"_{role}_{os.getpid()}", options=NodeOptions(graph=args.graph))


def _plain(value):
    """numpy arrays and scalars to plain lists/numbers for YAML output."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, bytes):
        return list(value)
    return value


class _EchoDumper(__import__("yaml").SafeDumper):
    """Block style for mappings, flow style for lists of scalars (``[0.0, 0.0, 9.81]``)."""


def _represent_list(dumper, data):
    flow = all(not isinstance(v, (list, dict)) for v in data)
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_EchoDumper.add_representer(list, _represent_list)


def to_yaml(value) -> str:
    """YAML text of a message dict (or one field of it), as ``topic echo`` prints it."""
    import yaml

    out = yaml.dump(value, Dumper=_EchoDumper, default_flow_style=False, sort_keys=False).rstrip()
    return out[:-4].rstrip() if out.endswith("\n...") else out


def _select(d, path: str | None):
    if not path:
        return d
    for part in path.split("."):
        if isinstance(d, dict) and part in d:
            d = d[part]
        elif isinstance(d, list) and part.isdigit() and int(part) < len(d):
            d = d[int(part)]
        else:
            raise KeyError(part)
    return d


def _cmd_topic_echo(args) -> int:
    from sparsemocap.graph.node import GraphError
    from sparsemocap.msgs import get_message_class

    try:
        node = _join(args, "echo")
    except GraphError as exc:
        _err(str(exc))
        return EXIT_NO_DAEMON
    classes: dict[str, type | None] = {}
    state = {"n": 0, "code": 0}

    def on_raw(topic, type_name, schema, data, recv_ns):
        cls = classes.get(type_name)
        if type_name and type_name not in classes:
            try:
                cls = classes[type_name] = get_message_class(type_name)
            except LookupError:
                cls = classes[type_name] = None
        if cls is None:
            out = f"<{len(data)} bytes of unknown type {type_name or '?'}>"
        else:
            try:
                value = _plain(cls.deserialize(data).to_dict())
            except Exception as exc:
                print(f"# undecodable message ({exc})", flush=True)
                return
            try:
                value = _select(value, args.field)
            except KeyError as exc:
                _err(f"topic {topic!r} ({type_name}) has no field {args.field!r} (at {exc.args[0]!r})")
                state["code"] = 1
                node.request_shutdown()
                return
            out = to_yaml(value)
        print(out + "\n---", flush=True)
        state["n"] += 1
        if args.once or (args.count and state["n"] >= args.count):
            node.request_shutdown()

    try:
        node.create_raw_subscription(args.topic, on_raw, 100)
        node.spin()
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
    return state["code"]


def _cmd_topic_hz(args) -> int:
    import collections

    import numpy as np

    from sparsemocap.graph.node import GraphError

    try:
        node = _join(args, "hz")
    except GraphError as exc:
        _err(str(exc))
        return EXIT_NO_DAEMON
    stamps: collections.deque = collections.deque(maxlen=args.window + 1)
    reports = {"n": 0}

    def on_raw(topic, type_name, schema, data, recv_ns):
        stamps.append(recv_ns * 1e-9)

    def report():
        if len(stamps) < 2:
            print("no new messages")
        else:
            dt = np.diff(np.asarray(stamps))
            print(f"average rate: {1.0 / dt.mean():.3f}\n\tmin: {dt.min():.4f}s max: {dt.max():.4f}s "
                  f"std dev: {dt.std():.5f}s window: {len(dt)}", flush=True)
        reports["n"] += 1
        if args.times and reports["n"] >= args.times:
            node.request_shutdown()

    try:
        node.create_raw_subscription(args.topic, on_raw, 1000)
        node.create_timer(1.0, report)
        node.spin()
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
    return 0


def _cmd_topic_pub(args) -> int:
    import yaml

    from sparsemocap.graph.node import GraphError
    from sparsemocap.graph.qos import QoSProfile, TRANSIENT_LOCAL
    from sparsemocap.msgs import get_message_class

    try:
        cls = get_message_class(args.type)
        values = yaml.safe_load(args.values) if args.values else {}
        msg = cls.from_dict(values or {})
        msg.serialize()
    except Exception as exc:
        _err(f"cannot build a {args.type} from {args.values!r}: {exc}")
        return 1
    try:
        node = _join(args, "pub")
        qos = QoSProfile(depth=1, durability=TRANSIENT_LOCAL) if args.latched else QoSProfile(depth=10)
        pub = node.create_publisher(cls, args.topic, qos)
    except GraphError as exc:
        _err(str(exc))
        return EXIT_NO_DAEMON if "answer" in str(exc) else 1
    times = 1 if args.once else args.times
    try:
        while True:
            pub.publish(msg)
            print(f"publishing #{pub.seq}: {values}", flush=True)
            if times and pub.seq >= times:
                break
            deadline = time.monotonic() + 1.0 / args.rate
            while (left := deadline - time.monotonic()) > 0:
                node.spin_once(left)
        node.wait_for_quiescence(2.0)  # let current subscribers get it before we leave
        if args.latched:
            node.spin()  # a latched value lives as long as its publisher
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
    return 0


def _cmd_graph(args) -> int:
    g = _graph(args)
    if g is None:
        return EXIT_NO_DAEMON
    nodes = sorted((n for n in g["nodes"] if _visible(n["name"], args.all)), key=lambda n: n["name"])
    if args.dot:
        print(graph_dot(nodes))
        return 0
    for n in nodes:
        print(n["name"])
        for p in n["publishers"]:
            print(f"  pub  {p['topic']} [{p['type']}]")
        for s in n["subscriptions"]:
            print(f"  sub  {s['topic'] or '*'} [{s['type'] or 'any'}]")
    return 0


def graph_dot(nodes: list[dict]) -> str:
    """Graphviz dot of nodes (boxes) and topics (ellipses), edges publisher -> topic -> subscriber."""
    def q(s: str) -> str:
        return '"' + s.replace('"', '\\"') + '"'

    lines = ["digraph sparsemocap {", "  rankdir=LR;", "  node [fontname=Helvetica];"]
    topics = set()
    for n in nodes:
        lines.append(f"  {q('n:' + n['name'])} [label={q(n['name'])}, shape=box];")
        for p in n["publishers"]:
            topics.add((p["topic"], p["type"]))
            lines.append(f"  {q('n:' + n['name'])} -> {q('t:' + p['topic'])};")
        for s in n["subscriptions"]:
            t = s["topic"] or "*"
            topics.add((t, s["type"]))
            lines.append(f"  {q('t:' + t)} -> {q('n:' + n['name'])};")
    for t, typ in sorted(topics, key=lambda x: x[0]):
        label = f"{t}\\n{typ}" if typ else t
        lines.append(f"  {q('t:' + t)} [label=\"{label}\", shape=ellipse];")
    lines.append("}")
    return "\n".join(lines)


# -- registration ----------------------------------------------------------------------------
def _common(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    p.add_argument("--graph", default=None, help="graph address (ipc://DIR or tcp://HOST:PORT); "
                   "default $SPARSEMOCAP_GRAPH or the per-user IPC graph")
    p.add_argument("--timeout", type=float, default=2.0, help=argparse.SUPPRESS)
    return p


def register(subparsers) -> None:
    p = _common(subparsers.add_parser(
        "run", help="run one node executable (ROS 2 style --ros-args)",
        description="Run a node executable in the foreground: sparsemocap run talker --ros-args "
                    "-r __node:=name -r __ns:=/ns -r from:=to -p name:=value --params-file FILE. "
                    "Several nodes in one process: sparsemocap run component_container --ros-args -r "
                    "__node:=name --node EXEC [--ros-args ...] --node EXEC [--ros-args ...] (what a launch "
                    "file's container: entry runs). "
                    "Exit 0 when done or stopped, 78 on a configuration error, 69 without a daemon."))
    p.add_argument("executable", help="name from sparsemocap.nodes.EXECUTABLES (talker, listener, ...)")
    p.add_argument("node_args", nargs=argparse.REMAINDER, help="--ros-args ...")
    p.add_argument("--log-level", default="INFO")
    p.set_defaults(func=_cmd_run)

    p = _common(subparsers.add_parser(
        "daemon", help="run the graph daemon (registry + proxy) in the foreground",
        description="Run the graph daemon every node connects to. Binds IPC or loopback only unless "
                    "--keys is given; removes its IPC files on SIGINT/SIGTERM."))
    p.add_argument("--bind", default=None, help="address to bind, e.g. tcp://0.0.0.0:7400 (needs --keys)")
    p.add_argument("--keys", default=None, help="CURVE key directory from `sparsemocap keys generate` "
                   "(default $SPARSEMOCAP_KEYS)")
    p.add_argument("--log-level", default="INFO")
    p.set_defaults(func=_cmd_daemon)

    p = subparsers.add_parser("keys", help="CURVE keys for graphs spanning hosts",
                              description="Manage the CURVE keys that secure a non-loopback graph.")
    ks = p.add_subparsers(dest="keys_verb", metavar="ACTION", required=True)
    g = ks.add_parser("generate", help="write a server and a client key pair into DIR",
                      description="Write server.key(_secret), client.key(_secret) and authorized/ into DIR.")
    g.add_argument("directory")
    g.add_argument("--force", action="store_true", help="replace existing keys")
    g.set_defaults(func=_cmd_keys)

    p = subparsers.add_parser("node", help="list the nodes of the running graph",
                              description="Inspect the nodes registered with the graph daemon.")
    ns = p.add_subparsers(dest="node_verb", metavar="ACTION", required=True)
    lp = _common(ns.add_parser("list", help="print every node's fully qualified name",
                               description="Print the fully qualified name of every node in the graph."))
    lp.add_argument("-a", "--all", action="store_true", help="include hidden nodes (names starting with _)")
    lp.set_defaults(func=_cmd_node_list)

    p = subparsers.add_parser("topic", help="list, inspect, echo, measure and publish topics",
                              description="Inspect and use the topics of the running graph.")
    ts = p.add_subparsers(dest="topic_verb", metavar="ACTION", required=True)
    tp = _common(ts.add_parser("list", help="print every topic", description="Print every topic in the graph."))
    tp.add_argument("-t", "--show-types", action="store_true", help="print each topic's type too")
    tp.set_defaults(func=_cmd_topic_list)
    tp = _common(ts.add_parser("info", help="type, publishers and subscribers of a topic",
                               description="Print a topic's type, its publishers and its subscribers with QoS."))
    tp.add_argument("topic")
    tp.set_defaults(func=_cmd_topic_info)
    tp = _common(ts.add_parser("echo", help="print the messages of a topic as YAML",
                               description="Join the graph and print each message of TOPIC as YAML, '---' between."))
    tp.add_argument("topic")
    tp.add_argument("--once", action="store_true", help="exit after the first message")
    tp.add_argument("--count", type=int, default=0, help="exit after N messages")
    tp.add_argument("--field", default=None, help="print only this field, e.g. linear_acceleration.y")
    tp.set_defaults(func=_cmd_topic_echo)
    tp = _common(ts.add_parser("hz", help="measure the publishing rate of a topic",
                               description="Print the receive rate of TOPIC once a second."))
    tp.add_argument("topic")
    tp.add_argument("--window", type=int, default=100, help="messages to average over")
    tp.add_argument("--times", type=int, default=0, help="exit after N reports (0 = never)")
    tp.set_defaults(func=_cmd_topic_hz)
    tp = _common(ts.add_parser("pub", help="publish a message given as YAML",
                               description="Publish TYPE built from the YAML mapping VALUES on TOPIC."))
    tp.add_argument("topic")
    tp.add_argument("type", help="e.g. std_msgs/msg/String")
    tp.add_argument("values", nargs="?", default="{}", help="YAML mapping, e.g. '{data: hello}'")
    tp.add_argument("--rate", type=float, default=1.0, help="messages per second")
    tp.add_argument("--once", action="store_true", help="publish one message and exit")
    tp.add_argument("--times", type=int, default=0, help="publish N messages and exit (0 = forever)")
    tp.add_argument("--latched", action="store_true", help="transient-local: late subscribers get it; stays up")
    tp.set_defaults(func=_cmd_topic_pub)

    p = _common(subparsers.add_parser("graph", help="print the graph's nodes and topics (text or Graphviz dot)",
                                      description="Print every node with its publishers and subscriptions, "
                                                  "or the graph as Graphviz dot (--dot)."))
    p.add_argument("--dot", action="store_true", help="Graphviz dot output")
    p.add_argument("-a", "--all", action="store_true", help="include hidden nodes")
    p.set_defaults(func=_cmd_graph)


def main(argv: list[str] | None = None) -> int:
    """``python -m sparsemocap.graph.cli VERB ...`` is ``sparsemocap VERB ...``."""
    from sparsemocap.cli import main as cli_main

    return cli_main(argv)


if __name__ == "__main__":
    sys.exit(main())
