"""Live sensor streams to model windows: align sites by stamp, resample, low-pass, window.

The live feature extractor and every offline path that claims to be "the same as
the graph" go through this module, so the two agree by construction:

- :class:`SiteAligner` puts the sites' timestamped samples (each site its own
  jittered ~100 Hz clock) on one frame clock at the model rate. Frame ``k`` is
  at ``origin + k / rate`` where ``origin`` is the latest of the sites' first
  stamps (the moment every site has spoken), and its value per site is the
  linear interpolation of that site's samples (:func:`numpy.interp`, the
  formula of :func:`sparsemocap.sensors.dataset.resample_to_frames`). A frame
  is emitted once every site has a sample at or after its time, so the
  alignment never depends on arrival order or on wall-clock time.
- A site that falls more than ``late_s`` of sensor time behind the others is
  declared *missing*: frames go on with that site's last sample held and the
  frame says which sites are missing (the caller reports it). The alignment
  itself never shifts: frame times stay on the one clock.
- A sample that cannot be on the clock is refused, counted per site and reason
  (``rejected``), and never reaches the windows: non-finite values; a stamp
  not after the site's previous one; a stamp more than ``max_jump_s`` after
  the newest stamp of every site (one bad clock must not make the aligner
  fill years of frames). If a site keeps sending stamps off the timeline,
  backwards or ahead, for ``resync_after`` samples in a row, its clock really
  moved (a log replayed again, a device restarted): the aligner starts again
  on the new timeline (``resyncs`` counts it).
- :class:`WindowStream` low-passes each frame with the dataset's causal filter
  (:class:`~sparsemocap.sensors.dataset.StreamingLowPass`, exactly
  :func:`~sparsemocap.sensors.dataset.condition`) and cuts windows of D frames
  every hop frames (window ``i`` covers frames ``hop·i … hop·i+D−1``, as
  :func:`~sparsemocap.model.clips.sensor_windows`), each with the last
  ``history`` frames of gyro for the category and stop detector.
- :func:`frames_from_samples` is the whole-recording equivalent, used offline.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from sparsemocap.sensors.dataset import DEFAULT_CUTOFF_HZ, StreamingLowPass, condition

__all__ = ["SiteAligner", "StampGuard", "AlignedFrames", "WindowStream", "Window", "frames_from_samples", "frame_clock"]

NS = 1_000_000_000


def frame_clock(origin_ns: int, first: int, n: int, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """Times of frames ``first … first+n−1``: seconds after ``origin_ns`` and absolute stamps (ns).

    Seconds are ``k / rate`` (the same float as ``np.arange(F) / rate`` offline).
    """
    k = np.arange(first, first + n, dtype=float)
    t = k / rate
    return t, origin_ns + np.round(t * NS).astype(np.int64)


class StampGuard:
    """Tells stamps off a stream's timeline from a clock that really moved (module notes).

    A stamp more than ``max_jump_s`` after ``newest_ns`` (the newest stamp of the
    stream, or of every stream it is aligned with) is a jump ahead; one before
    ``previous_ns`` went back. Either is refused until ``resync_after`` such
    stamps come in a row: then the clock moved for good, and the caller starts
    again on the new timeline.
    """

    def __init__(self, max_jump_s: float = 5.0, resync_after: int = 30):
        if not max_jump_s > 0:
            raise ValueError(f"The 'max_jump_s' parameter must be > 0. Got {max_jump_s!r} instead.")
        if not (isinstance(resync_after, int) and resync_after >= 1):
            raise ValueError(f"The 'resync_after' parameter must be an int >= 1. Got {resync_after!r} instead.")
        self.max_jump_ns = max_jump_s * NS
        self.resync_after = resync_after
        self.off = 0  # off-timeline stamps in a row

    def check(self, stamp_ns: int, newest_ns: int | None, previous_ns: int | None = None) -> str | None:
        """None (on the timeline), ``"jump ahead"``, ``"not after the previous stamp"`` or ``"resync"``."""
        ahead = newest_ns is not None and stamp_ns - newest_ns > self.max_jump_ns
        back = previous_ns is not None and stamp_ns < previous_ns
        if not (ahead or back):
            self.off = 0
            return None
        self.off += 1
        if self.off < self.resync_after:
            return "jump ahead" if ahead else "not after the previous stamp"
        self.off = 0
        return "resync"


@dataclass
class AlignedFrames:
    """Frames emitted by one :meth:`SiteAligner.push`.

    Attributes
    ----------
    index : ndarray of shape (n,)
        Frame numbers on the clock.
    stamp_ns : ndarray of shape (n,), int64
        Absolute frame times, ns.
    data : ndarray of shape (n, W, 6)
        Accel (m/s²) and gyro (rad/s) per site, in site order; not yet filtered.
    missing : tuple of str
        Sites held at their last sample in these frames.
    """

    index: np.ndarray
    stamp_ns: np.ndarray
    data: np.ndarray
    missing: tuple[str, ...] = ()


class SiteAligner:
    """Align several sites' timestamped IMU samples onto one frame clock (module notes).

    Parameters
    ----------
    sites : sequence of str
        Site names in feature order.
    rate : float, default=60.0
        Frame rate, Hz.
    late_s : float, default=0.25
        A site whose newest sample is this many seconds of sensor time behind the
        newest stamp of any other site is declared missing.
    max_jump_s : float, default=5.0
        A stamp this far after the newest stamp of every site is refused as off the timeline.
    resync_after : int, default=30
        Consecutive off-timeline samples of one site (earlier than its previous
        stamp, or a jump) after which the aligner restarts on their timeline.

    Attributes
    ----------
    origin_ns : int or None
        Stamp of frame 0 once every site has spoken.
    next_frame : int
        Number of the next frame to emit.
    missing : set of str
        Sites currently declared missing.
    dropped : dict of str to int
        Per site, samples refused for any reason (the sum over ``rejected``).
    rejected : dict of str to dict of str to int
        Per site and reason (``REJECT_REASONS``), samples refused.
    last_rejection : tuple of (str, str) or None
        (site, reason) of the latest refused sample (None once a sample is taken), for the caller's log.
    resyncs : int
        How many times the aligner restarted on a moved clock.
    """

    REJECT_REASONS = ("non-finite", "not after the previous stamp", "jump ahead")

    def __init__(self, sites, rate: float = 60.0, late_s: float = 0.25, max_jump_s: float = 5.0,
                 resync_after: int = 30):
        self.sites = tuple(sites)
        if not self.sites or len(set(self.sites)) != len(self.sites):
            raise ValueError(f"sites must be distinct names, at least one; got {list(sites)}")
        if not rate > 0:
            raise ValueError(f"The 'rate' parameter of SiteAligner must be > 0. Got {rate!r} instead.")
        if not late_s > 0:
            raise ValueError(f"The 'late_s' parameter of SiteAligner must be > 0. Got {late_s!r} instead.")
        if not max_jump_s > late_s:
            raise ValueError(f"The 'max_jump_s' parameter of SiteAligner must be > late_s ({late_s!r}). "
                             f"Got {max_jump_s!r} instead.")
        self._guards = {s: StampGuard(max_jump_s, resync_after) for s in self.sites}
        self.rate = float(rate)
        self.late_s = float(late_s)
        self.max_jump_s = float(max_jump_s)
        self.resync_after = resync_after
        self._index = {s: i for i, s in enumerate(self.sites)}
        self.resyncs = 0
        self.rejected = {s: dict.fromkeys(self.REJECT_REASONS, 0) for s in self.sites}
        self.reset()

    def reset(self) -> None:
        self._t: dict[str, list[int]] = {s: [] for s in self.sites}     # stamps, ns
        self._v: dict[str, list[np.ndarray]] = {s: [] for s in self.sites}
        self._first: dict[str, int] = {}
        self.origin_ns: int | None = None
        self.next_frame = 0
        self.missing: set[str] = set()
        self.last_rejection: tuple[str, str] | None = None

    @property
    def dropped(self) -> dict[str, int]:
        return {s: sum(r.values()) for s, r in self.rejected.items()}

    def first_ns(self, site: str) -> int | None:
        """Stamp of the first sample of ``site`` (None before it has spoken)."""
        return self._first.get(site)

    def newest_ns(self, site: str) -> int | None:
        t = self._t[site]
        return t[-1] if t else None

    def push(self, site: str, stamp_ns: int, accel, gyro) -> AlignedFrames | None:
        """Add one sample (accel m/s², gyro rad/s) of ``site``; return the frames it completes, if any."""
        if site not in self._index:
            raise KeyError(f"unknown site {site!r}; expected one of {list(self.sites)}")
        ts = self._t[site]
        stamp_ns = int(stamp_ns)
        value = np.concatenate([np.asarray(accel, float).ravel(), np.asarray(gyro, float).ravel()])
        if value.shape != (6,) or not np.isfinite(value).all():
            return self._reject(site, "non-finite")
        newest = max((t[-1] for t in self._t.values() if t), default=None)
        verdict = self._guards[site].check(stamp_ns, newest, ts[-1] if ts else None)
        if verdict == "resync":  # the clock moved for good: start again on the new timeline with this sample
            self.reset()
            self.resyncs += 1
            ts = self._t[site]
        elif verdict is not None:
            return self._reject(site, verdict)
        elif ts and stamp_ns == ts[-1]:
            return self._reject(site, "not after the previous stamp")
        self.last_rejection = None
        ts.append(stamp_ns)
        self._v[site].append(value)
        self._first.setdefault(site, stamp_ns)
        if self.origin_ns is None:
            if len(self._first) < len(self.sites):
                return None
            self.origin_ns = max(self._first.values())
        return self._emit()

    def _reject(self, site: str, reason: str) -> None:
        self.rejected[site][reason] += 1
        self.last_rejection = (site, reason)
        return None

    def _ready_until_ns(self) -> tuple[int, set[str]]:
        """Latest frame time every live site covers, and the sites now missing."""
        newest = {s: self._t[s][-1] for s in self.sites}
        late = self.late_s * NS
        missing = set()
        for s in self.sites:
            others = [newest[o] for o in self.sites if o != s]
            if others and max(others) - newest[s] > late:
                missing.add(s)
        live = [newest[s] for s in self.sites if s not in missing]
        return (min(live) if live else max(newest.values())), missing

    def _emit(self) -> AlignedFrames | None:
        until, missing = self._ready_until_ns()
        self.missing = missing
        # frames k with origin + k/rate <= until
        last = int(np.floor((until - self.origin_ns) / NS * self.rate + 1e-9))
        while last >= self.next_frame and frame_clock(self.origin_ns, last, 1, self.rate)[1][0] > until:
            last -= 1
        n = last - self.next_frame + 1
        if n <= 0:
            return None
        t, stamps = frame_clock(self.origin_ns, self.next_frame, n, self.rate)
        out = np.empty((n, len(self.sites), 6))
        for w, s in enumerate(self.sites):
            ts = (np.asarray(self._t[s], dtype=np.int64) - self.origin_ns) * 1e-9
            vs = np.asarray(self._v[s])
            for c in range(6):
                out[:, w, c] = np.interp(t, ts, vs[:, c])
        index = np.arange(self.next_frame, self.next_frame + n)
        self.next_frame += n
        self._trim(t[-1])
        return AlignedFrames(index, stamps, out, tuple(s for s in self.sites if s in missing))

    def _trim(self, t_last: float) -> None:
        """Keep per site the last sample at or before the newest emitted frame, and all after it."""
        for s in self.sites:
            ts = self._t[s]
            rel = (np.asarray(ts, dtype=np.int64) - self.origin_ns) * 1e-9
            keep_from = max(0, int(np.searchsorted(rel, t_last, side="right")) - 1)
            if keep_from:
                del ts[:keep_from]
                del self._v[s][:keep_from]


@dataclass
class Window:
    """One model window.

    Attributes
    ----------
    index : int
        Window number i (covers frames hop·i … hop·i+D−1).
    stamp_ns : int
        Stamp of the window's last frame, ns.
    data : ndarray of shape (D, W, 6)
        Filtered accel (m/s²) and gyro (rad/s).
    gyro_history : ndarray of shape (h, W, 3)
        Gyro of the last h ≤ ``history`` frames up to the window's end, rad/s.
    missing : tuple of str
        Sites held (missing) in any frame of the window's new part.
    """

    index: int
    stamp_ns: int
    data: np.ndarray
    gyro_history: np.ndarray
    missing: tuple[str, ...] = ()


class WindowStream:
    """Low-pass aligned frames and cut them into model windows (module notes).

    Parameters
    ----------
    length : int
        D, frames per window.
    hop : int
        Frames between window starts.
    rate : float
        Frame rate, Hz (for the filter).
    cutoff_hz : float or None, default=DEFAULT_CUTOFF_HZ
        Low-pass cut-off (the training data's); None disables it.
    history : int, default=30
        Gyro frames kept for the category/stop detector.
    """

    def __init__(self, length: int, hop: int, rate: float, cutoff_hz: float | None = DEFAULT_CUTOFF_HZ,
                 history: int = 30):
        if not 1 <= hop < length:
            raise ValueError(f"hop must be in [1, length-1]; got length={length}, hop={hop}")
        self.length, self.hop, self.rate, self.cutoff_hz = int(length), int(hop), float(rate), cutoff_hz
        self.history = int(history)
        self.reset()

    def reset(self) -> None:
        self._lp = None if self.cutoff_hz is None else StreamingLowPass(self.rate, self.cutoff_hz)
        self._frames: deque = deque(maxlen=self.length)
        self._gyro: deque = deque(maxlen=self.history)
        self._missing: deque = deque(maxlen=self.length)
        self.n_frames = 0
        self.n_windows = 0

    def push(self, frames: AlignedFrames) -> list[Window]:
        """Filter the frames and return the windows they complete."""
        out = []
        for k in range(len(frames.index)):
            x = frames.data[k] if self._lp is None else self._lp.step(frames.data[k])
            self._frames.append(x)
            self._missing.append(frames.missing)
            self.n_frames += 1
            first = self.n_windows == 0
            if self.n_frames < self.length:
                continue
            # the decoder's category history: all D frames of the first window, then each window's new hop
            if first and self.n_frames == self.length:
                self._gyro.extend(f[:, 3:] for f in self._frames)
            elif not first:
                self._gyro.append(x[:, 3:])
            if (self.n_frames - self.length) % self.hop == 0:
                miss = sorted({s for m in list(self._missing)[-self.hop:] for s in m})
                out.append(Window(self.n_windows, int(frames.stamp_ns[k]), np.asarray(self._frames),
                                  np.asarray(self._gyro), tuple(miss)))
                self.n_windows += 1
        return out


def frames_from_samples(samples: dict, sites, rate: float = 60.0,
                        cutoff_hz: float | None = DEFAULT_CUTOFF_HZ) -> tuple[int, np.ndarray]:
    """Offline equivalent of :class:`SiteAligner` + the filter of :class:`WindowStream` on a whole recording.

    Parameters
    ----------
    samples : dict of str to (stamps_ns, accel, gyro)
        Per site: ndarray (n,) int64 stamps, ns; (n, 3) m/s²; (n, 3) rad/s.
    sites : sequence of str
        Feature order.
    rate : float
    cutoff_hz : float or None

    Returns
    -------
    origin_ns : int
        Stamp of frame 0.
    frames : ndarray of shape (F, W, 6)
        Filtered frames: every frame whose time all sites cover (no site missing).
    """
    sites = tuple(sites)
    origin = max(int(np.asarray(samples[s][0])[0]) for s in sites)
    until = min(int(np.asarray(samples[s][0])[-1]) for s in sites)
    n = int(np.floor((until - origin) / NS * rate + 1e-9)) + 1
    while n > 0 and frame_clock(origin, n - 1, 1, rate)[1][0] > until:
        n -= 1
    t, _ = frame_clock(origin, 0, n, rate)
    out = np.empty((n, len(sites), 6))
    for w, s in enumerate(sites):
        st, a, g = samples[s]
        ts = (np.asarray(st, dtype=np.int64) - origin) * 1e-9
        v = np.concatenate([np.asarray(a, float), np.asarray(g, float)], axis=1)
        for c in range(6):
            out[:, w, c] = np.interp(t, ts, v[:, c])
    return origin, condition(out, rate, cutoff_hz)
