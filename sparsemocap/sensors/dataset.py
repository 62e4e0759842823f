"""Training datasets: mocap frames with aligned sensor data, one file per dataset.

A :class:`TrainingDataset` is a list of :class:`Take` objects. A take is one
stretch of motion at the model rate (60 fps by default): the joint rotations
and root translation of every frame, and what each sensor site measured at
those same frames (calibrated, SI units), plus provenance saying where it all
came from. A take is made either by :func:`synth_dataset` (mocap + virtual
Wii Remotes, ``provenance["method"] == "synth"``) or by the collection state
machine of :mod:`sparsemocap.sensors.collection` (a user imitating the mocap,
``"collected"``); the format is the same either way.

File format (``.npz``, no pickle): arrays ``take<i>.<field>`` for ``rotations``
(F, J, 4), ``root_translation`` (F, 3), ``accel`` (F, W, 3) and ``gyro``
(F, W, 3), and one uint8 array ``__meta__`` holding UTF-8 JSON with
``format`` (:data:`FORMAT`), ``version`` (:data:`VERSION`), the site names,
the model rate and, per take, its name, category, frame count, skeleton
(source reference and joint arrays) and provenance.
:meth:`TrainingDataset.load` checks all of it and says which field of which
take is wrong.

The synthetic signal path (:func:`synth_dataset`), per trial and site: ideal
IMU signals from the mocap at its own rate → a seeded Wii Remote (~100 Hz with
jitter, ±3 g, quantisation, noise, bias and drift) that first lies flat and
still for one rest-calibration window of the live calibrator (warm-up, then
averaging: about 2 s) → counts back to SI with the remote's reported
calibration → gyro bias from that window, subtracted → resampled onto the
model frames → :func:`condition` (:func:`device_path` has the details).

Signal conditioning
-------------------
Sensor samples reach the model through :func:`resample_to_frames` (linear
interpolation of timestamped samples onto the frame clock) and then
:func:`condition` (a *causal* Butterworth low-pass, :data:`DEFAULT_CUTOFF_HZ`,
order :data:`DEFAULT_FILTER_ORDER`, started at rest on the first sample). The
live feature extractor can only filter causally, so training data are filtered
the same way: train and test signals then carry the same small filter lag.
:class:`StreamingLowPass` is the same filter, sample by sample, for live use.
"""

from __future__ import annotations

import hashlib
import json
import shlex
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Mapping, Sequence

import numpy as np
from scipy.signal import butter, sosfilt, sosfilt_zi

log = logging.getLogger(__name__)

#: Value of the ``format`` metadata field of every dataset file.
FORMAT = "sparsemocap.training_dataset"
#: Current file version; files of other versions are refused.
VERSION = 1
#: Default model frame rate, Hz (the thesis's 60 Hz).
DEFAULT_RATE = 60.0
#: Default -3 dB cut-off of the sensor low-pass, Hz.
DEFAULT_CUTOFF_HZ = 10.0
#: Order of the causal Butterworth sensor low-pass.
DEFAULT_FILTER_ORDER = 2

_ARRAY_FIELDS = {"rotations": 4, "root_translation": 3, "accel": 3, "gyro": 3}


class DatasetError(ValueError):
    """A dataset file or take is malformed, of another version, or inconsistent."""


#: Leading bytes of a zip archive (an ``.npz``) and of a single ``.npy`` array.
_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")
_NPY_MAGIC = b"\x93NUMPY"


def _check_npz_magic(path: Path) -> None:
    """Refuse a file that is neither an ``.npz`` nor an ``.npy`` before ``np.load`` sees it.

    ``np.load`` takes any other file for a pickle and answers with advice to pass
    ``allow_pickle``, which is wrong for a dataset: it is simply not a dataset file.
    """
    with open(path, "rb") as f:
        head = f.read(6)
    if not head.startswith(_ZIP_MAGIC) and head != _NPY_MAGIC:
        what = "it is empty" if not head else f"it is not a zip archive (starts with {head!r})"
        raise DatasetError(f"{path}: not a sparsemocap dataset file (.npz): {what}")


# --------------------------------------------------------------------------- signal path


def resample_to_frames(times: np.ndarray, values: np.ndarray, frame_times: np.ndarray) -> np.ndarray:
    """Linearly interpolate timestamped samples onto frame times.

    Parameters
    ----------
    times : ndarray of shape (n_samples,), s
        Sample stamps, non-decreasing (jittered stamps are fine).
    values : ndarray of shape (n_samples, ...)
        Samples, any unit.
    frame_times : ndarray of shape (n_frames,), s
        Where to evaluate. Outside ``[times[0], times[-1]]`` the end samples are held.

    Returns
    -------
    ndarray of shape (n_frames, ...)
    """
    times = np.asarray(times, dtype=float)
    values = np.asarray(values, dtype=float)
    frame_times = np.asarray(frame_times, dtype=float)
    if times.ndim != 1 or values.shape[:1] != times.shape:
        raise ValueError(f"times must be (n,) and values (n, ...); got {times.shape} and {values.shape}")
    if times.size == 0:
        raise ValueError("no samples to resample")
    if np.any(np.diff(times) < 0):
        raise ValueError("sample times must be non-decreasing")
    flat = values.reshape(len(times), -1)
    out = np.empty((len(frame_times), flat.shape[1]))
    for c in range(flat.shape[1]):
        out[:, c] = np.interp(frame_times, times, flat[:, c])
    return out.reshape((len(frame_times),) + values.shape[1:])


def lowpass_sos(rate: float, cutoff_hz: float = DEFAULT_CUTOFF_HZ, order: int = DEFAULT_FILTER_ORDER) -> np.ndarray:
    """Second-order sections of the causal sensor low-pass at ``rate`` Hz."""
    nyq = 0.5 * rate
    if not 0.0 < cutoff_hz < nyq:
        raise ValueError(f"cutoff_hz must be in (0, {nyq:g}) (Nyquist at rate={rate:g} Hz); got {cutoff_hz!r}")
    return butter(order, cutoff_hz / nyq, output="sos")


def condition(values: np.ndarray, rate: float, cutoff_hz: float | None = DEFAULT_CUTOFF_HZ, order: int = DEFAULT_FILTER_ORDER) -> np.ndarray:
    """Causal Butterworth low-pass along axis 0, started in steady state on the first sample.

    Parameters
    ----------
    values : ndarray of shape (n_frames, ...)
        Sensor samples at ``rate`` (m/s² or rad/s).
    rate : float
        Frame rate, Hz.
    cutoff_hz : float or None, default=DEFAULT_CUTOFF_HZ
        -3 dB frequency, Hz; ``None`` returns a copy.
    order : int, default=DEFAULT_FILTER_ORDER

    Returns
    -------
    ndarray, same shape as ``values``.
    """
    values = np.asarray(values, dtype=float)
    if cutoff_hz is None or len(values) == 0:
        return values.copy()
    sos = lowpass_sos(rate, cutoff_hz, order)
    zi = sosfilt_zi(sos)  # (n_sections, 2): steady state for a unit input
    zi = zi.reshape(zi.shape + (1,) * (values.ndim - 1)) * values[0][None, None]
    out, _ = sosfilt(sos, values, axis=0, zi=zi)
    return out


class StreamingLowPass:
    """The filter of :func:`condition`, one sample at a time (for the live path).

    ``StreamingLowPass(rate).step(x)`` over the rows of ``x`` gives exactly
    ``condition(x, rate)``.
    """

    def __init__(self, rate: float, cutoff_hz: float = DEFAULT_CUTOFF_HZ, order: int = DEFAULT_FILTER_ORDER):
        self.rate = rate
        self.cutoff_hz = cutoff_hz
        self.order = order
        self._sos = lowpass_sos(rate, cutoff_hz, order)
        self._zi = None

    def step(self, x: np.ndarray) -> np.ndarray:
        """Filter one sample ``x`` (any shape); returns the filtered sample."""
        x = np.asarray(x, dtype=float)
        if self._zi is None:
            zi = sosfilt_zi(self._sos)
            self._zi = zi.reshape(zi.shape + (1,) * x.ndim) * x[None, None]
        y, self._zi = sosfilt(self._sos, x[None], axis=0, zi=self._zi)
        return y[0]


# --------------------------------------------------------------------------- takes


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


@dataclass(eq=False)
class Take:
    """One stretch of motion with the sensor data measured along it, at the model rate.

    Attributes
    ----------
    name : str
        Identifier, e.g. the trial id ``"02_01"``.
    category : str
        Motion category (``"walking"``, ``"sword playing"``...).
    fps : float
        Frame rate of every array, Hz.
    rotations : ndarray of shape (n_frames, n_joints, 4)
        Joint rotations (w, x, y, z) in the order of the source motion's joints.
    root_translation : ndarray of shape (n_frames, 3), m
    accel : ndarray of shape (n_frames, n_sites, 3), m/s²
        Calibrated specific force in each sensor's frame (+1 g up at rest).
    gyro : ndarray of shape (n_frames, n_sites, 3), rad/s
        Calibrated angular velocity in each sensor's frame, bias removed.
    sites : tuple of str
        Sensor site names, in the order of axis 1 of ``accel``/``gyro``.
    skeleton : dict
        The skeleton the rotations refer to (:func:`skeleton_record`): its source
        (``path``, ``kind`` "asf"/"bvh", ``sha256``, ``asf`` for AMC, ``mirrored``)
        and its arrays (``joint_names``, ``parents``, ``offsets`` m, ``tips`` m,
        ``rest_axes``, ``rotation_orders``, ``end_site``), so :meth:`load_motion`
        needs no data files.
    provenance : dict
        JSON-able record of how the take was made (``"method"``: ``"synth"`` or
        ``"collected"``, the trial, source path and SHA-256, frame range, sites
        and mountings, device calibration and noise seed, time-warp info).
    """

    name: str
    category: str
    fps: float
    rotations: np.ndarray
    root_translation: np.ndarray
    accel: np.ndarray
    gyro: np.ndarray
    sites: tuple[str, ...]
    skeleton: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)

    def __post_init__(self):
        self.sites = tuple(self.sites)
        for name in _ARRAY_FIELDS:
            setattr(self, name, np.asarray(getattr(self, name), dtype=float))
        self.validate()

    @property
    def n_frames(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def duration(self) -> float:
        """Seconds covered by the frames."""
        return self.n_frames / self.fps

    def validate(self, where: str = "") -> None:
        """Check shapes and values; raises :class:`DatasetError` naming the field."""
        where = where or f"take {self.name!r}"
        f, w = self.rotations.shape[0] if self.rotations.ndim else -1, len(self.sites)
        want = {
            "rotations": (f, None, 4),
            "root_translation": (f, 3),
            "accel": (f, w, 3),
            "gyro": (f, w, 3),
        }
        for name, shape in want.items():
            got = getattr(self, name).shape
            if len(got) != len(shape) or any(s is not None and s != g for s, g in zip(shape, got)):
                pretty = "(" + ", ".join("J" if s is None else str(s) for s in shape) + ")"
                raise DatasetError(f"{where}: field '{name}' must have shape {pretty}; got {got}")
            if not np.all(np.isfinite(getattr(self, name))):
                raise DatasetError(f"{where}: field '{name}' contains NaN or infinite values")
        if not (isinstance(self.fps, (int, float)) and self.fps > 0):
            raise DatasetError(f"{where}: field 'fps' must be a positive number; got {self.fps!r}")
        if len(set(self.sites)) != len(self.sites):
            raise DatasetError(f"{where}: field 'sites' has duplicate names: {list(self.sites)}")

    @property
    def parents(self) -> np.ndarray:
        """Parent index of each joint (J,), -1 for the root (from the stored skeleton)."""
        if "parents" in self.skeleton:
            return np.asarray(self.skeleton["parents"], dtype=int)
        return self.load_motion().skeleton.parents

    def positions(self) -> np.ndarray:
        """World joint positions (F, J, 3), m, by forward kinematics of the stored frames."""
        return self.load_motion().fk()[0]

    def load_motion(self):
        """The take's frames as a :class:`sparsemocap.motion.Motion` at ``fps``.

        The skeleton is rebuilt from the arrays stored in ``skeleton`` (so the
        source files are not needed); if those are absent, it is reloaded from
        ``skeleton["path"]``.
        """
        from sparsemocap.motion import Motion, Skeleton, load_motion

        sk = self.skeleton
        if sk.get("joint_names"):
            skel = Skeleton(sk["joint_names"], sk["parents"], sk["offsets"], kind=sk["kind"], tips=sk.get("tips"),
                            rest_axes=sk.get("rest_axes"), rotation_orders=sk.get("rotation_orders"),
                            end_site=sk.get("end_site"))
        elif sk.get("path"):
            skel = load_motion(sk["path"], sk.get("asf")).skeleton
        else:
            raise DatasetError(f"take {self.name!r}: field 'skeleton' has neither joint arrays nor a source path")
        if skel.n_joints != self.rotations.shape[1]:
            raise DatasetError(f"take {self.name!r}: skeleton has {skel.n_joints} joints, rotations have {self.rotations.shape[1]}")
        return Motion(skel, self.root_translation, self.rotations, self.fps, name=self.name,
                      source=sk.get("path"), meta={"take": self.name, "method": self.provenance.get("method")})


# --------------------------------------------------------------------------- dataset


class TrainingDataset:
    """Takes that share sensor sites and frame rate; saved as one ``.npz`` file.

    Parameters
    ----------
    takes : iterable of Take, default=()
    meta : dict, optional
        Free JSON-able information about the whole dataset (e.g. the command that made it).

    Examples
    --------
    >>> ds = synth_dataset(["02_01"], categories="walking", seed=1)   # doctest: +SKIP
    >>> ds.save("train.npz"); TrainingDataset.load("train.npz")      # doctest: +SKIP
    """

    def __init__(self, takes: Iterable[Take] = (), meta: dict | None = None):
        self.takes: list[Take] = []
        self.meta = dict(meta or {})
        for take in takes:
            self.add(take)

    # container ------------------------------------------------------------
    def add(self, take: Take) -> None:
        """Append a take; it must have the sites and frame rate of the others."""
        take.validate()
        if self.takes:
            first = self.takes[0]
            if take.sites != first.sites:
                raise DatasetError(f"take {take.name!r} has sites {list(take.sites)}; the dataset has {list(first.sites)}")
            if take.fps != first.fps:
                raise DatasetError(f"take {take.name!r} is at {take.fps:g} fps; the dataset is at {first.fps:g} fps")
        self.takes.append(take)

    def __len__(self) -> int:
        return len(self.takes)

    def __iter__(self):
        return iter(self.takes)

    def __getitem__(self, i) -> Take:
        return self.takes[i]

    @property
    def sites(self) -> tuple[str, ...]:
        return self.takes[0].sites if self.takes else ()

    @property
    def fps(self) -> float | None:
        return self.takes[0].fps if self.takes else None

    @property
    def categories(self) -> list[str]:
        """Distinct categories in take order."""
        return list(dict.fromkeys(t.category for t in self.takes))

    @property
    def n_frames(self) -> int:
        return sum(t.n_frames for t in self.takes)

    def extend(self, takes: Iterable[Take]) -> None:
        """Append several takes (see :meth:`add`)."""
        for take in takes:
            self.add(take)

    @classmethod
    def concat(cls, datasets: Iterable["TrainingDataset"]) -> "TrainingDataset":
        """One dataset holding the takes of all ``datasets`` (same sites and rate), in order."""
        datasets = list(datasets)
        out = cls(meta={"concat_of": [d.meta for d in datasets]})
        for d in datasets:
            out.extend(d.takes)
        return out

    def by_category(self, category: str) -> "TrainingDataset":
        """The takes of one category, as a new dataset."""
        return TrainingDataset([t for t in self.takes if t.category == category], self.meta)

    def summary(self) -> str:
        """Human-readable description (what ``sparsemocap dataset info`` prints)."""
        lines = [
            f"{FORMAT} v{VERSION}: {len(self)} take(s), {self.n_frames} frames"
            + (f" at {self.fps:g} fps ({self.n_frames / self.fps:.2f} s)" if self.takes else ""),
            f"sites: {', '.join(self.sites) or '-'}",
        ]
        for cat in self.categories:
            sub = [t for t in self.takes if t.category == cat]
            lines.append(f"category {cat!r}: {len(sub)} take(s), {sum(t.n_frames for t in sub)} frames")
        for t in self.takes:
            p = t.provenance
            extra = []
            if "noise_seed" in p:
                extra.append(f"seed {p['noise_seed']}")
            if p.get("source", {}).get("path"):
                extra.append(Path(p["source"]["path"]).name)
            acc = np.linalg.norm(t.accel, axis=-1)
            gyr = np.linalg.norm(t.gyro, axis=-1)
            lines.append(
                f"  {t.name:<16} {t.category:<22} {t.n_frames:6d} frames {t.duration:7.2f} s  "
                f"{p.get('method', '?'):<9} |a| {acc.mean():5.2f} m/s² (max {acc.max():5.1f})  "
                f"|ω| {gyr.mean():5.2f} rad/s  {' '.join(extra)}"
            )
        return "\n".join(lines)

    # I/O --------------------------------------------------------------------
    def save(self, path: str | os.PathLike) -> Path:
        """Write the dataset to ``path`` (``.npz``, compressed, no pickle), atomically."""
        path = Path(path)
        meta = {
            "format": FORMAT,
            "version": VERSION,
            "fps": self.fps,
            "sites": list(self.sites),
            "meta": self.meta,
            "takes": [
                {
                    "name": t.name,
                    "category": t.category,
                    "fps": t.fps,
                    "sites": list(t.sites),
                    "n_frames": t.n_frames,
                    "skeleton": t.skeleton,
                    "provenance": t.provenance,
                }
                for t in self.takes
            ],
        }
        arrays = {"__meta__": np.frombuffer(json.dumps(meta, default=_json_default).encode("utf-8"), dtype=np.uint8)}
        for i, t in enumerate(self.takes):
            for name in _ARRAY_FIELDS:
                arrays[f"take{i}.{name}"] = getattr(t, name)
        tmp = path.with_name(path.name + ".part")
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> "TrainingDataset":
        """Read a file written by :meth:`save`; refuses other formats and versions with a reason."""
        path = Path(path)
        try:
            _check_npz_magic(path)
            npz = np.load(path, allow_pickle=False)
        except FileNotFoundError:
            raise DatasetError(f"{path}: no such dataset file") from None
        except IsADirectoryError:
            raise DatasetError(f"{path}: is a folder, not a sparsemocap dataset (.npz) file") from None
        except DatasetError:
            raise
        except Exception as exc:  # a damaged archive fails in many ways (zip, zlib, npy header parsing)
            raise DatasetError(f"{path}: not a sparsemocap dataset (.npz) file: {type(exc).__name__}: {exc}") from None
        if not isinstance(npz, np.lib.npyio.NpzFile):
            raise DatasetError(f"{path}: not a sparsemocap dataset: expected an .npz archive, got a single array")
        with npz:
            try:
                if "__meta__" not in npz.files:
                    raise DatasetError(f"{path}: not a sparsemocap dataset: no '__meta__' entry (entries: {npz.files[:5]})")
                try:
                    meta = json.loads(npz["__meta__"].tobytes().decode("utf-8"))
                except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                    raise DatasetError(f"{path}: field '__meta__' is not valid UTF-8 JSON: {exc}") from None
                if not isinstance(meta, dict) or meta.get("format") != FORMAT:
                    got = meta.get("format") if isinstance(meta, dict) else type(meta).__name__
                    raise DatasetError(f"{path}: field 'format' must be {FORMAT!r}; got {got!r}")
                version = meta.get("version")
                if version != VERSION:
                    hint = "older" if isinstance(version, int) and version < VERSION else "newer"
                    raise DatasetError(
                        f"{path}: dataset format version {version!r} is {hint} than this program's "
                        f"version {VERSION}; rebuild it (e.g. `sparsemocap dataset synth`)"
                    )
                takes_meta = meta.get("takes")
                if not isinstance(takes_meta, list):
                    raise DatasetError(f"{path}: field 'takes' must be a list; got {type(takes_meta).__name__}")
                takes = []
                for i, tm in enumerate(takes_meta):
                    where = f"{path}: take {i}"
                    if not isinstance(tm, dict):
                        raise DatasetError(f"{where}: expected an object with name, category, fps, sites; got {tm!r:.60}")
                    for key, typ in (("name", str), ("category", str), ("fps", (int, float)), ("sites", list)):
                        if not isinstance(tm.get(key), typ):
                            raise DatasetError(f"{where}: field '{key}' missing or of wrong type (got {tm.get(key)!r})")
                    arrays = {}
                    for name in _ARRAY_FIELDS:
                        key = f"take{i}.{name}"
                        if key not in npz.files:
                            raise DatasetError(f"{where} ({tm['name']!r}): array '{key}' is missing")
                        arrays[name] = npz[key]
                    take = Take.__new__(Take)
                    take.name, take.category, take.fps = tm["name"], tm["category"], float(tm["fps"])
                    take.sites = tuple(tm["sites"])
                    take.skeleton = dict(tm.get("skeleton") or {})
                    take.provenance = dict(tm.get("provenance") or {})
                    for name, arr in arrays.items():
                        setattr(take, name, np.asarray(arr, dtype=float))
                    take.validate(where=f"{where} ({tm['name']!r})")
                    if "n_frames" in tm and tm["n_frames"] != take.n_frames:
                        raise DatasetError(f"{where} ({tm['name']!r}): field 'n_frames' says {tm['n_frames']}, arrays have {take.n_frames}")
                    takes.append(take)
            except DatasetError:
                raise
            except Exception as exc:  # damaged member: zip CRC, zlib, npy header, ...
                raise DatasetError(f"{path}: corrupt dataset file: {type(exc).__name__}: {exc}") from None
        try:
            return cls(takes, meta.get("meta"))
        except DatasetError as exc:
            raise DatasetError(f"{path}: {exc}") from None


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON-serialisable: {type(o).__name__}")


# --------------------------------------------------------------------------- synth


#: Categories of the thesis's trials (from the shared data README), used when none is given.
THESIS_CATEGORIES = {
    "02_01": "walking", "02_02": "walking",
    "02_03": "running", "09_06": "running",
    "02_07": "sword playing", "02_08": "sword playing", "02_09": "sword playing",
    "124_04": "basketball free throw",
    "124_01": "baseball pitch", "124_02": "baseball pitch",
}


def skeleton_record(motion, path: Path | None = None) -> dict:
    """JSON-able description of ``motion``'s skeleton: where it came from and its arrays."""
    sk = motion.skeleton
    source = Path(path or motion.source) if (path or motion.source) else None
    rec = {
        "kind": sk.kind,
        "path": str(source) if source else None,
        "sha256": file_sha256(source) if source and source.exists() else None,
        "mirrored": bool(motion.meta.get("mirrored", False)),
        "joint_names": list(sk.joint_names),
        "parents": sk.parents.tolist(),
        "offsets": sk.offsets.tolist(),
        "tips": sk.tips.tolist(),
        "rest_axes": sk.rest_axes.tolist(),
        "rotation_orders": list(sk.rotation_orders),
        "end_site": sk.end_site.tolist(),
    }
    if source is not None and source.suffix.lower() == ".amc":
        from sparsemocap.motion import find_asf

        try:
            asf = find_asf(source)
            rec["asf"] = str(asf)
            rec["asf_sha256"] = file_sha256(asf)
        except FileNotFoundError:
            pass
    return rec


def site_record(site) -> dict:
    """JSON-able description of a sensor site (name, bone, mounting, offset)."""
    mounting = site.mounting if isinstance(site.mounting, str) else [float(v) for v in np.asarray(site.mounting).ravel()]
    return {
        "name": site.name,
        "bone": site.bone if isinstance(site.bone, str) else dict(site.bone),
        "mounting": mounting,
        "offset": None if site.offset is None else [float(v) for v in site.offset],
    }


def calibration_record(cal) -> dict:
    """The factory calibration a remote reports (what the calibrator reads), JSON-able."""
    return {
        "accel_zero_counts": list(cal.accel.zero),
        "accel_one_g_counts": list(cal.accel.one),
        "accel_checksum_ok": bool(cal.accel.checksum_ok),
        "motionplus_block_hex": cal.motionplus.to_bytes().hex(),
    }


def device_path(ideal, site: str, device, *, rest=None, noise_seed: int | None = None):
    """One remote's view of a site, calibrated back to SI as the live calibrator does.

    The remote first lies still and flat (accelerometer +1 g on its Z, no
    rotation) long enough for one rest window of the live calibrator
    (:class:`sparsemocap.sensors.calibration.RestCalibrator`: ``warmup``
    samples discarded, ``window`` averaged, refused if it moved); that mean is
    the gyro bias, subtracted from every later sample (the estimate's noise and
    the later bias drift remain). Counts are converted with the remote's reported
    calibration bytes as judged by
    :func:`sparsemocap.sensors.calibration.device_calibration_from_bytes`
    (documented defaults if they fail their checks), as the calibrator node does.

    Parameters
    ----------
    ideal : SensorSignals
        Ideal signals, times from 0.
    site : str
    device : WiimoteModel
    rest : RestCalibrator, optional
        Its ``warmup``, ``window`` and limits (default: the calibrator's defaults).
    noise_seed : int, optional
        Passed to :meth:`WiimoteModel.sample`.

    Returns
    -------
    times : ndarray of shape (n,), s (device clock, jittered ~100 Hz, from 0)
    accel : ndarray of shape (n, 3), m/s²
    gyro : ndarray of shape (n, 3), rad/s, bias removed
    bias : ndarray of shape (3,), rad/s, the estimate subtracted
    """
    from sparsemocap.sensors.calibration import RestCalibrator, device_calibration_from_bytes, rest_statistics
    from sparsemocap.sensors.imu import G0, SensorSignals
    from sparsemocap.sensors.wiimote import accel_counts_to_si, gyro_counts_to_si

    rest = rest or RestCalibrator()
    one = ideal.select([site])
    # Enough still time for warm-up + window at the device rate, with margin for clock error.
    pre = (rest.warmup + rest.window + 10) / device.params.rate_hz
    rate = max(float(ideal.rate), 1.0)
    n_pre = max(2, int(np.ceil(pre * rate)))
    t_pre = -pre + np.arange(n_pre) * (pre / n_pre)
    flat = np.zeros((n_pre, 1, 3))
    flat[..., 2] = G0
    sig = SensorSignals(np.concatenate([t_pre, one.times]), np.concatenate([flat, one.accel]),
                        np.concatenate([np.zeros((n_pre, 1, 3)), one.gyro]), (site,), one.rate)
    s = device.sample(sig, site, noise_seed=noise_seed)
    cal = device.calibration
    acc_cal, mp_cal, _ = device_calibration_from_bytes(cal.accel.to_eeprom(), cal.motionplus.to_bytes())
    accel = accel_counts_to_si(s.accel_counts, acc_cal)
    gyro = gyro_counts_to_si(s.gyro_counts, s.slow, mp_cal)
    still = np.nonzero(s.times < -1e-3)[0]  # samples of the still remote (not interpolated into the motion)
    win = still[rest.warmup:rest.warmup + rest.window]
    res = rest_statistics(accel[win], gyro[win], s.slow[win], rest.max_gyro_std, rest.max_accel_std)
    if not res.ok or len(win) < rest.window:
        raise RuntimeError(f"site {site!r}: simulated rest calibration failed ({res.reason or f'{len(win)} samples'})")
    keep = s.times >= 0.0
    return s.times[keep], accel[keep], gyro[keep] - res.gyro_bias, res.gyro_bias


#: Ideal specific force above this (m/s², 20 g) is taken as a glitch in the mocap, not motion.
GLITCH_ACCEL = 20 * 9.80665


def _glitch_warnings(ideal, fps: float, first_frame: int, trial: str = "TRIAL") -> list[str]:
    """Say where the ideal signals are implausible (mocap glitches such as the arm swing that starts the
    BVH conversions, after their reference pose). ``first_frame`` is the file's frame number of ``ideal``'s
    frame 0, so the frames named and the advice are in the file's own frame numbers (``motion convert``'s).

    The advice names ``motion convert --start/--stop``, which every caller can use
    (``reconstruct`` has no frame option, and train's ``frames:`` keeps the first N).
    """
    bad = np.linalg.norm(ideal.accel, axis=-1).max(axis=1) > GLITCH_ACCEL
    if not np.any(bad):
        return []
    idx = np.nonzero(bad)[0]
    lo, hi = first_frame + idx[0], first_frame + idx[-1]
    # A glitch in the first half is cut off the start, one in the second half off the end.
    cut = f"--start {hi + 1}" if idx[0] < len(bad) / 2 else f"--stop {lo}"
    return [f"ideal acceleration above {GLITCH_ACCEL / 9.80665:g} g at {len(idx)} source frame(s) "
            f"{lo}-{hi} (a glitch in the mocap?); to leave them out, cut the motion first, e.g. "
            f"`sparsemocap motion convert {shlex.quote(trial)} {cut} -o cut.bvh`, and use cut.bvh"]


def synth_take(
    trial: str,
    *,
    category: str | None = None,
    sites=None,
    rate: float = DEFAULT_RATE,
    seed: int = 0,
    noise: bool = True,
    data_root=None,
    cutoff_hz: float | None = DEFAULT_CUTOFF_HZ,
    device_params=None,
    frames: tuple[int, int] | None = None,
    trajectory_filter: Mapping[str, float | None] | None = None,
    mirror: bool = False,
    motion=None,
) -> Take:
    """One take of :func:`synth_dataset` (same parameters; ``seed`` seeds this take's devices).

    The trial is loaded with :func:`sparsemocap.motion.load_trial`, as the evaluation
    and the live graph load it: a BVH conversion's frame-0 reference pose is dropped,
    so ``frames`` count from the first captured frame. The provenance's
    ``source.frames`` (and the frame numbers of glitch warnings) are the file's own
    frame numbers ``[start, stop)``, for ``motion convert --start/--stop`` and for
    anyone reading the file: for a BVH conversion, one more than the ``frames`` given.
    ``motion`` may be given directly (then ``trial`` only names the take; ``frames``
    cut it; ``source.frames`` come from its ``meta["cut"]``, else ``[0, n_frames]``).
    ``mirror`` uses the left/right mirror image of the motion (take name
    ``<trial>~mirror``); its sites keep their names, so ``left_wrist`` is then on
    the mirrored skeleton's left arm (the original's right arm, reflected).
    """
    import dataclasses

    from sparsemocap.sensors.sites import DEFAULT_SITES, synthesize
    from sparsemocap.sensors.wiimote import WiimoteModel, WiimoteParams

    sites = tuple(DEFAULT_SITES if sites is None else sites)
    if motion is None:
        from sparsemocap.motion.data import load_trial

        # A stop past the end is clamped: "the first N frames" of a shorter trial is all of it.
        motion = load_trial(trial, data_root, frames)  # a BVH conversion's frame-0 reference pose dropped
    elif frames is not None:
        motion = motion.cut(int(frames[0]), min(int(frames[1]), motion.n_frames))
    path = Path(motion.source) if motion.source else None
    name = motion.name or Path(trial).stem
    # In the file's own frame numbers (Motion.cut keeps them in meta["cut"]): a BVH conversion's frames
    # after its reference pose start at 1.
    source_frames = [int(v) for v in motion.meta.get("cut", (0, motion.n_frames))]
    if mirror:
        motion = motion.mirror()
    # At the mocap rate: the device interpolates it at its own sample times.
    ideal = synthesize(motion, sites, **dict(trajectory_filter or {}))
    warnings = _glitch_warnings(ideal, motion.fps, source_frames[0], str(trial))
    for w in warnings:
        log.warning("%s: %s", name, w)
    model = motion.resample(rate)
    frame_times = np.arange(model.n_frames) / rate
    site_names = tuple(s.name for s in sites)
    accel = np.empty((model.n_frames, len(sites), 3))
    gyro = np.empty_like(accel)
    devices = []
    if noise:
        params = device_params if isinstance(device_params, WiimoteParams) else WiimoteParams.from_dict(
            dict(device_params or {}), where="device_params")
        dev_seeds = np.random.SeedSequence(seed).generate_state(len(sites))
        for w, site in enumerate(site_names):
            device = WiimoteModel(params, seed=int(dev_seeds[w]))
            t, a, g, bias = device_path(ideal, site, device)
            accel[:, w] = resample_to_frames(t, a, frame_times)
            gyro[:, w] = resample_to_frames(t, g, frame_times)
            devices.append({"site": site, "device_seed": int(dev_seeds[w]), "calibration": calibration_record(device.calibration),
                            "gyro_bias_estimate_rad_s": bias.tolist()})
    else:
        accel[:] = resample_to_frames(ideal.times, ideal.accel, frame_times)
        gyro[:] = resample_to_frames(ideal.times, ideal.gyro, frame_times)
    accel = condition(accel, rate, cutoff_hz)
    gyro = condition(gyro, rate, cutoff_hz)
    provenance = {
        "method": "synth",
        "trial": name,
        "mirrored": bool(mirror),
        "source": {"path": str(path) if path else None, "sha256": file_sha256(path) if path and path.exists() else None,
                   "fps": motion.fps, "frames": source_frames},
        "sites": [site_record(s) for s in sites],
        "noise": bool(noise),
        "noise_seed": int(seed),
        "devices": devices,
        "device_params": dataclasses.asdict(params) if noise else None,
        "synthesis": {k: v for k, v in ideal.meta.items() if k != "motion"},
        "filter": {"kind": "butterworth-causal", "order": DEFAULT_FILTER_ORDER, "cutoff_hz": cutoff_hz},
        "time_warp": None,
        "warnings": warnings,
    }
    return Take(f"{name}~mirror" if mirror else name, category or THESIS_CATEGORIES.get(name, "unknown"), float(rate), model.rotations,
                model.root_translation, accel, gyro, site_names, skeleton_record(motion, path), provenance)


ProgressFn = Callable[[int, int, str], None]


def synth_dataset(
    trials: Sequence[str],
    *,
    categories: str | Mapping[str, str] | None = None,
    sites=None,
    rate: float = DEFAULT_RATE,
    seed: int = 0,
    noise: bool = True,
    data_root: str | os.PathLike | None = None,
    cutoff_hz: float | None = DEFAULT_CUTOFF_HZ,
    device_params=None,
    frames: tuple[int, int] | None = None,
    trajectory_filter: Mapping[str, float | None] | None = None,
    mirror: bool = False,
    progress: ProgressFn | None = None,
) -> TrainingDataset:
    """Build a training dataset from mocap trials and virtual Wii Remotes.

    Each trial goes through the signal path of the live pipeline: ideal sensor
    signals from the mocap (:func:`sparsemocap.sensors.sites.synthesize`), a
    seeded Wii Remote per site (100 Hz with timing jitter, saturation,
    quantisation, noise, bias; :class:`sparsemocap.sensors.wiimote.WiimoteModel`),
    back to SI with that device's calibration as the calibrator does, gyro bias
    estimated from a simulated rest period and subtracted (leaving its residual
    error), resampled onto the mocap frames at ``rate`` and low-passed by
    :func:`condition`.

    Parameters
    ----------
    trials : sequence of str
        Trial ids (``"02_01"``) or motion file paths.
    categories : str or mapping, optional
        One category for all trials, or trial → category; unknown ones become ``"unknown"``.
    sites : sequence of sites, optional
        Sensor sites; default the sensors module's ``DEFAULT_SITES``.
    rate : float, default=60
        Model frame rate, Hz.
    seed : int, default=0
        Seeds every device (per trial and site, derived with ``numpy.random.SeedSequence``).
    noise : bool, default=True
        False skips the device model: ideal signals, resampled and filtered only.
    data_root : path, optional
        Where the CMU data lives (default: the motion package's setting).
    cutoff_hz : float or None, default=DEFAULT_CUTOFF_HZ
        Low-pass of :func:`condition`; ``None`` disables it.
    device_params : WiimoteParams or mapping, optional
        Wii Remote model parameters (default: its documented defaults).
    frames : (int, int), optional
        Keep only frames ``[a, b)`` of each trial (short tests, excerpts), counted from
        its first captured frame (a BVH conversion's frame-0 reference pose is dropped
        first; see :func:`synth_take`); a stop past the end is clamped.
    trajectory_filter : mapping, optional
        ``position_cutoff_hz`` / ``orientation_cutoff_hz`` of the IMU synthesis
        (default: the sensors module's), e.g. ``load_sensor_config()["filter"]``.
    mirror : bool, default=False
        Also add each trial's left/right mirror image (take ``<trial>~mirror``,
        its own device seeds): twice the data.
    progress : callable (done, total, message), optional

    Returns
    -------
    TrainingDataset
    """
    takes = []
    variants = (False, True) if mirror else (False,)
    total = len(trials) * len(variants)
    for i, trial in enumerate(trials):
        category = categories if isinstance(categories, str) else (categories or {}).get(trial)
        for v, mirrored in enumerate(variants):
            k = i * len(variants) + v
            if progress:
                progress(k, total, f"{trial}{' (mirrored)' if mirrored else ''}: synthesising")
            take = synth_take(
                trial,
                category=category,
                sites=sites,
                rate=rate,
                # Trial i's devices are seeded by child i of `seed` (as SeedSequence.spawn would), its
                # mirror image's by a grandchild, so adding mirrors leaves the other takes unchanged.
                seed=int(np.random.SeedSequence(seed, spawn_key=(i, 1) if mirrored else (i,)).generate_state(1)[0]),
                noise=noise,
                data_root=data_root,
                cutoff_hz=cutoff_hz,
                device_params=device_params,
                frames=frames,
                trajectory_filter=trajectory_filter,
                mirror=mirrored,
            )
            takes.append(take)
            if progress:
                progress(k + 1, total, f"{take.name}: {take.n_frames} frames")
    return TrainingDataset(takes, {"made_by": "synth_dataset", "seed": seed, "rate": rate, "noise": noise, "mirror": mirror})
