"""Data for training and evaluation: trials → virtual Wii Remote data → model takes.

The sensor signals always come from the motion as performed (its own skeleton);
the poses the model learns are put on one reference skeleton per model with
:func:`sparsemocap.motion.retarget.retarget` when a trial's skeleton differs
(another subject, or the BVH template), so every take of a model shares joints
and hierarchy as :class:`sparsemocap.model.Take` requires.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sparsemocap.motion import Motion, Skeleton, canonical_indices, quat
# The one trial loader (a BVH conversion's frame-0 reference pose dropped), re-exported under the names used here.
from sparsemocap.motion.data import load_trial, trial_path
from sparsemocap.motion.retarget import retarget, same_skeleton
from sparsemocap.sensors.filters import lowpass_motion

__all__ = ["EvalTake", "load_trial", "trial_path", "time_warp", "jitter_sites", "sensor_take", "model_take", "make_take",
           "slice_take", "skeleton_from_record", "skeleton_to_record"]


@dataclass
class EvalTake:
    """One trial prepared for a model: its sensors, its pose on the model skeleton and the ground truth.

    Attributes
    ----------
    take : sparsemocap.model.Take
        Rotations/positions on the model's reference skeleton, sensors from the real motion.
    truth : Motion
        The motion as performed, at the model rate, on its own skeleton.
    canonical : ndarray of shape (F, K, 3), m
        Canonical joint positions of ``truth``.
    info : dict
        JSON-able provenance (trial, seed, warp, mounting jitter).
    ref : Skeleton or None
        The model skeleton ``take`` is posed on (None: the truth's own).
    """

    take: object
    truth: Motion
    canonical: np.ndarray
    info: dict
    ref: object = None

    @property
    def sensors(self) -> np.ndarray:
        """(F, W, 6): accel m/s², gyro rad/s."""
        return self.take.sensors

    @property
    def n_frames(self) -> int:
        return self.take.n_frames


def smooth_tempo(duration: float, low: float, high: float, periods=(1.5, 4.0), seed: int = 0, fps: float = 120.0):
    """A smoothly varying tempo curve between ``low`` and ``high`` (×), sampled at ``fps``.

    Three sinusoids with random periods in ``periods`` (s) and random phases,
    scaled so the curve spans [low, high] around 1.
    """
    rng = np.random.default_rng(seed)
    n = int(np.ceil(duration * fps * max(1.0, 1.0 / low))) + 2
    t = np.arange(n) / fps
    x = np.zeros(n)
    for _ in range(3):
        x += rng.uniform(0.5, 1.0) * np.sin(2 * np.pi * t / rng.uniform(*periods) + rng.uniform(0, 2 * np.pi))
    x = x / max(np.abs(x).max(), 1e-9)
    return t, np.where(x >= 0, 1.0 + x * (high - 1.0), 1.0 + x * (1.0 - low))


def time_warp(motion: Motion, low: float = 0.85, high: float = 1.15, periods=(1.5, 4.0), seed: int = 0) -> Motion:
    """The motion re-performed at a smoothly varying tempo (``low``–``high`` ×), same frame rate.

    Source time advances by ``tempo(t) · dt`` per output frame; rotations are
    slerped and the root interpolated linearly between source frames.
    """
    fps = motion.fps
    t, tempo = smooth_tempo(motion.duration, low, high, periods, seed, fps)
    s = np.concatenate([[0.0], np.cumsum(tempo[:-1]) / fps])  # source time of each output frame
    last = (motion.n_frames - 1) / fps
    s = s[s <= last + 1e-9]
    u = s * fps
    i0 = np.minimum(np.floor(u).astype(int), motion.n_frames - 2)
    w = np.clip(u - i0, 0.0, 1.0)
    rot = quat.slerp(motion.rotations[i0], motion.rotations[i0 + 1], np.broadcast_to(w[:, None], (len(u), motion.skeleton.n_joints)))
    root = (1 - w)[:, None] * motion.root_translation[i0] + w[:, None] * motion.root_translation[i0 + 1]
    return motion._with(root_translation=root, rotations=rot,
                        time_warp={"tempo": [float(low), float(high)], "periods_s": list(periods), "seed": int(seed),
                                   "frames_in": motion.n_frames, "frames_out": len(u)})


def jitter_sites(sites, skeleton: Skeleton, degrees: float, seed: int = 0):
    """Sites whose mountings are turned by a random rotation of about ``degrees`` (1 sigma per axis).

    Models strapping the remotes on again for another performance.
    """
    from sparsemocap.sensors.sites import SensorSite

    rng = np.random.default_rng(seed)
    out = []
    for s in sites:
        _, _, m = s.resolve(skeleton)
        dq = quat.from_rotvec(np.deg2rad(degrees) * rng.standard_normal(3))
        out.append(SensorSite(s.name, s.bone, tuple(float(v) for v in quat.mul(m, dq)), s.offset))
    return tuple(out)


def sensor_take(motion: Motion, *, category: str, seed: int, sites=None, rate: float = 60.0):
    """Virtual Wii Remote data of ``motion`` (a :class:`sparsemocap.sensors.dataset.Take`)."""
    from sparsemocap.sensors.dataset import synth_take

    return synth_take(motion.name, motion=motion, category=category, sites=sites, rate=rate, seed=int(seed))


def model_take(ds_take, motion_at_rate: Motion, skeleton: Skeleton):
    """A :class:`sparsemocap.model.Take`: sensors of ``ds_take``, pose of ``motion_at_rate`` on ``skeleton``."""
    from sparsemocap.model import Take

    m = motion_at_rate if same_skeleton(motion_at_rate.skeleton, skeleton) else retarget(motion_at_rate, skeleton)
    n = min(m.n_frames, ds_take.n_frames)
    pos, _ = m.fk()
    return Take(ds_take.name, ds_take.category, float(ds_take.fps), m.rotations[:n], m.root_translation[:n], pos[:n],
                ds_take.accel[:n], ds_take.gyro[:n], skeleton.parents.copy())


def make_take(trial: str | Motion, *, category: str, seed: int, skeleton: Skeleton | None = None, sites=None,
              rate: float = 60.0, data_root=None, warp: dict | None = None, mount_jitter_deg: float = 0.0,
              frames: int | None = None, start: int = 0, pose_cutoff_hz: float | None = None) -> EvalTake:
    """Load (or take) a trial, optionally re-perform it, synthesise its sensors and pose it on ``skeleton``.

    Parameters
    ----------
    trial : str or Motion
        A trial id or file (loaded with :func:`load_trial`: a BVH conversion's frame-0
        reference pose is dropped, and ``start``/``frames`` count from the first
        captured frame), or a motion as it is.
    category : str
    seed : int
        Noise seed of the virtual remotes (also seeds the warp and the mounting jitter).
    skeleton : Skeleton, optional
        The model's reference skeleton; default the trial's own.
    warp : dict, optional
        ``{"tempo": [low, high], "period_s": [a, b]}`` for a time-warped re-performance.
    mount_jitter_deg : float
        Random mounting rotation per site (re-strapped remotes).
    frames : int, optional
        Keep only the first ``frames`` mocap frames (short tests).
    start : int
        Drop this many mocap frames at the start first (glitches at the start of a file).
    pose_cutoff_hz : float, optional
        Low-pass the take's poses (what a method trained on it retrieves and plays; ``take``) at this
        cut-off (:func:`sparsemocap.sensors.filters.lowpass_motion`), cleaning them of marker jitter; the
        truth (``truth``, ``canonical``) and the sensors stay those of the motion as captured.
    """
    from sparsemocap.sensors.sites import DEFAULT_SITES

    motion = trial if isinstance(trial, Motion) else load_trial(trial, data_root)
    if start:
        motion = motion.cut(int(start))
    if frames:
        motion = motion.cut(0, min(int(frames), motion.n_frames))
    info = {"trial": motion.name, "seed": int(seed), "category": category, "skeleton": motion.skeleton.kind}
    if warp:
        lo, hi = warp.get("tempo", (0.85, 1.15))
        motion = time_warp(motion, lo, hi, tuple(warp.get("period_s", (1.5, 4.0))), seed=seed + 7919)
        info["time_warp"] = motion.meta["time_warp"]
    site_list = tuple(DEFAULT_SITES if sites is None else sites)
    if mount_jitter_deg:
        site_list = jitter_sites(site_list, motion.skeleton, mount_jitter_deg, seed=seed + 104729)
        info["mounting_jitter_deg"] = float(mount_jitter_deg)
    ds = sensor_take(motion, category=category, seed=seed, sites=site_list, rate=rate)
    at_rate = motion.resample(rate)
    sk = motion.skeleton if skeleton is None else skeleton
    take = model_take(ds, lowpass_motion(at_rate, pose_cutoff_hz), sk)
    if pose_cutoff_hz is not None:
        info["pose_cutoff_hz"] = float(pose_cutoff_hz)
    n = take.n_frames
    truth = at_rate.cut(0, n)
    canon = truth.fk()[0][:, canonical_indices(truth.skeleton)]
    return EvalTake(take, truth, canon, info, sk)


def slice_take(et: EvalTake, start: int, stop: int) -> EvalTake:
    """Frames ``[start, stop)`` of an :class:`EvalTake` (for time-block folds)."""
    from sparsemocap.model import Take

    t = et.take
    s = slice(start, stop)
    take = Take(f"{t.name}[{start}:{stop}]", t.category, t.fps, t.rotations[s], t.root_translation[s], t.positions[s],
                t.accel[s], t.gyro[s], t.parents)
    return EvalTake(take, et.truth.cut(start, stop), et.canonical[s], {**et.info, "frames": [start, stop]}, et.ref)


def skeleton_to_record(sk: Skeleton) -> dict:
    """JSON-able arrays of a skeleton (stored in model artifacts)."""
    return {"kind": sk.kind, "joint_names": list(sk.joint_names), "parents": sk.parents.tolist(),
            "offsets": sk.offsets.tolist(), "tips": sk.tips.tolist(), "rest_axes": sk.rest_axes.tolist(),
            "rotation_orders": list(sk.rotation_orders), "end_site": sk.end_site.tolist()}


def skeleton_from_record(rec: dict) -> Skeleton:
    return Skeleton(rec["joint_names"], rec["parents"], rec["offsets"], kind=rec["kind"], tips=rec.get("tips"),
                    rest_axes=rec.get("rest_axes"), rotation_orders=rec.get("rotation_orders"), end_site=rec.get("end_site"))
