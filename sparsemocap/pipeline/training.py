"""Train (or reuse from a cache) the models the live graph loads: ours and the four baselines.

:func:`train_methods_file` is ``sparsemocap train`` behind a cache (the demo's
model); :func:`train_models` writes one artifact per method from the public
library alone (``synth_dataset``, the estimators of :mod:`sparsemocap.model`,
``save_model``), which the live-graph tests and benchmarks load one by one.
Artifacts are cached by a hash of everything that determines them.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np

__all__ = ["to_model_take", "train_models", "default_cache", "METHODS"]

#: Baseline method name → estimator class name in :mod:`sparsemocap.model`.
METHODS = {"knn": "KNNBaseline", "pca": "PCABaseline", "lda": "LDABaseline", "polynomial": "PolynomialBaseline"}


def default_cache() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "sparsemocap" / "models"


def to_model_take(take):
    """A :class:`sparsemocap.sensors.dataset.Take` as the model's :class:`~sparsemocap.model.Take` (adds FK positions)."""
    from sparsemocap.model import Take

    motion = take.load_motion()
    pos, _ = motion.fk()
    return Take(take.name, take.category, float(take.fps), take.rotations, take.root_translation, pos,
                take.accel, take.gyro, np.asarray(motion.skeleton.parents))


def _key(trials, seed, model_params, methods) -> str:
    from sparsemocap import __version__
    from sparsemocap.model.artifact import VERSION

    # the artifact format is in the key: a cache written by an older model code is not reused
    blob = json.dumps({"trials": list(trials), "seed": seed, "params": model_params, "methods": list(methods),
                       "version": __version__, "format": VERSION}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def train_models(trials=("02_01",), *, seed: int = 1, methods=tuple(METHODS), model_params: dict | None = None,
                 cache: Path | None = None, data_root=None, log=None) -> dict[str, Path]:
    """Artifacts for ours (key ``"ours"``) and each baseline, trained on ``trials`` with device seed ``seed``.

    Returns
    -------
    dict of str to Path
        ``{"ours": .../ours.smc, "knn": .../knn.smc, ...}``; reused when already in ``cache``.
    """
    from sparsemocap import model as M
    from sparsemocap.sensors.dataset import synth_dataset

    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    model_params = dict(model_params or {})
    folder = Path(cache or default_cache()) / _key(trials, seed, model_params, methods)
    paths = {"ours": folder / "ours.smc", **{m: folder / f"{m}.smc" for m in methods}}
    if all(p.exists() for p in paths.values()):
        log(f"reusing trained models in {folder}")
        return paths
    folder.mkdir(parents=True, exist_ok=True)
    log(f"training on {', '.join(trials)} (virtual Wii Remotes, seed {seed}) -> {folder}")
    ds = synth_dataset(list(trials), seed=seed, data_root=data_root,
                       progress=lambda k, n, msg: log(f"  [{k}/{n}] {msg}"))
    takes = [to_model_take(t) for t in ds]
    prov = {"trials": list(trials), "seed": seed, "made_by": "sparsemocap.pipeline.training"}
    ours = M.ReconstructionModel(**model_params).fit(takes)
    M.save_model(paths["ours"], ours, prov)
    log(f"  ours: {len(ours.clips_)} clips, {ours.hmm_.n_states_} states")
    common = {k: model_params[k] for k in M.SHARED_PARAMS if k in model_params}
    for m in methods:
        est = getattr(M, METHODS[m])(**common).fit(takes)
        M.save_model(paths[m], est, prov)
        log(f"  {m}: fitted")
    return paths


def _inputs(trials) -> dict:
    """What else a trained model depends on: each trial's file (path, size, time) and the sensor model's text."""
    from sparsemocap.motion.data import find_trial
    from sparsemocap.resources import find_resource

    files = {}
    for t in trials:
        p = find_trial(t).resolve()
        st = p.stat()
        files[t] = [str(p), st.st_size, st.st_mtime_ns]
    return {"trial_files": files, "sensors": find_resource("config", "sensors.yaml").read_text()}


def train_methods_file(trials=("02_01",), *, seed: int = 1, config=None, cache: Path | None = None,
                       log=None, retrain: bool = False) -> Path:
    """One methods file as ``sparsemocap train CONFIG -o FILE`` writes it (ours + the four baselines), cached.

    ``config`` defaults to the project's ``config/train.yaml``; its ``trials`` and
    ``seed`` are replaced by the arguments. The cache key covers the config file's
    text, the trials and the files they were read from (another data root is
    another key), the sensor model (``config/sensors.yaml``), the seed and the
    library version; code edited in place is not in it: ``retrain`` trains anew.
    """
    from sparsemocap import __version__
    from sparsemocap.eval.cli import train_models as fit_methods
    from sparsemocap.eval.config import load_train_config
    from sparsemocap.model import save_model
    from sparsemocap.resources import find_resource

    log = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    config = Path(config) if config else find_resource("config", "train.yaml")
    text = config.read_text()
    from sparsemocap.model.artifact import VERSION

    key = hashlib.sha256(json.dumps({"config": text, "trials": list(trials), "seed": seed, **_inputs(trials),
                                     "version": __version__, "format": VERSION}).encode()).hexdigest()[:16]
    path = Path(cache or default_cache()) / f"methods-{key}.smc"
    if path.exists() and not retrain:
        log(f"reusing trained models {path}")
        return path
    cfg = load_train_config(config)
    cfg["trials"], cfg["seed"], cfg["categories"] = list(trials), seed, {}
    log(f"training ours + KNN, PCA, LDA, polynomial on {', '.join(trials)} (virtual Wii Remotes, seed {seed}; "
        f"{config})")
    methods, prov = fit_methods(cfg, lambda msg: log("  " + msg))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".partial")
    save_model(tmp, methods, provenance=prov)
    tmp.replace(path)
    return path
