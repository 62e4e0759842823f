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
"""

from __future__ import annotations

import numpy as np

from ..motion import quat
from .graph import transition_offset_weights

__all__ = ["Blender", "root_motion"]

_Y = np.array([0.0, 1.0, 0.0])
_XZ = np.array([1.0, 0.0, 1.0])  # root displacement is horizontal; height is set absolutely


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
    yaw_q, rest = quat.swing_twist_yaw(rotations[:, :, 0])
    h = quat.yaw(rotations[:, :, 0])
    dh = np.zeros_like(h)
    dh[:, 1:] = _wrap(np.diff(h, axis=1))
    step = np.zeros_like(root_translation)
    step[:, 1:] = quat.rotate(quat.conj(yaw_q[:, :-1]), np.diff(root_translation, axis=1))
    return rest, dh, step, root_translation[..., 1].copy()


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
    heading_tau : float or None, default=None
        Time constant (frames) with which the integrated heading returns to the
        start heading; None integrates without correction (the thesis).
    """

    def __init__(self, rotations: np.ndarray, root_translation: np.ndarray, hop: int, transition_frames: int = 4,
                 heading_tau: float | None = None):
        self.rotations = np.asarray(rotations, float)
        n, D, J, _ = self.rotations.shape
        if not 1 <= hop < D:
            raise ValueError(f"hop must be in [1, D-1]={[1, D - 1]}, got {hop}")
        self.hop = hop
        self.transition_frames = transition_frames
        if heading_tau is not None and not heading_tau > 0:
            raise ValueError(f"heading_tau must be > 0 frames or None, got {heading_tau}")
        self.heading_tau = heading_tau
        self.rest, self.dheading, self.step_xz, self.height = root_motion(self.rotations, np.asarray(root_translation, float))
        self._first_yaw = quat.yaw(self.rotations[:, :, 0])
        self._root_start = np.asarray(root_translation, float)
        self._decays: dict = {}
        self._identities: dict = {}
        self.reset()

    def reset(self, position=None, heading=None) -> None:
        """Forget the stream; optionally fix the start root position (m) and heading (rad)."""
        self._pos = None if position is None else np.asarray(position, float).copy()
        self._heading = heading
        self._heading_ref = None  # start heading the leak returns to (heading_tau)
        self._last = None  # last output local pose (J, 4), root as rest rotation
        self._last_root = None

    def _blend(self, states, weights, start: int):
        """Blended local pose (root as rest) and root motion for clip frames ``start`` … D−1."""
        states = np.asarray(states)
        w = np.asarray(weights, float)
        R = self.rotations[states, start:]  # (p, f, J, 4), a fresh copy of only the played frames
        R[:, :, 0] = self.rest[states, start:]
        if len(states) == 1:
            pose = R[0]
        else:
            pose = quat.weighted_mean(R, w, axis=0)
        wn = w / w.sum()
        # these (p, D) products keep their original operand layout: matmul's rounding depends on it
        frames = np.arange(start, self.rotations.shape[1])
        dh = wn @ self.dheading[states][:, frames]
        step = np.einsum("p,pfc->fc", wn, self.step_xz[states][:, frames])
        y = wn @ self.height[states][:, frames]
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
        pose, dh, step, y = self._blend(states, weights, start)
        best = int(np.asarray(states)[int(np.argmax(weights))])
        sensed = None if sensed_dheading is None else np.asarray(sensed_dheading, float)[start:]
        return self.play(pose, dh, step, y, self._root_start[best, start], float(self._first_yaw[best, start]), prefix,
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
        pose = np.array(pose, dtype=float)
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
            decay = self._decay(len(pose) - 1)
            k = int(np.count_nonzero(decay))
            if k:
                ident = self._identity((k,) + offset.shape[:-1])
                w = np.broadcast_to(decay[:k, None], ident.shape[:-1])
                pose[1 : k + 1] = quat.mul(quat.slerp(ident, np.broadcast_to(offset, ident.shape), w), pose[1 : k + 1])
        # integrate: heading_t = heading_{t-1} + dh_t; pos_t = pos_{t-1} + R(heading_{t-1}) step_t
        heads = self._integrate_heading(head, np.asarray(dheading, float), sensed_dheading)
        yaw_q = quat.from_axis_angle(_Y, heads)  # elementwise: row t is the heading of frame t
        moves = quat.rotate(yaw_q[:-1], step[1:]) * _XZ
        positions = np.empty((len(pose), 3))
        positions[0] = pos
        np.cumsum(moves, axis=0, out=positions[1:])
        positions[1:] += pos
        positions[:, 1] = height
        rot = pose.copy()
        rot[:, 0] = quat.mul(yaw_q, pose[:, 0])
        emit_from = 0 if (first and prefix) else 1
        self._pos, self._heading = positions[-1].copy(), float(heads[-1])
        self._last = pose[-1]
        self._last_root = positions[-1].copy()
        self._last_rot = rot[-1]
        return rot[emit_from:], positions[emit_from:]

    def _decay(self, n_frames: int) -> np.ndarray:
        """Cached :func:`transition_offset_weights` (the same few frame counts every step)."""
        d = self._decays.get(n_frames)
        if d is None:
            d = self._decays[n_frames] = transition_offset_weights(n_frames, self.transition_frames)
        return d

    def _identity(self, shape: tuple) -> np.ndarray:
        """Cached identity quaternions of ``shape + (4,)`` (read only)."""
        q = self._identities.get(shape)
        if q is None:
            q = self._identities[shape] = quat.identity(shape)
            q.flags.writeable = False
        return q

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
        a = np.exp(-1.0 / self.heading_tau)
        ref = self._heading_ref
        if sensed is not None:
            sensed = np.asarray(sensed, float)
            if sensed.shape != dheading.shape:
                raise ValueError(f"sensed_dheading has shape {sensed.shape}, the played frames' heading changes {dheading.shape}")
            heads = np.empty(len(dheading))
            e = _wrap(np.array(head - ref))
            heads[0] = head
            for t in range(1, len(dheading)):
                ref = ref + sensed[t]
                e = a * (e + dheading[t] - sensed[t])
                heads[t] = ref + e
            self._heading_ref = ref
            return heads
        heads = np.empty(len(dheading))
        e = _wrap(np.array(head - ref))
        heads[0] = head
        for t in range(1, len(dheading)):
            e = a * (e + dheading[t])
            heads[t] = ref + e
        return heads

    def hold(self, n_frames: int | None = None):
        """Repeat the last output pose (a stop, thesis §3.9); shapes as :meth:`step`."""
        if self._last is None:
            raise RuntimeError("hold() before any step(): there is no pose to hold")
        k = self.hop if n_frames is None else n_frames
        return np.repeat(self._last_rot[None], k, 0), np.repeat(self._last_root[None], k, 0)
