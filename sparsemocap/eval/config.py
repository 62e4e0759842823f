"""Evaluation and training configs: YAML with defaults, checked key by key.

An unknown key or a value of the wrong type is an error naming the file, the
line and the key path (``config/eval.yaml:12: motions[2].trian: unknown key``).
"""

from __future__ import annotations

import copy
from pathlib import Path

import yaml

__all__ = ["ConfigError", "load_yaml", "check_keys", "EVAL_DEFAULTS", "TRAIN_DEFAULTS", "load_eval_config",
           "load_train_config", "default_config_path"]

_CONFIG_DIR = Path(__file__).resolve().parents[2] / "config"


class ConfigError(ValueError):
    """A config file that does not follow its schema (message names file, line, key)."""


def default_config_path(name: str) -> Path:
    """``config/<name>`` of the checkout, or of the installed ``sparsemocap.config`` package."""
    p = _CONFIG_DIR / name
    if p.exists():
        return p
    from importlib import resources
    return Path(str(resources.files("sparsemocap.config") / name))


def _lines(node, path=(), out=None):
    out = {} if out is None else out
    if isinstance(node, yaml.MappingNode):
        for k, v in node.value:
            key = path + (k.value,)
            out[key] = k.start_mark.line + 1
            _lines(v, key, out)
    elif isinstance(node, yaml.SequenceNode):
        for i, v in enumerate(node.value):
            out[path + (i,)] = v.start_mark.line + 1
            _lines(v, path + (i,), out)
    return out


def load_yaml(path) -> tuple[dict, dict, str]:
    """``(data, lines, where)``: the mapping in ``path``, the line of every key path, the file name."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except IsADirectoryError:
        raise ConfigError(f"{path}: is a folder, not a config file") from None
    except UnicodeDecodeError as e:  # a binary file (a model, an image) given by mistake
        raise ConfigError(f"{path}: not a text (UTF-8) config file: byte {e.start} cannot be decoded") from None
    except OSError as e:
        raise ConfigError(f"{path}: cannot read the config file: {e.strerror or e}") from None
    try:
        node = yaml.compose(text)
        data = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data, _lines(node) if node is not None else {}, str(path)


def _fmt_path(path) -> str:
    s = ""
    for p in path:
        s += f"[{p}]" if isinstance(p, int) else (f".{p}" if s else str(p))
    return s or "<top>"


def _err(where, lines, path, msg):
    line = lines.get(tuple(path))
    loc = f"{where}:{line}" if line else where
    return ConfigError(f"{loc}: {_fmt_path(path)}: {msg}")


def check_keys(data, schema, where="config", lines=None, path=()):
    """Check ``data`` against ``schema`` and fill in defaults; returns the merged copy.

    ``schema`` is a default value: a dict (keys allowed are its keys; a key
    ``"*"`` allows any key with that sub-schema), a list (``[x]``: a list of
    items checked against ``x``; ``[]``: any list), a type-bearing default
    (int/float/str/bool: the value must have that type; ints count as floats),
    or ``None`` (anything).
    """
    lines = lines or {}
    if isinstance(schema, dict):
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise _err(where, lines, path, f"expected a mapping, got {type(data).__name__} {data!r:.60}")
        out = {}
        if "*" in schema:
            for k, v in data.items():
                out[k] = check_keys(v, schema["*"], where, lines, path + (k,))
            return out
        for k in data:
            if k not in schema:
                raise _err(where, lines, path + (k,), f"unknown key '{k}' (expected one of {', '.join(map(str, schema))})")
        for k, default in schema.items():
            if k in data:
                out[k] = check_keys(data[k], default, where, lines, path + (k,))
            elif isinstance(default, dict):
                out[k] = check_keys({}, default, where, lines, path + (k,))
            elif isinstance(default, list) and default and isinstance(default[0], dict):
                out[k] = []
            else:
                out[k] = copy.deepcopy(default)
        return out
    if isinstance(schema, list):
        if data is None:
            return []
        if not isinstance(data, list):
            raise _err(where, lines, path, f"expected a list, got {type(data).__name__} {data!r:.60}")
        if not schema:
            return list(data)
        return [check_keys(x, schema[0], where, lines, path + (i,)) for i, x in enumerate(data)]
    if schema is None or data is None:
        return data
    if isinstance(schema, bool):
        ok = isinstance(data, bool)
    elif isinstance(schema, int):
        ok = isinstance(data, int) and not isinstance(data, bool)
    elif isinstance(schema, float):
        ok = isinstance(data, (int, float)) and not isinstance(data, bool)
    elif isinstance(schema, str):
        ok = isinstance(data, str)
    else:
        ok = True
    if not ok:
        raise _err(where, lines, path, f"expected {type(schema).__name__}, got {type(data).__name__} {data!r:.60}")
    return float(data) if isinstance(schema, float) else data


_MOTION = {"name": "", "category": None, "train": [], "test": "", "same_trial": False, "params": {"*": None}}

EVAL_DEFAULTS = {
    "seeds": {"train": 1, "test": 2, "validation": 3},
    "rate": 60.0,
    "data_root": None,
    "sites": None,
    "reperformance": {"tempo": [0.85, 1.15], "period_s": [1.5, 4.0], "mounting_jitter_deg": 5.0},
    # see config/eval.yaml and sparsemocap.eval.protocol: scheme per-model | pooled; pool_reference mean-pose |
    # best-baseline | none; single_trial blocks | blocks+reperformance | reperformance; min_category_accuracy
    # None (no gate) or a share in [0, 1]; category_tolerance a share; add_reperformance (bool): the old name
    # of single_trial blocks+reperformance
    "selection": {"scheme": "per-model", "pool_reference": "mean-pose", "single_trial": "blocks", "folds": 3,
                  "metric": "rms_cm", "min_category_accuracy": None, "category_tolerance": 0.0,
                  "add_reperformance": None},
    "methods": {
        "ours": {"params": {"*": None}, "variants": {"*": {"*": None}}},
        # a mapping of parameters (list values: candidates) or a list of such mappings (the union of their grids)
        "knn": None,
        "pca": None,
        "lda": None,
        "polynomial": None,
        "mean-pose": {"*": None},
        "oracle": {"*": None},
    },
    "motions": [_MOTION],
    "mixed": {"name": "mixed", "motions": [], "params": {"*": None}, "variants": {"*": {"*": None}}},
    "trim_start": {"*": 0},
    # low-pass of every take's poses (what the methods retrieve and play), Hz; null: as captured
    "pose_cutoff_hz": None,
    "heading_alignment": "sequence",
    "plots": True,
    "frames": None,
}

TRAIN_DEFAULTS = {
    "name": "model",
    "trials": [],
    "dataset": None,
    "categories": {"*": ""},
    "seed": 1,
    "rate": 60.0,
    "data_root": None,
    "sites": None,
    "methods": ["ours", "knn", "pca", "lda", "polynomial"],
    "model": {"*": None},
    "baselines": {"knn": {"*": None}, "pca": {"*": None}, "lda": {"*": None}, "polynomial": {"*": None}},
    "frames": None,
    "pose_cutoff_hz": None,
}


def _validate_eval(cfg, where, lines):
    if not cfg["motions"]:
        raise _err(where, lines, ("motions",), "at least one motion is needed")
    names = set()
    for i, m in enumerate(cfg["motions"]):
        for key in ("name", "test"):
            if not m[key]:
                raise _err(where, lines, ("motions", i), f"key '{key}' is required")
        if not m["train"]:
            raise _err(where, lines, ("motions", i), "key 'train' must list at least one trial")
        m["train"] = [str(t) for t in m["train"]]
        m["test"] = str(m["test"])
        if m["category"] is None:
            m["category"] = m["name"]
        if m["name"] in names:
            raise _err(where, lines, ("motions", i, "name"), f"duplicate motion name {m['name']!r}")
        names.add(m["name"])
    for i, n in enumerate(cfg["mixed"]["motions"]):
        if n not in names:
            raise _err(where, lines, ("mixed", "motions", i), f"unknown motion {n!r} (motions are: {', '.join(sorted(names))})")
    if cfg["selection"]["folds"] < 2:
        raise _err(where, lines, ("selection", "folds"), f"must be >= 2, got {cfg['selection']['folds']}")
    if cfg["selection"]["metric"] not in ("rms_cm", "rms_heading_free_cm", "mpjpe_cm"):
        raise _err(where, lines, ("selection", "metric"), f"must be rms_cm, rms_heading_free_cm or mpjpe_cm, got {cfg['selection']['metric']!r}")
    _validate_selection(cfg["selection"], where, lines)
    if cfg["heading_alignment"] not in ("sequence", "start", "none"):
        raise _err(where, lines, ("heading_alignment",), f"must be sequence, start or none, got {cfg['heading_alignment']!r}")
    lo, hi = cfg["reperformance"]["tempo"]
    if not 0 < lo <= 1 <= hi:
        raise _err(where, lines, ("reperformance", "tempo"), f"expected [low <= 1, high >= 1] with low > 0, got {[lo, hi]}")
    if not cfg["methods"]["ours"]["variants"]:
        cfg["methods"]["ours"]["variants"] = {"thesis": {}}
    _check_frames(cfg, where, lines)
    _check_pose_cutoff(cfg, where, lines)
    # params (and a motion's params) are one value per key; a list value inside a variant or a baseline grid
    # is a list of candidates (sparsemocap.eval.protocol.candidates)
    _check_model_params(cfg["methods"]["ours"]["params"], where, lines, ("methods", "ours", "params"))
    for name, v in cfg["methods"]["ours"]["variants"].items():
        _check_model_params(v, where, lines, ("methods", "ours", "variants", name), candidates=True)
    for i, m in enumerate(cfg["motions"]):
        _check_model_params(m["params"], where, lines, ("motions", i, "params"))
    _check_model_params(cfg["mixed"]["params"], where, lines, ("mixed", "params"))
    for name, v in cfg["mixed"]["variants"].items():
        _check_model_params(v, where, lines, ("mixed", "variants", name), candidates=True)
    # every candidate of ours as the protocol builds it (params, then a motion's, then the variant's values);
    # a conflict the params have without any variant is blamed on them
    ours = cfg["methods"]["ours"]["params"]
    _check_model_combinations(ours, {}, where, lines, ("methods", "ours", "params"))
    for i, m in enumerate(cfg["motions"]):
        _check_model_combinations({**ours, **m["params"]}, {}, where, lines, ("motions", i, "params"))
        for name, v in cfg["methods"]["ours"]["variants"].items():
            _check_model_combinations({**ours, **m["params"]}, v, where, lines, ("methods", "ours", "variants", name),
                                      f"(with the params of motion {m['name']!r})")
    _check_model_combinations({**ours, **cfg["mixed"]["params"]}, {}, where, lines, ("mixed", "params"))
    for name, v in cfg["mixed"]["variants"].items():
        _check_model_combinations({**ours, **cfg["mixed"]["params"]}, v, where, lines, ("mixed", "variants", name),
                                  "(with the mixed model's params)")
    from .methods import BASELINES
    for name in ("knn", "pca", "lda", "polynomial"):
        spec = cfg["methods"][name]
        spec = {} if spec is None else spec
        grids = spec if isinstance(spec, list) else [spec]
        for i, g in enumerate(grids):
            at = ("methods", name, i) if isinstance(spec, list) else ("methods", name)
            if not isinstance(g, dict):
                raise _err(where, lines, at, f"expected a mapping of {name} parameters (or a list of them), "
                                             f"got {type(g).__name__} {g!r:.60}")
            _check_params(BASELINES[name], name, g, where, lines, at, candidates=True)
        cfg["methods"][name] = spec
    return cfg


def _validate_selection(sel, where, lines):
    from .protocol import POOL_REFERENCES, SCHEMES, SINGLE_TRIAL_FOLDS

    for key, allowed in (("scheme", SCHEMES), ("pool_reference", POOL_REFERENCES), ("single_trial", SINGLE_TRIAL_FOLDS)):
        if not isinstance(sel[key], str) or sel[key] not in allowed:
            raise _err(where, lines, ("selection", key), f"must be one of {', '.join(allowed)}, got {sel[key]!r}")
    gate = sel["min_category_accuracy"]
    if gate is not None and (isinstance(gate, bool) or not isinstance(gate, (int, float)) or not 0 <= gate <= 1):
        raise _err(where, lines, ("selection", "min_category_accuracy"),
                   f"must be null or a share in [0, 1] (0.95 = 95 %), got {gate!r}")
    if gate is not None:
        sel["min_category_accuracy"] = float(gate)
    if not 0 <= sel["category_tolerance"] <= 1:
        raise _err(where, lines, ("selection", "category_tolerance"),
                   f"must be a share in [0, 1] (0.03 = 3 percentage points), got {sel['category_tolerance']!r}")
    old = sel.pop("add_reperformance")
    if old is not None:
        if not isinstance(old, bool):
            raise _err(where, lines, ("selection", "add_reperformance"), f"expected bool, got {type(old).__name__} {old!r}")
        if old and sel["single_trial"] == "reperformance":
            raise _err(where, lines, ("selection", "add_reperformance"),
                       "contradicts single_trial: reperformance; give single_trial only")
        if old:  # the old name of blocks + a re-performance fold
            sel["single_trial"] = "blocks+reperformance"


def _check_params(cls, what, params, where, lines, path, candidates=False):
    """Refuse a parameter ``cls`` does not take, or a value its ``_parameter_constraints`` refuse, naming the key.

    The values are checked as the config loads, by the estimator's own check
    (the one ``fit`` runs first: "The 'n_clusters' parameter of
    ReconstructionModel must be an int in the range [2, inf). Got 'ten'
    instead."), so that a typo is refused at once instead of failing every
    candidate minutes into a run. With ``candidates`` a list value is a list of
    candidates, each checked and named by its index (``threshold[1]``).
    Constraints between parameters (hop < length) are checked on whole candidates by
    :func:`_check_model_combinations`; those that need the data stay in ``fit``.
    """
    from sklearn.utils._param_validation import InvalidParameterError

    known = cls._get_param_names()
    for k, v in params.items():
        if k not in known:
            raise _err(where, lines, path + (k,), f"unknown {what} parameter '{k}' (expected one of {', '.join(known)})")
        many = candidates and isinstance(v, list)
        if many and not v:
            raise _err(where, lines, path + (k,), "an empty list of candidates (give at least one value)")
        for j, x in enumerate(v if many else [v]):
            try:
                cls(**{k: x})._validate_params()  # one parameter set, the others at their (valid) defaults
            except InvalidParameterError as e:
                raise _err(where, lines, path + ((k, j) if many else (k,)), str(e)) from None


def _check_model_params(params, where, lines, path, candidates=False):
    from sparsemocap.model import ReconstructionModel
    _check_params(ReconstructionModel, "model", params, where, lines, path, candidates)


def _check_model_combinations(base: dict, variant: dict, where, lines, path, context: str = ""):
    """Refuse a candidate whose parameters conflict (``ReconstructionModel.check_combinations``), naming it."""
    from sparsemocap.model import ReconstructionModel

    from .methods import param_grid
    for g in param_grid(variant):
        try:
            ReconstructionModel(**{**base, **g}).check_combinations()
        except ValueError as e:
            lists = {k: g[k] for k in variant if isinstance(variant[k], list)}
            prefix = " ".join(x for x in (f"candidate {lists}" if lists else "", context) if x)
            raise _err(where, lines, path, f"{prefix}: {e}" if prefix else str(e)) from None


def _check_frames(cfg, where, lines):
    """``frames``: null (every frame) or a count >= 1 (0 used to mean every frame, silently)."""
    n = cfg["frames"]
    if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 1):
        raise _err(where, lines, ("frames",), f"must be null (every frame) or a number of mocap frames >= 1, got {n!r}")


def _check_pose_cutoff(cfg, where, lines):
    """``pose_cutoff_hz``: null or a cut-off below the Nyquist frequency of the model rate (the poses are
    filtered at that rate)."""
    c = cfg["pose_cutoff_hz"]
    if c is not None and (isinstance(c, bool) or not isinstance(c, (int, float)) or not 0 < c < cfg["rate"] / 2):
        raise _err(where, lines, ("pose_cutoff_hz",),
                   f"must be null (poses as captured) or a cut-off in (0, {cfg['rate'] / 2:g}) Hz (below Nyquist at "
                   f"rate {cfg['rate']:g}), got {c!r}")
    if c is not None:
        cfg["pose_cutoff_hz"] = float(c)


def _check_categories(cfg, where, lines):
    """Every key of a training config's ``categories`` names one of its ``trials`` (else it would be ignored)."""
    for k in cfg["categories"]:
        if k not in cfg["trials"]:
            known = (f"trials are {', '.join(cfg['trials'])}" if cfg["trials"] else
                     "no 'trials' are given: a dataset's takes carry their own categories")
            raise _err(where, lines, ("categories", k), f"names no trial of 'trials' ({known})")


def load_eval_config(path=None, overrides: dict | None = None) -> dict:
    """The evaluation config at ``path`` (default ``config/eval.yaml``), checked, with defaults."""
    path = default_config_path("eval.yaml") if path is None else path
    data, lines, where = load_yaml(path)
    if overrides:
        data = {**data, **overrides}
    cfg = check_keys(data, EVAL_DEFAULTS, where, lines)
    cfg["_source"] = where
    return _validate_eval(cfg, where, lines)


def _beside(config_path, trial: str) -> str:
    """``trial`` as the config means it: a relative file path (a '/' or an .amc/.bvh ending) from the config's folder."""
    p = Path(trial)
    if p.is_absolute() or not ("/" in trial or p.suffix.lower() in (".amc", ".bvh")):
        return trial
    return str(Path(config_path).parent / p)


def load_train_config(path) -> dict:
    """A training config (``config/train.yaml``), checked, with defaults."""
    data, lines, where = load_yaml(path)
    cfg = check_keys(data, TRAIN_DEFAULTS, where, lines)
    if not cfg["trials"] and not cfg["dataset"]:
        raise _err(where, lines, ("trials",), "list at least one trial (or give 'dataset')")
    if cfg["dataset"] and cfg["trials"]:
        raise _err(where, lines, ("dataset",), "give either 'trials' or 'dataset', not both")
    if cfg["dataset"]:
        p = Path(cfg["dataset"])
        cfg["dataset"] = str(p if p.is_absolute() else Path(where).parent / p)
    cfg["trials"] = [str(t) for t in cfg["trials"]]
    _check_categories(cfg, where, lines)
    # a trial given as a file path is relative to the config file, as 'dataset' is (ids are looked up as ever)
    resolved = {t: _beside(where, t) for t in cfg["trials"]}
    cfg["trials"] = [resolved[t] for t in cfg["trials"]]
    cfg["categories"] = {resolved.get(k, k): v for k, v in (cfg["categories"] or {}).items()}
    _check_frames(cfg, where, lines)
    _check_pose_cutoff(cfg, where, lines)
    from .methods import BASELINES, METHOD_NAMES
    if not cfg["methods"]:
        raise _err(where, lines, ("methods",), f"list at least one method (of {', '.join(METHOD_NAMES)})")
    for i, m in enumerate(cfg["methods"]):
        if m not in METHOD_NAMES:
            raise _err(where, lines, ("methods", i), f"unknown method {m!r} (expected one of {', '.join(METHOD_NAMES)})")
        if m in cfg["methods"][:i]:
            raise _err(where, lines, ("methods", i), f"method {m!r} is listed twice")
    _check_model_params(cfg["model"], where, lines, ("model",))
    _check_model_combinations(cfg["model"], {}, where, lines, ("model",))
    for name, params in cfg["baselines"].items():
        _check_params(BASELINES[name], name, params, where, lines, ("baselines", name))
    cfg["_source"] = where
    return cfg
