"""Composable nodes: several nodes in one process, one executor, messages handed over as objects.

The equivalent of a ROS 2 component container (``rclcpp_components``' ``component_container``
with ``use_intra_process_comms``). Each node keeps its own name, namespace, parameters,
remaps and registry entry -- ``node list``, ``topic info``, a visualiser or ``topic echo``
attached from another terminal see exactly what they see when the nodes run as separate
processes -- but:

- one poll loop serves the sockets and timers of all of them (:meth:`ComponentContainer.spin_once`);
- a message one of them publishes on a topic another one subscribes to is queued for that
  subscription as the object itself (no encoding, decoding or socket on that path; the
  subscription's QoS depth and order hold as for received messages; see
  :class:`~sparsemocap.graph.node.IntraProcess`), while the encoded copy still goes out on the
  socket for subscribers outside the process;
- a callback that raises is logged with its traceback and counted
  (:attr:`ComponentContainer.callback_errors`); the node and its siblings keep running (the
  message is lost, as it would be with a separate process that died and respawned).

Why: on a virtual machine whose scheduler wakes a sleeping process late by tens of ms at
the tail, every process hop in a chain draws from that tail again; a chain in one process
pays it once (``bench/bench_pipeline.py`` measures both).

Only nodes that spin with :meth:`Node.spin <sparsemocap.graph.node.Node.spin>` compose: one
that drives its own loop (overrides ``spin``, like ``sim_imu``, which sleeps to each sample's
due time) is refused. A slow callback delays its siblings (one thread): compose a chain whose
stages follow each other anyway, not a renderer with a decoder.

From the command line (what a launch file's ``container:`` entity runs)::

    sparsemocap run component_container --ros-args -r __node:=decoding \\
        --node feature_extractor --ros-args -r __node:=feature_extractor --params-file P.yaml \\
        --node hmm_decoder --ros-args -r __ns:=/a -r observation:=/x/observation --params-file P.yaml

Each ``--node EXEC`` (a name of ``sparsemocap.nodes.EXECUTABLES`` or ``module:Class``) starts
one node, configured by the ``--ros-args`` that follow it; the first ``--ros-args`` (before any
``--node``) are the container's own (its name, for logs, and ``--graph``). The container
exits when its last node has shut down.
"""

from __future__ import annotations

import collections
import dataclasses
import importlib
import logging
import math
import time

import zmq

from sparsemocap.graph.args import NodeOptions, parse_ros_args
from sparsemocap.graph.names import ConfigurationError
from sparsemocap.graph.node import IntraProcess, Node

__all__ = ["ComponentContainer", "CONTAINER_EXECUTABLE", "parse_container_args", "resolve_node_class"]

#: The executable name that runs a container (``sparsemocap run component_container ...``).
CONTAINER_EXECUTABLE = "component_container"

_VALUE_FLAGS = {"-r", "--remap", "-p", "--param", "--params-file", "--graph"}


def parse_container_args(argv: list[str]) -> tuple[NodeOptions, list[tuple[str, NodeOptions]]]:
    """Split ``[ROSARGS] (--node EXEC [ROSARGS])...`` into the container's options and each node's.

    Returns
    -------
    own : NodeOptions
        The container's (``__node`` names it; ``--graph`` is the default of every node).
    nodes : list of (str, NodeOptions)
        Executable and options per node, in order.

    Raises
    ------
    ConfigurationError
        ``--node`` without an executable, or a bad ``--ros-args`` group (named by its node).
    """
    groups: list[tuple[str | None, list[str]]] = [(None, [])]
    args = list(argv)
    i = 0
    while i < len(args):
        tok = args[i]
        if tok == "--node":
            if i + 1 >= len(args) or args[i + 1].startswith("-"):
                raise ConfigurationError(f"--node needs an executable name (argument {i + 1} of the container)")
            groups.append((args[i + 1], []))
            i += 2
            continue
        groups[-1][1].append(tok)
        if tok in _VALUE_FLAGS and i + 1 < len(args):  # a flag's value is never a '--node'
            groups[-1][1].append(args[i + 1])
            i += 1
        i += 1
    own = parse_ros_args(groups[0][1])
    nodes = []
    for k, (exe, rest) in enumerate(groups[1:], 1):
        try:
            opts = parse_ros_args(rest)
        except ConfigurationError as exc:
            raise ConfigurationError(f"container node {k} ({exe}): {exc}") from None
        if opts.graph is None:
            opts.graph = own.graph
        nodes.append((exe, opts))
    return own, nodes


def resolve_node_class(name: str) -> type:
    """The node class of executable ``name`` (``sparsemocap.nodes.EXECUTABLES``) or of ``module:Class``.

    Raises
    ------
    ConfigurationError
        Unknown name, or one that is not a composable :class:`Node` subclass.
    """
    from sparsemocap.nodes import EXECUTABLES

    spec = EXECUTABLES.get(name, name if ":" in name else None)
    if spec is None:
        raise ConfigurationError(f"unknown executable {name!r}; known: {', '.join(sorted(EXECUTABLES))}")
    module, _, attr = spec.partition(":")
    try:
        cls = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ConfigurationError(f"executable {name!r}: cannot load {spec!r}: {exc}") from None
    _check_composable(cls, name)
    return cls


def _check_composable(cls, name: str) -> None:
    if not (isinstance(cls, type) and issubclass(cls, Node)):
        raise ConfigurationError(f"executable {name!r} is not a node class and cannot be composed")
    if cls.spin is not Node.spin:
        raise ConfigurationError(f"executable {name!r} ({cls.__name__}) drives its own loop (it overrides "
                                 "Node.spin) and cannot be composed; run it as its own process")


class ComponentContainer:
    """Nodes of one process spun by one executor, with intra-process delivery between them.

    Parameters
    ----------
    name : str, default="component_container"
        For logs and reports.
    graph : str or None
        Default graph address of the nodes it loads (None: ``$SPARSEMOCAP_GRAPH`` or the default).

    Attributes
    ----------
    intra : IntraProcess
        The nodes' shared subscription table (``intra.delivered`` counts hand-overs).
    callback_errors : collections.Counter
        Callbacks that raised, per node (fully qualified name).

    Examples
    --------
    >>> c = ComponentContainer(graph=address)                                # doctest: +SKIP
    >>> c.load_node(Talker, NodeOptions(parameter_overrides={"rate": 50.0}))  # doctest: +SKIP
    >>> c.load_node(Listener)                                                # doctest: +SKIP
    >>> c.spin()                                                             # doctest: +SKIP
    """

    def __init__(self, name: str = "component_container", *, graph: str | None = None):
        self.name = name
        self.graph = graph
        self.intra = IntraProcess()
        self.callback_errors: collections.Counter = collections.Counter()
        self._nodes: list[Node] = []
        self._shutdown = False
        self._logger = logging.getLogger(name)

    @property
    def nodes(self) -> list[Node]:
        """The live nodes, in load order (the order the executor serves them)."""
        return list(self._nodes)

    # -- loading -----------------------------------------------------------------------------
    def load_node(self, node_class: type, options: NodeOptions | None = None) -> Node:
        """Build ``node_class(options=...)`` inside the container and return it.

        ``options.intra_process`` is set to :attr:`intra`; ``options.graph`` defaults to the
        container's. Load producers before their consumers: the executor serves nodes in
        load order, so a chain then runs through in one pass.

        Raises
        ------
        ConfigurationError
            The class drives its own loop (overrides ``spin``), or its ``__init__`` refused its
            configuration (a :class:`~sparsemocap.graph.params.ParameterError`).
        """
        _check_composable(node_class, getattr(node_class, "__name__", str(node_class)))
        options = dataclasses.replace(options or NodeOptions(), intra_process=self.intra)
        if options.graph is None:
            options.graph = self.graph
        node = node_class(options=options)
        self._nodes.append(node)
        return node

    def add_node(self, node: Node) -> Node:
        """Serve an already built ``node`` in this executor too (say, probes of several graphs).

        Its messages go through the sockets unless it was built with
        ``NodeOptions(intra_process=container.intra)``.
        """
        _check_composable(type(node), type(node).__name__)
        if node not in self._nodes:
            self._nodes.append(node)
        return node

    def remove_node(self, node: Node) -> None:
        """Destroy ``node`` and stop serving it (the others keep running)."""
        if node in self._nodes:
            self._nodes.remove(node)
        node.destroy_node()

    # -- executor ----------------------------------------------------------------------------
    def _guard(self, node: Node, fn, *args) -> None:
        """Run one node's step; an exception is logged and counted, never passed to the siblings."""
        try:
            fn(*args)
        except Exception:
            fqn = node.get_fully_qualified_name()
            self.callback_errors[fqn] += 1
            n = self.callback_errors[fqn]
            if n == 1 or n % 100 == 0:
                node.get_logger().error("a callback of node '%s' raised (%d so far); it and the other nodes "
                                        "of container '%s' keep running", fqn, n, self.name, exc_info=n == 1)

    def _reap(self) -> None:
        for n in [n for n in self._nodes if n._shutdown]:
            self._logger.info("node '%s' has shut down", n.get_fully_qualified_name())
            self.remove_node(n)

    def spin_once(self, timeout_s: float | None = None) -> None:
        """One round for every node: wait for any of their sockets (up to the next timer or
        ``timeout_s``), move what arrived, run due timers, then run queued callbacks until
        the queues are empty (a chain published within this round included, bounded by the
        number of nodes), and report barrier rounds."""
        self._reap()
        nodes = self._nodes
        if not nodes:
            return
        wait = max(0.0, min(n._next_due() for n in nodes) - time.monotonic())
        if timeout_s is not None:
            wait = min(wait, timeout_s)
        items, owner = [], {}
        for n in nodes:
            for sock, flags in n._poller.sockets:
                items.append((sock, flags))
                owner[sock] = n
        # round up, as Node.spin_once: a sub-millisecond wait must not become a busy poll(0)
        for sock, _ in zmq.zmq_poll(items, math.ceil(wait * 1000)):
            n = owner[sock]
            self._guard(n, n._on_readable, sock)
        now = time.monotonic()
        for n in nodes:
            if not n._shutdown:
                self._guard(n, n._run_timers, now)
        for _ in range(len(nodes)):
            busy = False
            for n in nodes:
                if n._shutdown:
                    continue
                if any(s.queue for s in n._subs.values()):
                    busy = True
                    self._guard(n, n._process_queues)
                self._guard(n, n._check_round)
            if not busy:
                break
        self._reap()

    def spin(self) -> None:
        """Spin until every node has shut down or :meth:`request_shutdown` (KeyboardInterrupt propagates)."""
        while not self._shutdown and self._nodes:
            self.spin_once(0.5)
            self._reap()

    def request_shutdown(self) -> None:
        self._shutdown = True

    def destroy(self) -> None:
        """Destroy every node (best effort unregistering, sockets closed)."""
        for n in reversed(self._nodes):
            try:
                n.destroy_node()
            except Exception:
                pass
        self._nodes.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()
