"""CURVE keys for graphs that span hosts.

``sparsemocap keys generate DIR`` writes (ZeroMQ certificate files, ``zmq.auth``)::

    DIR/server.key          daemon public key      (every node needs it)
    DIR/server.key_secret   daemon secret key      (the daemon host only)
    DIR/client.key          node public key
    DIR/client.key_secret   node secret key        (every node host)
    DIR/authorized/client.key  public keys the daemon lets in (add more here)

The daemon refuses to bind a non-loopback TCP address without keys. With keys, its
three sockets are CURVE servers and an authenticator admits only clients whose public
key is in ``DIR/authorized``; nodes find the keys through ``$SPARSEMOCAP_KEYS``
(or ``--keys`` on the CLI).

Nodes of a CURVE graph send their data through the daemon's proxy rather than peer to
peer (:func:`sparsemocap.graph.transport.direct_data`), so the server secret stays on the
daemon host and the daemon's authenticator vets every peer.
"""

from __future__ import annotations

import ipaddress
import os
import shutil
import socket
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

__all__ = ["generate_keys", "load_keys", "keys_from_env", "is_loopback_address", "CurveKeys", "KeyError_"]

KEYS_ENV = "SPARSEMOCAP_KEYS"


class KeyError_(Exception):
    """Keys missing or unreadable."""


@dataclass(frozen=True)
class CurveKeys:
    directory: Path
    server_public: bytes
    server_secret: bytes | None
    client_public: bytes
    client_secret: bytes
    authorized: Path


def generate_keys(directory: str | Path, *, force: bool = False) -> Path:
    """Create a server and a client key pair in ``directory`` (mode 0700)."""
    import zmq.auth

    d = Path(directory)
    if (d / "server.key").exists() and not force:
        raise KeyError_(f"{d}: keys already exist (use --force to replace them)")
    d.mkdir(parents=True, exist_ok=True)
    os.chmod(d, 0o700)
    zmq.auth.create_certificates(str(d), "server")
    zmq.auth.create_certificates(str(d), "client")
    auth = d / "authorized"
    auth.mkdir(exist_ok=True)
    shutil.copy(d / "client.key", auth / "client.key")
    for p in d.glob("*.key_secret"):
        os.chmod(p, 0o600)
    return d


def load_keys(directory: str | Path) -> CurveKeys:
    """Read a key directory written by :func:`generate_keys`."""
    import zmq.auth

    d = Path(directory)

    def load(name: str, secret: bool):
        path = d / (name + (".key_secret" if secret else ".key"))
        if not path.exists():
            if secret and name == "server":
                return None, None
            raise KeyError_(f"{path}: key file missing (run `sparsemocap keys generate {d}`)")
        try:
            return zmq.auth.load_certificate(str(path))
        except Exception as exc:  # zmq raises ValueError/OSError with little context
            raise KeyError_(f"{path}: not a valid CURVE certificate ({exc})") from None

    spub, ssec = load("server", True)
    if spub is None:
        spub, _ = load("server", False)
    cpub, csec = load("client", True)
    return CurveKeys(d, spub, ssec, cpub, csec, d / "authorized")


def keys_from_env() -> CurveKeys | None:
    path = os.environ.get(KEYS_ENV)
    return load_keys(path) if path else None


def is_loopback_address(address: str) -> bool:
    """True for ``ipc://`` and for TCP on 127.0.0.0/8, ::1 or ``localhost``."""
    parts = urlsplit(address)
    if parts.scheme in ("ipc", "inproc"):
        return True
    host = parts.hostname or ""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        try:
            return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
        except OSError:
            return False
