"""One versioned model file: a zip of ``.npy`` arrays plus JSON metadata, never pickle.

Layout::

    meta.json          {"format": "sparsemocap-model", "version": 5, "model": <tree>,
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
version-4 file by its version. 5 adds ``decision_lag`` (ours: decisions one or two
observations late) and ``junction_tau`` (ours and every baseline: the spring
junction); files of versions 1–4 load with both off (0 and None: each decision played
as it is made, the linear junction), and older code refuses a version-5 file by its
version instead of by "params do not match".
"""

from __future__ import annotations

import datetime as _dt
import io
import json
import math
import zipfile
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from . import baselines, category, cluster, graph, hmm, pipeline, reduce
from .clips import Clips

__all__ = ["save_model", "load_model", "ArtifactError", "FORMAT", "VERSION"]

FORMAT = "sparsemocap-model"
VERSION = 5
READABLE_VERSIONS = (1, 2, 3, 4, 5)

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


def _decode(v, arrays, where: str, at: str = "model"):
    """The object encoded by tree entry ``v``; ``where`` is the file, ``at`` the entry's place in the tree."""
    if isinstance(v, list):
        return [_decode(x, arrays, where, f"{at}[{i}]") for i, x in enumerate(v)]
    if not isinstance(v, dict):
        return v
    if "__array__" in v:
        key = v["__array__"]
        if key not in arrays:
            raise ArtifactError(f"{where}: missing array 'arrays/{key}.npy'")
        return arrays[key]
    if "__csr__" in v:
        p = {k: _decode(x, arrays, where, f"{at}.{k}") for k, x in v["__csr__"].items()}
        return sp.csr_matrix((p["data"], p["indices"], p["indptr"]), shape=tuple(v["shape"]))
    if "__clips__" in v:
        return Clips(**{k: _decode(x, arrays, where, f"{at}.{k}") for k, x in v["__clips__"].items()})
    if "__tuple__" in v:
        return tuple(_decode(x, arrays, where, f"{at}[{i}]") for i, x in enumerate(v["__tuple__"]))
    if "__dict__" in v:
        return {k: _decode(x, arrays, where, f"{at}.{k}") for k, x in v["__dict__"].items()}
    if "__estimator__" in v:
        return _decode_estimator(v, arrays, where, at)
    raise ArtifactError(f"{where}: {at}: unrecognised entry with keys {sorted(v)}")


def _decode_estimator(v: dict, arrays, where: str, at: str):
    """An estimator entry: its class, parameters checked by the class's own table, then its fitted state.

    The checks run here, on load, so a damaged file is refused naming the entry
    instead of failing later inside decoding (a bad ``emission``) or with sklearn's
    "not fitted" (an emptied ``state``).
    """
    from sklearn.utils._param_validation import InvalidParameterError

    name = v["__estimator__"]
    if name not in _REGISTRY:
        raise ArtifactError(f"{where}: {at}: unknown estimator class {name!r} (known: {', '.join(sorted(_REGISTRY))})")
    params = _decode(v["params"], arrays, where, f"{at}.params")
    if not isinstance(params, dict):
        raise ArtifactError(f"{where}: {at}.params must be a mapping of {name} parameters, got {type(params).__name__}")
    state = v.get("state")
    if not isinstance(state, dict) or not state:
        got = "an empty mapping" if isinstance(state, dict) else type(state).__name__
        raise ArtifactError(f"{where}: {at}.state must hold the fitted {name} (its attributes ending in '_'), got {got}")
    try:
        est = _REGISTRY[name](**params)
    except TypeError as e:  # a parameter the class does not take
        raise ArtifactError(f"{where}: {at}.params do not match {name} ({e})") from None
    try:
        est._validate_params()  # the estimator's own _parameter_constraints, as fit checks them
    except InvalidParameterError as e:
        raise ArtifactError(f"{where}: {at}.params: {e}") from None
    for a, x in state.items():
        setattr(est, a, _decode(x, arrays, where, f"{at}.{a}"))
    return est


def read_meta(path) -> dict:
    """The metadata of a model file (format, version, provenance), checked.

    Structure and types are checked here (a mapping; ``version`` an int;
    ``provenance`` a mapping whose ``rate`` is a finite positive number), so every
    reader of the provenance can trust it; each refusal names the field and the file.
    """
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
    except IsADirectoryError:
        raise ArtifactError(f"{path}: is a folder, not a model file") from None
    except OSError as e:  # no permission, a device, an I/O error
        raise ArtifactError(f"{path}: cannot read the model file ({e.strerror or e})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ArtifactError(f"{path}: corrupt 'meta.json' ({e})") from None
    _check_meta(meta, path)
    return meta


def _check_meta(meta, path: Path) -> None:
    """Refuse a ``meta.json`` of the wrong shape, naming the field (the tree is checked by ``_decode``)."""
    if not isinstance(meta, dict):
        raise ArtifactError(f"{path}: 'meta.json' must be a JSON object, got a {type(meta).__name__}")
    if meta.get("format") != FORMAT:
        raise ArtifactError(f"{path}: format {meta.get('format')!r}, expected {FORMAT!r}")
    version = meta.get("version")
    # bool is an int subclass and 4.0 == 4: only a JSON integer is a version
    if type(version) is not int or version not in READABLE_VERSIONS:
        *older, newest = (str(v) for v in READABLE_VERSIONS)
        expected = f"{', '.join(older)} or {newest}" if older else newest
        kind = "" if type(version) is int else f" (a {type(version).__name__}, not an integer)"
        raise ArtifactError(f"{path}: model format version {version!r}{kind}, expected {expected} "
                            "(retrain or convert the model)")
    for key in ("model", "provenance"):
        if key not in meta:
            raise ArtifactError(f"{path}: 'meta.json' lacks the '{key}' key")
    if not isinstance(meta["model"], dict):
        raise ArtifactError(f"{path}: 'model' in 'meta.json' must be an encoded model (a JSON object), "
                            f"got a {type(meta['model']).__name__}")
    _check_provenance(meta["provenance"], path)


def _check_provenance(prov, path: Path) -> None:
    """The provenance fields readers rely on: a mapping; ``rate`` (Hz) finite and > 0; ``sites`` valid sites."""
    if not isinstance(prov, dict):
        raise ArtifactError(f"{path}: 'provenance' must be a JSON object, got a {type(prov).__name__}")
    if "rate" in prov:
        rate = prov["rate"]
        if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not math.isfinite(rate) or rate <= 0:
            raise ArtifactError(f"{path}: provenance.rate must be a finite number of Hz > 0, got {rate!r}")
    if prov.get("sites") is not None:
        from sparsemocap.sensors.sites import sites_from_config

        try:
            sites_from_config(prov["sites"])
        except ValueError as e:
            raise ArtifactError(f"{path}: provenance.sites: {e}") from None
    if "skeleton" in prov and not isinstance(prov["skeleton"], dict):
        raise ArtifactError(f"{path}: provenance.skeleton must be a JSON object (a skeleton record), "
                            f"got a {type(prov['skeleton']).__name__}")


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
    except ArtifactError:
        raise
    except (TypeError, KeyError, AttributeError, ValueError, IndexError) as e:  # an entry of the wrong shape
        raise ArtifactError(f"{path}: model entry does not match its class ({type(e).__name__}: {e})") from None
