"""Quality of service: the few policies that matter here, with rclpy's names.

What ZeroMQ gives and what it does not
--------------------------------------
Data goes from the publisher's own XPUB straight to each subscriber's SUB (through the
daemon's proxy only in a CURVE graph) over IPC or TCP, which never reorder (per
publisher) or corrupt data. ZeroMQ PUB/SUB has no acknowledgements: a message is lost
when a high-water mark (HWM) is hit, or when it is published before the subscriber has
connected and subscribed (see the discovery timing in :mod:`sparsemocap.graph.node`). So:

``RELIABLE``
    Large HWMs (100 000 messages per subscriber at the publisher, and at the subscriber) and a
    local queue of ``max(depth, 10000)`` messages; the node moves at most 1000 messages
    per spin from its socket to the queues, so a subscriber that keeps up on average
    loses nothing. Overflow of the local queue is counted (``Subscription.dropped``) and
    logged once; overflow of a ZeroMQ HWM (a subscriber 100 000 messages behind) is silent,
    ZeroMQ does not report it. A publisher is never blocked by a slow subscriber.
``BEST_EFFORT``
    The node drains its socket into a drop-oldest queue of ``depth`` messages per
    subscription, so the callback always sees the newest data ("latest wins") and a
    slow subscriber stalls no one. Drops are counted, not logged.
``TRANSIENT_LOCAL`` (latched)
    The publisher keeps its last ``depth`` messages; when a latched (or raw) subscription
    of the topic registers, the daemon asks it to send them again, so a late subscriber
    gets the last "calibrated" status (as in ROS 2, only while the publisher is alive).
    Subscribers drop the copies they already had (per-publisher sequence numbers).

``create_subscription`` returns only once every known publisher (and the proxy) has
installed the subscription (a marker/ack round trip), so everything published after that
point reaches it; ``create_publisher`` returns once the topic's subscribers have connected.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum

__all__ = [
    "ReliabilityPolicy", "DurabilityPolicy", "QoSProfile", "qos_profile_default",
    "qos_profile_sensor_data", "qos_profile_latched", "qos_profile_system_default", "as_qos",
    "qos_to_ros2", "qos_from_ros2",
]


class ReliabilityPolicy(IntEnum):
    RELIABLE = 1
    BEST_EFFORT = 2


class DurabilityPolicy(IntEnum):
    VOLATILE = 1
    TRANSIENT_LOCAL = 2


RELIABLE = ReliabilityPolicy.RELIABLE
BEST_EFFORT = ReliabilityPolicy.BEST_EFFORT
VOLATILE = DurabilityPolicy.VOLATILE
TRANSIENT_LOCAL = DurabilityPolicy.TRANSIENT_LOCAL

#: Local queue size of a reliable subscription regardless of ``depth``.
RELIABLE_QUEUE = 10000


@dataclass(frozen=True)
class QoSProfile:
    """Reliability, history depth and durability of a publisher or subscription.

    Parameters
    ----------
    depth : int, default=10
        History depth (KEEP_LAST): queue length of a best-effort subscription and the
        number of messages a latched topic replays to late subscribers.
    reliability : ReliabilityPolicy, default=RELIABLE
    durability : DurabilityPolicy, default=VOLATILE
    """

    depth: int = 10
    reliability: ReliabilityPolicy = ReliabilityPolicy.RELIABLE
    durability: DurabilityPolicy = DurabilityPolicy.VOLATILE

    def __post_init__(self):
        if not isinstance(self.depth, int) or isinstance(self.depth, bool) or self.depth < 1:
            raise ValueError(f"The 'depth' parameter of QoSProfile must be an int >= 1. Got {self.depth!r} instead.")
        object.__setattr__(self, "reliability", ReliabilityPolicy(self.reliability))
        object.__setattr__(self, "durability", DurabilityPolicy(self.durability))

    @property
    def latched(self) -> bool:
        return self.durability is DurabilityPolicy.TRANSIENT_LOCAL

    def to_dict(self) -> dict:
        return {"depth": self.depth, "reliability": self.reliability.name, "durability": self.durability.name}

    @classmethod
    def from_dict(cls, d: dict) -> "QoSProfile":
        return cls(depth=int(d.get("depth", 10)), reliability=ReliabilityPolicy[d.get("reliability", "RELIABLE")],
                   durability=DurabilityPolicy[d.get("durability", "VOLATILE")])

    def __str__(self) -> str:
        return f"{self.reliability.name.lower()}/{self.durability.name.lower()}/depth={self.depth}"


qos_profile_default = QoSProfile()
qos_profile_system_default = qos_profile_default
qos_profile_sensor_data = QoSProfile(depth=5, reliability=BEST_EFFORT)
qos_profile_latched = QoSProfile(depth=1, durability=TRANSIENT_LOCAL)


def as_qos(qos: "QoSProfile | int | None") -> QoSProfile:
    """Accept a profile, a bare depth (as rclpy does) or None (the default profile)."""
    if qos is None:
        return qos_profile_default
    if isinstance(qos, QoSProfile):
        return qos
    if isinstance(qos, int) and not isinstance(qos, bool):
        return QoSProfile(depth=qos)
    raise TypeError(f"Expected a QoSProfile or a history depth (int), got {type(qos).__name__}")


# rmw's enum values, as older rosbag2 versions write them in offered_qos_profiles
_RMW_RELIABILITY = {1: ReliabilityPolicy.RELIABLE, 2: ReliabilityPolicy.BEST_EFFORT}
_RMW_DURABILITY = {1: DurabilityPolicy.TRANSIENT_LOCAL, 2: DurabilityPolicy.VOLATILE}


def qos_to_ros2(qos: QoSProfile) -> dict:
    """One entry of a rosbag2 ``offered_qos_profiles`` list (policy names as newer rosbag2 writes them)."""
    return {"history": "keep_last", "depth": qos.depth, "reliability": qos.reliability.name.lower(),
            "durability": qos.durability.name.lower()}


def qos_from_ros2(d: dict, where: str = "QoS profile") -> QoSProfile:
    """Read a rosbag2 QoS entry: names (``reliable``) or rmw enum numbers (``1``); unknown keys ignored.

    System defaults (0) and a missing or zero depth fall back to this module's defaults.

    Raises
    ------
    ValueError
        A policy value that is neither (names ``where``, the key and the value).
    """
    if not isinstance(d, dict):
        raise ValueError(f"{where}: expected a mapping, got {d!r}")

    def policy(key, enum, numbers, default):
        v = d.get(key, 0)
        if isinstance(v, str) and v.strip().upper() in enum.__members__:
            return enum[v.strip().upper()]
        if isinstance(v, int) and not isinstance(v, bool) and (v in numbers or v == 0):
            return numbers.get(v, default)
        if isinstance(v, str) and v.strip().lower() == "system_default":
            return default
        raise ValueError(f"{where}: {key} must be one of {[m.lower() for m in enum.__members__]} "
                         f"(or an rmw number), got {v!r}")

    depth = d.get("depth", 0)
    if not isinstance(depth, int) or isinstance(depth, bool) or depth < 0:
        raise ValueError(f"{where}: depth must be an int >= 0, got {depth!r}")
    return QoSProfile(depth=depth or qos_profile_default.depth,
                      reliability=policy("reliability", ReliabilityPolicy, _RMW_RELIABILITY, RELIABLE),
                      durability=policy("durability", DurabilityPolicy, _RMW_DURABILITY, VOLATILE))
