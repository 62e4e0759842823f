"""Wire format and addresses of a graph (shared by the daemon, nodes and the CLI).

Graph address
-------------
One setting names a graph: ``$SPARSEMOCAP_GRAPH`` (or ``--graph``), default
``ipc://$XDG_RUNTIME_DIR/sparsemocap/default`` (``/tmp/sparsemocap-$UID/default`` without
``XDG_RUNTIME_DIR``). An ``ipc://DIR`` graph has three sockets in ``DIR``: ``xsub``
(publishers connect), ``xpub`` (subscribers connect) and ``registry``. A
``tcp://HOST:PORT`` graph uses ports PORT, PORT+1 and PORT+2.

Data path
---------
Peer to peer, as ROS 2 (DDS) does: each node that publishes binds one XPUB socket of its
own (its *data endpoint*: ``ipc://DIR/p-<node_id>`` in an IPC graph, ``tcp://127.0.0.1:<port>``
in a loopback TCP graph) and announces it in its ``advertise`` requests; the registry hands
each subscriber the endpoints of the publishers of its topics (in the replies to ``check``
and ``subscribe``, and in ``peer`` pushes when a publisher appears later), and the
subscriber's one SUB socket connects to every one of them. Every SUB also stays connected
to the daemon's XSUB/XPUB proxy, which still carries the subscription acks and anything a
foreign PUB sends into the graph. A CURVE graph (keys given, i.e. any non-loopback
address) keeps the data on the proxy: publishers connect a PUB to its XSUB, so only the
daemon needs the server secret (:func:`direct_data`).

Data messages, one frame::

    topic (utf-8) + b"\0" + header (HEADER: pub_id u64, seq u64, publish time ns i64, flags u16) + payload

The NUL ends the topic, so a subscription to ``topic + b"\0"`` is an exact-name match made by
ZeroMQ's prefix filter, which never reads past it into the payload. One frame, not two: on the
receiving side every extra frame costs a ``recv`` and a ``RCVMORE`` query in Python, which
measured 4x the cost of receiving a one-frame message (``bench/bench_transport.py``).

``flags & FLAG_BARRIER``: a quiescence barrier (payload = round number, u64), not data.

Topics starting with ``\0`` are internal: the proxy-mode publisher hello
(``HELLO_TOPIC + b"\0" + node_id``) and subscription acks. A subscriber subscribes to a fresh
marker ``ACK_PREFIX + node_id + b"/" + k``; the daemon (through the proxy) answers
``marker + b"\0"`` and every publisher whose XPUB saw it answers ``marker + b"\0" + its
node_id`` — so the subscriber knows when its subscriptions are installed upstream, and a
publisher knows which subscriber nodes have connected to it.

Registry messages (node DEALER <-> daemon ROUTER) are one JSON object per frame.
"""

from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

__all__ = ["GRAPH_ENV", "default_graph", "graph_address", "Endpoints", "endpoints", "HEADER",
           "FLAG_BARRIER", "HELLO_TOPIC", "ACK_PREFIX", "SEP", "PEER_PREFIX", "direct_data", "encode", "decode"]

GRAPH_ENV = "SPARSEMOCAP_GRAPH"

HEADER = struct.Struct("<QQqH")
FLAG_BARRIER = 1
HELLO_TOPIC = b"\x00hello"
ACK_PREFIX = b"\x00ack/"
SEP = b"\x00"
#: File name prefix of a node's data endpoint in an IPC graph's folder.
PEER_PREFIX = "p-"


def default_graph() -> str:
    runtime = os.environ.get("XDG_RUNTIME_DIR")
    base = Path(runtime) / "sparsemocap" if runtime and os.path.isdir(runtime) else Path(f"/tmp/sparsemocap-{os.getuid()}")
    return f"ipc://{base}/default"


def graph_address(graph: str | None = None) -> str:
    """The graph to use: ``graph`` if given, else ``$SPARSEMOCAP_GRAPH``, else :func:`default_graph`."""
    address = graph or os.environ.get(GRAPH_ENV) or default_graph()
    scheme = urlsplit(address).scheme
    if scheme not in ("ipc", "tcp"):
        raise ValueError(f"graph address {address!r}: expected ipc://DIR or tcp://HOST:PORT")
    return address.rstrip("/") if scheme == "ipc" else address


@dataclass(frozen=True)
class Endpoints:
    graph: str
    xsub: str
    xpub: str
    registry: str
    ipc_dir: Path | None

    def data_bind(self, node_id: str) -> str:
        """Where a node binds its data endpoint (a wildcard port on TCP; see ``last_endpoint``)."""
        if self.ipc_dir is not None:
            return f"ipc://{self.ipc_dir}/{PEER_PREFIX}{node_id}"
        host = urlsplit(self.connect("registry")).hostname or "127.0.0.1"
        return f"tcp://[{host}]:*" if ":" in host else f"tcp://{host}:*"

    def connect(self, which: str) -> str:
        """Connect form of an endpoint (a wildcard bind host becomes loopback)."""
        addr = getattr(self, which)
        return addr.replace("://0.0.0.0:", "://127.0.0.1:").replace("://*:", "://127.0.0.1:")


def endpoints(graph: str | None = None) -> Endpoints:
    address = graph_address(graph)
    parts = urlsplit(address)
    if parts.scheme == "ipc":
        d = Path(address[len("ipc://"):])
        return Endpoints(address, f"ipc://{d}/xsub", f"ipc://{d}/xpub", f"ipc://{d}/registry", d)
    host, port = parts.hostname, parts.port
    if port is None:
        raise ValueError(f"graph address {address!r}: a tcp graph needs a port (tcp://HOST:PORT)")
    host = f"[{host}]" if host and ":" in host else host
    return Endpoints(address, f"tcp://{host}:{port}", f"tcp://{host}:{port + 1}", f"tcp://{host}:{port + 2}", None)


def direct_data(ep: Endpoints, keys) -> bool:
    """True if nodes of this graph send data peer to peer; False: through the daemon's proxy.

    Direct needs no keys: IPC, or TCP on a loopback address without CURVE. With CURVE keys
    the data stays on the proxy (the daemon's key pair), so peers need no server secret.
    """
    from sparsemocap.graph.security import is_loopback_address
    return keys is None and (ep.ipc_dir is not None or is_loopback_address(ep.connect("registry")))


def encode(obj: dict) -> bytes:
    return json.dumps(obj, separators=(",", ":")).encode()


def decode(data: bytes) -> dict:
    obj = json.loads(data)
    if not isinstance(obj, dict):
        raise ValueError("registry message is not a JSON object")
    return obj


def curve_client(sock, keys) -> None:
    """Make ``sock`` a CURVE client of the daemon (``keys`` from :mod:`sparsemocap.graph.security`)."""
    sock.curve_secretkey = keys.client_secret
    sock.curve_publickey = keys.client_public
    sock.curve_serverkey = keys.server_public


def curve_server(sock, keys) -> None:
    sock.curve_secretkey = keys.server_secret
    sock.curve_publickey = keys.server_public
    sock.curve_server = True
