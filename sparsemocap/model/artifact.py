"""One versioned model file: a zip of ``.npy`` arrays plus JSON metadata, never pickle.

Layout::

    meta.json          {"format": "sparsemocap-model", "version": 4, "model": <tree>,
                        "provenance": {...}, "created": "...", "library": "..."}
    arrays/<key>.npy   every array of the tree, loaded with allow_pickle=False

The tree encodes an estimator as its class name, its ``get_params()`` and its
fitted attributes (names ending in ``_``); arrays, CSR matrices, :class:`Clips`
and nested estimators are encoded recursively. Only the classes in
``_REGISTRY`` can be built on load.

Versions: 2 adds :class:`~sparsemocap.model.category.FeatureCategoryVote` and
the ``"feature"`` emission's state (``ClipHMM.templates_``, ``sigma_``,
``feature_means_``); a version-1 file holds a subset of that and still loads
(parameters it lacks take their defaults). Older code refuses a version-2 file
by its version instead of failing on an unknown class. 3 adds the parameters
``playback`` (ours and the KNN/PCA/LDA baselines) and ``category_source="filter"``
with ``category_dwell``, ``category_scale`` and ``category_confidence``; version-1
and -2 files load with their defaults (clip playback, no filter), and code that
predates them refuses a version-3 file by its version. 4 adds ``transition_jump``
(paths that may leave the action graph) and ``single_path_radius`` (the gated
blend); files of versions 1–3 load with both off (None), and older code refuses a
version-4 file by its version.
"""

from __future__ import annotations

import datetime as _dt
import io
import json
import zipfile
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from . import baselines, category, cluster, graph, hmm, pipeline, reduce
from .clips import Clips

__all__ = ["save_model", "load_model", "ArtifactError", "FORMAT", "VERSION"]

FORMAT = "sparsemocap-model"
VERSION = 4
READABLE_VERSIONS = (1, 2, 3, 4)

_REGISTRY = {
    cls.__name__: cls
    for cls in (
        reduce.SensorPCA, cluster.ClipKMeans, cluster.ClusterLDA, graph.ActionGraph, hmm.ClipHMM,
        category.CategoryDetector, category.FeatureCategoryVote, pipeline.ReconstructionModel, baselines.KNNBaseline,
        baselines.PCABaseline, baselines.LDABaseline, baselines.PolynomialBaseline,
    )
}


class ArtifactError(ValueError):
    """A model file that cannot be loaded: says which file and why."""


class _Encoder:
    def __init__(self):
        self.arrays: dict[str, np.ndarray] = {}

    def array(self, a: np.ndarray, key: str) -> dict:
        a = np.asarray(a)
        if a.dtype == object:
            raise TypeError(f"cannot store object array at {key!r}")
        self.arrays[key] = a
        return {"__array__": key}

    def encode(self, v, key: str):
        if isinstance(v, np.ndarray):
            return self.array(v, key)
        if sp.issparse(v):
            v = sp.csr_matrix(v)
            return {"__csr__": {"data": self.array(v.data, key + ".data"), "indices": self.array(v.indices, key + ".indices"),
                                "indptr": self.array(v.indptr, key + ".indptr")}, "shape": list(v.shape)}
        if isinstance(v, Clips):
            return {"__clips__": {f: self.encode(getattr(v, f), f"{key}.{f}") for f in v.__dataclass_fields__}}
        if type(v).__name__ in _REGISTRY and hasattr(v, "get_params"):
            state = {a: self.encode(x, f"{key}.{a}") for a, x in vars(v).items() if a.endswith("_") and not a.startswith("_")}
            return {"__estimator__": type(v).__name__, "params": self.encode(v.get_params(deep=False), key + ".params"),
                    "state": state}
        if isinstance(v, np.generic):
            return v.item()
        if isinstance(v, tuple):
            return {"__tuple__": [self.encode(x, f"{key}.{i}") for i, x in enumerate(v)]}
        if isinstance(v, list):
            return [self.encode(x, f"{key}.{i}") for i, x in enumerate(v)]
        if isinstance(v, dict):
            if not all(isinstance(k, str) for k in v):
                raise TypeError(f"cannot store dict with non-str keys at {key!r}")
            return {"__dict__": {k: self.encode(x, f"{key}.{k}") for k, x in v.items()}}
        if v is None or isinstance(v, (bool, int, float, str)):
            return v
        raise TypeError(f"cannot store a {type(v).__name__} at {key!r}")


def save_model(path, model, provenance: dict | None = None) -> Path:
    """Write a fitted model (ours or a baseline) to one versioned file.

    Parameters
    ----------
    path : str or Path
    model : ReconstructionModel or a baseline estimator
    provenance : dict, optional
        Free JSON data (config, data source, command); merged with the model's own
        ``provenance_`` when it has one.
    """
    enc = _Encoder()
    tree = enc.encode(model, "model")
    meta = {
        "format": FORMAT,
        "version": VERSION,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "model": tree,
        "provenance": {**(getattr(model, "provenance_", None) or {}), **(provenance or {})},
    }
    path = Path(path)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("meta.json", json.dumps(meta))
        for key, a in enc.arrays.items():
            buf = io.BytesIO()
            np.save(buf, a, allow_pickle=False)
            z.writestr(f"arrays/{key}.npy", buf.getvalue())
    return path


def _decode(v, arrays, where: str):
    if isinstance(v, list):
        return [_decode(x, arrays, where) for x in v]
    if not isinstance(v, dict):
        return v
    if "__array__" in v:
        key = v["__array__"]
        if key not in arrays:
            raise ArtifactError(f"{where}: missing array 'arrays/{key}.npy'")
        return arrays[key]
    if "__csr__" in v:
        p = {k: _decode(x, arrays, where) for k, x in v["__csr__"].items()}
        return sp.csr_matrix((p["data"], p["indices"], p["indptr"]), shape=tuple(v["shape"]))
    if "__clips__" in v:
        return Clips(**{k: _decode(x, arrays, where) for k, x in v["__clips__"].items()})
    if "__tuple__" in v:
        return tuple(_decode(x, arrays, where) for x in v["__tuple__"])
    if "__dict__" in v:
        return {k: _decode(x, arrays, where) for k, x in v["__dict__"].items()}
    if "__estimator__" in v:
        name = v["__estimator__"]
        if name not in _REGISTRY:
            raise ArtifactError(f"{where}: unknown estimator class '{name}' (known: {', '.join(sorted(_REGISTRY))})")
        est = _REGISTRY[name](**_decode(v["params"], arrays, where))
        for a, x in v["state"].items():
            setattr(est, a, _decode(x, arrays, where))
        return est
    raise ArtifactError(f"{where}: unrecognised entry with keys {sorted(v)}")


def read_meta(path) -> dict:
    """The metadata of a model file (format, version, provenance), checked."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as z:
            if "meta.json" not in z.namelist():
                raise ArtifactError(f"{path}: not a sparsemocap model (no 'meta.json' inside)")
            meta = json.loads(z.read("meta.json"))
    except zipfile.BadZipFile as e:
        raise ArtifactError(f"{path}: not a sparsemocap model file (not a zip archive: {e})") from None
    except FileNotFoundError:
        raise ArtifactError(f"{path}: no such model file") from None
    except json.JSONDecodeError as e:
        raise ArtifactError(f"{path}: corrupt 'meta.json' ({e})") from None
    if meta.get("format") != FORMAT:
        raise ArtifactError(f"{path}: format {meta.get('format')!r}, expected {FORMAT!r}")
    if meta.get("version") not in READABLE_VERSIONS:
        *older, newest = (str(v) for v in READABLE_VERSIONS)
        expected = f"{', '.join(older)} or {newest}" if older else newest
        raise ArtifactError(f"{path}: model format version {meta.get('version')!r}, expected {expected} "
                            "(retrain or convert the model)")
    for key in ("model", "provenance"):
        if key not in meta:
            raise ArtifactError(f"{path}: 'meta.json' lacks the '{key}' key")
    return meta


def load_model(path):
    """Load a model written by :func:`save_model`; raises :class:`ArtifactError` saying why it cannot."""
    path = Path(path)
    meta = read_meta(path)
    arrays = {}
    try:
        with zipfile.ZipFile(path) as z:
            for name in z.namelist():
                if name.startswith("arrays/") and name.endswith(".npy"):
                    arrays[name[len("arrays/") : -len(".npy")]] = np.load(io.BytesIO(z.read(name)), allow_pickle=False)
    except (zipfile.BadZipFile, ValueError, OSError) as e:
        raise ArtifactError(f"{path}: corrupt array data ({e})") from None
    try:
        return _decode(meta["model"], arrays, str(path))
    except (TypeError, KeyError) as e:
        raise ArtifactError(f"{path}: model entry does not match its class ({e})") from None
