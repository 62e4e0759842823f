"""Launch files: the ROS 2 ``launch_yaml`` subset, parsed into a list of process actions.

This module is pure: it reads YAML, resolves arguments, substitutions, includes,
groups, namespaces, remaps and parameters, and returns :class:`ProcessAction` objects
that say exactly which command each process runs. Nothing is started here; the
:mod:`sparsemocap.graph.supervisor` runs the actions.

A launch file holds one ``launch:`` list of one-key entities::

    launch:
    - arg: {name: trial, default: "02_02", description: "CMU trial", choice: [{value: "02_02"}, {value: "02_03"}]}
    - let: {name: model, value: "$(var trial).npz"}
    - include: {file: "$(dirname)/sensors.yaml", arg: [{name: backend, value: virtual}]}
    - group:
      - push-ros-namespace: {namespace: left_wrist}
      - node: {pkg: sparsemocap, exec: calibrator, name: calibrator, respawn: true, respawn_delay: 1.0,
               param: [{from: "$(find-config calibrator.yaml)"}, {name: window, value: 100}],
               remap: [{from: raw, to: /left_wrist/raw}], if: "$(var use_x)", output: screen}
    - executable: {cmd: "python -c 'print(1)'", name: one_shot}
    - executable: {cmd: [sparsemocap, bag, record, -a]}   # `sparsemocap` = this installation's command
    - container:                                          # several nodes in one process
        name: decoding
        respawn: true
        compose: "$(var compose)"
        composable_node:
        - {pkg: sparsemocap, exec: feature_extractor, param: [{name: model, value: m.smc}]}
        - {pkg: sparsemocap, exec: hmm_decoder, namespace: a, remap: [{from: observation, to: /observation}]}

Containers mirror ROS 2's ``ComposableNodeContainer`` (launch_ros' ``node_container`` with
its ``composable_node`` list): the ``container`` entity is one process
(``sparsemocap run component_container``, :mod:`sparsemocap.graph.container`) that loads each
``composable_node`` -- keys ``pkg``, ``exec``, ``name``, ``namespace``, ``param``, ``remap``,
``if``, ``unless``, read exactly as a ``node``'s -- under one executor with intra-process
delivery. The container's own keys: ``name`` (default ``component_container``),
``namespace`` (of its label only; the nodes' namespaces come from their entries and the
enclosing groups, as in ROS 2), ``respawn``, ``respawn_delay``, ``required``, ``output``,
``env``, and ``compose`` (default true; ``false`` runs each composable node as its own
process with the container's respawn/required/output/env settings, so one launch argument
switches a chain between one process and several without writing its nodes twice). The
supervisor respawns a dead container with all its nodes. ``launch-prefix`` (on ``node``,
``executable`` and ``container``, as ROS 2's) runs the process through another command, e.g.
``launch-prefix: "chrt -f 10"`` for real-time scheduling of every thread. Only executables of
``sparsemocap.nodes.EXECUTABLES`` (node classes) can be composed, and not those that drive
their own loop (``sim_imu``): the container refuses those at start-up (exit 78).

Substitutions: ``$(var NAME)``, ``$(env NAME)``, ``$(env NAME DEFAULT)``, ``$(dirname)``,
``$(filename)``, ``$(find-config NAME)``, ``$(find-launch NAME)``; they nest
(``$(find-config $(var node).yaml)``). ``if:`` / ``unless:`` work on every entity and take
``true``/``false``/``1``/``0``.

Every error names the place it comes from as ``file:line:col`` (1-based), followed by the
chain of includes that led there. Keys an entity does not know are errors.

Scoping: a ``group`` (unless ``scoped: false``) and an ``include`` see the variables and
namespace of their parent, and what they set (``let``, ``arg``, ``push-ros-namespace``)
stays inside them. Command-line arguments reach every file; an ``include`` may pass only
arguments the included file declares. Relative paths (``include: {file}``, ``param:
[{from}]``) are tried beside the including file first, then as given, then in the
project's ``launch/`` (includes) or ``config/`` (parameter files) folder.

Parameter files use the ROS 2 layout ``node_key: {ros__parameters: {...}}`` and are read
and matched by :mod:`sparsemocap.graph.params`, as the node itself would (``/**``, bare
``name`` in any namespace, ``/**/name``, ``/ns/*``, ``/ns/name``; within a file the more
specific key wins). The ``param:`` list is merged in order (later entries win) and the
node gets the result as one generated file keyed by its fully qualified name. Nested
mappings are flattened with dots (``filter: {cutoff: 5}`` is ``filter.cutoff``).
"""

from __future__ import annotations

import os
import re
import shlex
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml
from yaml.constructor import SafeConstructor
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

__all__ = [
    "LaunchError",
    "LaunchArgument",
    "ProcessAction",
    "LaunchPlan",
    "CONFIG_ERROR_EXIT",
    "parse_launch_file",
    "parse_launch_text",
    "declared_arguments",
    "parse_cli_arguments",
    "load_executables",
    "resolve_launch_path",
    "ros_parameters_layout",
]

#: Exit code a node uses for a configuration error (unknown or ill-typed parameter), as
#: sysexits.h ``EX_CONFIG``; the supervisor never respawns a node that exits with it.
CONFIG_ERROR_EXIT = 78

#: Test hook: ``name=/path/script.py`` pairs separated by ``os.pathsep`` register extra
#: executables run as ``python script.py --ros-args ...`` (tests only; the project's own
#: executables live in ``sparsemocap.nodes.EXECUTABLES``).
EXTRA_EXECUTABLES_ENV = "SPARSEMOCAP_LAUNCH_EXTRA_EXECUTABLES"

_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_TRUE = {"true", "1", "yes", "on"}
_FALSE = {"false", "0", "no", "off"}


class LaunchError(Exception):
    """A launch file is wrong: the message starts with ``file:line:col:``."""


@dataclass(frozen=True)
class Where:
    """A position in a launch file, 1-based, plus the include chain that led there."""

    file: str
    line: int
    col: int
    chain: tuple[str, ...] = ()

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}"

    def error(self, message: str) -> LaunchError:
        text = f"{self}: {message}"
        for site in reversed(self.chain):
            text += f"\n  included from {site}"
        return LaunchError(text)


@dataclass(frozen=True)
class LaunchArgument:
    """A declared launch argument (``arg`` entity), for ``--show-args``."""

    name: str
    default: str | None
    description: str
    choices: tuple[str, ...]
    where: str


@dataclass
class ProcessAction:
    """One process to run: a sparsemocap node or a plain command.

    Attributes
    ----------
    kind : {'node', 'executable', 'container'}
    label : str
        Name used to prefix its output lines and in reports (the node's fully qualified
        name without the leading slash, or the executable's ``name``).
    program : list of str
        The command before the ROS arguments (``python -m sparsemocap run EXEC``), or the
        whole command of an ``executable``.
    exec_name, node_name, namespace : str
        Node only: executable key, node name, absolute namespace (``/`` or ``/a/b``).
    params : dict
        Node only: merged parameters ``{dotted_name: value}`` (later sources win).
    remaps : list of (str, str)
    respawn : bool
    respawn_delay : float, seconds
    required : bool
        Its exit shuts the whole launch down.
    output : {'screen', 'log'}
    env : dict of str to str
        Extra environment variables for this process.
    where : str
        ``file:line:col`` of the entity.
    nodes : list of ProcessAction
        Container only: its composable nodes (kind ``'node'``, empty ``program``), in load order.
    component : str
        Composable node only: what the container loads (an executable name or ``module:Class``).
    prefix : list of str
        ``launch-prefix``: a command the process is run through (``chrt -f 10``, ``nice -n 5``);
        ignored for a container's nodes (the container's own applies to all of them).
    """

    kind: str
    label: str
    program: list[str]
    exec_name: str = ""
    node_name: str = ""
    namespace: str = "/"
    params: dict[str, Any] = field(default_factory=dict)
    remaps: list[tuple[str, str]] = field(default_factory=list)
    respawn: bool = False
    respawn_delay: float = 0.0
    required: bool = False
    output: str = "screen"
    env: dict[str, str] = field(default_factory=dict)
    where: str = ""
    nodes: list["ProcessAction"] = field(default_factory=list)
    component: str = ""
    prefix: list[str] = field(default_factory=list)

    @property
    def fqn(self) -> str:
        """Fully qualified node name (``/left_wrist/calibrator``); the label for executables."""
        if self.kind == "executable":
            return self.label
        return (self.namespace.rstrip("/") + "/" + self.node_name) if self.namespace != "/" else "/" + self.node_name

    def command(self, params_file: str | os.PathLike | None = None) -> list[str]:
        """The full command line (after the ``launch-prefix``); ``params_file`` is the generated ROS 2 parameter file."""
        if self.kind == "executable":
            return [*self.prefix, *self.program]
        argv = [*self.prefix, *self.program, *self._ros_args(params_file)]
        for n in self.nodes:  # a container: one --node block per composable node, all sharing the file
            argv += ["--node", n.component, *n._ros_args(params_file)]
        return argv

    def _ros_args(self, params_file) -> list[str]:
        argv = ["--ros-args", "-r", f"__node:={self.node_name}", "-r", f"__ns:={self.namespace}"]
        for src, dst in self.remaps:
            argv += ["-r", f"{src}:={dst}"]
        if params_file is not None and self.kind == "node":
            argv += ["--params-file", os.fspath(params_file)]
        return argv

    def params_document(self) -> dict[str, Any]:
        """The parameters in ROS 2 layout keyed by the fully qualified name (a container's: every node's)."""
        if self.kind == "container":
            doc: dict[str, Any] = {}
            for n in self.nodes:
                doc.update(n.params_document())
            return doc
        return ros_parameters_layout(self.fqn, self.params)


@dataclass
class LaunchPlan:
    """What a launch file resolves to: the processes, in start order, and its arguments."""

    file: str
    processes: list[ProcessAction]
    arguments: dict[str, str]


def ros_parameters_layout(fqn: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """``{fqn: {'ros__parameters': params}}`` with dotted names kept flat (ROS 2 accepts both)."""
    return {fqn: {"ros__parameters": dict(params)}}


# ---------------------------------------------------------------------------------------
# Small pure helpers


def parse_cli_arguments(tokens: Sequence[str]) -> dict[str, str]:
    """Parse ``name:=value`` tokens from the command line.

    Raises
    ------
    LaunchError
        A token without ``:=`` or with a bad name.
    """
    out: dict[str, str] = {}
    for tok in tokens:
        name, sep, value = tok.partition(":=")
        if not sep or not _NAME_RE.match(name):
            raise LaunchError(f"launch argument {tok!r} must look like name:=value")
        out[name] = value
    return out


def _join_ns(base: str, ns: str) -> str:
    """Namespace ``ns`` relative to ``base`` (absolute ``ns`` replaces it)."""
    if not ns:
        return base
    full = ns if ns.startswith("/") else base.rstrip("/") + "/" + ns
    parts = [p for p in full.split("/") if p]
    return "/" + "/".join(parts)


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = value


def load_executables() -> dict[str, list[str]]:
    """The known executables: name -> program (argv before ``--ros-args``).

    From ``sparsemocap.nodes.EXECUTABLES`` (run as ``python -m sparsemocap run NAME``), plus the
    test hook ``$SPARSEMOCAP_LAUNCH_EXTRA_EXECUTABLES``.
    """
    out: dict[str, list[str]] = {}
    try:
        from sparsemocap.nodes import EXECUTABLES  # the runtime's registry
    except ImportError:
        EXECUTABLES = {}
    for name in EXECUTABLES:
        out[name] = [sys.executable, "-m", "sparsemocap", "run", name]
    for item in filter(None, os.environ.get(EXTRA_EXECUTABLES_ENV, "").split(os.pathsep)):
        name, _, script = item.partition("=")
        out[name] = [sys.executable, script]
    return out


def resolve_launch_path(name: str | os.PathLike, relative_to: Path | None = None) -> Path:
    """A launch file by path (relative to ``relative_to`` first) or by name in the project's ``launch/``."""
    from sparsemocap.resources import find_resource

    path = Path(name)
    if not path.is_absolute() and relative_to is not None and (relative_to / path).exists():
        return (relative_to / path).resolve()
    return find_resource("launch", os.fspath(name)).resolve()


# ---------------------------------------------------------------------------------------
# YAML with positions


def _where(node: Node, ctx: "_Context") -> Where:
    return Where(ctx.file_label, node.start_mark.line + 1, node.start_mark.column + 1, ctx.chain)


def _compose(text: str, label: str, chain: tuple[str, ...]) -> Node | None:
    try:
        return yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = Where(label, mark.line + 1, mark.column + 1, chain) if mark else Where(label, 1, 1, chain)
        raise where.error(f"not valid YAML: {exc.problem or exc.context}") from None


def _construct(node: Node) -> Any:
    return SafeConstructor().construct_object(node, deep=True)


class _Entity:
    """One ``tag: {...}`` mapping; its keys are checked against the tag's allowed keys up front."""

    def __init__(self, tag: str, node: MappingNode, ctx: "_Context", allowed: Sequence[str]):
        self.tag, self.node, self.ctx = tag, node, ctx
        self.items: dict[str, Node] = {}
        self.label = tag
        for knode, vnode in node.value:
            key = knode.value if isinstance(knode, ScalarNode) else str(_construct(knode))
            if key in self.items:
                raise _where(knode, ctx).error(f"{tag}: duplicate key {key!r}")
            self.items[key] = vnode
        name = self.items.get("name")
        if isinstance(name, ScalarNode):
            self.label = f"{tag} {name.value!r}"
        elif tag in ("node", "composable_node") and isinstance(self.items.get("exec"), ScalarNode):
            self.label = f"{tag} {self.items['exec'].value!r}"
        for knode, _ in node.value:
            if knode.value not in allowed:
                raise _where(knode, ctx).error(
                    f"{self.label}: unknown key {knode.value!r} (expected one of: {', '.join(allowed)})")

    @property
    def where(self) -> Where:
        return _where(self.node, self.ctx)

    def node_of(self, key: str) -> Node | None:
        return self.items.get(key)

    def string(self, key: str, default: str | None = None, *, required: bool = False) -> str | None:
        node = self.items.get(key)
        if node is None:
            if required:
                raise self.where.error(f"{self.label}: missing required key {key!r}")
            return default
        if not isinstance(node, ScalarNode):
            raise _where(node, self.ctx).error(f"{self.label}: {key!r} must be a scalar; got a {_kind(node)}")
        return self.ctx.substitute(node.value, _where(node, self.ctx))

    def boolean(self, key: str, default: bool) -> bool:
        text = self.string(key)
        if text is None:
            return default
        return _to_bool(text, _where(self.items[key], self.ctx), f"{self.label}: {key!r}")

    def number(self, key: str, default: float) -> float:
        text = self.string(key)
        if text is None:
            return default
        try:
            value = float(text)
        except ValueError:
            raise _where(self.items[key], self.ctx).error(f"{self.label}: {key!r} must be a number; got {text!r}") from None
        if not value >= 0:
            raise _where(self.items[key], self.ctx).error(f"{self.label}: {key!r} must be >= 0; got {text!r}")
        return value

    def mappings(self, key: str) -> list[MappingNode]:
        """A list of mappings (``param:``, ``remap:``, ``choice:``...)."""
        node = self.items.get(key)
        if node is None:
            return []
        if not isinstance(node, SequenceNode) or not all(isinstance(n, MappingNode) for n in node.value):
            raise _where(node, self.ctx).error(f"{self.label}: {key!r} must be a list of mappings like [{{name: ..., value: ...}}]")
        return list(node.value)

    def condition(self) -> bool:
        """``if:`` / ``unless:`` of this entity."""
        ok = True
        if "if" in self.items:
            ok = ok and self.boolean("if", True)
        if "unless" in self.items:
            ok = ok and not self.boolean("unless", False)
        return ok


def _kind(node: Node) -> str:
    return {ScalarNode: "scalar", SequenceNode: "list", MappingNode: "mapping"}.get(type(node), "node")


def _to_bool(text: str, where: Where, what: str) -> bool:
    low = text.strip().lower()
    if low in _TRUE:
        return True
    if low in _FALSE:
        return False
    raise where.error(f"{what} must be true or false (or 1/0); got {text!r}")


# ---------------------------------------------------------------------------------------
# The parser


@dataclass
class _Shared:
    """State shared across one whole launch (all files)."""

    executables: Mapping[str, Sequence[str] | str]
    processes: list[ProcessAction] = field(default_factory=list)
    declared: dict[str, str] = field(default_factory=dict)  # arg name -> where declared
    fqns: dict[str, str] = field(default_factory=dict)
    stack: list[Path] = field(default_factory=list)  # files being parsed, for include cycles


@dataclass
class _Context:
    file: Path | None
    file_label: str
    chain: tuple[str, ...]
    vars: dict[str, str]
    namespace: str
    shared: _Shared
    local_declared: set[str] = field(default_factory=set)

    def child(self) -> "_Context":
        return _Context(self.file, self.file_label, self.chain, dict(self.vars), self.namespace, self.shared, self.local_declared)

    def substitute(self, text: str, where: Where) -> str:
        """Resolve ``$(...)`` in ``text`` (innermost first)."""
        if "$(" not in text:
            return text
        out = []
        i = 0
        while True:
            j = text.find("$(", i)
            if j < 0:
                out.append(text[i:])
                break
            out.append(text[i:j])
            depth, k = 0, j
            while k < len(text):
                if text.startswith("$(", k):
                    depth += 1
                    k += 2
                    continue
                if text[k] == ")":
                    depth -= 1
                    if depth == 0:
                        break
                k += 1
            if k >= len(text):
                raise where.error(f"unterminated substitution in {text!r} (missing ')')")
            inner = self.substitute(text[j + 2:k], where)
            out.append(self._apply(inner, where))
            i = k + 1
        return "".join(out)

    def _apply(self, inner: str, where: Where) -> str:
        try:
            parts = shlex.split(inner)
        except ValueError as exc:
            raise where.error(f"bad substitution $({inner}): {exc}") from None
        if not parts:
            raise where.error("empty substitution $()")
        kind, args = parts[0], parts[1:]

        def arity(lo: int, hi: int) -> None:
            if not lo <= len(args) <= hi:
                want = f"{lo}" if lo == hi else f"{lo} to {hi}"
                raise where.error(f"$({kind}) takes {want} argument(s); got {len(args)} in $({inner})")

        if kind == "var":
            arity(1, 1)
            if args[0] not in self.vars:
                known = ", ".join(sorted(self.vars)) or "none"
                raise where.error(f"$(var {args[0]}): launch argument {args[0]!r} is not set (set here: {known})")
            return self.vars[args[0]]
        if kind == "env":
            arity(1, 2)
            if args[0] in os.environ:
                return os.environ[args[0]]
            if len(args) == 2:
                return args[1]
            raise where.error(f"$(env {args[0]}): environment variable {args[0]!r} is not set and has no default")
        if kind in ("dirname", "filename"):
            arity(0, 0)
            if self.file is None:
                raise where.error(f"$({kind}) needs a launch file; this text has none")
            return str(self.file.parent if kind == "dirname" else self.file)
        if kind in ("find-config", "find-launch"):
            arity(1, 1)
            from sparsemocap.resources import find_resource

            try:
                return str(find_resource(kind.split("-")[1], args[0]).resolve())
            except FileNotFoundError as exc:
                raise where.error(f"$({inner}): {exc}") from None
        raise where.error(f"unknown substitution $({kind}); expected one of: var, env, dirname, filename, find-config, find-launch")

    def value(self, node: Node) -> Any:
        """A typed YAML value with substitutions in its strings (re-typed if unquoted)."""
        if isinstance(node, ScalarNode):
            if node.tag == "tag:yaml.org,2002:str" and "$(" in node.value:
                text = self.substitute(node.value, _where(node, self))
                if node.style is None:  # unquoted: the result is typed like YAML would type it
                    try:
                        typed = yaml.safe_load(text)
                    except yaml.YAMLError:
                        return text
                    return typed if isinstance(typed, (bool, int, float, str)) or typed is None else text
                return text
            return _construct(node)
        if isinstance(node, SequenceNode):
            return [self.value(n) for n in node.value]
        if isinstance(node, MappingNode):
            return {str(_construct(k)): self.value(v) for k, v in node.value}
        return _construct(node)


_HANDLERS: dict[str, tuple[tuple[str, ...], Any]] = {}


def _handler(tag: str, *allowed: str):
    def deco(fn):
        _HANDLERS[tag] = (allowed + ("if", "unless"), fn)
        return fn
    return deco


def _parse_entities(seq: Node, ctx: _Context, what: str) -> None:
    if not isinstance(seq, SequenceNode):
        raise _where(seq, ctx).error(f"{what} must be a list of entities like '- node: {{...}}'; got a {_kind(seq)}")
    for item in seq.value:
        if not isinstance(item, MappingNode) or len(item.value) != 1:
            raise _where(item, ctx).error(
                f"each entry of {what} must be a one-key mapping like '- node: {{...}}' (known: {', '.join(_HANDLERS)})")
        knode, body = item.value[0]
        tag = knode.value
        if tag not in _HANDLERS:
            raise _where(knode, ctx).error(f"unknown entity {tag!r} (expected one of: {', '.join(_HANDLERS)})")
        allowed, fn = _HANDLERS[tag]
        if tag == "group" and isinstance(body, SequenceNode):
            _group_children(body, ctx.child())
            continue
        if not isinstance(body, MappingNode):
            raise _where(body, ctx).error(f"{tag}: expected a mapping of keys; got a {_kind(body)}")
        ent = _Entity(tag, body, ctx, allowed)
        if ent.condition():
            fn(ent, ctx)


def _record(node: MappingNode, ctx: _Context, what: str, allowed: Sequence[str], required: Sequence[str]) -> dict[str, Node]:
    items = {}
    for knode, vnode in node.value:
        if knode.value not in allowed:
            raise _where(knode, ctx).error(f"{what}: unknown key {knode.value!r} (expected one of: {', '.join(allowed)})")
        items[knode.value] = vnode
    for key in required:
        if key not in items:
            raise _where(node, ctx).error(f"{what}: missing required key {key!r}")
    return items


def _scalar(node: Node, ctx: _Context, what: str) -> str:
    if not isinstance(node, ScalarNode):
        raise _where(node, ctx).error(f"{what} must be a scalar; got a {_kind(node)}")
    return ctx.substitute(node.value, _where(node, ctx))


@_handler("arg", "name", "default", "description", "choice")
def _arg(ent: _Entity, ctx: _Context) -> None:
    name = ent.string("name", required=True)
    if not _NAME_RE.match(name):
        raise _where(ent.items["name"], ctx).error(f"arg: bad name {name!r} (letters, digits, '_')")
    choices = []
    for c in ent.mappings("choice"):
        rec = _record(c, ctx, f"arg {name!r}: choice", ("value",), ("value",))
        choices.append(_scalar(rec["value"], ctx, f"arg {name!r}: choice value"))
    default = ent.string("default")
    ctx.shared.declared.setdefault(name, str(ent.where))
    ctx.local_declared.add(name)
    if name in ctx.vars:
        value = ctx.vars[name]
    elif default is not None:
        value = default
    else:
        raise ent.where.error(f"launch argument {name!r} is required (no default): give it as {name}:=VALUE")
    if choices and value not in choices:
        raise ent.where.error(f"launch argument {name!r} must be one of {choices}; got {value!r}")
    ctx.vars[name] = value


@_handler("let", "name", "value")
def _let(ent: _Entity, ctx: _Context) -> None:
    name = ent.string("name", required=True)
    ctx.vars[name] = ent.string("value", required=True)


@_handler("push-ros-namespace", "namespace")
def _push_ns(ent: _Entity, ctx: _Context) -> None:
    ns = ent.string("namespace", required=True)
    _check_namespace(ns, _where(ent.items["namespace"], ctx), "push-ros-namespace")
    ctx.namespace = _join_ns(ctx.namespace, ns)


def _check_namespace(ns: str, where: Where, what: str) -> None:
    for part in ns.strip("/").split("/"):
        if part and not _NAME_RE.match(part):
            raise where.error(f"{what}: bad namespace {ns!r}: part {part!r} must be letters, digits and '_', not starting with a digit")


def _group_children(seq: SequenceNode, ctx: _Context) -> None:
    _parse_entities(seq, ctx, "group")


@_handler("group", "launch", "scoped")
def _group(ent: _Entity, ctx: _Context) -> None:
    children = ent.node_of("launch")
    if children is None:
        raise ent.where.error("group: missing 'launch:' list of entities (or write the group as a list)")
    scoped = ent.boolean("scoped", True)
    _parse_entities(children, ctx.child() if scoped else ctx, "group")


@_handler("include", "file", "arg")
def _include(ent: _Entity, ctx: _Context) -> None:
    fnode = ent.items.get("file")
    name = ent.string("file", required=True)
    where = _where(fnode, ctx)
    try:
        path = resolve_launch_path(name, ctx.file.parent if ctx.file else None)
    except FileNotFoundError as exc:
        raise where.error(f"include: {exc}") from None
    site = str(ent.where)
    if path in ctx.shared.stack:
        cycle = " -> ".join(_label(p) for p in ctx.shared.stack + [path])
        raise where.error(f"include: cycle of includes: {cycle}")
    child = ctx.child()
    given = {}
    for a in ent.mappings("arg"):
        rec = _record(a, ctx, "include: arg", ("name", "value"), ("name", "value"))
        given[_scalar(rec["name"], ctx, "include: arg name")] = (_scalar(rec["value"], ctx, "include: arg value"), _where(a, ctx))
    child.vars.update({k: v for k, (v, _) in given.items()})
    child.local_declared = set()
    _parse_file(path, child, ctx.chain + (site,))
    for k, (_, w) in given.items():
        if k not in child.local_declared:
            raise w.error(f"include: {path.name} declares no launch argument {k!r} "
                          f"(it declares: {', '.join(sorted(child.local_declared)) or 'none'})")
    ctx.local_declared |= child.local_declared


def _common(ent: _Entity) -> dict[str, Any]:
    output = ent.string("output", "screen")
    if output not in ("screen", "log"):
        raise _where(ent.items["output"], ent.ctx).error(f"{ent.label}: 'output' must be 'screen' or 'log'; got {output!r}")
    env = {}
    for e in ent.mappings("env"):
        rec = _record(e, ent.ctx, f"{ent.label}: env", ("name", "value"), ("name", "value"))
        env[_scalar(rec["name"], ent.ctx, "env name")] = _scalar(rec["value"], ent.ctx, "env value")
    text = ent.string("launch-prefix", "")
    try:
        prefix = shlex.split(text)
    except ValueError as exc:
        raise _where(ent.items["launch-prefix"], ent.ctx).error(f"{ent.label}: cannot split launch-prefix {text!r}: {exc}") from None
    return dict(
        prefix=prefix,
        respawn=ent.boolean("respawn", False),
        respawn_delay=ent.number("respawn_delay", 0.0),
        required=ent.boolean("required", False),
        output=output,
        env=env,
        where=str(ent.where),
    )


_COMMON_KEYS = ("respawn", "respawn_delay", "required", "output", "env", "launch-prefix")


@_handler("node", "pkg", "exec", "name", "namespace", "param", "remap", *_COMMON_KEYS)
def _node(ent: _Entity, ctx: _Context) -> None:
    _add(_node_action(ent, ctx, _common(ent)), ent, ctx)


def _node_action(ent: _Entity, ctx: _Context, common: dict[str, Any], composable: bool = False) -> ProcessAction:
    """The process action of a ``node`` entity (or, ``composable``, of a container's node)."""
    pkg = ent.string("pkg", "sparsemocap")
    if pkg != "sparsemocap":
        raise _where(ent.items["pkg"], ctx).error(f"{ent.label}: pkg must be 'sparsemocap'; got {pkg!r} (use 'executable: {{cmd: ...}}' for other programs)")
    exe = ent.string("exec", required=True)
    known = ctx.shared.executables
    if exe not in known:
        raise _where(ent.items["exec"], ctx).error(
            f"{ent.label}: unknown executable {exe!r} (known: {', '.join(sorted(known)) or 'none registered in sparsemocap.nodes.EXECUTABLES'})")
    prog = known[exe]
    program = [sys.executable, "-m", "sparsemocap", "run", exe] if isinstance(prog, str) else list(prog)
    component = ""
    if exe == "component_container" and not composable:
        raise _where(ent.items["exec"], ctx).error(
            f"{ent.label}: a component container is written as a 'container:' entity with a 'composable_node:' list")
    if composable:
        if isinstance(prog, str):
            component = prog  # module:Class
        elif list(prog[-2:]) == ["run", exe] and exe != "component_container":
            component = exe  # one of sparsemocap.nodes.EXECUTABLES
        else:
            raise _where(ent.items["exec"], ctx).error(
                f"{ent.label}: executable {exe!r} is a script ({shlex.join(prog)}), not a node class of "
                "sparsemocap.nodes.EXECUTABLES; it cannot be loaded into a container")
        program = []
    name = ent.string("name", exe)
    if not _NAME_RE.match(name):
        raise _where(ent.items["name"], ctx).error(f"{ent.label}: bad node name {name!r} (letters, digits, '_', not starting with a digit)")
    ns = ent.string("namespace", "")
    if ns:
        _check_namespace(ns, _where(ent.items["namespace"], ctx), ent.label)
    action = ProcessAction(kind="node", label="", program=program, exec_name=exe, node_name=name,
                           namespace=_join_ns(ctx.namespace, ns), component=component,
                           **dict(common, where=str(ent.where)))
    action.label = action.fqn.lstrip("/")
    ent.label = f"{ent.tag} {action.fqn!r}"
    for p in ent.mappings("param"):
        keys = {k.value for k, _ in p.value}
        if "from" in keys:
            rec = _record(p, ctx, f"{ent.label}: param", ("from",), ("from",))
            fname = _scalar(rec["from"], ctx, "param from")
            fpath = Path(fname)
            if not fpath.is_absolute() and ctx.file is not None and (ctx.file.parent / fpath).exists():
                fpath = ctx.file.parent / fpath
            elif not fpath.exists():
                from sparsemocap.resources import find_resource

                try:  # a bare name of the project's config/ folder
                    fpath = find_resource("config", fname)
                except FileNotFoundError:
                    pass  # reported below as unreadable, under the name given
            from sparsemocap.graph.params import ParameterError, load_params_file, params_for_node

            try:
                content = load_params_file(fpath)
            except ParameterError as exc:
                raise _where(rec["from"], ctx).error(f"{ent.label}: {exc}") from None
            action.params.update(params_for_node([content], action.node_name, action.namespace))
        else:
            rec = _record(p, ctx, f"{ent.label}: param", ("name", "value"), ("name", "value"))
            pname = _scalar(rec["name"], ctx, "param name")
            _flatten(pname, ctx.value(rec["value"]), action.params)
    for r in ent.mappings("remap"):
        rec = _record(r, ctx, f"{ent.label}: remap", ("from", "to"), ("from", "to"))
        action.remaps.append((_scalar(rec["from"], ctx, "remap from"), _scalar(rec["to"], ctx, "remap to")))
    return action


_COMPOSABLE_KEYS = ("pkg", "exec", "name", "namespace", "param", "remap", "if", "unless")


@_handler("container", "name", "namespace", "compose", "composable_node", *_COMMON_KEYS)
def _container(ent: _Entity, ctx: _Context) -> None:
    name = ent.string("name", "component_container")
    if not _NAME_RE.match(name):
        raise _where(ent.items["name"], ctx).error(f"{ent.label}: bad container name {name!r} (letters, digits, '_', not starting with a digit)")
    ns = ent.string("namespace", "")
    if ns:
        _check_namespace(ns, _where(ent.items["namespace"], ctx), ent.label)
    compose = ent.boolean("compose", True)
    common = _common(ent)
    seq = ent.items.get("composable_node")
    if seq is None:
        raise ent.where.error(f"{ent.label}: missing required key 'composable_node' (a list of node entries "
                              "like {pkg: sparsemocap, exec: hmm_decoder, name: ...})")
    if not isinstance(seq, SequenceNode) or not all(isinstance(n, MappingNode) for n in seq.value):
        raise _where(seq, ctx).error(f"{ent.label}: 'composable_node' must be a list of node entries like "
                                     "{pkg: sparsemocap, exec: hmm_decoder}; got a " + _kind(seq)
                                     + ("" if not isinstance(seq, SequenceNode) else " with other items"))
    nodes = []
    for item in seq.value:
        sub = _Entity("composable_node", item, ctx, _COMPOSABLE_KEYS)
        if sub.condition():
            nodes.append((_node_action(sub, ctx, common, composable=True), sub))
    if not compose:  # each node its own process, under the container's settings
        for action, sub in nodes:
            action.program = _program_of(ctx.shared.executables, action.exec_name)
            action.component = ""
            action.label = action.fqn.lstrip("/")
            _add(action, sub, ctx)
        return
    if not nodes:
        return  # every node switched off by its condition: no empty process
    known = ctx.shared.executables.get("component_container")
    program = list(known) if isinstance(known, (list, tuple)) else \
        [sys.executable, "-m", "sparsemocap", "run", "component_container"]
    action = ProcessAction(kind="container", label="", program=program, exec_name="component_container",
                           node_name=name, namespace=_join_ns(ctx.namespace, ns), **common)
    action.label = action.fqn.lstrip("/")
    ent.label = f"container {action.fqn!r}"
    for node, sub in nodes:
        node.label = node.fqn.lstrip("/")
        first = ctx.shared.fqns.get(node.label)
        if first is not None:
            raise sub.where.error(f"{sub.label}: a process named {node.label!r} is already launched at {first}")
        ctx.shared.fqns[node.label] = str(sub.where)
        action.nodes.append(node)
    _add(action, ent, ctx)


def _program_of(executables: Mapping[str, Sequence[str] | str], exe: str) -> list[str]:
    """The argv (before ``--ros-args``) that runs executable ``exe`` as its own process."""
    prog = executables[exe]
    return [sys.executable, "-m", "sparsemocap", "run", exe] if isinstance(prog, str) else list(prog)


@_handler("executable", "cmd", "name", *_COMMON_KEYS)
def _executable(ent: _Entity, ctx: _Context) -> None:
    node = ent.items.get("cmd")
    if node is None:
        raise ent.where.error("executable: missing required key 'cmd'")
    if isinstance(node, SequenceNode):
        argv = [_scalar(n, ctx, "executable: cmd item") for n in node.value]
    else:
        text = _scalar(node, ctx, "executable: cmd")
        try:
            argv = shlex.split(text)
        except ValueError as exc:
            raise _where(node, ctx).error(f"executable: cannot split cmd {text!r}: {exc}") from None
    if not argv:
        raise _where(node, ctx).error("executable: 'cmd' is empty")
    name = ent.string("name", Path(argv[0]).name)
    if argv[0] == "sparsemocap":  # this installation's command, whatever is on PATH
        argv = [sys.executable, "-m", "sparsemocap", *argv[1:]]
    action = ProcessAction(kind="executable", label=name, program=argv, **_common(ent))
    _add(action, ent, ctx)


def _add(action: ProcessAction, ent: _Entity, ctx: _Context) -> None:
    first = ctx.shared.fqns.get(action.label)
    if first is not None:
        raise ent.where.error(f"{ent.label}: a process named {action.label!r} is already launched at {first}")
    ctx.shared.fqns[action.label] = str(ent.where)
    ctx.shared.processes.append(action)


def _parse_root(root: Node | None, ctx: _Context) -> None:
    if root is None:
        raise Where(ctx.file_label, 1, 1, ctx.chain).error("empty launch file (expected 'launch:' with a list of entities)")
    if not isinstance(root, MappingNode):
        raise _where(root, ctx).error(f"a launch file must be a mapping with one key 'launch:'; got a {_kind(root)}")
    body = None
    for knode, vnode in root.value:
        if knode.value != "launch":
            raise _where(knode, ctx).error(f"unknown top-level key {knode.value!r} (expected only 'launch')")
        body = vnode
    if body is None:
        raise _where(root, ctx).error("missing 'launch:'")
    _parse_entities(body, ctx, "launch")


def _label(path: Path) -> str:
    try:
        rel = os.path.relpath(path)
    except ValueError:
        return str(path)
    return str(path) if rel.startswith("..") else rel


def _parse_file(path: Path, ctx: _Context, chain: tuple[str, ...]) -> None:
    stack = ctx.shared.stack
    try:
        text = path.read_text()
    except OSError as exc:
        raise LaunchError(f"{chain[-1] + ': ' if chain else ''}cannot read launch file {path}: {exc.strerror}") from None
    ctx.file, ctx.file_label, ctx.chain = path, _label(path), chain
    stack.append(path)
    try:
        _parse_root(_compose(text, ctx.file_label, chain), ctx)
    finally:
        stack.pop()


def _finish(shared: _Shared, cli: Mapping[str, str], file: str, vars: dict[str, str]) -> LaunchPlan:
    unknown = sorted(set(cli) - set(shared.declared))
    if unknown:
        declared = ", ".join(sorted(shared.declared)) or "none"
        raise LaunchError(f"{file}: unknown launch argument(s) {', '.join(unknown)} given on the command line (declared: {declared})")
    return LaunchPlan(file=file, processes=shared.processes, arguments={k: vars[k] for k in shared.declared if k in vars})


def parse_launch_file(path: str | os.PathLike, arguments: Mapping[str, str] | None = None, *,
                      executables: Mapping[str, Sequence[str] | str] | None = None) -> LaunchPlan:
    """Parse a launch file into a :class:`LaunchPlan`.

    Parameters
    ----------
    path : path-like
        A launch file, or the name of one in the project's ``launch/`` folder.
    arguments : dict of str to str, optional
        ``name:=value`` arguments from the command line.
    executables : mapping, optional
        Known node executables: name -> program argv (list) or ``"module:Class"`` spec (run
        with ``python -m sparsemocap run NAME``). Default: :func:`load_executables`.

    Raises
    ------
    LaunchError
        With ``file:line:col`` of the offending entity and the include chain.
    """
    try:
        file = resolve_launch_path(path, Path.cwd())
    except FileNotFoundError as exc:
        raise LaunchError(str(exc)) from None
    cli = dict(arguments or {})
    shared = _Shared(executables=load_executables() if executables is None else executables)
    ctx = _Context(None, "", (), dict(cli), "/", shared)
    _parse_file(file, ctx, ())
    return _finish(shared, cli, _label(file), ctx.vars)


def parse_launch_text(text: str, arguments: Mapping[str, str] | None = None, *,
                      executables: Mapping[str, Sequence[str] | str] | None = None,
                      filename: str | os.PathLike | None = None) -> LaunchPlan:
    """Parse launch YAML given as text (tests, ``-c``); ``filename`` anchors ``$(dirname)`` and includes."""
    cli = dict(arguments or {})
    shared = _Shared(executables=load_executables() if executables is None else executables)
    path = Path(filename).resolve() if filename is not None else None
    label = _label(path) if path is not None else "<string>"
    ctx = _Context(path, label, (), dict(cli), "/", shared)
    if path is not None:
        shared.stack.append(path)
    _parse_root(_compose(text, label, ()), ctx)
    return _finish(shared, cli, label, ctx.vars)


def declared_arguments(path: str | os.PathLike) -> list[LaunchArgument]:
    """The ``arg`` entities of a launch file, its groups and the files it includes, without evaluating the rest.

    As ``ros2 launch --show-args``: an included file's arguments are listed too
    (they are set from the command line like the file's own), once per name,
    the outermost declaration first; those the ``include`` sets itself (its
    ``arg:`` list) are not, since the command line cannot reach them. An
    include whose path names a launch argument is followed with that
    argument's default (``source_$(var source).yaml``: the default source's).
    """
    try:
        file = resolve_launch_path(path, Path.cwd())
    except FileNotFoundError as exc:
        raise LaunchError(str(exc)) from None
    out: list[LaunchArgument] = []
    seen: set[str] = set()
    raw = lambda n: n.value if isinstance(n, ScalarNode) else None  # noqa: E731

    def collect(file: Path, given: dict, stack: tuple[Path, ...]) -> None:
        label = _label(file)
        ctx = _Context(file, label, (), {k: v for k, v in given.items() if v is not None}, "/", _Shared(executables={}))
        root = _compose(file.read_text(), label, ())

        def walk(seq: Node) -> None:
            if not isinstance(seq, SequenceNode):
                return
            for item in seq.value:
                if not isinstance(item, MappingNode) or len(item.value) != 1:
                    continue
                knode, body = item.value[0]
                if knode.value == "group":
                    walk(body if isinstance(body, SequenceNode) else dict((k.value, v) for k, v in getattr(body, "value", [])).get("launch"))
                elif knode.value == "include" and isinstance(body, MappingNode):
                    d = {k.value: v for k, v in body.value}
                    try:
                        name = ctx.substitute(raw(d.get("file")) or "", _where(body, ctx))
                        child = resolve_launch_path(name, file.parent)
                    except (LaunchError, FileNotFoundError):
                        continue  # a path that depends on an argument's value: nothing to list without it
                    if child in stack:
                        continue  # the launch itself reports the cycle
                    passed = {}
                    for a in getattr(d.get("arg"), "value", []):
                        rec = {k.value: raw(v) for k, v in getattr(a, "value", [])}
                        try:
                            passed[rec.get("name")] = ctx.substitute(rec.get("value") or "", _where(a, ctx))
                        except LaunchError:
                            passed[rec.get("name")] = None  # hidden all the same; its value is unknown here
                    collect(child, passed, stack + (child,))
                elif knode.value == "arg" and isinstance(body, MappingNode):
                    d = {k.value: v for k, v in body.value}
                    name = raw(d.get("name")) if d.get("name") else "?"
                    if name in seen or name in given:
                        continue
                    seen.add(name)
                    if raw(d.get("default")) is not None:  # later includes' paths may name it: follow its default
                        try:
                            ctx.vars.setdefault(name, ctx.substitute(raw(d["default"]), _where(body, ctx)))
                        except LaunchError:
                            pass
                    choices = tuple(raw(v) for c in getattr(d.get("choice"), "value", []) for k, v in getattr(c, "value", []) if k.value == "value")
                    out.append(LaunchArgument(name=name, default=raw(d["default"]) if "default" in d else None,
                                              description=raw(d["description"]) if "description" in d else "",
                                              choices=choices, where=str(_where(body, ctx))))

        if isinstance(root, MappingNode):
            for k, v in root.value:
                if k.value == "launch":
                    walk(v)

    collect(file, {}, (file,))
    return out
