"""Keeping the live graph's processes on time: a precise wait to an absolute deadline and GC settling.

Measured on the sim graph (bench/bench_pipeline.py, 60 s runs): a full (generation 2)
garbage collection in a node that holds a loaded model (~100 000 tracked objects)
takes 50–190 ms, several times the whole latency budget; and a poll timeout is whole
milliseconds, so a source that must publish on a sub-millisecond schedule (sim_imu,
every 2.5 ms at 4 × 100 Hz) cannot wait for its samples with ``spin_once`` alone.
``settle_gc`` removes the first; ``sleep_until_ns`` serves the node with ``spin_once``
until shortly before a deadline and sleeps the rest precisely.
"""

from __future__ import annotations

import gc
import time

__all__ = ["settle_gc", "sleep_until_ns"]

#: Leftover waits longer than this go through the node's poll (sockets stay served), s.
POLL_SLICE_S = 0.002


def settle_gc() -> int:
    """Collect once, then freeze every object alive now so later collections never trace them again.

    Call at the end of a node's start-up (after the model is loaded): the model's many
    long-lived objects are what made full collections take 50–190 ms (0 ms once frozen).
    Objects made afterwards are collected as usual.

    Returns
    -------
    int
        Objects moved to the permanent generation (``gc.get_freeze_count()``).
    """
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def sleep_until_ns(deadline_ns: int, spin_once=None, clock=time.time_ns) -> None:
    """Return at (not before) the wall-clock time ``deadline_ns``, ns, serving the node meanwhile.

    Waits longer than :data:`POLL_SLICE_S` are spent in ``spin_once(timeout_s)`` (so sockets,
    heartbeats and registry traffic go on), ending about a slice before the deadline; the
    rest is one :func:`time.sleep`, which is precise to ~0.1 ms where a poll timeout is
    whole milliseconds.

    Parameters
    ----------
    deadline_ns : int
        Absolute time, ns, on ``clock``.
    spin_once : callable(float) or None
        The node's ``spin_once``; None only sleeps.
    clock : callable() -> int
        Time source, ns (``time.time_ns``: sensor stamps are wall-clock).
    """
    while True:
        left = (deadline_ns - clock()) / 1e9
        if left <= 0:
            return
        if spin_once is not None and left > 2 * POLL_SLICE_S:
            spin_once(left - POLL_SLICE_S)
            continue
        time.sleep(left)
