"""PNG figures of an evaluation (matplotlib, Agg backend, no display needed).

- ``rms_bars.png`` — RMS (eq. 25) per motion and method (the thesis's Fig. 5.2);
- ``distance_grid_<motion>.png`` — normalised end-to-start distances of the clips (Fig. 3.11);
- ``pca_variance_<motion>.png`` — cumulative explained variance of accel and gyro PCA (Figs. 3.6/3.7);
- ``action_graph_<motion>.png`` — the pruned action graph, clips around a circle in take/time order;
- ``error_curve_<motion>.png`` — per-frame RMS of every method over the test take.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

__all__ = ["plot_all", "slug"]

_COLORS = {"ours": "tab:red", "knn": "tab:purple", "pca": "tab:orange", "lda": "tab:pink", "polynomial": "gold",
           "mean-pose": "tab:gray", "oracle": "tab:green"}


def slug(name: str) -> str:
    """File-name form of a motion name ("basketball: 06_14 -> 124_04" → "basketball-06_14-124_04")."""
    return re.sub(r"[^A-Za-z0-9_]+", "-", name).strip("-").lower()


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def rms_bars(results, path):
    plt = _plt()
    methods = ["ours", "knn", "pca", "lda", "polynomial", "mean-pose", "oracle"]
    motions = [m for res in results for m in dict.fromkeys(r.motion for r in res.rows)]
    vals = {(r.motion, r.method): r.rms_cm for res in results for r in res.rows}
    fig, ax = plt.subplots(figsize=(max(8, 1.3 * len(motions)), 4.5))
    w = 0.8 / len(methods)
    x = np.arange(len(motions))
    for i, m in enumerate(methods):
        ax.bar(x + (i - len(methods) / 2 + 0.5) * w, [vals.get((mo, m), np.nan) for mo in motions], w,
               label=m, color=_COLORS.get(m))
    ax.set_xticks(x)
    ax.set_xticklabels(motions, rotation=25, ha="right", fontsize=8)
    ax.set_ylabel("RMS, cm (eq. 25)")
    ax.set_title("Average RMS per motion, held-out test")
    ax.legend(fontsize=7, ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def distance_grid(model, path, title, max_clips: int = 400):
    plt = _plt()
    n = len(model.clips_)
    idx = np.arange(n) if n <= max_clips else np.linspace(0, n - 1, max_clips).astype(int)
    g = model.graph_.grid(model.clips_, idx)
    fig, ax = plt.subplots(figsize=(5.5, 5))
    im = ax.imshow(g, cmap="viridis", vmin=0, vmax=1, interpolation="nearest")
    fig.colorbar(im, ax=ax, label="normalised distance")
    ax.set_xlabel("clip j (start)")
    ax.set_ylabel("clip i (end)")
    ax.set_title(f"Distance grid, {title} (G = {model.threshold})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def pca_variance(model, path, title):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for part in ("accel", "gyro"):
        r = getattr(model.pca_, f"{part}_explained_variance_ratio_")
        k = len(getattr(model.pca_, f"{part}_components_"))
        c = np.cumsum(r)
        ax.plot(np.arange(1, len(c) + 1), c, label=f"{part} ({k} kept)")
    ax.axhline(model.variance, color="k", lw=0.8, ls="--", label=f"{model.variance:g} kept")
    ax.set_xscale("log")
    ax.set_xlabel("components")
    ax.set_ylabel("cumulative explained variance")
    ax.set_title(f"PCA of sensor windows, {title}", fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def action_graph(model, path, title, max_edges: int = 4000):
    """Clips on a circle in take/time order (colour: category), edges as chords (dark: natural successors)."""
    plt = _plt()
    from matplotlib.collections import LineCollection

    g = model.graph_
    clips = model.clips_
    nodes = g.nodes_
    n = len(nodes)
    ang = 2 * np.pi * np.arange(n) / n
    xy = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    d = g.dist_.tocoo()
    succ = g.successor_[d.row] == d.col
    other = np.flatnonzero(~succ)
    if len(other) > max_edges:  # keep the figure readable and fast; say so in the title
        other = np.random.default_rng(0).choice(other, max_edges, replace=False)
    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    ax.add_collection(LineCollection(np.stack([xy[d.row[other]], xy[d.col[other]]], axis=1), colors="tab:blue",
                                     linewidths=0.3, alpha=0.25))
    s = np.flatnonzero(succ)
    ax.add_collection(LineCollection(np.stack([xy[d.row[s]], xy[d.col[s]]], axis=1), colors="0.1", linewidths=1.2))
    cat = clips.category[nodes]
    sc = ax.scatter(xy[:, 0], xy[:, 1], s=10, c=cat, cmap="tab10", vmin=0, vmax=9, zorder=3)
    for ci, name in enumerate(clips.categories):
        ax.scatter([], [], c=[plt.get_cmap("tab10")(ci)], s=10, label=name)
    if len(clips.categories) > 1:
        ax.legend(fontsize=7, loc="lower right")
    del sc
    ax.set_aspect("equal")
    ax.set_xlim(-1.1, 1.1)
    ax.set_ylim(-1.1, 1.1)
    ax.axis("off")
    shown = "" if len(other) == int((~succ).sum()) else f", {len(other)} shown"
    ax.set_title(f"Action graph, {title}: {n} of {g.n_clips_} clips (largest SCC),\n{d.nnz} edges "
                 f"({int(succ.sum())} natural successors, dark{shown}); clips in take/time order around the circle",
                 fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def error_curve(rows, path, title, fps: float = 60.0):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 3.8))
    for r in rows:
        if ":" in r.method or "rms_cm" not in r.per_frame:
            continue
        e = r.per_frame["rms_cm"]
        ax.plot(np.arange(len(e)) / fps, e, label=f"{r.method} ({r.rms_cm:.2f})", color=_COLORS.get(r.method), lw=1)
    ax.set_xlabel("time in the test take, s")
    ax.set_ylabel("RMS per frame, cm")
    ax.set_title(f"Per-frame error, {title}", fontsize=9)
    ax.legend(fontsize=7, ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_all(results, out_dir, fps: float = 60.0) -> list[Path]:
    """Write every figure of ``results`` (list of :class:`~sparsemocap.eval.protocol.MotionResult`) into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "rms_bars.png"]
    rms_bars(results, written[0])
    for res in results:
        s = slug(res.motion)
        if res.model is not None:
            for fn, name in ((distance_grid, "distance_grid"), (pca_variance, "pca_variance"), (action_graph, "action_graph")):
                p = out / f"{name}_{s}.png"
                fn(res.model, p, res.motion)
                written.append(p)
        for motion in dict.fromkeys(r.motion for r in res.rows):
            p = out / f"error_curve_{slug(motion)}.png"
            error_curve([r for r in res.rows if r.motion == motion], p, motion, fps)
            written.append(p)
    return written
