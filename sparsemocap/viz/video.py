"""Off-screen output: an MP4 writer and a one-call sequence renderer for the demo."""

from __future__ import annotations

import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from . import geometry as geo
from .scene import AvatarScene

__all__ = ["VideoWriter", "fit_frame", "render_sequence"]


def fit_frame(frame: np.ndarray, height: int, width: int) -> np.ndarray:
    """Resample an image to (height, width) by nearest neighbour, the whole picture kept.

    For a window the user has resized while a video of fixed size is written.

    Parameters
    ----------
    frame : ndarray of shape (h, w, channels)
    height, width : int
        Output size, pixels.

    Returns
    -------
    ndarray of shape (height, width, channels), the input itself if already that size.
    """
    frame = np.asarray(frame)
    h, w = frame.shape[:2]
    if (h, w) == (height, width):
        return frame
    rows = np.minimum((np.arange(height) + 0.5) * h / height, h - 1).astype(np.intp)
    cols = np.minimum((np.arange(width) + 0.5) * w / width, w - 1).astype(np.intp)
    return np.ascontiguousarray(frame[rows[:, None], cols[None, :]])


class VideoWriter:
    """Write RGB frames to an H.264 MP4 through imageio-ffmpeg.

    Parameters
    ----------
    path : str or Path
        Output file (parent folders are created).
    fps : float
        Frame rate of the video, frames per second.
    quality : int, default=7
        imageio's 0–10 quality scale.

    Frames must all have the same shape (height, width, 3), uint8; height and
    width should be even (H.264 with yuv420p).
    """

    def __init__(self, path, fps: float, quality: int = 7):
        import imageio.v2 as imageio

        if not fps > 0:
            raise ValueError(f"The 'fps' parameter of VideoWriter must be > 0. Got {fps!r} instead.")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fps = float(fps)
        self.n_frames = 0
        self._shape = None
        # macro_block_size=2: keep the frame size (yuv420p needs only even sides).
        self._writer = imageio.get_writer(
            str(self.path), format="FFMPEG", mode="I", fps=self.fps, codec="libx264",
            quality=quality, pixelformat="yuv420p", macro_block_size=2,
            ffmpeg_log_level="error",
        )

    def write(self, frame: np.ndarray) -> None:
        """Append one frame, ndarray of shape (height, width, 3), uint8."""
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise ValueError(f"VideoWriter({self.path}): a frame must be uint8 of shape (height, width, 3). Got {frame.dtype} {frame.shape} instead.")
        if self._shape is None:
            self._shape = frame.shape
        elif frame.shape != self._shape:
            raise ValueError(f"VideoWriter({self.path}): frame {self.n_frames} has shape {frame.shape}, the first had {self._shape}.")
        self._writer.append_data(frame)
        self.n_frames += 1

    def close(self) -> None:
        """Finish the file."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _progress(i: int, n: int, t0: float, stream) -> None:
    el = time.perf_counter() - t0
    rate = i / el if el > 0 else 0.0
    eta = (n - i) / rate if rate > 0 else float("nan")
    stream.write(f"\rrendering frame {i}/{n} ({100.0 * i / n:5.1f} %, {rate:5.1f} frames/s, eta {eta:5.1f} s)")
    if i == n:
        stream.write("\n")
    stream.flush()


def render_sequence(
    streams: Mapping[str, np.ndarray],
    parents: Mapping[str, np.ndarray] | np.ndarray | Sequence[int],
    fps: float,
    out_mp4,
    out_png=None,
    png_frame: int | None = None,
    info_per_frame: Sequence[Mapping] | None = None,
    *,
    joint_names: Mapping[str, Sequence[str]] | Sequence[str] | None = None,
    labels: Mapping[str, str] | None = None,
    max_fps: float = 60.0,
    window_size: tuple[int, int] = (1280, 720),
    yaw: float | str = "auto",
    floor: float | str = "auto",
    progress: bool = True,
    **scene_kwargs,
) -> dict:
    """Render pose streams side by side to an MP4 (and one PNG frame).

    Parameters
    ----------
    streams : dict of str → ndarray of shape (n_frames, n_joints, 3), metres
        One avatar per entry, lanes left to right in dict order; colour by
        name (`color_for`). Streams may differ in length: a finished stream
        holds its last pose.
    parents : ndarray of shape (n_joints,) or dict of str → ndarray
        The skeleton(s), one for all streams or per stream name.
    fps : float
        Frame rate of the streams, frames per second.
    out_mp4 : str or Path
        Video written here.
    out_png : str or Path, optional
        A snapshot written here too.
    png_frame : int, optional
        Stream frame index of the snapshot; default the middle frame.
    info_per_frame : sequence of dict, optional
        HUD entries per stream frame (same indexing as the streams).
    joint_names : sequence of str or dict of str → sequence, optional
        For the head sphere.
    labels : dict of str → str, optional
        Legend labels per stream; default the names.
    max_fps : float, default=60
        Streams faster than this are decimated by an integer step (CMU raw
        120 fps → 60 fps video); the video plays in real time.
    yaw : float or "auto"
        Scene yaw in radians; "auto" turns the first stream's net travel
        towards the camera (`geometry.travel_yaw`) so walkers stay in their lanes.
    floor : float or "auto"
        Floor height; "auto" uses the lowest joint over all streams' frames
        (5th percentile of the per-frame minima, robust to a stray frame).
    progress : bool, default=True
        Print progress to stderr.
    **scene_kwargs
        Passed to `AvatarScene` (lane_spacing, root_motion, ...).

    Returns
    -------
    summary : dict
        ``frames`` (video frames written), ``video_fps``, ``step``,
        ``seconds`` (wall time), ``render_fps`` (frames/s achieved),
        ``mp4`` and ``png`` (paths or None).
    """
    if not streams:
        raise ValueError("render_sequence: 'streams' is empty; give at least one name → (n_frames, n_joints, 3) array.")
    seqs = {k: np.asarray(v, dtype=float) for k, v in streams.items()}
    for k, v in seqs.items():
        if v.ndim != 3 or v.shape[2] != 3 or v.shape[0] < 1:
            raise ValueError(f"render_sequence: stream {k!r} must have shape (n_frames, n_joints, 3). Got {v.shape} instead.")
    par = parents if isinstance(parents, Mapping) else {k: parents for k in seqs}
    names = joint_names if isinstance(joint_names, Mapping) else {k: joint_names for k in seqs}
    missing = [k for k in seqs if k not in par]
    if missing:
        raise ValueError(f"render_sequence: no parents for stream(s) {missing} (have {list(par)}).")
    if not fps > 0:
        raise ValueError(f"render_sequence: 'fps' must be > 0. Got {fps!r} instead.")

    step = max(1, int(round(fps / max_fps))) if fps > max_fps else 1
    video_fps = fps / step
    n_total = max(len(v) for v in seqs.values())
    frames = list(range(0, n_total, step))
    if png_frame is None:
        png_frame = frames[len(frames) // 2]
    if not 0 <= png_frame < n_total:
        raise ValueError(f"render_sequence: 'png_frame' must be in [0, {n_total}). Got {png_frame} instead.")
    if info_per_frame is not None and len(info_per_frame) < n_total:
        raise ValueError(f"render_sequence: 'info_per_frame' needs one dict per stream frame ({n_total}). Got {len(info_per_frame)} instead.")

    first = next(iter(seqs))
    if yaw == "auto":
        root = int(np.flatnonzero(np.asarray(par[first]) < 0)[0])
        yaw = geo.travel_yaw(seqs[first][:, root])
    if floor == "auto":
        floor = float(min(np.percentile(v[:, :, 1].min(axis=1), 5) for v in seqs.values()))

    t0 = time.perf_counter()
    png_written = None
    scene = AvatarScene(window_size, off_screen=True, yaw=float(yaw), floor=float(floor), **scene_kwargs)
    try:
        for k in seqs:
            scene.add_avatar(k, par[k], label=(labels or {}).get(k), joint_names=names.get(k))
        with VideoWriter(out_mp4, video_fps) as writer:
            for n, f in enumerate(frames):
                for k, v in seqs.items():
                    scene.update(k, v[min(f, len(v) - 1)])
                if info_per_frame is not None:
                    scene.set_info(info_per_frame[f])
                img = scene.render(dt=1.0 / video_fps)
                writer.write(img)
                # The snapshot is the rendered frame nearest to png_frame.
                if out_png is not None and png_written is None and f + step > png_frame:
                    import imageio.v3 as iio

                    Path(out_png).parent.mkdir(parents=True, exist_ok=True)
                    iio.imwrite(out_png, img)
                    png_written = str(out_png)
                if progress and (n % 30 == 29 or n == len(frames) - 1):
                    _progress(n + 1, len(frames), t0, sys.stderr)
            n_written = writer.n_frames
    finally:
        scene.close()
    seconds = time.perf_counter() - t0
    return {
        "frames": n_written, "video_fps": video_fps, "step": step, "seconds": seconds,
        "render_fps": n_written / seconds if seconds > 0 else float("inf"),
        "mp4": str(out_mp4), "png": png_written,
    }
