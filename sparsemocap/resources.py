"""Where the project's own files are: launch files, config files, message definitions.

They live in the top-level folders of a checkout (``launch/``, ``config/``,
``msgs/``) and are installed as the packages ``sparsemocap.launch``,
``sparsemocap.config`` and ``sparsemocap.msgs``; this module finds them either way.
"""

from __future__ import annotations

import importlib
from pathlib import Path

_FOLDERS = {"launch": "sparsemocap.launch", "config": "sparsemocap.config", "msgs": "sparsemocap.msgs"}


def resource_dir(kind: str) -> Path:
    """Return the folder holding the project's ``kind`` files ('launch', 'config' or 'msgs')."""
    if kind not in _FOLDERS:
        raise ValueError(f"unknown resource kind {kind!r}; expected one of {sorted(_FOLDERS)}")
    module = importlib.import_module(_FOLDERS[kind])
    return Path(module.__file__).resolve().parent


def find_resource(kind: str, name: str) -> Path:
    """Resolve ``name`` as a path if it exists, else as a file of the project's ``kind`` folder.

    ``find_resource('launch', 'sim.yaml')`` and ``find_resource('launch', 'sim')`` both find
    the installed ``launch/sim.yaml``.
    """
    path = Path(name)
    if path.exists():
        return path
    folder = resource_dir(kind)
    for candidate in (folder / name, folder / f"{name}.yaml"):
        if candidate.exists():
            return candidate
    known = sorted(p.name for p in folder.glob("*.yaml"))
    raise FileNotFoundError(f"no {kind} file {name!r} here or in {folder} (known: {', '.join(known) or 'none'})")


class OutputError(ValueError):
    """An output path a command cannot write (its message names the path and why)."""


def prepare_output(path, directory: bool = False) -> Path:
    """Make ``path``'s folder (or ``path`` itself with ``directory``) and check it can be written, before any work.

    A verb calls this first, so that a mistyped or read-only output costs nothing
    instead of failing after the training or decoding it was to hold.

    Raises
    ------
    OutputError
        Naming ``path`` and the reason (a file where a folder is needed, a folder
        that cannot be made, a folder where a file cannot be created).
    """
    p = Path(path)
    folder = p if directory else p.parent
    if not directory and p.is_dir():
        raise OutputError(f"{p}: is a folder; give a file name")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        blocker = next(a for a in (folder, *folder.parents) if a.exists())
        raise OutputError(f"{p}: {blocker} is a file, not a folder") from None
    except OSError as e:
        raise OutputError(f"{p}: cannot make the folder {folder}: {e.strerror or e}") from None
    _probe(p, folder)
    return p


def _probe(p: Path, folder: Path) -> None:
    """Create and remove a file in ``folder``: a real write, since ``os.access`` says yes to root everywhere
    (``/proc``, a read-only mount) where the write itself would fail after the work."""
    import os
    import tempfile

    try:
        fd, probe = tempfile.mkstemp(prefix=".sparsemocap-probe-", dir=folder)
    except OSError as e:
        raise OutputError(f"{p}: the folder {folder} is not writable ({e.strerror or e})") from None
    os.close(fd)
    try:
        os.unlink(probe)
    except OSError:  # written but not removable (a sticky folder of another user): writing works, which is the question
        pass
