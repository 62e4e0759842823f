"""``load_motion``: one entry point for AMC (+ASF) and BVH files."""

from __future__ import annotations

import re
from pathlib import Path

from .asf import read_amc, read_asf
from .bvh import read_bvh
from .skeleton import Motion, MotionFormatError

_TRIAL = re.compile(r"^\d+_\d+$")
DEFAULT_FPS = 120.0


class SkeletonNotFoundError(FileNotFoundError):
    """An AMC without its ASF; the advice names how to give one (``asf=...`` or a CLI's ``--asf``)."""

    def __init__(self, amc_path, expected: str, found=(), option: str = "asf=..."):
        self.amc_path, self.expected, self.found, self.option = Path(amc_path), expected, tuple(found), option
        found_text = f" (found {', '.join(found)})" if found else ""
        super().__init__(f"no skeleton for {amc_path}: expected {expected} beside it{found_text}; pass {option}")

    def with_option(self, option: str) -> "SkeletonNotFoundError":
        """The same error advising ``option`` (``--asf`` where a command line is the caller)."""
        return SkeletonNotFoundError(self.amc_path, self.expected, self.found, option)


def find_asf(amc_path) -> Path:
    """The ASF beside an AMC: ``<subject>.asf`` for ``<subject>_<trial>.amc``, else the only ASF there.

    Raises :class:`SkeletonNotFoundError` (a FileNotFoundError) when there is none or several.
    """
    amc_path = Path(amc_path)
    subject = amc_path.stem.split("_")[0]
    cand = amc_path.with_name(f"{subject}.asf")
    if cand.exists():
        return cand
    others = sorted(amc_path.parent.glob("*.asf")) + sorted(amc_path.parent.glob("*.ASF"))
    if len(others) == 1:
        return others[0]
    raise SkeletonNotFoundError(amc_path, cand.name, [p.name for p in others])


def index_fps(amc_path) -> float | None:
    """Frame rate of trial ``<stem>`` from a CMU ``INDEX.txt`` in the AMC's folder or up to two above it."""
    amc_path = Path(amc_path)
    for folder in list(amc_path.resolve().parents)[:3]:
        index = folder / "INDEX.txt"
        if index.exists():
            pat = re.compile(rf"^{re.escape(amc_path.stem)}\s+(\d+(?:\.\d+)?)\s")
            for line in index.read_text(errors="replace").splitlines():
                m = pat.match(line)
                if m:
                    return float(m.group(1))
            return None
    return None


def load_motion(path, asf=None, *, fps: float | None = None, unit: float | None = None) -> Motion:
    """Read a motion file (``.amc`` with its ASF, or ``.bvh``) into a :class:`Motion`.

    Parameters
    ----------
    path : path-like
        An ``.amc`` or ``.bvh`` file, or a CMU trial id such as ``"02_01"`` (found with
        :func:`sparsemocap.motion.data.find_trial`).
    asf : path-like, optional
        Skeleton of an AMC; default ``<subject>.asf`` beside it.
    fps : float, optional
        AMC frame rate (AMC files do not say); default from a CMU ``INDEX.txt`` near the
        file, else 120. BVH files give their own ``Frame Time``.
    unit : float, optional
        Metres per file length unit, overriding the ASF ``:units`` / the BVH detection.

    Raises
    ------
    MotionFormatError
        For malformed files (file, line, what was expected).
    FileNotFoundError
        If the file or its skeleton does not exist.
    """
    p = Path(path)
    if not p.exists() and _TRIAL.match(str(path)):
        from .data import find_trial
        p = find_trial(str(path))
    if not p.exists():
        raise FileNotFoundError(f"no motion file {p}")
    suffix = p.suffix.lower()
    if suffix not in (".amc", ".bvh"):
        raise MotionFormatError(p, None, f"unknown motion file type {p.suffix!r}: expected .amc or .bvh")
    if suffix == ".amc":
        asf = find_asf(p) if asf is None else asf
        skel = _read(read_asf, asf, "skeleton (.asf)", length_unit=unit)
        if fps is None:
            fps = index_fps(p) or DEFAULT_FPS
        return _read(read_amc, p, "motion (.amc)", skel, fps=fps)
    return _read(read_bvh, p, "motion (.bvh)", unit=unit)


def _read(reader, path, what: str, *args, **kwargs):
    """``reader(path, ...)`` with a folder or an unreadable file reported as a bad input naming ``path``.

    The readers open the file themselves; an OSError there (a folder named ``x.bvh``,
    no permission) would otherwise escape every CLI's error handling as a traceback.
    """
    p = Path(path)
    if p.is_dir():
        raise MotionFormatError(p, None, f"is a folder, not a {what} file")
    if not p.exists():
        raise FileNotFoundError(f"no {what} file {p}")
    try:
        return reader(p, *args, **kwargs)
    except OSError as exc:
        raise MotionFormatError(p, None, f"cannot read the {what} file: {exc.strerror or exc}") from None
