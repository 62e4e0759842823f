"""The compared methods behind one interface: fit on takes, reconstruct canonical poses.

``ours`` is :class:`sparsemocap.model.ReconstructionModel`; ``knn``, ``pca``,
``lda`` and ``polynomial`` are the thesis's §4 baselines; ``mean-pose`` and
``oracle`` are reference rows computed from the training poses directly:

- ``mean-pose``: the mean root-relative canonical pose of all training frames,
  shown at every frame (what no sensor information gives);
- ``oracle``: per test frame, the training frame whose pose (placed on the test
  body, heading ignored) is nearest to the ground truth in root-relative
  canonical positions, turned to the test frame's heading — the floor of pure
  retrieval from this training set (it looks at the answer, heading included).
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from sparsemocap.model import KNNBaseline, LDABaseline, PCABaseline, PolynomialBaseline, ReconstructionModel
from sparsemocap.motion import Motion, canonical_indices, quat
from sparsemocap.motion.retarget import pose_on_skeleton

__all__ = ["BASELINES", "METHOD_NAMES", "REFERENCE_ROWS", "make_method", "param_grid", "reconstruct_canonical",
           "ReconstructionRun", "mean_pose", "oracle_pose", "CategoryRecorder"]

BASELINES = {"knn": KNNBaseline, "pca": PCABaseline, "lda": LDABaseline, "polynomial": PolynomialBaseline}
METHOD_NAMES = ["ours", "knn", "pca", "lda", "polynomial"]
REFERENCE_ROWS = ["mean-pose", "oracle"]


def param_grid(params: dict) -> list[dict]:
    """Every combination of a parameter mapping whose list values are candidates.

    >>> param_grid({"k": [1, 5], "length": 10})
    [{'k': 1, 'length': 10}, {'k': 5, 'length': 10}]
    """
    keys = list(params)
    values = [v if isinstance(v, list) else [v] for v in params.values()]
    return [dict(zip(keys, combo)) for combo in itertools.product(*values)] or [{}]


def make_method(name: str, params: dict, n_clips: int | None = None):
    """An unfitted estimator for method ``name`` with ``params``.

    ``n_clusters`` is capped at ``n_clips`` (small cross-validation folds can
    have fewer clips than clusters).
    """
    params = dict(params)
    if n_clips is not None and name in ("ours", "lda"):
        params["n_clusters"] = int(min(params.get("n_clusters", 10), max(2, n_clips)))
    if name == "ours":
        return ReconstructionModel.from_config(params, where="methods.ours")
    try:
        cls = BASELINES[name]
    except KeyError:
        raise ValueError(f"unknown method {name!r}; expected one of {', '.join(METHOD_NAMES)}") from None
    known = cls._get_param_names()
    for k in params:
        if k not in known:
            raise ValueError(f"methods.{name}: unknown parameter '{k}' (expected one of {', '.join(known)})")
    return cls(**params)


def n_clips_of(takes, length: int = 10, hop: int | None = None) -> int:
    """How many clips of ``length`` frames every ``hop`` frames (default ``length // 2``) the takes hold.

    The configs' values are checked when they load (:mod:`sparsemocap.eval.config`);
    a bad pair from code is refused with the estimators' range, not a ZeroDivisionError.
    """
    hop = length // 2 if hop is None else hop
    if not (isinstance(length, int) and length >= 2 and isinstance(hop, int) and hop >= 1):
        raise ValueError(f"clips need an int length >= 2 and an int hop >= 1, got length={length!r}, hop={hop!r}")
    return int(sum(max(0, (t.n_frames - length) // hop + 1) for t in takes))


class CategoryRecorder:
    """Wraps a decoder of ``ours``: records the category of the best path's played state per observation.

    The played state is the best path's current one, or with ``decision_lag`` its state that many steps back
    on a later observation's best path (``ReconstructionDecoder.last_played``): one entry per observation, in order.
    """

    def __init__(self, decoder, state_category):
        self.decoder = decoder
        self.state_category = np.asarray(state_category)
        self.categories: list[int] = []

    def reset(self):
        self.categories = []
        self.decoder.reset()

    def push(self, window, prefix=False):
        return self._record(self.decoder.push(window, prefix=prefix))

    def flush(self):
        return self._record(self.decoder.flush())

    def _record(self, frames):
        self.categories.extend(int(self.state_category[p.states[0]]) for p in self.decoder.last_played)
        return frames

    def hold(self, n_frames=None):
        return self.decoder.hold(n_frames)


class ReconstructionRun:
    """Result of one method on one test take."""

    def __init__(self, canonical, seconds, categories=None, rotations=None, root=None):
        self.canonical = canonical
        self.seconds = seconds
        self.categories = categories
        self.rotations = rotations
        self.root = root


def reconstruct_canonical(method, sensors: np.ndarray, skeleton, fps: float, record_categories: bool = False) -> ReconstructionRun:
    """Run a fitted method over a recording; canonical positions (F, K, 3) m on ``skeleton``."""
    from sparsemocap.model.pipeline import run_stream

    t0 = time.perf_counter()
    cats = None
    if record_categories and isinstance(method, ReconstructionModel):
        rec = CategoryRecorder(method.decoder(), method.state_category_)
        rot, root = run_stream(rec, sensors, method.length, method.hop_)
        cats = np.asarray(rec.categories)
    else:
        rot, root = method.reconstruct(sensors)
    seconds = time.perf_counter() - t0
    m = Motion(skeleton, root, rot, fps)
    canon = m.fk()[0][:, canonical_indices(skeleton)]
    return ReconstructionRun(canon, seconds, cats, rot, root)


def _local(canon):
    return canon - canon[:, :1]


def mean_pose(train_canonical: list[np.ndarray], n_frames: int) -> np.ndarray:
    """The mean root-relative training pose repeated ``n_frames`` times, (F, K, 3) m (root at 0)."""
    allp = np.concatenate([_local(c) for c in train_canonical])
    return np.repeat(allp.mean(axis=0)[None], n_frames, axis=0)


def _turn(poses, angle):
    """Root-relative poses (N, K, 3) turned about +Y by ``angle`` (N,) rad."""
    q = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.asarray(angle, float))
    return quat.rotate(q[:, None, :], poses)


def oracle_pose(train_canonical: list[np.ndarray], truth: np.ndarray, pose_rest=None, body_rest=None,
                block: int = 2048, groups=None) -> np.ndarray:
    """Per frame of ``truth`` (F, K, 3), the nearest training pose, facing the truth's way (root at 0).

    The sensors carry no heading, so the search ignores it: training and test
    poses are turned to heading 0 (hip line, :func:`~sparsemocap.eval.metrics.heading_from_hips`),
    the nearest root-relative pose is taken, and it is turned to the test
    frame's heading. Training poses are placed on the truth's body once
    (first-frame lengths, rest-pose hub shapes ``pose_rest``/``body_rest``, see
    :func:`~sparsemocap.motion.retarget.pose_on_skeleton`) for the search.

    ``groups``: lists of joint indices (K) searched separately, each group's
    root-relative positions taken from its own nearest training frame (the floor
    of a retrieval that picks each limb group on its own; ``bench/limb_oracle.py``);
    None: the whole pose from one frame, the ``oracle`` row.
    """
    from .metrics import heading_from_hips

    train = np.concatenate([_local(c) for c in train_canonical])  # (N, K, 3)
    placed = pose_on_skeleton(train, truth[0], pose_rest=pose_rest, body_rest=body_rest)
    placed = placed - placed[:, :1]
    placed = _turn(placed, -heading_from_hips(placed))
    local = _local(truth)
    yaw_t = heading_from_hips(local)
    T = _turn(local, -yaw_t).reshape(len(truth), -1)
    K = truth.shape[1]
    out = np.empty((len(truth), K, 3))
    for joints in ([np.arange(K)] if groups is None else [np.asarray(g) for g in groups]):
        cols = (joints[:, None] * 3 + np.arange(3)).ravel()
        X = placed.reshape(len(placed), -1)[:, cols]
        sq = (X**2).sum(1)
        best = np.empty(len(T), dtype=int)
        for a in range(0, len(T), block):
            d2 = sq[None] - 2.0 * T[a : a + block][:, cols] @ X.T
            best[a : a + block] = np.argmin(d2, axis=1)
        chosen = train[best]
        out[:, joints] = _turn(chosen, yaw_t - heading_from_hips(chosen))[:, joints]
    return out
