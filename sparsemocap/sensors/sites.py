"""Sensor sites on a skeleton, and synthesis of their ideal signals from a motion.

A site is a bone, a point on it (default: the bone's far end) and a mounting
rotation (sensor frame in the bone's frame). The defaults put a remote at each
wrist (end of the radius) and each ankle (end of the tibia).

Mounting ``"along+up"`` / ``"along+forward"`` builds the rotation from the rest
pose (where every joint frame of our skeletons is world-aligned, Y up, the
character facing +Z): the remote's +Y points along the bone toward its far end
and its +Z points to world up (wrists: out of the back of the wrist, assuming
CMU's palms-down T pose) or forward (ankles: out of the front of the shin);
+X = Y × Z completes a right-handed frame. See docs/sensors.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from sparsemocap.motion import quat
from sparsemocap.sensors import filters
from sparsemocap.sensors.imu import SensorSignals, imu_from_trajectory

#: Bone carrying each default site, per skeleton kind (mirrors sparsemocap.motion.SITE_BONES).
_DEFAULT_BONES = {
    "left_wrist": {"asf": "lradius", "bvh": "lForeArm"},
    "right_wrist": {"asf": "rradius", "bvh": "rForeArm"},
    "left_ankle": {"asf": "ltibia", "bvh": "lShin"},
    "right_ankle": {"asf": "rtibia", "bvh": "rShin"},
}
_REST_REFS = {"up": np.array([0.0, 1.0, 0.0]), "forward": np.array([0.0, 0.0, 1.0])}


def _site_bones():
    try:  # the motion package's table is the source of truth when present
        from sparsemocap.motion import SITE_BONES
        return SITE_BONES
    except ImportError:
        return _DEFAULT_BONES


def mounting_from_rest(along: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Quaternion of a sensor frame (in the bone frame) with +Y along ``along`` and +Z toward ``ref``.

    Parameters
    ----------
    along : ndarray of shape (3,), bone frame; the sensor's +Y (normalised here)
    ref : ndarray of shape (3,), bone frame; the sensor's +Z is its part perpendicular to ``along``
    """
    y = np.asarray(along, float)
    if np.linalg.norm(y) < 1e-9:
        raise ValueError("cannot mount a sensor along a zero-length bone; give an explicit mounting")
    y = y / np.linalg.norm(y)
    z = np.asarray(ref, float) - np.dot(ref, y) * y
    if np.linalg.norm(z) < 1e-6:
        raise ValueError(f"mounting reference {ref} is parallel to the bone {along}; give an explicit mounting")
    z = z / np.linalg.norm(z)
    x = np.cross(y, z)
    return quat.from_matrix(np.stack([x, y, z], axis=1))  # columns: sensor axes in the bone frame


@dataclass(frozen=True)
class SensorSite:
    """Where a sensor sits.

    Parameters
    ----------
    name : str
        Site name, e.g. ``"right_wrist"``.
    bone : str or mapping of skeleton kind to str
        Joint whose frame carries the sensor (``{"asf": "rradius", "bvh": "rForeArm"}``).
    mounting : ndarray of shape (4,) or str
        Sensor frame in the bone frame (wxyz), or ``"along+up"`` / ``"along+forward"``
        (built from the rest pose, see the module docstring).
    offset : ndarray of shape (3,), m, optional
        Sensor position in the bone frame; default the bone's far end (tip).
    """

    name: str
    bone: str | Mapping[str, str]
    mounting: object = "along+up"
    offset: tuple | None = None

    def bone_for(self, kind: str) -> str:
        if isinstance(self.bone, str):
            return self.bone
        try:
            return self.bone[kind]
        except KeyError:
            raise KeyError(f"sensor site {self.name!r} names no bone for {kind!r} skeletons (has {dict(self.bone)})") from None

    def resolve(self, skeleton) -> tuple[int, np.ndarray, np.ndarray]:
        """``(joint index, offset (3,) m, mounting (4,))`` on ``skeleton``."""
        bone = self.bone_for(skeleton.kind)
        j = skeleton.index(bone)
        tip = skeleton.tip_offset(bone)
        offset = tip if self.offset is None else np.asarray(self.offset, float)
        if isinstance(self.mounting, str):
            along, _, ref = self.mounting.partition("+")
            if along != "along" or ref not in _REST_REFS:
                raise ValueError(f"sensor site {self.name!r}: mounting must be a quaternion or one of "
                                 f"'along+up', 'along+forward'; got {self.mounting!r}")
            m = mounting_from_rest(tip, _REST_REFS[ref])
        else:
            m = quat.normalize(np.asarray(self.mounting, float))
            if m.shape != (4,):
                raise ValueError(f"sensor site {self.name!r}: mounting must be 4 numbers (w, x, y, z); got {self.mounting!r}")
        return j, offset, m


DEFAULT_SITES: tuple[SensorSite, ...] = tuple(
    SensorSite(name, dict(_site_bones().get(name, _DEFAULT_BONES[name])), "along+up" if "wrist" in name else "along+forward")
    for name in ("left_wrist", "right_wrist", "left_ankle", "right_ankle")
)


def sites_from_config(entries) -> tuple[SensorSite, ...]:
    """Sites from config entries: site names or mappings ``{name, bone, mounting?, offset?}``.

    A name (``left_wrist``) is one of :data:`DEFAULT_SITES`, as ``dataset synth --sites``
    takes them, so ``sites: [left_wrist, right_ankle]`` picks two of the defaults; a
    mapping defines a site in full (see config/sensors.yaml). Errors name the entry.
    """
    if isinstance(entries, (str, Mapping)) or not hasattr(entries, "__iter__"):
        # A bare string would otherwise be iterated character by character.
        raise ValueError(f"sensors.sites: expected a list of site names or {{name, bone, ...}} mappings, "
                         f"got {entries!r}")
    return tuple(_site_from_entry(e, f"sensors.sites[{k}]") for k, e in enumerate(entries))


def _site_from_entry(e, where: str) -> SensorSite:
    """One config entry (a default site's name or a full mapping) as a :class:`SensorSite`."""
    if isinstance(e, str):
        by_name = {s.name: s for s in DEFAULT_SITES}
        if e not in by_name:
            raise ValueError(f"{where}: unknown site {e!r}; known: {', '.join(by_name)} "
                             "(or give a mapping {name, bone, mounting?, offset?})")
        return by_name[e]
    if not isinstance(e, Mapping):
        raise ValueError(f"{where}: expected a site name or a mapping {{name, bone, mounting?, offset?}}, got {e!r}")
    unknown = set(e) - {"name", "bone", "mounting", "offset"}
    if unknown or "name" not in e or "bone" not in e:
        raise ValueError(f"{where}: expected keys name, bone, mounting?, offset?; got {sorted(e)}")
    mount = e.get("mounting", "along+up")
    try:
        return SensorSite(e["name"], e["bone"] if isinstance(e["bone"], str) else dict(e["bone"]),
                          mount if isinstance(mount, str) else tuple(float(v) for v in mount),
                          None if e.get("offset") is None else tuple(float(v) for v in e["offset"]))
    except (TypeError, ValueError) as exc:  # e.g. `offset: 5` or a bone that is a list
        raise ValueError(f"{where} ({e.get('name')!r}): bone must be a name or {{kind: name}}, mounting a "
                         f"quaternion or 'along+up'/'along+forward', offset 3 numbers ({exc})") from None


def site_trajectories(motion, sites=DEFAULT_SITES) -> tuple[np.ndarray, np.ndarray]:
    """World trajectories of the sensor frames: positions (F, W, 3) m and orientations (F, W, 4)."""
    pos, ori = motion.fk()
    P, Q = [], []
    for s in sites:
        j, off, mount = s.resolve(motion.skeleton)
        P.append(pos[:, j] + quat.rotate(ori[:, j], off))
        Q.append(quat.mul(ori[:, j], mount))
    return np.stack(P, 1), np.stack(Q, 1)


def synthesize(motion, sites=DEFAULT_SITES, rate: float | None = None,
               position_cutoff_hz: float | None = filters.DEFAULT_POSITION_CUTOFF_HZ,
               orientation_cutoff_hz: float | None = filters.DEFAULT_ORIENTATION_CUTOFF_HZ) -> SensorSignals:
    """Ideal 6-axis signals of ``sites`` on ``motion``.

    Parameters
    ----------
    motion : sparsemocap.motion.Motion
    sites : sequence of SensorSite, default=DEFAULT_SITES
    rate : float, optional
        Resample to this rate (Hz); default the motion's frame rate.
    position_cutoff_hz, orientation_cutoff_hz : float or None
        Trajectory low-pass cut-offs (see ``filters``); None = raw differences.

    Returns
    -------
    SensorSignals, times from 0 at the motion's first frame.
    """
    sites = tuple(sites)
    P, Q = site_trajectories(motion, sites)
    acc, gyr = [], []
    for w in range(len(sites)):
        a, g = imu_from_trajectory(P[:, w], Q[:, w], motion.fps, position_cutoff_hz, orientation_cutoff_hz)
        acc.append(a)
        gyr.append(g)
    sig = SensorSignals(np.arange(motion.n_frames) / motion.fps, np.stack(acc, 1), np.stack(gyr, 1),
                        tuple(s.name for s in sites), motion.fps,
                        {"motion": getattr(motion, "name", ""), "position_cutoff_hz": position_cutoff_hz,
                         "orientation_cutoff_hz": orientation_cutoff_hz})
    return sig if rate is None else sig.resample(rate)
