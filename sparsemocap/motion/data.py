"""Where the CMU motion data are, and how to fetch trials for users who have none.

The data root is, in order of precedence:

1. an explicit path (the ``--data`` flag of the CLI, or ``data_root(explicit)``);
2. the environment variable ``SPARSEMOCAP_DATA``;
3. the key ``data_root`` of ``config/data.yaml`` (relative paths are relative to
   that file's folder; ``null`` means "no setting");
4. ``<checkout>/../shared/data``: the shared folder beside the repository, if it exists;
5. the user cache ``$XDG_CACHE_HOME/sparsemocap/data`` (default
   ``~/.cache/sparsemocap/data``), where ``sparsemocap data fetch`` puts trials, if it exists.

A data root holds ``cmu/<subject>/<subject>_<trial>.amc`` with ``<subject>.asf`` and
``cmu_bvh/<subject>/<trial>.bvh``, the layout of the shared copy.
"""

from __future__ import annotations

import os
import re
import sys
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import yaml

ENV_VAR = "SPARSEMOCAP_DATA"
CMU_BASE_URL = "http://mocap.cs.cmu.edu/subjects"
_CHECKOUT = Path(__file__).resolve().parents[2]
_TRIAL = re.compile(r"^(\d+)_(\d+)$")


class DataNotFoundError(FileNotFoundError):
    """No data root or trial where the settings say; the message lists where it looked."""


class FetchError(OSError):
    """A download failed (network absent, server error); the message says which URL and why."""


def cache_root() -> Path:
    """The user cache folder for fetched trials (it need not exist)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "sparsemocap" / "data"


def _config_file() -> Path | None:
    try:
        from sparsemocap.resources import resource_dir
        path = resource_dir("config") / "data.yaml"
    except Exception:  # config package missing: no config setting
        return None
    return path if path.exists() else None


def _config_root() -> tuple[Path | None, Path | None]:
    path = _config_file()
    if path is None:
        return None, None
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML ({exc})") from None
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: expected a mapping with key 'data_root', got {type(doc).__name__}")
    unknown = set(doc) - {"data_root"}
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {', '.join(sorted(unknown))} (expected only 'data_root')")
    value = doc.get("data_root")
    if value is None:
        return None, path
    if not isinstance(value, str):
        raise ValueError(f"{path}: 'data_root' must be a path string or null, got {value!r}")
    p = Path(os.path.expanduser(value))
    return (p if p.is_absolute() else path.parent / p), path


def _check_folder(p: Path, source: str) -> None:
    """Refuse a data root that is missing or is a file, naming the setting it came from."""
    if p.is_dir():
        return
    what = "is not a folder" if p.exists() else "does not exist"
    raise DataNotFoundError(f"data folder {p} (from {source}) {what}")


def data_root(explicit=None) -> Path:
    """The folder holding the motion data (see the module docstring for the precedence).

    Raises
    ------
    DataNotFoundError
        If the chosen setting names a missing folder, or nothing is found at all.
    """
    if explicit:
        p = Path(explicit).expanduser()
        _check_folder(p, "--data")
        return p
    env = os.environ.get(ENV_VAR)
    if env:
        p = Path(env).expanduser()
        _check_folder(p, f"${ENV_VAR}")
        return p
    cfg, cfg_path = _config_root()
    if cfg is not None:
        _check_folder(cfg, f"data_root in {cfg_path}")
        return cfg
    shared = _CHECKOUT.parent / "shared" / "data"
    if shared.is_dir():
        return shared
    cache = cache_root()
    if cache.is_dir():
        return cache
    raise DataNotFoundError(
        f"no motion data found: set --data, ${ENV_VAR} or data_root in config/data.yaml; "
        f"looked in {shared} and {cache}. Download trials with 'sparsemocap data fetch 02_01'.")


def looks_like_path(text: str) -> bool:
    """Whether ``text`` names a file rather than a trial id (a folder separator or a motion suffix)."""
    return "/" in text or os.sep in text or text.lower().endswith((".amc", ".bvh", ".asf"))


def _subject(trial: str) -> str:
    """The subject of trial id ``'02_01'``; a string that is no trial id is refused by what it looks like."""
    trial = str(trial)
    m = _TRIAL.match(trial)
    if m:
        return m.group(1)
    if looks_like_path(trial):  # a file path in a config or on the command line: say the file is missing
        raise DataNotFoundError(f"no such file: {trial}")
    raise ValueError(f"trial id must look like '02_01' (subject_trial), got {trial!r}")


def trial_paths(trial: str, root) -> list[Path]:
    """Where trial ``'02_01'`` would be under ``root``: the AMC, then the BVH.

    Raises :class:`DataNotFoundError` ("no such file") for a string that looks like a
    path, ValueError for anything else that is not a trial id.
    """
    subject = _subject(trial)
    root = Path(root)
    return [root / "cmu" / subject / f"{trial}.amc", root / "cmu_bvh" / subject / f"{trial}.bvh"]


def find_trial(trial: str, root=None) -> Path:
    """Path of CMU trial ``trial`` (e.g. ``'02_01'``): its AMC if present, else its BVH.

    Looks in ``data_root(root)``, then in the fetch cache.
    """
    _subject(trial)  # a missing file is reported as such before any data root is looked for
    roots = [data_root(root)]
    if root is None and cache_root() not in roots:
        roots.append(cache_root())
    tried = []
    for r in roots:
        for p in trial_paths(trial, r):
            if p.exists():
                return p
            tried.append(str(p))
    raise DataNotFoundError(f"trial {trial} not found (looked for {', '.join(tried)}); "
                            f"download it with 'sparsemocap data fetch {trial}'")


def trial_path(trial, root=None) -> Path:
    """The motion file of a trial given by path (an existing file, returned as is) or by id (:func:`find_trial`).

    Raises :class:`DataNotFoundError` as :func:`find_trial` does (a trial id that is
    nowhere, or a path that does not exist).
    """
    p = Path(trial)
    return p if p.exists() else find_trial(str(trial), root)


def has_reference_pose(motion) -> bool:
    """Whether frame 0 of ``motion`` is the reference pose of a CMU BVH conversion, not a captured frame.

    The shared BVH conversions (``cmu_bvh/``: ``124_04``, ``06_14``) have one frame
    more than CMU's index: frame 0 has zero root rotation and near-zero joint angles,
    a reference pose the converter added (see the shared data README, section
    "BVH: cmu_bvh/", note "Frames"). It is recognised by a BVH skeleton (CMU-BVH
    joint names: ``skeleton.kind == "bvh"``) whose frame 0 has exactly no root
    rotation, which a captured frame never has; so a BVH cut from such a file
    (``motion convert --start``), or one written from an ASF motion, keeps its frame 0.
    """
    if motion.skeleton.kind != "bvh" or motion.n_frames < 2:
        return False
    return bool(np.allclose(motion.rotations[0, 0], (1.0, 0.0, 0.0, 0.0), rtol=0.0, atol=1e-9))


def load_trial(trial, root=None, frames: tuple[int, int] | None = None):
    """A CMU trial given by id (``"124_04"``, found under ``data_root(root)``) or by file path, as a Motion.

    The one loader of trials for evaluation, training data and the live graph. A BVH
    conversion's frame-0 reference pose (:func:`has_reference_pose`) is dropped: it is
    no captured frame, and playing it would put a jump (a large fake acceleration)
    between it and the first real frame. Frames of the result, and ``frames``, count
    from the first captured frame; ``motion.meta["cut"]`` gives the file's own frame
    numbers ``[start, stop)`` (e.g. ``(1, 727)`` for the whole of ``124_04``).

    Parameters
    ----------
    trial : str or path-like
    root : path-like, optional
        Data root for trial ids (default: see :func:`data_root`).
    frames : (int, int), optional
        Keep only frames ``[start, stop)`` of the result (after the reference pose is
        dropped); a stop past the end is clamped.

    Raises
    ------
    DataNotFoundError
        The trial or file does not exist (a FileNotFoundError, so an OSError).
    ValueError
        A malformed trial id, a malformed file (MotionFormatError) or an empty ``frames`` range.
    """
    from .io import load_motion  # io imports this module (trial ids); imported here to keep the modules acyclic

    m = load_motion(trial_path(trial, root))
    if has_reference_pose(m):
        m = m.cut(1)
    if frames is not None:
        m = m.cut(int(frames[0]), min(int(frames[1]), m.n_frames))
    return m


def _download(url: str, dest: Path, timeout: float, progress) -> None:
    tmp = dest.with_name(dest.name + ".part")
    try:
        with urllib.request.urlopen(url, timeout=timeout) as resp:
            total = int(resp.headers.get("Content-Length") or 0)
            done = 0
            with open(tmp, "wb") as f:
                while True:
                    chunk = resp.read(1 << 16)
                    if not chunk:
                        break
                    f.write(chunk)
                    done += len(chunk)
                    if progress:
                        progress(dest.name, done, total)
            os.replace(tmp, dest)  # never leave a half file under the real name
    except urllib.error.HTTPError as exc:
        tmp.unlink(missing_ok=True)
        raise FetchError(f"cannot download {url}: server answered {exc.code} {exc.reason}") from None
    except (urllib.error.URLError, OSError, TimeoutError) as exc:
        tmp.unlink(missing_ok=True)
        reason = getattr(exc, "reason", exc)
        raise FetchError(f"cannot download {url}: {reason} (is the network reachable? "
                         f"timeout {timeout:g} s)") from None


def _print_progress(name, done, total):
    pct = f" {100 * done / total:5.1f}%" if total else ""
    sys.stderr.write(f"\r  {name}: {done / 1e3:8.1f} kB{pct}")
    sys.stderr.flush()


def _make_folder(folder: Path, dest: Path) -> None:
    """Create ``folder`` under the download folder ``dest``; a file in the way is a :class:`FetchError` naming it."""
    for p in (folder, *folder.parents):
        if p.exists() and not p.is_dir():
            raise FetchError(f"cannot download into {dest}: {p} is a file, not a folder")
        if p == dest:
            break
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FetchError(f"cannot download into {dest}: cannot create {folder} ({exc.strerror or exc})") from None


def fetch_trials(trials, dest=None, base_url: str = CMU_BASE_URL, timeout: float = 5.0,
                 progress=_print_progress) -> list[Path]:
    """Download CMU trials (AMC plus the subject's ASF) into ``dest`` (default the user cache).

    ``<base_url>/<subject>/<subject>_<trial>.amc`` and ``<base_url>/<subject>/<subject>.asf``
    are saved as ``<dest>/cmu/<subject>/...``; files already there are kept.

    Returns the AMC paths. Raises :class:`FetchError` on the first failed download
    (after at most ``timeout`` seconds without an answer).
    """
    dest = cache_root() if dest is None else Path(dest)
    out = []
    for trial in trials:
        m = _TRIAL.match(trial)
        if not m:
            raise ValueError(f"trial id must look like '02_01' (subject_trial), got {trial!r}")
        subject = m.group(1)
        folder = dest / "cmu" / subject
        _make_folder(folder, dest)
        for fname in (f"{subject}.asf", f"{trial}.amc"):
            target = folder / fname
            if target.exists():
                continue
            _download(f"{base_url.rstrip('/')}/{subject}/{fname}", target, timeout, progress)
            if progress:
                sys.stderr.write("\n")
        out.append(folder / f"{trial}.amc")
    return out
