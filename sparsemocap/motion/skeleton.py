"""The one in-memory motion type: a :class:`Skeleton` plus per-frame root translation and joint rotations.

Conventions (both ASF/AMC and BVH are brought to them on reading):

- metres, seconds, radians; world Y up; quaternions (w, x, y, z), see :mod:`.quat`;
- every joint has a *rest frame* aligned with the world axes when the skeleton is in
  its rest pose (the BVH convention). ``offsets[j]`` is joint ``j``'s origin relative to
  its parent's origin in that rest frame, and ``rotations[f, j]`` turns joint ``j``'s
  frame relative to its parent's (the root's is its world orientation). So
  ``R_world[j] = R_world[parent] ⊗ rotations[j]`` and
  ``p[j] = p[parent] + R_world[parent] · offsets[j]``;
- an ASF bone is a joint placed at the bone's *start* (where it rotates); its far end
  is the origin of its children, or ``tip_offset`` for leaf bones. The ASF bone's own
  ``axis`` frame (CMU's anatomical axes) is kept as ``rest_axes``: the bone frame in
  world at frame ``f`` is ``orientations[f, j] ⊗ rest_axes[j]``.
"""

from __future__ import annotations

import numpy as np

from . import quat


#: Longest file content quoted in an error message (a binary file's "line" can be kilobytes).
QUOTE_LIMIT = 60


def quoted(text, limit: int = QUOTE_LIMIT) -> str:
    """``repr`` of file content for an error message, cut to about ``limit`` characters."""
    if not isinstance(text, str) or len(text) <= limit:
        return repr(text)
    return f"{text[:limit]!r}... ({len(text)} characters)"


class MotionFormatError(ValueError):
    """A motion or skeleton file does not follow its format.

    The message names the file, the line (1-based, when known) and what was expected.
    """

    def __init__(self, path, line: int | None, message: str):
        self.path = str(path)
        self.line = line
        self.detail = message
        where = f"{self.path}:{line}" if line else self.path
        super().__init__(f"{where}: {message}")


def _mirror_name(name: str, names: set[str]) -> str:
    """The left/right counterpart of ``name`` if that joint exists, else ``name`` itself."""
    for a, b in (("left", "right"), ("Left", "Right"), ("l", "r"), ("L", "R")):
        for x, y in ((a, b), (b, a)):
            if name.startswith(x) and (y + name[len(x):]) in names:
                return y + name[len(x):]
    return name


class Skeleton:
    """Joint hierarchy with rest offsets, in metres.

    Parameters
    ----------
    joint_names : list of str, length J
        Unique names; parents come before their children.
    parents : array-like of int, shape (J,)
        Parent index of each joint, -1 for the root (joint 0, the only root).
    offsets : array-like of shape (J, 3), metres
        Joint origin relative to the parent's origin, in the parent's rest frame.
    kind : {"asf", "bvh"}
        The joint-naming family: "asf" for CMU ASF bone names (also when read back
        from a BVH we wrote), "bvh" for the BVH template's names (``hip``,
        ``rForeArm``, ...); see :data:`sparsemocap.motion.CANONICAL_JOINTS`.
    tips : array-like of shape (J, 3), metres, optional
        Far end of each joint's bone in its own rest frame (default: the offset of
        its first child, zero for a leaf).
    rest_axes : array-like of shape (J, 4), optional
        The bone's own axis frame (ASF ``axis``) in the rest frame; identity for BVH.
    rotation_orders : list of str, optional
        Rotation axes of each joint as stored in its file, e.g. ``"zxy"`` (BVH channel
        order) or ``"xyz"``/``"x"`` (ASF dof); ``""`` for joints without rotations.
    end_site : array-like of bool, shape (J,), optional
        True for BVH ``End Site`` points (read as joints named ``<parent>_end``).
    """

    def __init__(self, joint_names, parents, offsets, *, kind, tips=None, rest_axes=None,
                 rotation_orders=None, end_site=None):
        self.joint_names = list(joint_names)
        self.parents = np.asarray(parents, dtype=int)
        self.offsets = np.asarray(offsets, dtype=float).reshape(-1, 3)
        self.kind = kind
        n = len(self.joint_names)
        if self.parents.shape != (n,) or self.offsets.shape != (n, 3):
            raise ValueError(f"skeleton needs {n} parents and offsets, got {self.parents.shape} and {self.offsets.shape}")
        if n == 0 or self.parents[0] != -1 or np.any(self.parents[1:] < 0) or np.any(self.parents[1:] >= np.arange(1, n)):
            raise ValueError("joints must be in topological order: joint 0 the only root, every parent before its child")
        if len(set(self.joint_names)) != n:
            raise ValueError("joint names must be unique")
        self._index = {name: i for i, name in enumerate(self.joint_names)}
        if tips is None:
            tips = np.zeros((n, 3))
            for j in range(n - 1, 0, -1):  # reversed, so the first child wins
                tips[self.parents[j]] = self.offsets[j]
        self.tips = np.asarray(tips, dtype=float).reshape(n, 3)
        self.rest_axes = quat.identity((n,)) if rest_axes is None else np.asarray(rest_axes, dtype=float).reshape(n, 4)
        self.rotation_orders = ["zxy"] * n if rotation_orders is None else list(rotation_orders)
        self.end_site = np.zeros(n, bool) if end_site is None else np.asarray(end_site, dtype=bool)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def index(self, name: str) -> int:
        """Index of joint ``name``; KeyError naming the known joints."""
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"no joint {name!r} in this {self.kind} skeleton; known joints: {', '.join(self.joint_names)}") from None

    def children(self, j: int) -> list[int]:
        return [int(c) for c in np.flatnonzero(self.parents == j)]

    def tip_offset(self, name: str) -> np.ndarray:
        """(3,) metres: far end of joint ``name``'s bone in that joint's frame (its child's offset, or the end site)."""
        return self.tips[self.index(name)].copy()

    def bone_lengths(self) -> np.ndarray:
        """(J,) metres: distance of each joint from its parent (0 for the root)."""
        return np.linalg.norm(self.offsets, axis=1)

    def mirror_permutation(self) -> np.ndarray:
        """(J,) int: index of each joint's left/right counterpart (itself for central joints)."""
        names = set(self.joint_names)
        perm = np.array([self._index[_mirror_name(n, names)] for n in self.joint_names])
        if np.any(perm[perm] != np.arange(self.n_joints)) or np.any(
            self.parents[perm][1:] != np.where(self.parents[1:] >= 0, perm[self.parents[1:]], -1)
        ):
            raise ValueError("left/right joint names do not form a symmetric hierarchy; cannot mirror")
        return perm

    def __repr__(self) -> str:
        return f"Skeleton(kind={self.kind!r}, {self.n_joints} joints, root={self.joint_names[0]!r})"


def fk_positions(parents: np.ndarray, offsets: np.ndarray, root_translation: np.ndarray,
                 rotations: np.ndarray) -> np.ndarray:
    """World joint positions (F, J, 3), metres: :func:`forward_kinematics` without orientations.

    p_j = p_parent + R_parent offset_j and R_j = R_parent r_j, through rotation
    matrices converted once up front: several times faster than a quaternion
    product per joint on the few frames of one observation (the live blender's hot path).
    """
    local = quat.to_matrix(np.asarray(rotations, float))  # (F, J, 3, 3)
    n_frames, n_joints = local.shape[:2]
    glob = np.empty_like(local)
    pos = np.empty((n_frames, n_joints, 3))
    for j in range(n_joints):  # topological order: the parent is done already
        p = parents[j]
        if p < 0:
            glob[:, j] = local[:, j]
            pos[:, j] = root_translation + offsets[j]
        else:
            glob[:, j] = glob[:, p] @ local[:, j]
            pos[:, j] = pos[:, p] + glob[:, p] @ offsets[j]
    return pos


def forward_kinematics(parents: np.ndarray, offsets: np.ndarray, root_translation: np.ndarray,
                       rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions and orientations, vectorised over frames.

    Parameters
    ----------
    parents : ndarray of shape (J,), parents before children
    offsets : ndarray of shape (J, 3), metres
    root_translation : ndarray of shape (F, 3), metres
    rotations : ndarray of shape (F, J, 4), local rotations

    Returns
    -------
    positions : ndarray of shape (F, J, 3), metres, world
    orientations : ndarray of shape (F, J, 4), world orientation of each joint's frame
    """
    n_joints = rotations.shape[1]
    ori = np.empty(rotations.shape)
    for j in range(n_joints):
        p = parents[j]
        ori[:, j] = rotations[:, j] if p < 0 else quat.mul(ori[:, p], rotations[:, j])
    return fk_positions(parents, offsets, root_translation, rotations), ori


_REFLECT = {"x": np.array([-1.0, 1.0, 1.0]), "y": np.array([1.0, -1.0, 1.0]), "z": np.array([1.0, 1.0, -1.0])}


def reflect_quat(q: np.ndarray, axis: str = "x") -> np.ndarray:
    """Quaternions of ``S R S`` for the reflection ``S`` that negates world ``axis``.

    A rotation's axis is a pseudo-vector: under the reflection, its component along
    ``axis`` is kept and the other two are negated.
    """
    k = "xyz".index(axis)
    sign = -np.ones(4)
    sign[0] = 1.0
    sign[1 + k] = 1.0
    return np.asarray(q, dtype=float) * sign


class Motion:
    """A skeleton moving over time.

    Parameters
    ----------
    skeleton : Skeleton
    root_translation : ndarray of shape (F, 3), metres, world (Y up)
    rotations : ndarray of shape (F, J, 4), local joint rotations (w, x, y, z)
    fps : float
        Frame rate, frames per second.
    name : str
        Trial id such as ``"02_01"``.
    source : str or None
        File the motion came from.
    meta : dict, optional
        Free-form provenance (file units, the length scale applied, ...).
    """

    def __init__(self, skeleton: Skeleton, root_translation, rotations, fps: float, *, name: str = "",
                 source=None, meta: dict | None = None):
        self.skeleton = skeleton
        self.root_translation = np.asarray(root_translation, dtype=float)
        self.rotations = np.asarray(rotations, dtype=float)
        self.fps = float(fps)
        self.name = name
        self.source = None if source is None else str(source)
        self.meta = dict(meta or {})
        f = self.root_translation.shape[0] if self.root_translation.ndim == 2 else -1
        if self.root_translation.shape != (f, 3) or self.rotations.shape != (f, skeleton.n_joints, 4):
            raise ValueError(f"motion needs root_translation (F, 3) and rotations (F, {skeleton.n_joints}, 4); "
                             f"got {self.root_translation.shape} and {self.rotations.shape}")
        if not self.fps > 0:
            raise ValueError(f"fps must be > 0, got {fps}")

    @property
    def n_frames(self) -> int:
        return self.rotations.shape[0]

    @property
    def duration(self) -> float:
        """Seconds: ``n_frames / fps`` (CMU's convention)."""
        return self.n_frames / self.fps

    def fk(self) -> tuple[np.ndarray, np.ndarray]:
        """World joint positions (F, J, 3) in metres and orientations (F, J, 4) of each joint's frame."""
        return forward_kinematics(self.skeleton.parents, self.skeleton.offsets, self.root_translation, self.rotations)

    def bone_tip(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """Far end of bone ``name`` over time: positions (F, 3) m and the bone frame's orientations (F, 4).

        E.g. ``bone_tip('rradius')`` is the right wrist (end of the radius).
        """
        j = self.skeleton.index(name)
        pos, ori = self.fk()
        return pos[:, j] + quat.rotate(ori[:, j], self.skeleton.tips[j]), ori[:, j]

    def _with(self, skeleton=None, root_translation=None, rotations=None, fps=None, **meta) -> "Motion":
        m = dict(self.meta)
        m.update(meta)
        return Motion(self.skeleton if skeleton is None else skeleton,
                      self.root_translation if root_translation is None else root_translation,
                      self.rotations if rotations is None else rotations,
                      self.fps if fps is None else fps, name=self.name, source=self.source, meta=m)

    def cut(self, start_frame: int = 0, stop_frame: int | None = None) -> "Motion":
        """Frames ``start_frame`` (inclusive) to ``stop_frame`` (exclusive; None = to the end)."""
        stop = self.n_frames if stop_frame is None else int(stop_frame)
        start = int(start_frame)
        if not 0 <= start < stop <= self.n_frames:
            raise ValueError(f"cut range [{start_frame}, {stop_frame}) must satisfy 0 <= start < stop <= n_frames={self.n_frames}")
        return self._with(root_translation=self.root_translation[start:stop].copy(),
                          rotations=self.rotations[start:stop].copy(),
                          cut=(self.meta.get("cut", (0,))[0] + start, self.meta.get("cut", (0,))[0] + stop))

    def resample(self, fps: float) -> "Motion":
        """Motion at another frame rate over the same time span (from time 0, up to the last frame).

        Rotations are interpolated with slerp, the root translation linearly; new
        frames that fall on old frames copy them exactly.
        """
        fps = float(fps)
        if not fps > 0:
            raise ValueError(f"fps must be > 0, got {fps}")
        n = self.n_frames
        ratio = self.fps / fps  # old frames per new frame
        n_new = int(np.floor((n - 1) / ratio + 1e-9)) + 1
        u = np.arange(n_new) * ratio
        i0 = np.minimum(np.floor(u + 1e-9).astype(int), max(n - 2, 0))
        i1 = np.minimum(i0 + 1, n - 1)
        t = np.clip(u - i0, 0.0, 1.0)
        t[np.abs(t) < 1e-9] = 0.0
        t[np.abs(t - 1.0) < 1e-9] = 1.0
        a, b = self.rotations[i0], self.rotations[i1]
        tt = np.broadcast_to(t[:, None], a.shape[:2])
        rot = quat.slerp(a, b, tt)
        rot = np.where(tt[..., None] == 0.0, a, np.where(tt[..., None] == 1.0, b, rot))
        tr = (1.0 - t)[:, None] * self.root_translation[i0] + t[:, None] * self.root_translation[i1]
        return self._with(root_translation=tr, rotations=rot, fps=fps)

    def mirror(self, axis: str = "x") -> "Motion":
        """Left/right mirror image: reflect across the plane normal to world ``axis`` (the
        sagittal plane, world X for CMU) and swap the ``l*``/``r*`` joints.

        The skeleton is mirrored too, so ``fk`` of the result gives, for every joint,
        the reflected position of its counterpart: mirrored ``lwrist`` = reflected ``rwrist``.
        """
        sk = self.skeleton
        perm = sk.mirror_permutation()
        s = _REFLECT[axis]
        skel = Skeleton(sk.joint_names, sk.parents, sk.offsets[perm] * s, kind=sk.kind, tips=sk.tips[perm] * s,
                        rest_axes=reflect_quat(sk.rest_axes[perm], axis),
                        rotation_orders=[sk.rotation_orders[p] for p in perm], end_site=sk.end_site[perm])
        return self._with(skeleton=skel, root_translation=self.root_translation * s,
                          rotations=reflect_quat(self.rotations[:, perm], axis),
                          mirrored=not self.meta.get("mirrored", False))

    def __repr__(self) -> str:
        return (f"Motion(name={self.name!r}, {self.skeleton.kind} skeleton of {self.skeleton.n_joints} joints, "
                f"{self.n_frames} frames at {self.fps:g} fps = {self.duration:.2f} s)")
