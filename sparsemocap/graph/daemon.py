"""The graph daemon: one per graph, the registry plus an XSUB/XPUB proxy.

Every node connects here; no node is configured with another's address. Data goes peer to
peer (see :mod:`sparsemocap.graph.transport`): the registry tells subscribers where the
publishers of their topics are, and pushes ``peer`` (a publisher's data endpoint) to every
node subscribed to a topic when a publisher of it is advertised, and ``peer_gone`` when a
node leaves. The daemon

- hands out data endpoints: ``check``/``subscribe`` replies carry ``peers`` ({node_id:
  endpoint} of the topic's publishers, every publisher for a subscription of everything),
  ``advertise`` replies carry ``subscribers`` (node ids that will connect), so
  ``create_publisher`` can wait for them;
- forgets nodes whose process is gone (same host: a dead pid, checked when peers are
  handed out; otherwise no heartbeat for ``EXPIRY_S``) and removes the IPC data endpoint a
  killed node left behind, and at shutdown every one whose process is gone;
- forwards what is sent into its XSUB (publishers of a CURVE graph, which keep the data on
  the proxy; foreign PUB sockets) to subscribers (its XPUB, verbose) with ``zmq.proxy`` in
  a thread;
- answers each subscription-ack probe (``\\0ack/<node>/<k>``): an internal XPUB connected
  to the proxy's XSUB sees every subscription after the proxy's XPUB has installed it and
  answers through the proxy, so ``create_subscription`` returns only once it is live;
- answers each proxy-mode publisher hello (``\\0hello``), so ``create_publisher`` returns
  only once the publisher's messages reach the proxy;
- runs the registry (ROUTER): nodes say hello, advertise publishers and subscriptions
  with type name, type hash, schema and QoS, heartbeat, and ask for the graph;
  a publisher or subscription whose type hash differs from the topic's is refused;
- asks latched (transient-local) publishers to replay their last messages when a new
  latched or raw subscription of their topic registers (publisher-side history, as in ROS 2;
  subscribers drop copies they already had by per-publisher sequence number).

Quiescence (lock-step replay)
-----------------------------
A waiter sends ``quiesce``. The daemon runs rounds: it asks every node to send a
*barrier* on each of its publishers (an in-band marker carrying the publisher's current
sequence number, behind all its earlier messages on the same pipe) and tells each node
which publishers' barriers to expect on its subscriptions. A node reports the round done
once every expected barrier has arrived and its queues are empty (all earlier messages
processed), with its publishers' sequence numbers now. The graph is quiet when a round
completes in which no publisher's sequence number moved past its barrier; otherwise a
new round starts — so chains of any length are followed hop by hop. Timer-driven
publishers make "quiet" a moment, not a state.

Run it with ``sparsemocap daemon``; it removes its IPC files on SIGINT/SIGTERM.
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import sys
import threading
import time
import uuid
from pathlib import Path

import zmq

from sparsemocap.graph import transport
from sparsemocap.graph.security import CurveKeys, is_loopback_address
from sparsemocap.graph.transport import ACK_PREFIX, HELLO_TOPIC, PEER_PREFIX, SEP, Endpoints, decode, encode, endpoints

__all__ = ["GraphDaemon", "DaemonError", "daemon_command", "is_running", "request", "HEARTBEAT_S", "EXPIRY_S"]

log = logging.getLogger("sparsemocap.daemon")

HEARTBEAT_S = 1.0
EXPIRY_S = 10.0
HWM = 100_000
ROUND_RESTART_S = 1.0


def sweep_stale_peer_files(ipc_dir: Path) -> int:
    """Remove the nodes' IPC socket files in ``ipc_dir`` that nothing listens on any more; how many.

    A graph killed with SIGKILL (daemon and nodes) leaves them behind, and the next daemon
    on the same address would otherwise keep them forever. A file is removed only if
    connecting to it is refused, so a node that is still alive (waiting for a replaced
    daemon) keeps its file.
    """
    n = 0
    for path in ipc_dir.glob(PEER_PREFIX + "*"):
        probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        probe.settimeout(0.2)
        try:
            probe.connect(str(path))
        except ConnectionRefusedError:
            try:
                path.unlink()
                n += 1
            except FileNotFoundError:
                pass
        except OSError:
            pass  # not a socket we can judge (or busy): leave it
        finally:
            probe.close()
    return n


class DaemonError(Exception):
    """The daemon cannot start (bad bind address, missing keys, already running)."""


def daemon_command(graph: str | None = None) -> list[str]:
    """The argv that starts a daemon for ``graph`` in the foreground.

    Same as ``sparsemocap daemon [--graph GRAPH]``, through the graph verbs alone so it
    starts without importing the other areas of the package.
    """
    cmd = [sys.executable, "-m", "sparsemocap", "daemon"]
    return cmd + ["--graph", graph] if graph else cmd


def request(graph: str | None, message: dict, timeout: float = 1.0, keys: CurveKeys | None = None) -> dict | None:
    """Send one registry request and return the reply, or None if none came within ``timeout`` s."""
    ep = endpoints(graph)
    if ep.ipc_dir is not None and not Path(ep.registry[len("ipc://"):]).exists():
        return None
    if keys is None:
        from sparsemocap.graph.security import keys_from_env
        keys = keys_from_env() if not ep.ipc_dir else None
    ctx = zmq.Context.instance()
    sock = ctx.socket(zmq.DEALER)
    sock.linger = 0
    try:
        if keys is not None:
            transport.curve_client(sock, keys)
        sock.connect(ep.connect("registry"))
        message = dict(message, rid=1)
        sock.send(encode(message))
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0:
            if not sock.poll(int(left * 1000) + 1):
                return None
            reply = decode(sock.recv())
            if reply.get("rid") == 1:
                return reply
        return None
    finally:
        sock.close(0)


def is_running(graph: str | None = None, timeout: float = 0.5, keys: CurveKeys | None = None) -> bool:
    """True if a daemon answers on ``graph`` within ``timeout`` seconds (CURVE ``keys`` default to
    ``$SPARSEMOCAP_KEYS`` for TCP graphs)."""
    return request(graph, {"op": "ping"}, timeout, keys) is not None


class _NodeRecord:
    def __init__(self, node_id: str, info: dict, ident: bytes):
        self.node_id = node_id
        self.name = info.get("name", "?")
        self.pid = info.get("pid")
        self.host = info.get("host", "")
        self.ident = ident
        self.endpoint: str | None = None  # data endpoint (XPUB) once it publishes peer to peer
        self.last_seen = time.monotonic()
        self.pubs: dict[str, dict] = {}   # pub_id (str) -> registration
        self.subs: dict[str, dict] = {}   # sub_id -> registration

    def describe(self) -> dict:
        return {"node_id": self.node_id, "name": self.name, "pid": self.pid, "host": self.host,
                "publishers": [{k: p[k] for k in ("topic", "type", "qos")} for p in self.pubs.values()],
                "subscriptions": [{k: s.get(k) for k in ("topic", "type", "qos", "all")} for s in self.subs.values()],
                "endpoint": self.endpoint}

    def alive(self) -> bool:
        """False only if the node ran on this host and its process is gone."""
        if not self.pid or self.host != socket.gethostname():
            return True
        try:
            os.kill(int(self.pid), 0)
        except ProcessLookupError:
            return False
        except (PermissionError, ValueError, OverflowError):
            pass
        return True


class GraphDaemon:
    """Proxy + registry of one graph.

    Parameters
    ----------
    graph : str or None
        Address to bind (``ipc://DIR`` or ``tcp://HOST:PORT``); None means
        ``$SPARSEMOCAP_GRAPH`` or the default.
    keys : CurveKeys or None
        Enable CURVE (required for a non-loopback TCP address).
    """

    def __init__(self, graph: str | None = None, keys: CurveKeys | None = None):
        self.graph = graph
        self.keys = keys

    # -- setup -------------------------------------------------------------------------------
    def _bind(self) -> None:
        ep: Endpoints = endpoints(self.graph)
        self.ep = ep
        if ep.ipc_dir is None and not is_loopback_address(ep.graph) and self.keys is None:
            raise DaemonError(f"refusing to bind {ep.graph} (not loopback) without CURVE keys: "
                              "run `sparsemocap keys generate DIR` and start the daemon with --keys DIR")
        if self.keys is not None and self.keys.server_secret is None:
            raise DaemonError(f"{self.keys.directory}: the daemon needs server.key_secret")
        if is_running(ep.graph, 0.3, self.keys):
            raise DaemonError(f"a graph daemon is already running at {ep.graph}")
        if ep.ipc_dir is not None:
            ep.ipc_dir.mkdir(parents=True, exist_ok=True, mode=0o700)
            swept = sweep_stale_peer_files(ep.ipc_dir)
            if swept:
                log.info("removed %d IPC file(s) of nodes that no longer listen (a graph killed before)", swept)
        self.ctx = zmq.Context()
        self.auth = None
        if self.keys is not None:
            from zmq.auth.thread import ThreadAuthenticator
            self.auth = ThreadAuthenticator(self.ctx)
            self.auth.start()
            self.auth.configure_curve(domain="*", location=str(self.keys.authorized))
        self.xsub = self.ctx.socket(zmq.XSUB)
        self.xpub = self.ctx.socket(zmq.XPUB)
        self.router = self.ctx.socket(zmq.ROUTER)
        self.xpub.setsockopt(zmq.XPUB_VERBOSE, 1)
        self.xpub.sndhwm = HWM
        self.xsub.rcvhwm = HWM
        for s in (self.xsub, self.xpub, self.router):
            s.linger = 0
            if self.keys is not None:
                transport.curve_server(s, self.keys)
        tag = uuid.uuid4().hex[:8]
        front, back = f"inproc://front-{tag}", f"inproc://back-{tag}"
        for s, addr in ((self.xsub, ep.xsub), (self.xpub, ep.xpub), (self.router, ep.registry),
                        (self.xsub, front), (self.xpub, back)):
            try:
                s.bind(addr)
            except zmq.ZMQError as exc:
                self._close()
                raise DaemonError(f"cannot bind {addr}: {exc}") from None
        self.xsub.send(b"\x01")  # subscribe to everything: the proxy filters, publishers don't
        # Internal sockets: `tap` is a publisher to the proxy (it sees every subscription the
        # proxy forwards upstream and answers acks through the proxy); `hellos` a subscriber.
        self.tap = self.ctx.socket(zmq.XPUB)
        self.tap.setsockopt(zmq.XPUB_VERBOSE, 1)
        self.tap.linger = 0
        self.tap.connect(front)
        self.hellos = self.ctx.socket(zmq.SUB)
        self.hellos.linger = 0
        self.hellos.subscribe(HELLO_TOPIC)
        self.hellos.connect(back)
        self.control = self.ctx.socket(zmq.PAIR)
        self.control.linger = 0
        self.control.bind(f"inproc://control-{tag}")
        proxy_control = self.ctx.socket(zmq.PAIR)
        proxy_control.linger = 0
        proxy_control.connect(f"inproc://control-{tag}")

        def proxy():
            try:
                zmq.proxy_steerable(self.xsub, self.xpub, None, proxy_control)
            except zmq.ZMQError:
                pass
            finally:
                proxy_control.close(0)

        self.proxy_thread = threading.Thread(target=proxy, name="proxy", daemon=True)
        self.proxy_thread.start()

    def _close(self) -> None:
        if getattr(self, "proxy_thread", None) is not None:
            self.control.send(b"TERMINATE")
            self.proxy_thread.join(5)
        for s in (getattr(self, n, None) for n in ("xsub", "xpub", "router", "tap", "hellos", "control")):
            if s is not None:
                s.close(0)
        if self.auth is not None:
            self.auth.stop()
        self.ctx.term()
        if self.ep.ipc_dir is not None:
            for name in ("xsub", "xpub", "registry"):
                try:
                    (self.ep.ipc_dir / name).unlink()
                except FileNotFoundError:
                    pass
            for rec in list(getattr(self, "nodes", {}).values()):
                if not rec.alive():
                    self._unlink_endpoint(rec)
            try:
                self.ep.ipc_dir.rmdir()
            except OSError:
                pass

    # -- main loop ---------------------------------------------------------------------------
    def run(self, stop=None, ready=None) -> None:
        """Serve until SIGINT/SIGTERM (or ``stop.is_set()``); ``ready.set()`` once bound."""
        self._bind()
        self.nodes: dict[str, _NodeRecord] = {}
        self.waiters: list[dict] = []
        self.round = 0
        self.round_pending: set[str] | None = None
        self.round_started = 0.0
        self.replies: dict[str, dict] = {}
        self.stopping = False
        if threading_main():
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, self._on_signal)
        log.info("graph daemon at %s%s", self.ep.graph, " (CURVE)" if self.keys else "")
        if ready is not None:
            ready.set()
        poller = zmq.Poller()
        for s in (self.tap, self.hellos, self.router):
            poller.register(s, zmq.POLLIN)
        next_expiry = time.monotonic() + HEARTBEAT_S
        try:
            while not self.stopping and not (stop is not None and stop.is_set()):
                events = dict(poller.poll(20 if self.waiters else 100))
                if self.tap in events:
                    self._pump_subscriptions()
                if self.hellos in events:
                    self._pump_hellos()
                if self.router in events:
                    self._pump_registry()
                now = time.monotonic()
                if self.waiters:
                    self._quiescence_step(now)
                if now >= next_expiry:
                    next_expiry = now + HEARTBEAT_S
                    for nid in [n for n, r in self.nodes.items() if now - r.last_seen > EXPIRY_S]:
                        log.warning("node %s (%s) stopped heartbeating; removed", self.nodes[nid].name, nid)
                        self._remove_node(nid)
        finally:
            self._close()
            log.info("graph daemon stopped")

    def _on_signal(self, signum, frame) -> None:
        self.stopping = True

    # -- handshakes through the proxy --------------------------------------------------------
    def _pump_hellos(self) -> None:
        for _ in range(1000):
            try:
                frames = self.hellos.recv_multipart(zmq.NOBLOCK)
            except zmq.Again:
                return
            nid = frames[0][len(HELLO_TOPIC) + 1:]
            if frames[0][len(HELLO_TOPIC):len(HELLO_TOPIC) + 1] == SEP:
                rec = self.nodes.get(nid.decode(errors="replace"))
                if rec is not None:
                    self._push(rec, {"op": "pub_ready"})

    def _pump_subscriptions(self) -> None:
        for _ in range(1000):
            try:
                msg = self.tap.recv(zmq.NOBLOCK)
            except zmq.Again:
                return
            if msg[:1] == b"\x01" and msg[1:].startswith(ACK_PREFIX):
                self.tap.send(msg[1:] + SEP)

    # -- registry ----------------------------------------------------------------------------
    def _push(self, rec: _NodeRecord, msg: dict) -> None:
        try:
            self.router.send_multipart([rec.ident, encode(msg)], zmq.NOBLOCK)
        except zmq.ZMQError:
            pass

    def _reply(self, ident: bytes, req: dict, **body) -> None:
        body["rid"] = req.get("rid")
        self.router.send_multipart([ident, encode(body)])

    def _pump_registry(self) -> None:
        for _ in range(1000):
            try:
                ident, payload = self.router.recv_multipart(zmq.NOBLOCK)[:2]
            except zmq.Again:
                return
            except ValueError:
                continue
            try:
                req = decode(payload)
                self._handle(ident, req)
            except Exception as exc:  # a bad request must never take the daemon down
                log.warning("bad registry request %r: %s", payload[:200], exc)
                try:
                    self._reply(ident, {}, error=f"bad request: {exc}")
                except zmq.ZMQError:
                    pass

    def _topic_type(self, topic: str) -> dict | None:
        for rec in self.nodes.values():
            for reg in list(rec.pubs.values()) + list(rec.subs.values()):
                if reg["topic"] == topic and reg.get("hash"):
                    return dict(reg, node=rec.name)
        return None

    def _check_type(self, rec: _NodeRecord, req: dict, role: str) -> str | None:
        if not req.get("hash"):
            return None
        have = self._topic_type(req["topic"])
        if have is None or have["hash"] == req["hash"]:
            return None
        msg = (f"type mismatch on topic '{req['topic']}': it has type {have['type']} (hash {have['hash'][:16]}, "
               f"from node {have['node']}); refused {role} of type {req['type']} (hash {req['hash'][:16]}) "
               f"from node {rec.name}")
        for other in self.nodes.values():
            if other is not rec and any(r["topic"] == req["topic"] for r in list(other.pubs.values()) + list(other.subs.values())):
                self._push(other, {"op": "log", "level": "error", "msg": msg})
        log.error("%s", msg)
        return msg

    def _request_replay(self, sub: dict) -> None:
        """Ask latched publishers of the new subscription's topic to send their history again."""
        latched = sub.get("all") or (sub.get("qos") or {}).get("durability") == "TRANSIENT_LOCAL"
        if not latched and not sub.get("raw"):
            return
        for rec in self.nodes.values():
            for p in rec.pubs.values():
                if (p.get("qos") or {}).get("durability") == "TRANSIENT_LOCAL" and (
                        sub.get("all") or p["topic"] == sub["topic"]):
                    self._push(rec, {"op": "replay", "id": p["id"]})

    def _handle(self, ident: bytes, req: dict) -> None:
        op = req.get("op")
        nid = req.get("node_id")
        rec = self.nodes.get(nid) if nid else None
        if rec is not None:
            rec.last_seen = time.monotonic()
            rec.ident = ident
        if op == "ping":
            return self._reply(ident, req, ok=True, graph=self.ep.graph)
        if op == "hello":
            if rec is None:
                rec = self.nodes[nid] = _NodeRecord(nid, req, ident)
                log.info("node %s joined (pid %s)", rec.name, rec.pid)
                twins = [r.pid for r in self.nodes.values() if r is not rec and r.name == rec.name and r.alive()]
                if twins:
                    log.warning("node %s (pid %s) has the name of node(s) already in the graph (pid %s): "
                                "remaps, parameters and introspection by name are ambiguous", rec.name, rec.pid,
                                ", ".join(map(str, twins)))
            return self._reply(ident, req, ok=True)
        if op in ("graph", "topic_info"):
            return self._reply(ident, req, ok=True, **self._graph_view(req.get("topic")))
        if op == "round_done":
            if rec is not None and self.round_pending is not None and req.get("round") == self.round:
                self.replies[nid] = req
                self.round_pending.discard(nid)
            return
        if op == "quiesce":
            self.waiters.append({"ident": ident, "req": req,
                                 "deadline": time.monotonic() + float(req.get("timeout", 10.0))})
            return
        if rec is None:
            return self._reply(ident, req, error="unknown_node")
        if op == "heartbeat":
            return self._reply(ident, req, ok=True)
        if op == "bye":
            self._remove_node(nid)
            return self._reply(ident, req, ok=True)
        if op == "advertise":
            err = self._check_type(rec, req, "publisher")
            if err:
                return self._reply(ident, req, error=err)
            rec.pubs[req["id"]] = req
            if req.get("endpoint"):
                rec.endpoint = req["endpoint"]
            subscribers = self._subscribers_of(req["topic"])
            self._reply(ident, req, ok=True, subscribers=[r.node_id for r in subscribers])
            if rec.endpoint:
                for other in subscribers:
                    self._push(other, {"op": "peer", "node_id": rec.node_id, "endpoint": rec.endpoint})
            return
        if op == "check":
            err = self._check_type(rec, req, "subscription")
            if err:
                return self._reply(ident, req, error=err)
            return self._reply(ident, req, ok=True, peers=self._peers_of(req))
        if op == "subscribe":
            err = self._check_type(rec, req, "subscription")
            if err:
                return self._reply(ident, req, error=err)
            rec.subs[req["id"]] = req
            self._reply(ident, req, ok=True, peers=self._peers_of(req))
            return self._request_replay(req)
        if op == "unadvertise":
            rec.pubs.pop(req.get("id"), None)
            return self._reply(ident, req, ok=True)
        if op == "unsubscribe":
            rec.subs.pop(req.get("id"), None)
            return self._reply(ident, req, ok=True)
        return self._reply(ident, req, error=f"unknown op {op!r}")

    def _subscribers_of(self, topic: str) -> list[_NodeRecord]:
        """Nodes with a subscription of ``topic`` (or of everything)."""
        return [r for r in self._alive_nodes()
                if any(s.get("all") or s["topic"] == topic for s in r.subs.values())]

    def _peers_of(self, sub: dict) -> dict[str, str]:
        """``{node_id: data endpoint}`` of the live publishers a subscription must connect to."""
        return {r.node_id: r.endpoint for r in self._alive_nodes() if r.endpoint and r.pubs and (
                sub.get("all") or any(p["topic"] == sub["topic"] for p in r.pubs.values()))}

    def _alive_nodes(self) -> list[_NodeRecord]:
        # A killed node must not be handed out as a peer for EXPIRY_S: connecting to it is
        # harmless, but a new subscriber would wait for its ack.
        for rec in [r for r in self.nodes.values() if not r.alive()]:
            log.warning("node %s (pid %s) is gone; removed", rec.name, rec.pid)
            self._remove_node(rec.node_id)
        return list(self.nodes.values())

    def _unlink_endpoint(self, rec: _NodeRecord) -> None:
        """Remove the IPC file of a node that cannot remove it itself any more (killed)."""
        if self.ep.ipc_dir is None or not rec.endpoint or not rec.endpoint.startswith("ipc://"):
            return
        path = Path(rec.endpoint[len("ipc://"):])
        if path.parent == self.ep.ipc_dir and path.name.startswith(PEER_PREFIX):
            try:
                path.unlink()
            except FileNotFoundError:
                pass

    def _remove_node(self, nid: str) -> None:
        rec = self.nodes.pop(nid, None)
        if rec is None:
            return
        log.info("node %s left", rec.name)
        if self.round_pending is not None:
            self.round_pending.discard(nid)
        if rec.endpoint:
            if not rec.alive():
                self._unlink_endpoint(rec)
            for other in self.nodes.values():
                self._push(other, {"op": "peer_gone", "node_id": nid, "endpoint": rec.endpoint})

    def _graph_view(self, topic: str | None = None) -> dict:
        topics: dict[str, dict] = {}
        for rec in self.nodes.values():
            for role, regs in (("publishers", rec.pubs), ("subscribers", rec.subs)):
                for reg in regs.values():
                    t = topics.setdefault(reg["topic"], {"type": None, "hash": None, "schema": None,
                                                         "publishers": [], "subscribers": []})
                    if reg.get("type") and (t["type"] is None or (reg.get("hash") and t["hash"] is None)):
                        t.update(type=reg["type"], hash=reg.get("hash"), schema=reg.get("schema"))
                    t[role].append({"node": rec.name, "qos": reg.get("qos")})
        if topic is not None:
            info = topics.get(topic)
            # a subscription of everything (bag record -a) hears this topic too: it counts as its subscriber,
            # or a publisher waiting for one (sim_imu's wait_for) would wait for ever
            every = [{"node": r.name, "qos": g.get("qos")} for r in self.nodes.values() for g in r.subs.values()
                     if g.get("all")]
            if every and info is not None:  # a topic nobody names stays unknown
                info = {**info, "subscribers": info["subscribers"] + [{**e, "all": True} for e in every]}
            return {"topic": topic, "info": info}
        return {"nodes": [r.describe() for r in self.nodes.values()], "topics": topics}

    # -- quiescence --------------------------------------------------------------------------
    def _start_round(self, now: float) -> None:
        self.round += 1
        self.round_started = now
        self.replies = {}
        self.round_pending = set(self.nodes)
        pubs_by_topic: dict[str, list[str]] = {}
        for rec in self.nodes.values():
            for p in rec.pubs.values():
                pubs_by_topic.setdefault(p["topic"], []).append(p["id"])
        every = [p for ids in pubs_by_topic.values() for p in ids]
        for rec in self.nodes.values():
            expect: set[str] = set()
            for s in rec.subs.values():
                expect.update(every if s.get("all") else pubs_by_topic.get(s["topic"], ()))
            self._push(rec, {"op": "barrier", "round": self.round, "expect": sorted(expect)})

    def _quiescence_step(self, now: float) -> None:
        for w in [w for w in self.waiters if now > w["deadline"]]:
            self.waiters.remove(w)
            self._reply(w["ident"], w["req"], ok=False, reason=self._why_busy())
        if not self.waiters:
            self.round_pending = None
            return
        if self.round_pending is None:
            return self._start_round(now)
        if self.round_pending:
            if now - self.round_started > ROUND_RESTART_S:
                self._start_round(now)  # a barrier was lost or a node is busy: ask again
            return
        quiet = self._why_busy() is None
        self.round_pending = None
        if quiet:
            for w in self.waiters:
                self._reply(w["ident"], w["req"], ok=True)
            self.waiters = []
        else:
            self._start_round(now)

    def _why_busy(self) -> str | None:
        if self.round_pending:
            names = sorted(self.nodes[n].name for n in self.round_pending if n in self.nodes)
            return f"node(s) {', '.join(names)} still processing (or a barrier was lost)"
        for nid, r in self.replies.items():
            moved = [p for p, s in (r.get("pubs") or {}).items() if s != (r.get("barrier") or {}).get(p)]
            if moved:
                name = self.nodes[nid].name if nid in self.nodes else nid
                return f"node {name} published during the last round"
        return None


def threading_main() -> bool:
    import threading
    return threading.current_thread() is threading.main_thread()


def main(graph: str | None = None, keys: CurveKeys | None = None) -> int:
    logging.basicConfig(level=logging.INFO, format="[%(levelname)s] [daemon]: %(message)s")
    GraphDaemon(graph, keys).run()
    return 0
