"""Tiny synthetic takes: a 5-joint chain moved by sinusoids, with matching virtual sensors."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from sparsemocap.model.clips import Take
from sparsemocap.model.hmm import ClipHMM
from sparsemocap.motion import quat

PARENTS = np.array([-1, 0, 1, 0, 3])
OFFSETS = np.array([[0, 0, 0], [0.2, -0.1, 0], [0, -0.4, 0], [-0.2, -0.1, 0], [0, -0.4, 0]], float)
SITES = (2, 4)
X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])


def fk(rotations: np.ndarray, root_translation: np.ndarray) -> np.ndarray:
    """World joint positions (N, J, 3) of the chain."""
    N, J = rotations.shape[:2]
    glob = np.empty_like(rotations)
    pos = np.empty((N, J, 3))
    for j in range(J):
        p = PARENTS[j]
        if p < 0:
            glob[:, j] = rotations[:, j]
            pos[:, j] = root_translation
        else:
            glob[:, j] = quat.mul(glob[:, p], rotations[:, j])
            pos[:, j] = pos[:, p] + quat.rotate(glob[:, p], OFFSETS[j])
    return pos


def global_rotations(rotations: np.ndarray) -> np.ndarray:
    glob = np.empty_like(rotations)
    for j in range(rotations.shape[1]):
        p = PARENTS[j]
        glob[:, j] = rotations[:, j] if p < 0 else quat.mul(glob[:, p], rotations[:, j])
    return glob


def make_take(name: str, category: str, n_frames: int, freq: float, amps=(0.8, 0.5), phase: float = 0.0,
              speed: float = 1.0, turn: float = 0.0, fps: float = 60.0, arms: bool = False) -> Take:
    """A take whose limbs swing sinusoidally at ``freq`` Hz; root walks at ``speed`` m/s turning ``turn`` rad/s."""
    t = np.arange(n_frames) / fps
    w = 2 * np.pi * freq
    rot = quat.identity((n_frames, 5))
    head = turn * t
    rot[:, 0] = quat.mul(quat.from_axis_angle(Y, head), quat.from_axis_angle(X, 0.05 * np.sin(2 * w * t)))
    a1, a2 = amps
    s = 1.0 if not arms else 0.3
    rot[:, 1] = quat.from_axis_angle(X, s * a1 * np.sin(w * t + phase))
    rot[:, 2] = quat.from_axis_angle(X, a2 * (1 + np.sin(w * t + phase + 1.0)))
    rot[:, 3] = quat.from_axis_angle(X if not arms else Z, a1 * np.sin(w * t + phase + np.pi))
    rot[:, 4] = quat.from_axis_angle(X, a2 * (1 + np.sin(w * t + phase + np.pi + 1.0)))
    fwd = quat.rotate(quat.from_axis_angle(Y, head), Z)
    root = np.cumsum(speed / fps * fwd, axis=0) + np.array([0.0, 1.0, 0.0])
    pos = fk(rot, root)
    glob = global_rotations(rot)
    site_pos = pos[:, list(SITES)]
    site_rot = glob[:, list(SITES)]
    acc = np.gradient(np.gradient(site_pos, 1 / fps, axis=0), 1 / fps, axis=0) + np.array([0, 9.81, 0])
    acc = quat.rotate(quat.conj(site_rot), acc)
    dq = quat.mul(quat.conj(site_rot[:-1]), site_rot[1:])
    gyro = np.concatenate([quat.to_rotvec(dq) * fps, np.zeros((1, len(SITES), 3))])
    gyro[-1] = gyro[-2]
    return Take(name, category, fps, rot, root, pos, acc, gyro, PARENTS.copy())


def random_hmm(n=8, M=3, seed=8, start="uniform", density=0.4) -> ClipHMM:
    """A small random strongly connected HMM (a ring plus random edges) over M hard-emission clusters."""
    rng = np.random.default_rng(seed)
    A = rng.random((n, n)) < density
    A[np.arange(n), (np.arange(n) + 1) % n] = True  # a ring keeps it strongly connected
    r, c = np.nonzero(A)
    dist = sp.csr_matrix((rng.random(len(r)) * 0.19, (r, c)), shape=(n, n))
    disc = rng.random((n, M))
    disc /= disc.max(1, keepdims=True)
    return ClipHMM(threshold=0.2, start=start).fit(dist, disc)
