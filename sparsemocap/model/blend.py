"""Blending the kept paths' clips into a continuous pose stream (thesis §3.8).

Per observation the blender plays the last ``hop`` frames of each kept path's
current clip, blended per joint with the path weights (eq. 23) by the weighted
quaternion mean. The root is never placed at a clip's stored position: the
blended per-frame root displacement (expressed in the previous frame's heading)
and heading change are integrated, so switching clips cannot teleport the
character. Root height is the blended clip height (absolute, so it cannot drift).

Heading
-------
The per-frame heading change is the weighted mean of the kept paths' clip yaw
rates. The thesis integrates it as is (``heading_tau=None``), so one wrong turn
played is kept for the rest of the take: the sensors (accelerometers tilt-only,
gyros without a heading reference) cannot pull it back. With ``heading_tau`` the
integrated heading leaks back to the stream's start heading with that time
constant (frames): e_t = a·(e_{t−1} + Δh_t), a = exp(−1/τ), e the heading
relative to the start. Turns faster than τ are played; a sustained turn of rate
ω settles at an offset of about ω·τ instead of growing without bound. Given
the gyro-sensed heading changes (``step(..., sensed_dheading=...)``,
:mod:`sparsemocap.model.heading`), the leak's target is the sensed heading
instead of the start heading: a complementary filter, the clips giving the fast
part of a turn and the gyros the slow part.

Transitions
-----------
Whenever the new frames do not continue the previous output (a path moved along
a non-successor graph edge, or the set of kept paths changed), the first
``transition_frames`` frames carry a per-joint rotation offset from the pose
the new clips expect before their first played frame to the pose actually shown
last, decaying to identity — the action graph's generated transition
(:func:`sparsemocap.model.graph.transition`), applied to the blended result so
it also covers changes of the kept path set. When the clips do continue the
output (natural successors) the offset is the identity and playback is exact.

That offset keeps the pose continuous but not its speed: where the new clips move
at another speed than the output did, the third difference (the jitter metric)
sees the change at the junction. With ``junction_tau`` the offset is instead a
critically damped spring (inertialization): it starts at the pose difference and
at the difference between the output's last angular velocity and the new clips'
(:func:`spring_offsets`) and decays with time constant τ frames, so pose and
speed are both continuous across the junction. The spring is memoryless, so a
junction that continues the previous one's decay sees no kink from the restart.

Timing
------
:class:`Blender` plays clips at their own speed (the thesis). :class:`AlignedBlender`
with :class:`PlaybackClock` and :func:`phase_offsets` plays them at fractional frames
along their training takes at the rate the observations imply (tempo-adaptive
playback, ``ReconstructionModel(playback="aligned")``; see the section at the end).
The decoders measure the alignment by :class:`WindowFeatures`, a table of every training
window's feature built once per decoder, so a step costs a lookup instead of transforming
``2·hop + 1`` candidate windows per kept path. Likewise :class:`AlignedBlender` holds every
take frame's slerp arc to the next frame (:func:`~sparsemocap.motion.quat.slerp_basis`), and
computes the root motion of only the frames it plays.

Speed
-----
A step works on a few paths × ``hop + 1`` frames × J joints, so its cost is the number of
numpy calls, not their size: the per-step paths avoid repeated validation and copies, use
the quaternion functions specialised to rotations about +Y (:func:`~sparsemocap.motion.quat.yaw_split`,
``mul_yaw``, ``rotate_yaw``) and keep the few-frame heading recursion in Python floats
(bench/bench_decode_ours.py measures them against the previous decoder).
"""

from __future__ import annotations

import numpy as np

from ..motion import quat
from .graph import transition_offset_weights

__all__ = ["Blender", "spring_offsets", "time_in_frames", "root_motion", "AlignedBlender", "PlaybackClock",
           "TakeFrames", "phase_offsets", "fractional_nearest", "path_frames", "WindowFeatures", "nearest_on_polylines"]


def spring_offsets(offset: np.ndarray, velocity: np.ndarray, tau: float, n_frames: int) -> np.ndarray:
    """A critically damped spring's offsets at frames 1 … n_frames (the junction's inertialization).

    x(t) = (x₀ + (v₀ + x₀/τ)·t)·e^(−t/τ): x(0) = x₀, x'(0) = v₀, no overshoot for v₀ = 0.

    Parameters
    ----------
    offset, velocity : ndarray of shape (..., 3)
        x₀ (rotation vectors, rad) and v₀ (rad per frame) at frame 0.
    tau : float
        Time constant, frames (> 0).
    n_frames : int

    Returns
    -------
    ndarray of shape (n_frames, ..., 3)
    """
    x0, v0 = np.asarray(offset, float), np.asarray(velocity, float)
    t = np.arange(1, n_frames + 1, dtype=float).reshape((-1,) + (1,) * x0.ndim)
    return (x0 + (v0 + x0 / tau) * t) * np.exp(-t / tau)


def time_in_frames(method, name: str) -> float | None:
    """A fitted method's time constant ``name`` (s; ``heading_tau``, ``junction_tau``) in frames of its clips.

    None when unset, or absent (an artifact from before the parameter).
    """
    tau = getattr(method, name, None)
    return None if tau is None else tau * method.clips_.fps


def _angular_step(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation vector (rad) of b·a⁻¹: each joint's angular step from pose a to pose b, in the offsets' frame."""
    return quat.to_rotvec(quat.mul(b, quat.conj(a)))


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def root_motion(rotations: np.ndarray, root_translation: np.ndarray):
    """Heading-frame root motion of clips.

    Parameters
    ----------
    rotations : ndarray of shape (n, D, J, 4)
    root_translation : ndarray of shape (n, D, 3), m

    Returns
    -------
    rest : ndarray of shape (n, D, 4)
        Root rotation with its heading (yaw about +Y) removed.
    dheading : ndarray of shape (n, D)
        Heading change into frame f from f−1, rad (0 at f = 0).
    step : ndarray of shape (n, D, 3)
        Root displacement into frame f from f−1 in frame f−1's heading frame, m
        (0 at f = 0; the y component is unused).
    height : ndarray of shape (n, D)
        Root height, m.
    """
    rest, h, dh, step = _root_motion(rotations[:, :, 0], root_translation)
    return rest, dh, step, root_translation[..., 1].copy()


def _root_motion(root: np.ndarray, root_translation: np.ndarray):
    """:func:`root_motion` from the root rotations (n, D, 4) alone; also returns the headings h (n, D), rad."""
    h, yaw_q, rest = quat.yaw_split(root)
    dh = np.zeros(h.shape)
    dh[:, 1:] = _wrap(h[:, 1:] - h[:, :-1])  # np.diff's arithmetic, without its overhead
    step = np.zeros(root_translation.shape)
    # the y component is unused (rotate_yaw passes it through; root height is set absolutely)
    step[:, 1:] = quat.rotate_yaw(quat.conj(yaw_q[:, :-1]), root_translation[:, 1:] - root_translation[:, :-1])
    return rest, h, dh, step


class Blender:
    """Incremental multi-path blender producing a continuous pose stream.

    Parameters
    ----------
    rotations : ndarray of shape (n, D, J, 4)
        Clip local joint rotations (joint 0 the root, global).
    root_translation : ndarray of shape (n, D, 3), m
    hop : int
        Frames output per observation.
    transition_frames : int, default=4
        Frames over which a junction's pose offset decays linearly (module notes).
    heading_tau : float or None, default=None
        Time constant (frames) with which the integrated heading returns to the
        start heading; None integrates without correction (the thesis).
    junction_tau : float or None, default=None
        Frames; the junction's offset is a critically damped spring with this time
        constant, matching pose and angular velocity (:func:`spring_offsets`),
        instead of the linear decay over ``transition_frames``.
    """

    def __init__(self, rotations: np.ndarray, root_translation: np.ndarray, hop: int, transition_frames: int = 4,
                 heading_tau: float | None = None, junction_tau: float | None = None):
        self.rotations = np.asarray(rotations, float)
        n, D, J, _ = self.rotations.shape
        if not 1 <= hop < D:
            raise ValueError(f"hop must be in [1, D-1]={[1, D - 1]}, got {hop}")
        self.hop = hop
        self.transition_frames = transition_frames
        if heading_tau is not None and not heading_tau > 0:
            raise ValueError(f"heading_tau must be > 0 frames or None, got {heading_tau}")
        self.heading_tau = heading_tau
        if junction_tau is not None and not junction_tau > 0:
            raise ValueError(f"junction_tau must be > 0 frames or None, got {junction_tau}")
        self.junction_tau = junction_tau
        self.rest, self.dheading, self.step_xz, self.height = root_motion(self.rotations, np.asarray(root_translation, float))
        self._first_yaw = quat.yaw(self.rotations[:, :, 0])
        self._root_start = np.asarray(root_translation, float)
        self._decays: dict = {}
        self.reset()

    def reset(self, position=None, heading=None) -> None:
        """Forget the stream; optionally fix the start root position (m) and heading (rad)."""
        self._pos = None if position is None else np.asarray(position, float).copy()
        self._heading = heading
        self._heading_ref = None  # start heading the leak returns to (heading_tau)
        self._last = None  # last output local pose (J, 4), root as rest rotation
        self._before_last = None  # the output pose before it (None: no speed to match yet)
        self._last_root = None

    def _blend(self, states: np.ndarray, w: np.ndarray, start: int):
        """Blended local pose (root as rest) and root motion for clip frames ``start`` … D−1 (fresh arrays)."""
        R = self.rotations[states, start:]  # (p, f, J, 4), a fresh copy of only the played frames
        R[:, :, 0] = self.rest[states, start:]
        if len(states) == 1:
            # one path: its weight normalises to exactly 1, so the weighted sums below are its own rows
            s = states[0]
            return R[0], self.dheading[s, start:], self.step_xz[s, start:], self.height[s, start:]
        pose = quat.weighted_mean(R, w, axis=0)
        wn = w / w.sum()
        # (p, f) products on C-ordered gathers (the gathers before 2026-12 were not: rounding-level differences)
        dh = wn @ self.dheading[states, start:]
        step = np.einsum("p,pfc->fc", wn, self.step_xz[states, start:])
        y = wn @ self.height[states, start:]
        return pose, dh, step, y

    def step(self, states, weights, prefix: bool = False, sensed_dheading=None):
        """Play one observation's frames.

        Parameters
        ----------
        states : ndarray of shape (p,)
            Clip ids of the kept paths' current clips.
        weights : ndarray of shape (p,)
            Blend weights (eq. 23).
        prefix : bool, default=False
            On the first call, also output the clips' frames before the played
            part (all D frames), so an offline stream covers the first window.
        sensed_dheading : ndarray of shape (D,), optional
            Heading change (rad) into each frame of the observation's window
            sensed by the gyros (:func:`sparsemocap.model.heading.sensed_yaw_rate`
            / fps); with ``heading_tau`` the played heading leaks toward the
            sensed heading instead of the start heading (:meth:`_integrate_heading`).

        Returns
        -------
        rotations : ndarray of shape (k, J, 4)
            k = hop (D on a first call with ``prefix``).
        root_translation : ndarray of shape (k, 3), m
        """
        D = self.rotations.shape[1]
        first = self._last is None
        start = 0 if (first and prefix) else D - self.hop - 1
        states = np.asarray(states)
        w = np.asarray(weights, float)
        pose, dh, step, y = self._blend(states, w, start)
        best = int(states[int(np.argmax(w))])
        sensed = None if sensed_dheading is None else np.asarray(sensed_dheading, float)[start:]
        return self._play(pose, dh, step, y, self._root_start[best, start], float(self._first_yaw[best, start]), prefix,
                          sensed)

    def play(self, pose, dheading, step, height, position0=None, heading0=0.0, prefix: bool = False,
             sensed_dheading=None):
        """Emit frames from blended frame data (also used by the polynomial baseline).

        Parameters
        ----------
        pose : ndarray of shape (f, J, 4)
            Local pose per frame, root as its heading-free rest rotation; frame 0
            is the frame before the played ones (only emitted on a first call with
            ``prefix``).
        dheading : ndarray of shape (f,)
            Heading change into each frame, rad.
        step : ndarray of shape (f, 3)
            Root displacement into each frame in the previous frame's heading frame, m.
        height : ndarray of shape (f,)
            Root height, m.
        position0, heading0 :
            Root position (m) and heading (rad) at frame 0 on the first call
            (``reset`` values win when given).
        sensed_dheading : ndarray of shape (f,), optional
            Gyro-sensed heading change into each frame, rad (see :meth:`step`).
        """
        return self._play(np.array(pose, dtype=float), dheading, step, height, position0, heading0, prefix,
                          sensed_dheading)

    def _play(self, pose, dheading, step, height, position0=None, heading0=0.0, prefix: bool = False,
              sensed_dheading=None):
        """:meth:`play` on a ``pose`` the caller hands over (it is changed in place and returned)."""
        first = self._last is None
        if first:
            pos = np.zeros(3) if position0 is None else np.asarray(position0, float).copy()
            head = float(heading0)
            if self._pos is not None:
                pos = self._pos.copy()
            if self._heading is not None:
                head = float(self._heading)
            self._heading_ref = head
        else:
            pos, head = self._pos, self._heading
            # offset from the pose the clips expect before the played frames to the
            # pose shown last: the generated transition, decaying to identity
            offset = quat.mul(self._last, quat.conj(pose[0]))
            if self.junction_tau is not None:
                self._spring(pose, offset)
            else:
                decay = self._decay(len(pose) - 1)
                if len(decay):
                    # slerp(identity, offset, decay) for the k decaying frames: the arc once per joint
                    pose[1 : len(decay) + 1] = quat.mul(quat.slerp_from_identity(offset, decay),
                                                        pose[1 : len(decay) + 1])
        # integrate: heading_t = heading_{t-1} + dh_t; pos_t = pos_{t-1} + R(heading_{t-1}) step_t
        heads = self._integrate_heading(head, np.asarray(dheading, float), sensed_dheading)
        yaw_q = quat.from_yaw(heads)  # elementwise: row t is the heading of frame t
        moves = quat.rotate_yaw(yaw_q[:-1], step[1:])  # its y is overwritten by the height below
        positions = np.empty((len(pose), 3))
        positions[0] = pos
        np.cumsum(moves, axis=0, out=positions[1:])
        positions[1:] += pos
        positions[:, 1] = height
        emit_from = 0 if (first and prefix) else 1
        self._pos, self._heading = positions[-1].copy(), float(heads[-1])
        if self.junction_tau is not None:  # only the spring matches the output's speed
            self._before_last = pose[-2].copy() if len(pose) > 1 else self._last
        self._last = pose[-1].copy()  # root as rest rotation, before the heading is put on below
        self._last_root = positions[-1].copy()
        pose[:, 0] = quat.mul_yaw(yaw_q, pose[:, 0])
        self._last_rot = pose[-1]
        return pose[emit_from:], positions[emit_from:]

    def _spring(self, pose: np.ndarray, offset: np.ndarray) -> None:
        """Put the junction's spring offset (:func:`spring_offsets`) on ``pose[1:]`` in place.

        The velocity to match is the output's last step (before last → last) less the new
        clips' step into their frame 0, which they do not hold: extrapolated linearly from
        their next two steps, so a constant angular acceleration passes unchanged.
        """
        if self._before_last is None or len(pose) < 2:
            velocity = np.zeros(offset.shape[:-1] + (3,))
        else:
            ahead = _angular_step(pose[0], pose[1])
            if len(pose) > 2:
                ahead = 2.0 * ahead - _angular_step(pose[1], pose[2])
            velocity = _angular_step(self._before_last, self._last) - ahead
        x = spring_offsets(quat.to_rotvec(offset), velocity, self.junction_tau, len(pose) - 1)
        pose[1:] = quat.mul(quat.from_rotvec(x), pose[1:])

    def _decay(self, n_frames: int) -> np.ndarray:
        """Cached nonzero head (k, 1) of :func:`transition_offset_weights` (the same few frame counts every step)."""
        d = self._decays.get(n_frames)
        if d is None:
            d = transition_offset_weights(n_frames, self.transition_frames)
            d = self._decays[n_frames] = d[: int(np.count_nonzero(d)), None]
        return d

    def _integrate_heading(self, head: float, dheading: np.ndarray, sensed: np.ndarray | None = None) -> np.ndarray:
        """Headings (f,) rad from frame 0's ``head`` and the changes ``dheading[1:]``.

        With ``sensed`` (f,) (gyro heading changes, rad) and ``heading_tau``, a
        complementary filter: the leak's target is the sensed heading
        s_t = s_{t−1} + sensed_t (from the start heading) instead of the start
        heading, e_t = a·(e_{t−1} + Δh_t − sensed_t), heading_t = s_t + e_t: the
        clips give the fast part of the turn, the gyros the slow part.
        """
        if self.heading_tau is None:
            return head + np.concatenate([[0.0], np.cumsum(dheading[1:])])
        # a few frames: the recursion in Python floats (the same IEEE arithmetic as numpy's scalars, less overhead)
        a = float(np.exp(-1.0 / self.heading_tau))
        ref = self._heading_ref
        dh = dheading.tolist()
        heads = [head]
        e = float(_wrap(np.array(head - ref)))
        if sensed is not None:
            sensed = np.asarray(sensed, float)
            if sensed.shape != dheading.shape:
                raise ValueError(f"sensed_dheading has shape {sensed.shape}, the played frames' heading changes {dheading.shape}")
            sn = sensed.tolist()
            for t in range(1, len(dh)):
                ref = ref + sn[t]
                e = a * (e + dh[t] - sn[t])
                heads.append(ref + e)
            self._heading_ref = ref
            return np.array(heads)
        for t in range(1, len(dh)):
            e = a * (e + dh[t])
            heads.append(ref + e)
        return np.array(heads)

    def hold(self, n_frames: int | None = None):
        """Repeat the last output pose (a stop, thesis §3.9); shapes as :meth:`step`."""
        if self._last is None:
            raise RuntimeError("hold() before any step(): there is no pose to hold")
        k = self.hop if n_frames is None else n_frames
        if self.junction_tau is not None:
            self._before_last = self._last.copy()  # the held pose does not move
        return np.repeat(self._last_rot[None], k, 0), np.repeat(self._last_root[None], k, 0)


# --- Playback timing: tempo-adaptive playback (ReconstructionModel(playback="aligned")) -------------------------
#
# The thesis plays each decoded clip's last ``hop`` frames at the clip's own speed, so the played phase is
# quantised to the hop (±hop/2 frames) and a performer slower or faster than the exemplar is followed only by
# repeating or skipping whole clips. "aligned" playback instead keeps a playhead along the best path's training
# take: each observation measures where in the take the window ends (the nearest of the windows starting up to
# ``hop`` frames before or after the decoded clip's start, in the same feature space, refined to a fraction of a
# frame between neighbouring windows) and plays the frames since the previous measurement at the rate they imply. Every kept
# path plays at that rate, ending at its own measured position, so paths that are neighbours in one take play the
# same frames instead of being blended out of phase.


class TakeFrames:
    """Per-frame values of every training take, rebuilt from its overlapping clips; fractional-frame lookup.

    Clip c covers frames ``start[c] … start[c]+D−1`` of take ``take[c]``; the union of a
    take's clips is its frames ``0 … max(start)+D−1`` (frames after the last clip's end
    are not stored in a model and do not exist here).

    Parameters
    ----------
    values : ndarray of shape (n, D, ...)
        Per clip and frame (rotations, root translation, sensors, ...).
    take : ndarray of shape (n,)
        Take index of each clip.
    start : ndarray of shape (n,)
        First frame of each clip in its take.

    Attributes
    ----------
    frames : ndarray of shape (N, ...)
        Every take's frames, one take after the other.
    base : ndarray of shape (n_takes,)
        Row of each take's frame 0 in ``frames``.
    length : ndarray of shape (n_takes,)
        Frames of each take (0 for a take index without clips).
    clip_length : int
        D, frames per clip.
    """

    def __init__(self, values: np.ndarray, take: np.ndarray, start: np.ndarray):
        values = np.asarray(values)
        take = np.asarray(take, dtype=np.int64)
        start = np.asarray(start, dtype=np.int64)
        D = self.clip_length = values.shape[1]
        self.length = np.zeros(int(take.max()) + 1 if len(take) else 0, dtype=np.int64)
        np.maximum.at(self.length, take, start + D)
        self.base = np.concatenate([[0], np.cumsum(self.length)[:-1]]).astype(np.int64)
        self.frames = np.zeros((int(self.length.sum()),) + values.shape[2:], values.dtype)
        # overlapping clips hold the same take frames, so the write order does not matter
        rows = self.base[take][:, None] + start[:, None] + np.arange(D)
        self.frames[rows.reshape(-1)] = values.reshape((-1,) + values.shape[2:])

    def index(self, take, x):
        """Neighbouring rows and weights of fractional frames ``x`` of takes ``take``.

        Parameters
        ----------
        take : ndarray of shape (p,)
        x : ndarray of shape (p, f)
            Frame positions in the take (clamped to its first and last frame).

        Returns
        -------
        i0, i1 : ndarray of int of shape (p, f)
            Rows of ``frames`` before and after each position.
        w : ndarray of shape (p, f)
            Weight of ``i1`` (0 on a whole frame).
        """
        take = np.asarray(take, dtype=np.int64)[:, None]
        L = self.length[take]
        # minimum(maximum(.)) is np.clip's arithmetic without its overhead (this runs at every aligned step)
        x = np.minimum(np.maximum(np.asarray(x, float), 0.0), L - 1)
        i0 = np.minimum(np.floor(x).astype(np.int64), np.maximum(L - 2, 0))
        w = np.minimum(np.maximum(x - i0, 0.0), 1.0)
        b = self.base[take]
        return b + i0, b + np.minimum(i0 + 1, L - 1), w

    def windows(self, take: int, starts: np.ndarray, length: int) -> tuple[np.ndarray, np.ndarray]:
        """The ``length``-frame windows of take ``take`` starting at ``starts`` that lie inside it.

        Returns
        -------
        windows : ndarray of shape (k, length, ...)
        inside : ndarray of bool of shape (len(starts),)
            Which starts gave a window (``k`` of them).
        """
        starts = np.asarray(starts, dtype=np.int64)
        inside = (starts >= 0) & (starts + length <= self.length[take])
        rows = self.base[take] + starts[inside][:, None] + np.arange(length)
        return self.frames[rows], inside


def fractional_nearest(candidates: np.ndarray, x: np.ndarray) -> float:
    """Fractional index of the point nearest ``x`` (r,) on the polyline through ``candidates`` (k, r).

    The best row j is refined on the two segments beside it: the point of
    (1 − u)·c_j + u·c_{j±1}, u ∈ [0, 1], nearest ``x``. With candidates the
    features of windows starting one frame apart this is the nearest window at a
    fractional start (features are linear in the window, so the feature of a
    linearly interpolated window is the interpolated feature); an exact match
    stays a whole index. Rows with NaN are ignored.
    """
    c = np.asarray(candidates, float)
    x = np.asarray(x, float)
    d2 = ((c - x) ** 2).sum(axis=1)
    j = int(np.nanargmin(d2))
    best, pos = d2[j], float(j)
    for n in (j - 1, j + 1):
        if not 0 <= n < len(c) or not np.isfinite(d2[n]):
            continue
        seg = c[n] - c[j]
        ss = float(seg @ seg)
        if ss <= 0:
            continue
        u = float(np.clip((x - c[j]) @ seg / ss, 0.0, 1.0))
        r = float(((c[j] + u * seg - x) ** 2).sum())
        if r < best:
            best, pos = r, j + u * (n - j)
    return pos


def phase_offsets(transform, sensors: TakeFrames, window: np.ndarray | None, take: np.ndarray, start: np.ndarray,
                  search: int, observed: np.ndarray | None = None) -> np.ndarray:
    """Where in its take each clip's window best matches ``window``, frames relative to the clip's start.

    The direct computation (every candidate window transformed at the call); the
    decoders use its precomputed form, :meth:`WindowFeatures.phase_offsets`, which gives
    the same offsets up to rounding.

    For clip p (take ``take[p]``, first frame ``start[p]``) the training windows
    starting at ``start[p] + δ``, δ = −search … search, are compared with the
    observed window in the feature space of ``transform``; the result is the
    :func:`fractional_nearest` δ (0 where fewer than two such windows exist).

    Parameters
    ----------
    transform : callable
        Sensor windows (k, D, W, 6) to features (k, r) (e.g. ``SensorPCA.transform``),
        affine in the window.
    sensors : TakeFrames
        The training takes' sensor frames (accel m/s², gyro rad/s).
    window : ndarray of shape (D, W, 6) or None
        The observed window (None when ``observed`` is given).
    take, start : ndarray of shape (p,)
    search : int
    observed : ndarray of shape (r,), optional
        The observed window's features, ``transform(window[None])[0]``, when the caller
        has them instead of the window (the live graph's hmm_decoder receives the
        observation's features, not its sensor window).

    Returns
    -------
    ndarray of shape (p,), frames
    """
    if observed is None:
        window = np.asarray(window, float)
        # the observation on its own, not in the candidates' batch: a matrix product's rounding depends on
        # the batch, and the live decoder must get these exact features from the observation message
        obs = np.asarray(transform(window[None]), float)[0]
    else:
        obs = np.asarray(observed, float)
    D = len(window) if observed is None else sensors.clip_length
    deltas = np.arange(-search, search + 1)
    found = [sensors.windows(int(t), s + deltas, D) for t, s in zip(np.asarray(take), np.asarray(start))]
    # one transform for every path's windows (the decoder's hot path)
    wins = [w for w, _ in found if len(w)]
    feats = transform(np.concatenate(wins)) if wins else np.zeros((0, len(obs)))
    k = 0
    out = np.zeros(len(found))
    for p, (_, inside) in enumerate(found):
        n = int(inside.sum())
        if n >= 2:
            c = np.full((len(deltas), len(obs)), np.nan)
            c[inside] = feats[k : k + n]
            out[p] = fractional_nearest(c, obs) - search
        k += n
    return out


def nearest_on_polylines(candidates: np.ndarray, x: np.ndarray) -> np.ndarray:
    """:func:`fractional_nearest` of every row of ``candidates`` (p, k, r) to the one point ``x`` (r,), vectorised.

    The same arithmetic as :func:`fractional_nearest` per row, up to rounding (nearest
    whole index j, then the segment towards j − 1, then towards j + 1, each kept when
    strictly nearer); rows with NaN are ignored. A row with no finite candidate gives NaN.

    Returns
    -------
    ndarray of shape (p,)
        Fractional indexes into axis 1.
    """
    c = np.asarray(candidates, float)
    x = np.asarray(x, float)
    p, k = c.shape[:2]
    rows = np.arange(p)
    diff = c - x
    d2 = np.einsum("pkr,pkr->pk", diff, diff)
    d2[np.isnan(d2)] = np.inf
    j = d2.argmin(axis=1)
    best = d2[rows, j]
    pos = np.where(np.isfinite(best), j, np.nan)
    # both neighbours at once (few, large numpy calls: this runs at every decoding step)
    n = j[:, None] + np.array([-1, 1])
    valid = (n >= 0) & (n < k)
    n = np.where(valid, n, j[:, None])
    cj = c[rows, j]
    seg = c[rows[:, None], n] - cj[:, None]                   # (p, 2, r)
    ss = np.einsum("pnr,pnr->pn", seg, seg)
    proj = -np.einsum("pnr,pr->pn", seg, diff[rows, j])       # (x − c_j)·seg
    valid &= ss > 0                                            # False for NaN (a missing neighbour) too
    u = np.where(valid, proj, 0.0) / np.where(valid, ss, 1.0)
    u = np.minimum(np.maximum(u, 0.0), 1.0)
    res = diff[rows, j][:, None] + u[..., None] * seg
    r = np.einsum("pnr,pnr->pn", res, res)
    # j − 1 first, as fractional_nearest: j + 1 replaces it only when strictly nearer still
    back = valid[:, 0] & (r[:, 0] < best)
    best = np.where(back, r[:, 0], best)
    pos = np.where(back, j - u[:, 0], pos)
    fwd = valid[:, 1] & (r[:, 1] < best)
    return np.where(fwd, j + u[:, 1], pos)


class WindowFeatures:
    """Features of the training window starting at every frame of every take: :func:`phase_offsets`, precomputed.

    :func:`phase_offsets` transforms the ``2·search + 1`` candidate windows of every
    kept path at every step, although the transform is fixed once the model is fitted.
    This table holds ``transform`` of the D-frame window starting at each frame
    s = 0 … L − D of each take (L its frames), computed once, so a step is a lookup
    plus the :func:`nearest_on_polylines` arithmetic. It is derived state, never stored
    in a model artifact: built from the artifact's clips by every decoder that needs it,
    in fixed chunks of windows, so every build (offline decoder, live hmm_decoder) gives
    the same bits.

    Parameters
    ----------
    sensors : TakeFrames
        The training takes' sensor frames (accel m/s², gyro rad/s), (N, W, 6).
    transform : callable or None
        Sensor windows (k, D, W, 6) to features (k, r), affine in the window (e.g.
        ``SensorPCA.transform``). None: the flattened raw window (k, D·W·6), as KNN
        compares them; no table is built then, the candidates are gathered from a
        strided view of the frames (a table would be D times the sensor frames and
        the gather is no cheaper than a row lookup).
    chunk : int, default=1024
        Windows per ``transform`` call while building.

    Attributes
    ----------
    table : ndarray of shape (n_windows, r) or None
        Every take's window features, one take after the other (None for raw windows).
    base : ndarray of shape (n_takes,)
        Row in ``table`` (or in the view) of each take's first window.
    count : ndarray of shape (n_takes,)
        Windows of each take, max(L − D + 1, 0).
    """

    def __init__(self, sensors: TakeFrames, transform=None, chunk: int = 1024):
        self.sensors = sensors
        D = self.clip_length = sensors.clip_length
        self.count = np.maximum(sensors.length - D + 1, 0)
        frames = sensors.frames
        # every window starting at a frame of the stacked takes (those crossing into the next take are never read)
        self._view = np.moveaxis(np.lib.stride_tricks.sliding_window_view(frames, D, axis=0), -1, 1) \
            if len(frames) >= D else np.zeros((0, D) + frames.shape[1:])
        if transform is None:
            self.table = None
            self.base = sensors.base.copy()
            return
        self.base = np.concatenate([[0], np.cumsum(self.count)[:-1]]).astype(np.int64)
        rows = np.concatenate([sensors.base[t] + np.arange(n) for t, n in enumerate(self.count)]).astype(np.int64) \
            if len(self.count) else np.zeros(0, np.int64)
        parts = [np.asarray(transform(self._view[rows[i : i + chunk]]), float) for i in range(0, len(rows), chunk)]
        self.table = np.concatenate(parts) if parts else np.zeros((0, 0))

    def candidates(self, take: np.ndarray, start: np.ndarray, search: int) -> tuple[np.ndarray, np.ndarray]:
        """Features of the windows starting at ``start[p] + δ``, δ = −search … search, of takes ``take``.

        Returns
        -------
        features : ndarray of shape (p, 2·search + 1, r)
            NaN where the window does not lie inside its take.
        inside : ndarray of bool of shape (p, 2·search + 1)
        """
        take = np.asarray(take, dtype=np.int64)
        s = np.asarray(start, dtype=np.int64)[:, None] + np.arange(-search, search + 1)
        inside = (s >= 0) & (s < self.count[take][:, None])
        src = self._view if self.table is None else self.table
        if len(src) == 0:
            return np.full(s.shape + (0,), np.nan), inside
        rows = np.where(inside, self.base[take][:, None] + s, 0)
        feats = src[rows]
        if self.table is None:
            feats = feats.reshape(s.shape + (-1,)).astype(float, copy=False)
        if not inside.all():
            feats[~inside] = np.nan
        return feats, inside

    def phase_offsets(self, observed: np.ndarray, take: np.ndarray, start: np.ndarray, search: int) -> np.ndarray:
        """:func:`phase_offsets` of the clips at ``take``, ``start`` from the observed window's features.

        Parameters
        ----------
        observed : ndarray of shape (r,)
            ``transform(window[None])[0]`` of the observed window (the raw flattened
            window when ``transform`` is None).
        take, start : ndarray of shape (p,)
        search : int

        Returns
        -------
        ndarray of shape (p,), frames
            0 for a clip with fewer than two candidate windows inside its take.
        """
        feats, inside = self.candidates(take, start, search)
        if feats.shape[-1] == 0:
            return np.zeros(len(feats))
        pos = nearest_on_polylines(feats, np.asarray(observed, float).reshape(-1))  # NaN without candidates
        return np.where(inside.sum(axis=1) >= 2, pos - search, 0.0)


class PlaybackClock:
    """Playhead of the best path along its training take (tempo-adaptive playback).

    Parameters
    ----------
    length : int
        D, frames per clip.
    hop : int
        Output frames per observation.
    rate_range : tuple of float, default=(0.5, 2.0)
        Playback rates (take frames per output frame) followed; a measured advance
        outside ``rate_range × hop`` (another take, a jump back or far ahead along the
        graph) restarts the playhead at the measured position at rate 1.
    """

    def __init__(self, length: int, hop: int, rate_range=(0.5, 2.0)):
        self.length = int(length)
        self.hop = int(hop)
        self.rate_range = tuple(rate_range)
        self.reset()

    def reset(self) -> None:
        """Forget the playhead (the next observation starts at rate 1)."""
        self._take = None
        self._pos = None

    def advance(self, take: int, start: int, end_offset: float, n_frames: int | None = None) -> np.ndarray:
        """Frames to play for one observation, in the decoded clip's own frame index.

        Parameters
        ----------
        take, start : int
            Take and first take frame of the best path's clip.
        end_offset : float
            Measured offset (frames) of the observed window's end from the clip's
            last frame (:func:`phase_offsets`).
        n_frames : int, optional
            Positions returned, default ``hop + 1``: the frame before the played
            ones, then the played ones (D on a first call that plays a whole clip).

        Returns
        -------
        ndarray of shape (n_frames,)
            Fractional clip frames, the last at ``D − 1 + end_offset``. Continuing the
            same take at a rate r = (end − previous end) / hop inside ``rate_range`` they
            are the previous end + r·k (k = hop+1−n_frames … hop), else spaced by 1.
        """
        h = self.hop
        n = h + 1 if n_frames is None else int(n_frames)
        end = start + self.length - 1 + float(end_offset)
        k = np.arange(h + 1 - n, h + 1, dtype=float)
        lo, hi = self.rate_range
        if self._take == take and lo * h <= end - self._pos <= hi * h:
            x = self._pos + (end - self._pos) * k / h
        else:
            x = end - h + k
        self._take, self._pos = take, float(x[-1])
        return x - start


def path_frames(clock: PlaybackClock, take: np.ndarray, start: np.ndarray, end_offsets: np.ndarray,
                n_frames: int | None = None) -> np.ndarray:
    """Clip frames of every kept path for one observation: the best path's playhead, each path ending at its own match.

    Row 0 is the best path: ``clock`` advances along its take (:meth:`PlaybackClock.advance`);
    every path plays the same frame steps, shifted so that its last frame is its own
    measured end, ``D − 1 + end_offsets[p]`` (paths that are neighbours in one take then
    play the same take frames instead of being blended out of phase).

    Parameters
    ----------
    clock : PlaybackClock
    take, start : ndarray of shape (p,)
        Take and first take frame of each path's clip, best first.
    end_offsets : ndarray of shape (p,), frames
        :func:`phase_offsets` of the paths' clips.
    n_frames : int, optional
        As :meth:`PlaybackClock.advance`.

    Returns
    -------
    ndarray of shape (p, n_frames)
        Fractional clip frames for :meth:`AlignedBlender.step_at`.
    """
    ends = np.asarray(end_offsets, float)
    x = clock.advance(int(take[0]), int(start[0]), float(ends[0]), n_frames)
    return (x - x[-1])[None] + (clock.length - 1 + ends)[:, None]


class AlignedBlender(Blender):
    """:class:`Blender` that can also play clips at fractional frames along their takes (:meth:`step_at`).

    Parameters
    ----------
    rotations, root_translation, hop, transition_frames, heading_tau, junction_tau :
        As :class:`Blender` (the states' clips).
    take, start : ndarray of shape (n,)
        Take and first take frame of each state's clip.
    take_rotations, take_root : TakeFrames
        The training takes' local joint rotations (J, 4) and root translation (3,) m
        per frame, from which fractional frames (also past a clip's own frames) are
        interpolated (slerp, linear).
    """

    def __init__(self, rotations, root_translation, hop, transition_frames=4, heading_tau=None, *, take, start,
                 take_rotations: TakeFrames, take_root: TakeFrames, junction_tau=None):
        super().__init__(rotations, root_translation, hop, transition_frames, heading_tau, junction_tau)
        self.take = np.asarray(take, dtype=np.int64)
        self.start = np.asarray(start, dtype=np.int64)
        self.take_rotations = take_rotations
        self.take_root = take_root
        # every take frame with the slerp arc to the next frame (the pairs TakeFrames.index returns: row r and
        # r + 1, or r itself at a take's last frame), precomputed: (N, J, 9) = frame, arc direction, arc angle
        # (quat.slerp_basis), so a step gathers once and does only the t-dependent part of a slerp
        R = take_rotations.frames
        nxt = np.arange(len(R)) + 1
        last = (take_rotations.base + take_rotations.length - 1)[take_rotations.length > 0]
        nxt[last] = last
        v, theta = quat.slerp_basis(R, R[nxt])
        self._arcs = np.concatenate([R, v, theta], axis=-1)

    @property
    def started(self) -> bool:
        """Whether a frame has been played since the last :meth:`reset`."""
        return self._last is not None

    def frames_at(self, states, frames):
        """Rotations (p, f, J, 4) and root translation (p, f, 3) m of ``states`` at clip frames ``frames`` (p, f)."""
        states = np.asarray(states)
        t = self.take[states]
        x = self.start[states][:, None] + np.asarray(frames, float)
        a, b, w = self.take_rotations.index(t, x)
        arc = self._arcs[a]  # (p, f, J, 9): the frames before each position and their arcs to the next ones
        rot = quat.slerp_along(arc[..., :4], arc[..., 4:8], arc[..., 8:], w[..., None])
        whole = w == 0
        if whole.any():
            rot[whole] = arc[whole][..., :4]  # whole frames exactly
        T = self.take_root.frames
        root = (1.0 - w)[..., None] * T[a] + w[..., None] * T[b]
        return rot, root

    def step_at(self, states, weights, frames, prefix: bool = False, sensed_dheading=None):
        """Play one observation's frames at fractional clip frames.

        Parameters
        ----------
        states, weights : ndarray of shape (p,)
            As :meth:`Blender.step`.
        frames : ndarray of shape (p, f)
            Clip frame of each path for the frame before the played ones (column 0)
            and the f − 1 played ones (:meth:`PlaybackClock.advance`); f = hop + 1, or D
            on a first call with ``prefix`` (all f emitted).
        sensed_dheading : ndarray of shape (D,), optional
            As :meth:`Blender.step`; its last f entries are used.

        Returns
        -------
        As :meth:`Blender.step`.
        """
        w = np.asarray(weights, float)
        rot, root = self.frames_at(states, frames)
        best = int(np.argmax(w))
        # root motion of only the played frames (those of the paths' fractional positions)
        rot[:, :, 0], h, dh, step = _root_motion(rot[:, :, 0], root)
        heading0 = float(h[best, 0])  # used on a first call only, as step's clip heading
        sensed = None if sensed_dheading is None else np.asarray(sensed_dheading, float)[-rot.shape[1]:]
        if len(w) == 1:
            # one path: its weight normalises to exactly 1, so the weighted sums are its own rows
            return self._play(rot[0], dh[0], step[0], root[0, :, 1], root[0, 0], heading0, prefix, sensed)
        pose = quat.weighted_mean(rot, w, axis=0)
        wn = w / w.sum()
        # the (p, f) products on C-ordered operands, as root_motion returns them: matmul's rounding depends on it
        return self._play(pose, wn @ dh, np.einsum("p,pfc->fc", wn, step), wn @ np.ascontiguousarray(root[..., 1]),
                          root[best, 0], heading0, prefix, sensed)
