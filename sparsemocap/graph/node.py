"""The Node base class (rclpy names): peer-to-peer data, discovery through the graph daemon.

A node wires itself in ``__init__`` and then spins::

    class Talker(Node):
        def __init__(self, options=None):
            super().__init__("talker", options=options)
            self.pub = self.create_publisher(String, "chatter", 10)
            self.create_timer(1.0 / self.declare_parameter("rate", 10.0), self.tick)

A node is single-threaded: callbacks, timers and registry traffic all run inside
:meth:`spin_once`; call its methods from that one thread only.

Sockets per node: one DEALER (to the registry); one SUB, connected to the daemon's proxy
(XPUB) and to the data endpoint of every publisher of the node's topics, as the registry
reports them; and, once the node publishes, one XPUB bound to its own data endpoint
(``ipc://GRAPHDIR/p-<node_id>``; in a CURVE graph a PUB connected to the proxy instead — see
:mod:`sparsemocap.graph.transport`). All closed with linger 0 by :meth:`destroy_node`, which
also removes the node's IPC file.

Intra-process delivery: nodes built with ``NodeOptions(intra_process=domain)`` (the nodes of one
:class:`~sparsemocap.graph.container.ComponentContainer`) share an :class:`IntraProcess` table of
their typed subscriptions. A message one of them publishes is put, as the object itself, into
the queue of each such subscription of its topic (depth and order as for received messages),
and still goes out on the socket for everyone else; the socket copy that reaches a sibling is
dropped by the sequence-number check every subscription already makes. So the object is
shared: a publisher must not change a message after publishing it, nor a callback the
message it is given.

Timing of discovery (what a caller can rely on): ``create_subscription`` returns once every
publisher known to the registry (and the proxy) has installed the subscription;
``create_publisher`` returns once every node then subscribed to the topic has connected
(each waited for at most ``PEER_WAIT_S``: a node busy outside ``spin`` cannot answer; it
then connects when it next spins, and misses what was published meanwhile).
"""

from __future__ import annotations

import collections
import logging
import math
import os
import random
import socket
import threading
import time
import uuid
import weakref
from typing import Any, Callable

import zmq

from sparsemocap.graph import transport
from sparsemocap.graph.args import NodeOptions
from sparsemocap.graph.daemon import HEARTBEAT_S, HWM
from sparsemocap.graph.names import (ConfigurationError, InvalidNameError, join_name, resolve_topic_name,
                                     validate_namespace, validate_node_name)
from sparsemocap.graph.params import (ParameterError, coerce_parameter, load_params_file, params_for_node,
                                      unknown_parameters_message)
from sparsemocap.graph.qos import RELIABLE_QUEUE, QoSProfile, ReliabilityPolicy, as_qos
from sparsemocap.graph.security import keys_from_env
from sparsemocap.graph.transport import (ACK_PREFIX, FLAG_BARRIER, HEADER, HELLO_TOPIC, SEP, decode, direct_data, encode,
                                         endpoints)

# A plain int: pyzmq rebuilds IntFlag values per call, which costs more than a small recv.
_NOBLOCK = int(zmq.NOBLOCK)

__all__ = ["Node", "NodeOptions", "Publisher", "Subscription", "Timer", "IntraProcess", "GraphError", "DaemonNotRunning",
           "TypeMismatchError", "ConfigurationError", "ParameterError", "InvalidNameError"]

REQUEST_TIMEOUT_S = 5.0
#: How long subscription and publisher set-up wait for peers to answer; a subscriber node
#: that did not is not waited for again by this node for SLOW_PEER_S (it is busy).
PEER_WAIT_S = 1.0
SLOW_PEER_S = 10.0
_HDR = HEADER.size
_CDR_LE = b"\x00\x01\x00\x00"  # CDR encapsulation header (Message.serialize writes the same)
_ACK_LEN = len(ACK_PREFIX)

#: Nodes not yet destroyed, so a runner can clean up one whose subclass ``__init__`` raised.
live_nodes: "weakref.WeakSet[Node]" = weakref.WeakSet()
#: The same, by node id: nodes of one thread serve each other's handshakes (see ``_local``).
_nodes_by_id: "weakref.WeakValueDictionary[str, Node]" = weakref.WeakValueDictionary()


class GraphError(RuntimeError):
    """The graph daemon refused a request or did not answer."""


class DaemonNotRunning(GraphError):
    """No graph daemon answers at the graph address."""


class TypeMismatchError(GraphError, TypeError):
    """A publisher or subscription's message type differs from the topic's."""


_last_arrival_ns = 0


def _arrival_ns() -> int:
    """The wall-clock receive time, ns, made strictly increasing in this process.

    Queued messages carry it; :meth:`Node._process_queues` delivers across
    subscriptions in its order, which must be the arrival order even when the
    clock's resolution is coarser than one message.
    """
    global _last_arrival_ns
    now = time.time_ns()
    if now <= _last_arrival_ns:
        now = _last_arrival_ns + 1
    _last_arrival_ns = now
    return now


def _with_topic(exc: Exception, topic: str) -> Exception:
    """The same kind of exception, its message prefixed with the topic."""
    try:
        new = type(exc)(f"topic '{topic}': {exc}")
        new.__cause__ = exc
        return new
    except Exception:
        exc.add_note(f"while publishing on topic '{topic}'")
        return exc


class IntraProcess:
    """The typed subscriptions of the nodes of one process that deliver to each other directly.

    Attributes
    ----------
    subs : dict of bytes to list of Subscription
        Per topic (encoded absolute name), in creation order.
    delivered : int
        Messages handed over as objects (one per subscription reached).
    """

    def __init__(self):
        self.subs: dict[bytes, list[Subscription]] = {}
        self.delivered = 0

    def add(self, sub: "Subscription") -> None:
        if sub.raw or sub.topic is None:
            return  # raw subscriptions want the bytes: they keep receiving them from the socket
        self.subs.setdefault(sub.topic.encode(), []).append(sub)

    def remove(self, sub: "Subscription") -> None:
        lst = self.subs.get(sub.topic.encode()) if sub.topic else None
        if lst and sub in lst:
            lst.remove(sub)
            if not lst:
                del self.subs[sub.topic.encode()]

    def offer(self, topic: bytes, pub_id: int, seq: int, msg) -> None:
        """Queue ``msg`` for every subscription of ``topic`` of its exact class (others get the bytes)."""
        cls = type(msg)
        now = _arrival_ns()
        for s in self.subs.get(topic, ()):
            if s.msg_class is not cls or s.node._closed:
                continue
            last = s._last
            if seq <= last.get(pub_id, -1):
                continue
            last[pub_id] = seq  # the socket copy, arriving later, is then skipped as seen
            s.received += 1
            q = s.queue
            if len(q) == q.maxlen:
                s._overflow()
            q.append((topic, pub_id, None, msg, now))  # frame None: ``start`` is the message itself
            self.delivered += 1


class Publisher:
    """Publishes messages of one type on one topic (made by :meth:`Node.create_publisher`)."""

    def __init__(self, node: "Node", msg_class, topic: str, qos: QoSProfile, pub_id: int):
        self.node, self.msg_class, self.topic, self.qos, self.pub_id = node, msg_class, topic, qos, pub_id
        self._topic_b = topic.encode()
        self._prefix = self._topic_b + SEP
        self._pack = HEADER.pack
        # transient local: the publisher keeps its history and replays it when asked (as ROS 2 does)
        self._history = collections.deque(maxlen=qos.depth) if qos.latched else None
        self.seq = 0

    @property
    def topic_name(self) -> str:
        return self.topic

    def publish(self, msg) -> None:
        """Serialize (which validates every field) and send ``msg``.

        Raises
        ------
        TypeError
            ``msg`` is not an instance of the publisher's message class.
        MessageFieldError
            A field value does not fit (the message names the topic and the field).
        """
        cls = self.msg_class
        if type(msg) is not cls and isinstance(cls, type) and not isinstance(msg, cls):
            raise TypeError(f"topic '{self.topic}': expected {getattr(cls, '_type', cls.__name__)}, "
                            f"got {getattr(msg, '_type', type(msg).__name__)}")
        # The hot path of every typed publisher: the envelope and the CDR encoding are
        # joined once into the frame (what Message.serialize does, plus our header).
        seq = self.seq + 1
        head = self._prefix + self._pack(self.pub_id, seq, time.time_ns(), 0)
        try:
            pack = type(msg)._pack_frame
            if pack is not None:
                frame = pack(msg, msg._type, head)
            else:
                parts = [head, _CDR_LE]
                type(msg)._enc_top(msg, parts, 0, msg._type)
                frame = b"".join(parts)
        except Exception as exc:
            raise _with_topic(exc, self.topic) from exc
        self.seq = seq
        node = self.node
        node._pub.send(frame)
        if self._history is not None:
            self._history.append(frame)
        if node._intra is not None and self._topic_b in node._intra.subs:
            node._intra.offer(self._topic_b, self.pub_id, seq, msg)

    def publish_raw(self, data: bytes, stamp_ns: int | None = None) -> None:
        """Send already-serialized bytes (for players); ``stamp_ns`` defaults to now."""
        self.seq += 1
        frame = self._prefix + self._pack(self.pub_id, self.seq, time.time_ns() if stamp_ns is None else stamp_ns,
                                          0) + data
        self.node._pub.send(frame)
        if self._history is not None:
            self._history.append(frame)

    def _replay(self) -> None:
        for frame in self._history or ():
            self.node._pub.send(frame)

    def _barrier(self, round_: int) -> None:
        self.node._pub.send(self._prefix + HEADER.pack(self.pub_id, self.seq, time.time_ns(), FLAG_BARRIER)
                            + round_.to_bytes(8, "little"))

    def get_subscription_count(self) -> int:
        """Subscriptions on this topic known to the registry (all nodes, this one included)."""
        return self.node.count_subscribers(self.topic)

    def destroy(self) -> None:
        self.node.destroy_publisher(self)


class Subscription:
    """A callback on one topic (or, for a raw subscription of everything, on all topics).

    Attributes
    ----------
    received : int
        Messages taken from the socket for this subscription (duplicates excluded).
    dropped : int
        Messages that fell off the front of the queue (``depth`` for best effort).
    decode_errors : collections.Counter
        Undecodable messages per publisher id (``0`` = malformed envelope).
    """

    def __init__(self, node, msg_class, topic: str | None, callback, qos: QoSProfile, raw: bool, sub_id: str):
        self.node, self.msg_class, self.topic, self.callback, self.qos = node, msg_class, topic, callback, qos
        self.raw, self.id = raw, sub_id
        size = qos.depth if qos.reliability is ReliabilityPolicy.BEST_EFFORT else max(qos.depth, RELIABLE_QUEUE)
        self.queue: collections.deque = collections.deque(maxlen=size)
        self._last: dict[int, int] = {}
        self.received = 0
        self.dropped = 0
        self.decode_errors: collections.Counter = collections.Counter()
        self._warned_drop = False
        # fast decoder that reads the payload in place in the transport frame (generated classes)
        self._decode = getattr(msg_class, "_deserialize", None) or (
            lambda frame, start, _cls=msg_class: _cls.deserialize(frame[start:]))

    @property
    def topic_name(self) -> str | None:
        return self.topic

    def _offer(self, topic: bytes, pub_id: int, seq: int, frame: bytes, start: int, recv_ns: int) -> None:
        """Queue a message: ``frame[start:]`` is its CDR payload (sliced only if a raw callback wants it)."""
        if seq <= self._last.get(pub_id, -1):
            return  # a latched replay we already had
        self._last[pub_id] = seq
        self.received += 1
        if len(self.queue) == self.queue.maxlen:
            self._overflow()
        self.queue.append((topic, pub_id, frame, start, recv_ns))

    def _overflow(self) -> None:
        """The queue is full: the append about to happen drops the oldest message."""
        self.dropped += 1
        if self.qos.reliability is ReliabilityPolicy.RELIABLE and not self._warned_drop:
            self._warned_drop = True
            self.node.get_logger().warning("topic '%s': subscriber queue full (%d); dropping oldest messages",
                                           self.topic, self.queue.maxlen)

    def _bad(self, topic: bytes, pub_id: int, why: str) -> None:
        self.decode_errors[pub_id] += 1
        if self.decode_errors[pub_id] == 1:
            peer = f"publisher {pub_id:016x}" if pub_id else "an unknown publisher"
            self.node.get_logger().warning("topic '%s': dropped a message from %s that does not decode (%s); "
                                           "further ones from it are only counted", topic.decode(errors="replace"),
                                           peer, why)

    def _deliver(self, item) -> None:
        topic, pub_id, frame, start, recv_ns = item
        if self.raw:
            name = topic.decode(errors="replace")
            type_name, schema = self.node._topic_type(name)
            self.callback(name, type_name, schema, frame[start:], recv_ns)
            return
        try:
            msg = self._decode(frame, start)
        except Exception as exc:  # any decoding failure of foreign bytes: drop, count, keep running
            self._bad(topic, pub_id, f"{type(exc).__name__}: {exc}")
            return
        self.callback(msg)

    def _deliver_all(self, n: int) -> int:
        """Deliver up to ``n`` queued messages (the loop of ``_deliver``, kept local for speed)."""
        if self.raw:
            q = self.queue
            for i in range(n):
                if not q or self.node._shutdown:
                    return i
                self._deliver(q.popleft())
            return n
        popleft, decode, callback, node = self.queue.popleft, self._decode, self.callback, self.node
        for i in range(n):
            if node._shutdown:
                return i
            try:
                topic, pub_id, frame, start, _ = popleft()
            except IndexError:  # a callback destroyed or drained us
                return i
            if frame is None:  # delivered within the process: the object itself
                callback(start)
                continue
            try:
                msg = decode(frame, start)
            except Exception as exc:  # any decoding failure of foreign bytes: drop, count, keep running
                self._bad(topic, pub_id, f"{type(exc).__name__}: {exc}")
                continue
            callback(msg)
        return n

    def destroy(self) -> None:
        self.node.destroy_subscription(self)


class Timer:
    """Calls ``callback()`` every ``period_s`` seconds from :meth:`Node.spin_once`."""

    def __init__(self, period_s: float, callback: Callable[[], Any]):
        if not period_s > 0:
            raise ValueError(f"The 'period_s' parameter of create_timer must be > 0. Got {period_s!r} instead.")
        self.period_s, self.callback = float(period_s), callback
        self.next_due = time.monotonic() + self.period_s
        self.cancelled = False

    def cancel(self) -> None:
        self.cancelled = True

    def reset(self) -> None:
        self.cancelled = False
        self.next_due = time.monotonic() + self.period_s


class Node:
    """A process's presence in the graph.

    Parameters
    ----------
    node_name : str
        Name; ``options.node_name`` (``-r __node:=...``) overrides it.
    namespace : str, default=""
        Namespace (``""`` = root); ``options.namespace`` (``-r __ns:=...``) overrides it.
    options : NodeOptions or None
        Graph address, remaps and parameter overrides from outside.

    Raises
    ------
    InvalidNameError
        A bad node name or namespace (a :class:`ConfigurationError`).
    DaemonNotRunning
        No daemon at the graph address (start ``sparsemocap daemon``).
    """

    def __init__(self, node_name: str, *, namespace: str = "", options: NodeOptions | None = None):
        options = options or NodeOptions()
        self._options = options
        self._name = validate_node_name(options.node_name or node_name)
        self._namespace = validate_namespace(options.namespace if options.namespace is not None else namespace)
        self._fqn = join_name(self._namespace, self._name)
        self._remaps = dict(options.remaps)
        files = [load_params_file(p) for p in options.params_files]
        self._overrides = params_for_node(files, self._name, self._namespace)
        self._overrides.update(options.parameter_overrides)
        self._override_texts = dict(options.parameter_texts)
        self._intra: IntraProcess | None = options.intra_process
        self._params: dict[str, Any] = {}
        self._param_descriptions: dict[str, str] = {}
        self._logger = logging.getLogger(self._fqn.lstrip("/").replace("/", ".") or "node")
        self._ep = endpoints(options.graph)
        self._keys = keys_from_env() if self._ep.ipc_dir is None else None
        self._node_id = uuid.uuid4().hex[:16]
        self._thread = threading.get_ident()
        self._nid_b = self._node_id.encode()
        self._ctx = zmq.Context.instance()
        self._closed = False
        self._shutdown = False
        self._rid = 0
        self._replies: dict[int, dict] = {}
        self._pub_ready = False
        self._publishers: list[Publisher] = []
        self._subs: dict[str, Subscription] = {}
        self._by_topic: dict[bytes, list[Subscription]] = {}
        self._all_subs: list[Subscription] = []
        self._targets: dict[bytes, list[Subscription]] = {}
        self._sub_refs: collections.Counter = collections.Counter()
        self._timers: list[Timer] = []
        self._sync = 0
        self._acked = 0
        self._round: int | None = None
        self._expect: set[int] = set()
        self._barrier_seqs: dict[str, int] = {}
        self._barriers_seen: dict[int, int] = {}
        self._type_cache: dict[str, tuple[str, str, float, list]] = {}
        self._reregistering = False
        self._async_rids: set[int] = set()
        self._direct = direct_data(self._ep, self._keys)
        self._endpoint: str | None = None       # our data endpoint (direct mode, once publishing)
        self._peers: dict[str, str] = {}          # node_id -> data endpoint our SUB is connected to
        self._peer_acks: dict[str, int] = {}      # node_id -> highest ack marker it answered
        self._hi_seen: collections.Counter = collections.Counter()  # subscriber node_id -> markers seen
        self._slow_peers: dict[str, float] = {}  # subscriber node_id -> until when we do not wait for it

        self._dealer = self._socket(zmq.DEALER)
        self._dealer.connect(self._ep.connect("registry"))
        self._sub = self._socket(zmq.SUB)
        self._sub.rcvhwm = HWM
        self._sub.connect(self._ep.connect("xpub"))
        self._pub = None
        self._poller = zmq.Poller()
        self._poller.register(self._sub, zmq.POLLIN)
        self._poller.register(self._dealer, zmq.POLLIN)
        self._req_poller = zmq.Poller()  # while waiting for a registry reply: registry and our XPUB
        self._req_poller.register(self._dealer, zmq.POLLIN)
        try:
            self._hello(first=True)
        except Exception:
            self._close_sockets()
            raise
        self._next_heartbeat = time.monotonic() + HEARTBEAT_S
        live_nodes.add(self)
        _nodes_by_id[self._node_id] = self

    # -- identity ----------------------------------------------------------------------------
    def get_name(self) -> str:
        return self._name

    def get_namespace(self) -> str:
        return self._namespace

    def get_fully_qualified_name(self) -> str:
        return self._fqn

    def get_logger(self) -> logging.Logger:
        return self._logger

    @property
    def graph(self) -> str:
        return self._ep.graph

    def resolve_topic_name(self, topic: str) -> str:
        """Absolute name of ``topic`` after namespace, ``~`` expansion and remapping."""
        return resolve_topic_name(topic, self._name, self._namespace, self._remaps)

    # -- parameters --------------------------------------------------------------------------
    def declare_parameter(self, name: str, default: Any, description: str = "") -> Any:
        """Declare ``name`` with ``default`` and return its value (an override if one was given).

        Raises
        ------
        ParameterError
            The override's type differs from the default's, or ``name`` was declared twice.
        """
        if name in self._params:
            raise ParameterError(f"node '{self._fqn}': parameter '{name}' declared twice")
        value = default
        if name in self._overrides:
            override = self._overrides[name]
            if isinstance(default, str) and name in self._override_texts and not isinstance(override, str):
                override = self._override_texts[name]  # '-p trial:=02_02' means the string
            value = coerce_parameter(name, default, override, self._fqn)
        self._params[name] = value
        self._param_descriptions[name] = description
        return value

    def get_parameter(self, name: str) -> Any:
        if name not in self._params:
            raise ParameterError(f"node '{self._fqn}': parameter '{name}' is not declared")
        return self._params[name]

    def has_parameter(self, name: str) -> bool:
        return name in self._params

    def get_parameters(self) -> dict[str, Any]:
        return dict(self._params)

    def check_parameters(self) -> None:
        """Raise :class:`ParameterError` if an override names no declared parameter (the runner calls it)."""
        unknown = [k for k in self._overrides if k not in self._params]
        if unknown:
            raise ParameterError(unknown_parameters_message(self._fqn, unknown, list(self._params)))

    # -- sockets and registry ----------------------------------------------------------------
    def _socket(self, kind):
        s = self._ctx.socket(kind)
        s.linger = 0
        if self._keys is not None:
            transport.curve_client(s, self._keys)
        return s

    def _hello(self, first: bool = False) -> None:
        reg = self._ep.registry
        if first and self._ep.ipc_dir is not None and not os.path.exists(reg[len("ipc://"):]):
            raise DaemonNotRunning(self._no_daemon_message())
        try:
            self._request({"op": "hello", "name": self._fqn, "pid": os.getpid(), "host": socket.gethostname()},
                          timeout=2.0 if first else REQUEST_TIMEOUT_S)
        except GraphError:
            if first:
                raise DaemonNotRunning(self._no_daemon_message()) from None
            raise

    def _no_daemon_message(self) -> str:
        hint = " (a CURVE graph also needs SPARSEMOCAP_KEYS)" if self._ep.ipc_dir is None else ""
        return (f"no graph daemon answers at {self._ep.graph}{hint}; start one with `sparsemocap daemon` "
                f"(or set SPARSEMOCAP_GRAPH to the graph to join)")

    def _request(self, msg: dict, timeout: float = REQUEST_TIMEOUT_S) -> dict:
        """Send a registry request and wait for its reply, serving other registry traffic meanwhile."""
        self._rid += 1
        rid = self._rid
        self._dealer.send(encode(dict(msg, node_id=self._node_id, rid=rid)))
        deadline = time.monotonic() + timeout
        while rid not in self._replies:
            left = deadline - time.monotonic()
            if left <= 0:
                raise GraphError(f"the graph daemon at {self._ep.graph} did not answer '{msg['op']}' "
                                 f"within {timeout:g} s")
            for sock, _ in self._req_poller.poll(int(left * 1000) + 1):
                if sock is self._dealer:
                    self._drain_dealer()
                else:
                    self._drain_xpub()
        reply = self._replies.pop(rid)
        if reply.get("error") == "unknown_node" and msg["op"] != "hello" and not self._reregistering:
            # the daemon restarted, or dropped us after a long silence (EXPIRY_S): join again, retry
            self._reregister()
            return self._request(msg, timeout)
        return reply

    def _drain_dealer(self) -> None:
        while True:
            try:
                msg = decode(self._dealer.recv(zmq.NOBLOCK))
            except zmq.Again:
                return
            except ValueError:
                continue
            op = msg.get("op")
            if op is None:
                rid = msg.get("rid")
                if rid in self._async_rids:
                    self._async_rids.discard(rid)
                    if msg.get("error") == "unknown_node":
                        self._reregister()
                elif rid is not None:
                    self._replies[rid] = msg
            elif op == "barrier":
                self._on_barrier_request(int(msg["round"]), msg.get("expect") or [])
            elif op == "replay":
                for p in self._publishers:
                    if str(p.pub_id) == msg.get("id"):
                        p._replay()
            elif op == "peer":
                self._connect_peers({msg.get("node_id"): msg.get("endpoint")}, announce=True)
            elif op == "peer_gone":
                self._disconnect_peer(msg.get("node_id"))
            elif op == "pub_ready":
                self._pub_ready = True
            elif op == "log":
                getattr(self._logger, msg.get("level", "info"), self._logger.info)("%s", msg.get("msg"))

    def _on_barrier_request(self, round_: int, expect: list[str]) -> None:
        """A quiescence round: put a barrier behind everything we published, then wait for ours."""
        for p in self._publishers:
            p._barrier(round_)
        self._round = round_
        self._expect = {int(x) for x in expect}
        self._barrier_seqs = {str(p.pub_id): p.seq for p in self._publishers}
        self._check_round()

    def _check_round(self) -> None:
        """Report the round done once every expected barrier arrived and every queue is empty."""
        r = self._round
        if r is None or any(s.queue for s in self._subs.values()):
            return
        if all(self._barriers_seen.get(p, 0) >= r for p in self._expect):
            self._round = None
            self._dealer.send(encode({"op": "round_done", "round": r, "node_id": self._node_id,
                                      "pubs": {str(p.pub_id): p.seq for p in self._publishers},
                                      "barrier": self._barrier_seqs}))

    def _reregister(self) -> None:
        """The daemon forgot us (it restarted or we were silent too long): register everything again."""
        if self._reregistering:
            return
        self._reregistering = True
        try:
            self._logger.info("re-registering with the graph daemon at %s", self._ep.graph)
            self._hello()
            self._barriers_seen.clear()  # a new daemon counts its rounds from 1 again
            if self._pub is not None and not self._direct:  # the proxy is new: make sure our PUB reaches it
                self._pub_ready = False
                self._pub_handshake()
            if self._pub is not None and self._direct and self._ep.ipc_dir is not None and \
                    not os.path.exists(self._endpoint[len("ipc://"):]):
                self._rebind_pub()  # the new daemon's folder lost our socket file
            for p in self._publishers:
                self._request(self._advertise_msg(p))
            if self._subs:
                for s in self._subs.values():
                    self._connect_peers(self._request(dict(self._subscribe_msg(s), op="check")).get("peers") or {})
                self._sync_subscriptions(set(self._peers))
            for s in self._subs.values():
                self._connect_peers(self._request(self._subscribe_msg(s)).get("peers") or {}, announce=True)
        except GraphError as exc:
            self._logger.warning("could not re-register: %s", exc)
        finally:
            self._reregistering = False

    def _heartbeat(self) -> None:
        self._rid += 1
        if len(self._async_rids) > 100:  # daemon gone for a while: forget unanswered heartbeats
            self._async_rids.clear()
        self._async_rids.add(self._rid)
        self._dealer.send(encode({"op": "heartbeat", "node_id": self._node_id, "rid": self._rid}))

    # -- publishers --------------------------------------------------------------------------
    def _ensure_pub(self) -> None:
        if self._pub is not None:
            return
        if self._direct:
            self._rebind_pub()
            return
        self._pub = self._socket(zmq.PUB)
        self._pub.sndhwm = HWM
        self._pub.connect(self._ep.connect("xsub"))
        self._pub_handshake()

    def _rebind_pub(self) -> None:
        """Bind (again) our data endpoint: an XPUB, so we see who subscribes (acks, replay)."""
        if self._pub is not None:
            self._poller.unregister(self._pub)
            self._req_poller.unregister(self._pub)
            self._pub.close(0)
        pub = self._socket(zmq.XPUB)
        pub.sndhwm = HWM
        pub.setsockopt(zmq.XPUB_VERBOSE, 1)  # every subscriber's markers, not only the first
        addr = self._endpoint if self._endpoint and self._ep.ipc_dir is not None else self._ep.data_bind(self._node_id)
        try:
            if addr.startswith("ipc://"):
                try:
                    os.unlink(addr[len("ipc://"):])  # our own stale file (rebinding after a daemon restart)
                except FileNotFoundError:
                    pass
            pub.bind(addr)
        except zmq.ZMQError as exc:
            pub.close(0)
            raise GraphError(f"cannot bind this node's data endpoint {addr}: {exc}") from None
        self._pub = pub
        self._endpoint = pub.last_endpoint.decode()
        self._poller.register(pub, zmq.POLLIN)
        self._req_poller.register(pub, zmq.POLLIN)

    def _pub_handshake(self) -> None:
        # PUB drops until connected: send hellos until the proxy reports one (no sleep-and-hope).
        deadline = time.monotonic() + REQUEST_TIMEOUT_S
        while not self._pub_ready:
            if time.monotonic() > deadline:
                raise GraphError(f"the graph daemon's proxy at {self._ep.xsub} did not see this node's publisher")
            self._pub.send(HELLO_TOPIC + SEP + self._nid_b)
            if self._dealer.poll(20):
                self._drain_dealer()

    def _drain_xpub(self) -> None:
        """Subscriptions arriving at our XPUB: answer ack markers, count who has connected."""
        if not self._direct or self._pub is None:
            return
        pub = self._pub
        for _ in range(1000):
            try:
                msg = pub.recv(_NOBLOCK)
            except zmq.Again:
                return
            if msg[:1] == b"\x01" and msg[1:_ACK_LEN + 1] == ACK_PREFIX:
                marker = msg[1:]
                self._hi_seen[marker[_ACK_LEN:].split(b"/", 1)[0].decode(errors="replace")] += 1
                try:
                    pub.send(marker + SEP + self._nid_b, _NOBLOCK)
                except zmq.ZMQError:
                    pass

    def _advertise_msg(self, p: Publisher) -> dict:
        cls = p.msg_class
        return {"op": "advertise", "id": str(p.pub_id), "topic": p.topic, "type": getattr(cls, "_type", None),
                "hash": getattr(cls, "_type_hash", None), "schema": getattr(cls, "_schema_text", None),
                "qos": p.qos.to_dict(), "endpoint": self._endpoint}

    def create_publisher(self, msg_class, topic: str, qos: QoSProfile | int = 10) -> Publisher:
        """Advertise ``topic`` with ``msg_class``.

        ``msg_class`` may also be any object with ``_type``, ``_type_hash`` and ``_schema_text``
        (a player that only knows a recording's schema); then only ``publish_raw`` is checked-free.

        Raises
        ------
        TypeMismatchError
            The topic already has another type (the message names both).
        """
        name = self.resolve_topic_name(topic)
        self._ensure_pub()
        pub = Publisher(self, msg_class, name, as_qos(qos), random.getrandbits(63) | 1)
        seen = dict(self._hi_seen)
        reply = self._request(self._advertise_msg(pub))
        if reply.get("error"):
            raise TypeMismatchError(reply["error"])
        self._publishers.append(pub)
        if self._direct:
            # The registry told the topic's subscribers about us; each announces itself with a
            # marker after its subscriptions, so once we have seen it, it gets what we publish.
            now = time.monotonic()
            waiting = {n for n in reply.get("subscribers") or () if self._slow_peers.get(n, 0.0) < now}
            for other in self._local(waiting):
                other._connect_peers({self._node_id: self._endpoint}, announce=True)
            deadline = now + PEER_WAIT_S
            while waiting:
                waiting = {n for n in waiting if self._hi_seen[n] <= seen.get(n, 0)}
                if not waiting or time.monotonic() > deadline:
                    break
                self._serve(20)
            if waiting:
                self._logger.debug("topic '%s': %d subscriber node(s) did not connect within %g s (busy?); "
                                   "they will when they next spin", name, len(waiting), PEER_WAIT_S)
                until = time.monotonic() + SLOW_PEER_S
                self._slow_peers.update((n, until) for n in waiting)
        return pub

    def destroy_publisher(self, pub: Publisher) -> None:
        if pub in self._publishers:
            self._publishers.remove(pub)
            self._request({"op": "unadvertise", "id": str(pub.pub_id)})

    # -- subscriptions -----------------------------------------------------------------------
    def _subscribe_msg(self, s: Subscription) -> dict:
        cls = s.msg_class
        return {"op": "subscribe", "id": s.id, "topic": s.topic or "", "all": s.topic is None,
                "type": getattr(cls, "_type", None) if cls is not None else None,
                "hash": getattr(cls, "_type_hash", None) if cls is not None else None,
                "schema": getattr(cls, "_schema_text", None) if cls is not None else None,
                "qos": s.qos.to_dict(), "raw": s.raw}

    def _marker(self) -> tuple[int, bytes]:
        k = self._sync = self._sync + 1
        return k, ACK_PREFIX + self._nid_b + b"/" + str(k).encode()

    def _sync_subscriptions(self, peers: set[str] = frozenset()) -> None:
        """Wait until the proxy and each publisher node in ``peers`` have installed every subscription
        of this node (marker/ack handshake; see :mod:`sparsemocap.graph.transport`).

        Raises GraphError if the proxy does not answer; a peer that does not answer within
        ``PEER_WAIT_S`` (busy, or just died) is only logged.
        """
        k, ack = self._marker()
        self._sub.subscribe(ack)
        now = time.monotonic()
        deadline, peer_deadline = now + REQUEST_TIMEOUT_S, now + PEER_WAIT_S
        try:
            while True:
                waiting = [n for n in peers if n in self._peers and self._peer_acks.get(n, 0) < k]
                if self._acked >= k and (not waiting or time.monotonic() > peer_deadline):
                    break
                if time.monotonic() > deadline:
                    raise GraphError(f"the graph daemon's proxy at {self._ep.xpub} did not acknowledge a subscription")
                for other in self._local(waiting):
                    other._drain_xpub()
                self._serve(20 if not waiting else 2)
            if waiting:
                self._logger.debug("%d publisher node(s) did not acknowledge a subscription within %g s",
                                   len(waiting), PEER_WAIT_S)
        finally:
            self._sub.unsubscribe(ack)

    def _local(self, nids) -> list["Node"]:
        """Other live nodes among ``nids`` that run in this thread.

        A peer handshake needs the other side to read its sockets; a node of this thread
        cannot while we wait (tests, and programs that build several nodes and spin them in
        turn), so we do its part: it is single-threaded and this is its thread.
        """
        me = self._thread
        return [n for n in (_nodes_by_id.get(i) for i in nids)
                if n is not None and n is not self and not n._closed and n._thread == me]

    def _connect_peers(self, peers: dict, announce: bool = False) -> set[str]:
        """Connect our SUB to publishers' data endpoints (``{node_id: endpoint}``); the new ones' ids.

        ``announce``: also send a marker to all of them (after our subscriptions, on the same
        pipes), so a publisher waiting in ``create_publisher`` knows we are connected.
        """
        new = set()
        for nid, endpoint in peers.items():
            if not nid or not endpoint or self._peers.get(nid) == endpoint:
                continue
            if nid in self._peers:
                self._disconnect_peer(nid)
            try:
                self._sub.connect(endpoint)
            except zmq.ZMQError as exc:
                self._logger.warning("cannot connect to the data endpoint %s of node %s: %s", endpoint, nid, exc)
                continue
            self._peers[nid] = endpoint
            new.add(nid)
        if announce and peers:
            _, marker = self._marker()
            self._sub.subscribe(marker)
            self._sub.unsubscribe(marker)  # the publisher's XPUB still reports the subscribe
        return new

    def _disconnect_peer(self, nid: str | None) -> None:
        endpoint = self._peers.pop(nid, None)
        self._peer_acks.pop(nid, None)
        if endpoint is not None:
            try:
                self._sub.disconnect(endpoint)
            except zmq.ZMQError:
                pass

    def _add_subscription(self, sub: Subscription) -> Subscription:
        # Registry first (a type mismatch installs nothing; the reply names the publishers to
        # connect to), then the socket subscription and its acks; latched history is requested
        # when the subscription registers, once we are live, so it cannot be missed.
        reply = self._request(dict(self._subscribe_msg(sub), op="check"))
        if reply.get("error"):
            raise TypeMismatchError(reply["error"])
        prefix = b"" if sub.topic is None else sub.topic.encode() + SEP
        if self._sub_refs[prefix] == 0:
            self._sub.subscribe(prefix)
        self._sub_refs[prefix] += 1
        self._subs[sub.id] = sub
        if sub.topic is None:
            self._all_subs.append(sub)
        else:
            self._by_topic.setdefault(sub.topic.encode(), []).append(sub)
        self._retarget()
        if self._intra is not None:
            self._intra.add(sub)
        try:
            peers = reply.get("peers") or {}
            self._connect_peers(peers)
            self._sync_subscriptions(set(peers))
            reply = self._request(self._subscribe_msg(sub))
            if reply.get("error"):
                raise TypeMismatchError(reply["error"])
            late = self._connect_peers(reply.get("peers") or {})  # advertised while we were syncing
            if late:
                self._sync_subscriptions(late)
        except Exception:
            self._forget_subscription(sub)
            raise
        return sub

    def _retarget(self) -> None:
        """Per topic, every subscription that gets its messages (its own, then those of everything)."""
        self._targets = {t: subs + self._all_subs for t, subs in self._by_topic.items() if subs}

    def create_subscription(self, msg_class, topic: str, callback: Callable[[Any], Any],
                            qos: QoSProfile | int = 10) -> Subscription:
        """Call ``callback(msg)`` for each message on ``topic``; returns once the subscription is live.

        Raises
        ------
        TypeMismatchError
            The topic already has another type (the message names both).
        """
        name = self.resolve_topic_name(topic)
        return self._add_subscription(Subscription(self, msg_class, name, callback, as_qos(qos), False,
                                                   uuid.uuid4().hex[:12]))

    def create_raw_subscription(self, topic: str | None, callback: Callable[[str, str, str, bytes, int], Any],
                                qos: QoSProfile | int = 10, msg_class=None) -> Subscription:
        """Receive undecoded messages: ``callback(topic, type_name, schema_text, data, receive_time_ns)``.

        ``topic=None`` subscribes to every topic (recorders, ``topic echo``). With
        ``msg_class`` the topic's type is checked like a normal subscription's.
        """
        name = None if topic is None else self.resolve_topic_name(topic)
        return self._add_subscription(Subscription(self, msg_class, name, callback, as_qos(qos), True,
                                                   uuid.uuid4().hex[:12]))

    def _forget_subscription(self, sub: Subscription) -> bool:
        if self._subs.pop(sub.id, None) is None:
            return False
        prefix = b"" if sub.topic is None else sub.topic.encode() + SEP
        (self._all_subs if sub.topic is None else self._by_topic.get(sub.topic.encode(), [])).remove(sub)
        self._retarget()
        if self._intra is not None:
            self._intra.remove(sub)
        self._sub_refs[prefix] -= 1
        if self._sub_refs[prefix] == 0:
            self._sub.unsubscribe(prefix)
        return True

    def destroy_subscription(self, sub: Subscription) -> None:
        if self._forget_subscription(sub):
            self._request({"op": "unsubscribe", "id": sub.id})

    def _topic_type(self, topic: str) -> tuple[str, str]:
        """``(type_name, schema_text)`` of a topic from the registry (cached; ``("", "")`` if unknown)."""
        hit = self._type_cache.get(topic)
        now = time.monotonic()
        if hit is not None and (hit[0] or now - hit[2] < 1.0):
            return hit[0], hit[1]
        try:
            info = self._request({"op": "topic_info", "topic": topic}, timeout=1.0).get("info") or {}
        except GraphError:
            info = {}
        entry = (info.get("type") or "", info.get("schema") or "", now,
                 [p["qos"] for p in info.get("publishers", []) if p.get("qos")])
        self._type_cache[topic] = entry
        return entry[0], entry[1]

    def _topic_qos(self, topic: str) -> list[dict]:
        """QoS (``QoSProfile.to_dict()``) of the topic's publishers when its type was first looked up."""
        self._topic_type(topic)
        return self._type_cache[topic][3]

    def count_subscribers(self, topic: str) -> int:
        """Subscriptions on ``topic`` (resolved like any topic name) known to the registry, as in rclpy."""
        info = self._request({"op": "topic_info", "topic": self.resolve_topic_name(topic)}).get("info") or {}
        return len(info.get("subscribers", []))

    def count_publishers(self, topic: str) -> int:
        """Publishers of ``topic`` known to the registry, as in rclpy."""
        info = self._request({"op": "topic_info", "topic": self.resolve_topic_name(topic)}).get("info") or {}
        return len(info.get("publishers", []))

    def topic_types(self) -> dict[str, str]:
        """``{topic: type_name}`` of every typed topic in the graph."""
        topics = self._request({"op": "graph"}).get("topics", {})
        return {t: i["type"] for t, i in topics.items() if i.get("type")}

    # -- receiving ---------------------------------------------------------------------------
    def _drain_sub(self, batch: int = 1000) -> None:
        # At most `batch` per call, so a reliable queue is processed before it could overflow;
        # the rest waits in ZeroMQ's buffers (HWM), which is the backpressure we want.
        # One frame per message (transport docstring); this loop is the receive hot path.
        recv = self._sub.recv
        targets_of = self._targets
        unpack = HEADER.unpack_from
        arrival_ns = _arrival_ns
        for _ in range(batch):
            try:
                frame = recv(_NOBLOCK)
            except zmq.Again:
                return
            i = frame.find(0)
            if i <= 0:
                self._ingest_other(frame, i)
                continue
            topic = frame[:i]
            targets = targets_of.get(topic)
            if targets is None:
                targets = self._all_subs
                if not targets:
                    continue  # a topic we do not subscribe to (a prefix subscription of everything ended)
                if frame[0] != 47:  # not "/...": names are absolute, so this is no envelope of ours
                    self._bad_envelope(frame[:64], targets, None)
                    continue
            if len(frame) < i + 1 + _HDR:
                self._bad_envelope(topic, targets, len(frame) - i - 1)
                continue
            pub_id, seq, _, flags = unpack(frame, i + 1)
            if flags & FLAG_BARRIER:
                if len(frame) == i + 1 + _HDR + 8:
                    self._barriers_seen[pub_id] = int.from_bytes(frame[i + 1 + _HDR:], "little")
                continue
            item = (topic, pub_id, frame, i + 1 + _HDR, arrival_ns())
            for s in targets:  # Subscription._offer, inlined
                last = s._last
                if seq <= last.get(pub_id, -1):
                    continue  # a latched replay we already had
                last[pub_id] = seq
                s.received += 1
                q = s.queue
                if len(q) == q.maxlen:
                    s._overflow()
                q.append(item)

    def _ingest_other(self, frame: bytes, i: int) -> None:
        """An internal message (``\\0...``: an ack) or one without a topic separator."""
        if i == 0:
            j = frame.find(0, 1)
            marker, body = (frame, b"") if j < 0 else (frame[:j], frame[j + 1:])
            mine = ACK_PREFIX + self._nid_b + b"/"
            if marker.startswith(mine):
                try:
                    k = int(marker[len(mine):])
                except ValueError:
                    return
                if body:
                    peer = body.decode(errors="replace")
                    self._peer_acks[peer] = max(self._peer_acks.get(peer, 0), k)
                else:
                    self._acked = max(self._acked, k)
            return
        if self._all_subs:  # no NUL after a topic: only a subscription of everything sees these
            self._bad_envelope(frame[:64], self._all_subs, None)

    def _bad_envelope(self, topic: bytes, targets: list, n: int | None) -> None:
        why = ("not '/topic' + NUL + header + payload" if n is None else
               f"{n} bytes after the topic (a {_HDR}-byte header at least)")
        for s in targets:
            s._bad(topic, 0, why)

    def _process_queues(self) -> int:
        """Deliver what is queued now, in arrival order across subscriptions; the number delivered.

        Why the order: after a stall the queues of several topics fill at once,
        and a callback that compares topics (the feature extractor aligns four
        sensor sites in time) must not see one topic's whole backlog before the
        others'. Each turn delivers the run of the oldest queue's messages that
        arrived before any other queue's head, so a lone busy topic is one call.
        """
        active = [s for s in self._subs.values() if s.queue]
        budget = sum(len(s.queue) for s in active)  # what arrives during the callbacks waits for the next spin
        n = 0
        while budget > 0 and not self._shutdown:
            active = [s for s in active if s.queue]
            if not active:
                break
            if len(active) == 1:
                return n + active[0]._deliver_all(budget)
            active.sort(key=lambda s: s.queue[0][4])
            first, later = active[0], active[1].queue[0][4]
            run = 0
            for item in first.queue:
                if item[4] >= later or run == budget:
                    break
                run += 1
            done = first._deliver_all(max(run, 1))
            n += done
            budget -= max(done, 1)
        return n

    def _serve(self, timeout_ms: int) -> None:
        """Wait up to ``timeout_ms`` for any socket and move what arrived (no callbacks run)."""
        for sock, _ in self._poller.poll(timeout_ms):
            self._on_readable(sock)

    def _on_readable(self, sock) -> None:
        """Move what arrived on one of this node's sockets (no callbacks run)."""
        if sock is self._sub:
            self._drain_sub()
        elif sock is self._dealer:
            self._drain_dealer()
        else:
            self._drain_xpub()

    # -- timers and spinning -----------------------------------------------------------------
    def create_timer(self, period_s: float, callback: Callable[[], Any]) -> Timer:
        timer = Timer(period_s, callback)
        self._timers.append(timer)
        return timer

    def destroy_timer(self, timer: Timer) -> None:
        timer.cancel()
        if timer in self._timers:
            self._timers.remove(timer)

    def _next_due(self) -> float:
        """Monotonic time of the next timer or heartbeat; ``-inf`` if messages are queued."""
        if any(s.queue for s in self._subs.values()):
            return -math.inf
        return min([t.next_due for t in self._timers if not t.cancelled] + [self._next_heartbeat])

    def _run_timers(self, now: float) -> None:
        """The heartbeat and every timer due at ``now`` (stops early once shut down)."""
        if now >= self._next_heartbeat:
            self._next_heartbeat = now + HEARTBEAT_S
            self._heartbeat()
        for t in list(self._timers):
            if not t.cancelled and now >= t.next_due:
                t.next_due += t.period_s
                if t.next_due < now:  # fell behind: skip the missed ticks
                    t.next_due = now + t.period_s
                t.callback()
                if self._shutdown:
                    return

    def spin_once(self, timeout_s: float | None = None) -> None:
        """Wait up to ``timeout_s`` (None: until something happens) and run what is due."""
        wait = max(0.0, self._next_due() - time.monotonic())
        if timeout_s is not None:
            wait = min(wait, timeout_s)
        # round up: a sub-millisecond wait rounded down to poll(0) busy-spins until the timer is due
        self._serve(math.ceil(wait * 1000))
        self._run_timers(time.monotonic())
        if self._shutdown:
            return
        self._process_queues()
        self._check_round()

    def spin(self) -> None:
        """Spin until :meth:`request_shutdown` (or KeyboardInterrupt, which propagates)."""
        while not self._shutdown:
            self.spin_once(0.5)

    def request_shutdown(self) -> None:
        """Make :meth:`spin` return after the current callback (a node that has finished its job)."""
        self._shutdown = True

    def wait_for_quiescence(self, timeout: float = 10.0) -> bool:
        """Block until everything published so far has been received and processed by every node.

        Takes part in the daemon's barrier rounds (see :mod:`sparsemocap.graph.daemon`) and
        processes this node's own queued messages while waiting; timers do not run. Returns False (and logs why at debug level) if the
        graph is not quiet within ``timeout`` seconds.
        """
        self._rid += 1
        rid = self._rid
        self._dealer.send(encode({"op": "quiesce", "node_id": self._node_id, "rid": rid, "timeout": timeout,
                                  "pubs": {str(p.pub_id): p.seq for p in self._publishers}}))
        deadline = time.monotonic() + timeout + 2.0
        while rid not in self._replies:
            if time.monotonic() > deadline:
                self.last_quiescence_reason = "the graph daemon did not answer"
                return False
            self._serve(20)
            self._process_queues()
            self._check_round()
        reply = self._replies.pop(rid)
        self.last_quiescence_reason = reply.get("reason")
        if not reply.get("ok"):
            self._logger.debug("graph not quiet: %s", reply.get("reason"))
        return bool(reply.get("ok"))

    # -- introspection -----------------------------------------------------------------------
    def counters(self) -> dict:
        """Per-topic counts of received, dropped and undecodable messages of this node's subscriptions."""
        out = {}
        for s in self._subs.values():
            c = out.setdefault(s.topic or "*", {"received": 0, "dropped": 0, "decode_errors": 0})
            c["received"] += s.received
            c["dropped"] += s.dropped
            c["decode_errors"] += sum(s.decode_errors.values())
        return out

    # -- shutdown ----------------------------------------------------------------------------
    def _close_sockets(self) -> None:
        for s in (self._pub, self._sub, self._dealer):
            if s is not None:
                s.close(0)
        self._closed = True
        if self._endpoint and self._endpoint.startswith("ipc://"):
            # libzmq removes the file when the socket's listener closes (asynchronously); remove
            # it now so that nothing is left behind when this process exits right after.
            try:
                os.unlink(self._endpoint[len("ipc://"):])
            except FileNotFoundError:
                pass
            if self._ep.ipc_dir is not None and not (self._ep.ipc_dir / "registry").exists():
                try:  # the daemon left before us: its folder is ours to remove
                    self._ep.ipc_dir.rmdir()
                except OSError:
                    pass

    def destroy_node(self) -> None:
        """Unregister (best effort, 0.5 s) and close every socket with linger 0."""
        if self._closed:
            return
        try:
            self._request({"op": "bye"}, timeout=0.5)
        except GraphError:
            pass
        self._close_sockets()
        live_nodes.discard(self)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy_node()
