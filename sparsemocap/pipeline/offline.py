"""Offline decoding of a recording exactly as the live graph decodes it (for eval and parity).

:func:`reconstruct_recording` reads the ``<site>/imu`` topics of an MCAP
recording, puts them on the graph's frame clock and filter
(:func:`sparsemocap.pipeline.stream.frames_from_samples`) and runs the model's
offline ``reconstruct`` (the same incremental decoder the graph's nodes split
between them). A lock-step playback of the same file through ``playback.yaml``
gives the same poses, bit for bit (``tests/pipeline/test_bag_lockstep_playback.py``).
"""

from __future__ import annotations

import numpy as np

from sparsemocap.pipeline.stream import frames_from_samples
from sparsemocap.sensors.dataset import DEFAULT_CUTOFF_HZ

__all__ = ["samples_from_bag", "reconstruct_recording", "write_samples_bag"]


def samples_from_bag(path, sites, imu_topic: str = "imu") -> dict:
    """Per site ``(stamps_ns (n,) int64, accel (n, 3) m/s², gyro (n, 3) rad/s)`` from a recording's ``/<site>/imu``."""
    from sparsemocap.graph.bag import BagReader
    from sparsemocap.pipeline.messages import Imu, imu_arrays, stamp_of

    topics = {f"/{s}/{imu_topic}": s for s in sites}
    rows = {s: ([], [], []) for s in sites}
    for rec in BagReader(path).messages(topics=list(topics)):
        msg = Imu.deserialize(rec.data)
        a, g = imu_arrays(msg)
        if not (np.isfinite(a).all() and np.isfinite(g).all()):
            continue  # refused as the live feature extractor refuses it (a NaN, or a field marked not measured)
        st, aa, gg = rows[topics[rec.topic]]
        st.append(stamp_of(msg))
        aa.append(a)
        gg.append(g)
    missing = [s for s, r in rows.items() if not r[0]]
    if missing:
        raise ValueError(f"{path}: no samples on {', '.join(f'/{s}/{imu_topic}' for s in missing)}")
    return {s: (np.asarray(st, dtype=np.int64), np.asarray(a), np.asarray(g)) for s, (st, a, g) in rows.items()}


def reconstruct_recording(model, path, sites, cutoff_hz: float | None = DEFAULT_CUTOFF_HZ):
    """Decode a recording offline as the graph does.

    Returns
    -------
    origin_ns : int
        Stamp of frame 0 (frame k at origin + k / rate).
    rotations : ndarray of shape (F, J, 4)
    root_translation : ndarray of shape (F, 3), m
    """
    origin, frames = frames_from_samples(samples_from_bag(path, sites), sites, float(model.clips_.fps), cutoff_hz)
    rot, root = model.reconstruct(frames)
    return origin, rot, root


def write_samples_bag(path, samples: dict, t0_ns: int) -> int:
    """Write :func:`sparsemocap.pipeline.sim.device_samples` as ``/<site>/imu`` (stamps ``t0_ns`` + t) to an MCAP.

    Returns the number of messages.
    """
    from sparsemocap.graph.bag import BagWriter
    from sparsemocap.pipeline.messages import Imu, imu_message
    from sparsemocap.pipeline.sim import merged_order

    n = 0
    with BagWriter(path) as w:
        for t, s, i in merged_order(samples, list(samples)):
            stamp = t0_ns + int(round(t * 1e9))
            smp = samples[s]
            w.write_message(f"/{s}/imu", imu_message(stamp, s, smp.accel[i], smp.gyro[i]), stamp, stamp)
            n += 1
    return n
