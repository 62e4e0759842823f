"""visualiser: any number of SkeletonPose topics as avatars side by side (thesis colours), window or MP4/PNG.

One avatar per topic, in the order given, coloured by method (truth blue, ours red,
KNN purple, PCA orange, LDA pink, polynomial yellow; :mod:`sparsemocap.viz`), with a
legend and a HUD (render fps, end-to-end latency = receive time − sensor stamp of the
newest pose of the first non-truth topic, current clip and category).

Two clocks:

- ``sync: stamp`` (default when writing a video): video frame n shows, per topic, the
  newest pose stamped at or before ``T0 + n / fps`` (T0 = the first stamp seen), and is
  rendered once every topic that has spoken has reached that time (or one of them is
  ``max_lag_s`` of sensor time ahead). The video is then the same whatever the machine's
  speed.
- ``sync: latest``: a timer renders the newest pose of every topic (live window).

Parameters
----------
topics : list of str (or its YAML text / comma-separated), default ["pose"]
names : list of str, default derived ("truth/pose" → truth, "pose" → ours, "knn/pose" → knn)
trial : str, default "02_02"
    Skeleton (parents, joint names) of the poses, from this trial's file.
model : str, default ""
    Or: the skeleton of a model artifact's clips (parents only).
fps : float, default 0.0
    Render rate, frames per second (the video's frame rate); 0 = auto: 60 (the blender's
    pose rate) in a window without a video, 30 otherwise. In the ``latest`` clock a frame
    is drawn only when a pose or the collection state has changed since the last one
    (or every tick while writing a video).
video, png : str, default ""
    Off-screen MP4 and PNG snapshot paths ("" = none).
png_at_s : float, default -1
    Stream time (s after T0) of the PNG; < 0: the last frame rendered.
width, height : int, default 1280, 720
off_screen : str, default "auto"
    "auto" (off-screen when there is no display, or as ``SPARSEMOCAP_OFF_SCREEN=1|0`` says),
    "true", "false". A window that cannot be opened falls back to off-screen, with a warning.
sync : str, default "auto"
    "stamp", "latest", or "auto" (stamp when writing a video).
max_lag_s : float, default 0.5
yaw : float, default 0.0
    Scene rotation about +Y, rad (turn the walk towards the camera).
root_motion : str, default "inplace"
    "inplace" pins every root to its lane (treadmill: methods whose heading and speed
    differ stay side by side), "relative" or "world" (see ``AvatarScene``).
floor : float, default nan
    Floor height, m; nan = the skeleton source's lowest joint (5th percentile over frames).
state_topic : str, default ""
    A collector's ``collect/state`` (std_msgs/String ``STATE|progress|message``): shown as the
    big state label, progress bar and prompt of the training-collection overlay.
exit_idle_s : float, default 0.0
    Finish (flush the video, exit) after this many wall seconds without a pose; 0 = never.

The window (see ``docs/visualiser.md``) is driven from the render timer: each tick draws
(if needed) and then handles the window's pending events without waiting, so poses keep
being received between frames. When the user closes the window (or presses q/e) the node
logs it, closes the video with the frames rendered so far, writes the PNG of the last
frame and exits with status 0; the rest of the graph keeps running.

SIGINT and SIGTERM stop it the same way (render what is left, close the video, exit 0).
Built in the main thread, the node replaces their handlers with ones that only request
the shutdown: the default ones raise KeyboardInterrupt wherever Python happens to be,
which is often inside a VTK callback (a pyvista algorithm during a render) where VTK
prints the exception and drops it, and the process would not stop. A second signal
during the final flush skips the frames not yet rendered.
"""

from __future__ import annotations

import math
import os
import signal
import threading
import time
from collections import deque
from pathlib import Path

import numpy as np

from sparsemocap.graph.node import Node
from sparsemocap.graph.params import ParameterError
from sparsemocap.pipeline.messages import SkeletonPose, stamp_of
from sparsemocap.pipeline.params import names_list

__all__ = ["Visualiser", "default_name"]


def default_name(topic: str) -> str:
    """Method name of a pose topic: ``truth/pose`` → truth, ``pose`` → ours, ``/ns/knn/pose`` → knn."""
    parts = [p for p in topic.split("/") if p]
    if parts and parts[-1] == "pose":
        parts = parts[:-1]
    return parts[-1] if parts else "ours"


class Visualiser(Node):
    def __init__(self, options=None):
        super().__init__("visualiser", options=options)
        # a list, or (from a launch argument) its YAML text or comma-separated names
        topics = names_list(self.declare_parameter("topics", None, "pose topics, one avatar each"), ["pose"])
        names = names_list(self.declare_parameter("names", None, "avatar names (colour keys)"), [])
        trial = self.declare_parameter("trial", "02_02", "trial whose skeleton the poses use")
        model = self.declare_parameter("model", "", "or a model artifact whose skeleton the poses use")
        fps = self.declare_parameter("fps", 0.0, "render rate, frames per second (0: 60 in a window, else 30)")
        video = self.declare_parameter("video", "", "MP4 output path")
        png = self.declare_parameter("png", "", "PNG snapshot path")
        self.png_at_s = self.declare_parameter("png_at_s", -1.0, "stream time of the PNG (<0: last frame)")
        width = self.declare_parameter("width", 1280, "pixels")
        height = self.declare_parameter("height", 720, "pixels")
        off = self.declare_parameter("off_screen", None, "auto, true or false")
        off = "auto" if off is None else str(off).lower()
        sync = self.declare_parameter("sync", "auto", "stamp, latest or auto")
        self.max_lag_ns = int(self.declare_parameter("max_lag_s", 0.5, "sensor-time lag before a topic is skipped") * 1e9)
        yaw = self.declare_parameter("yaw", 0.0, "scene yaw, rad")
        root_motion = self.declare_parameter("root_motion", "inplace", "relative, inplace or world")
        self.floor = self.declare_parameter("floor", float("nan"), "floor height, m (nan: from the first pose)")
        state_topic = self.declare_parameter("state_topic", "", "collector state topic ('' = none)")
        self.exit_idle_s = self.declare_parameter("exit_idle_s", 0.0, "exit after this long without poses (0: never)")
        fqn = self.get_fully_qualified_name()
        if not topics:
            raise ParameterError(f"node '{fqn}': parameter 'topics' is empty; give at least one pose topic")
        if off not in ("auto", "true", "false"):
            raise ParameterError(f"node '{fqn}': parameter 'off_screen' must be auto, true or false. Got {off!r} instead.")
        if sync not in ("auto", "stamp", "latest"):
            raise ParameterError(f"node '{fqn}': parameter 'sync' must be auto, stamp or latest. Got {sync!r} instead.")
        if not fps >= 0:
            raise ParameterError(f"node '{fqn}': parameter 'fps' must be >= 0 (0: auto). Got {fps} instead.")
        if names and len(names) != len(topics):
            raise ParameterError(f"node '{fqn}': parameter 'names' has {len(names)} entries for {len(topics)} topics")
        self.names = names or [default_name(t) for t in topics]
        self.sync = ("stamp" if video else "latest") if sync == "auto" else sync
        self.parents, self.joint_names, floor = self._skeleton(trial, model)
        if not math.isnan(self.floor):
            floor = self.floor

        from sparsemocap.viz import AvatarScene

        try:
            self.scene = AvatarScene((width, height), None if off == "auto" else off == "true", yaw=yaw,
                                     floor=floor, root_motion=root_motion, title=f"sparsemocap {fqn}")
        except ValueError as exc:
            raise ParameterError(f"node '{fqn}': {exc}") from None
        if self.scene.display_error:
            self.get_logger().warning("%s", self.scene.display_error)
        self.window = not self.scene.off_screen
        self.fps = fps or (60.0 if self.window and not video else 30.0)
        for n in self.names:
            self.scene.add_avatar(n, self.parents, joint_names=self.joint_names)
        self.writer = None
        if video:
            from sparsemocap.viz import VideoWriter

            self.writer = VideoWriter(video, self.fps)
        self.png = png
        self.queues = {n: deque() for n in self.names}
        self.received = {n: 0 for n in self.names}
        self.current: dict[str, object] = {}
        self.latency_ms: deque = deque(maxlen=60)
        self.t0_ns: int | None = None
        self.frame = 0
        self.frames_rendered = 0
        self.png_written = False
        self.last_image = None
        self.last_msg_wall = None
        self._dirty = False  # a pose or state arrived since the last frame (latest clock)
        self._finished = False
        self._stop_signals = 0
        self._old_handlers: dict = {}
        self._closed_logged = False
        self._resized_warned = False
        self._render_times: deque = deque(maxlen=30)
        for t, n in zip(topics, self.names):
            self.create_subscription(SkeletonPose, t, lambda msg, n=n: self.on_pose(n, msg), 1000)
        if state_topic:
            from sparsemocap.graph.qos import qos_profile_latched
            from sparsemocap.pipeline.messages import String

            self.create_subscription(String, state_topic, self.on_state, qos_profile_latched)
        self.create_timer(1.0 / self.fps, self.on_timer)
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old_handlers[sig] = signal.getsignal(sig)
                signal.signal(sig, self._on_stop_signal)
        from sparsemocap.pipeline.realtime import settle_gc

        settle_gc()  # the scene and skeleton are never traced by a collection again (no ~100 ms frame drops)
        self.get_logger().info("showing %s (%s clock, %s, %.0f fps)%s",
                               ", ".join(f"{n} <- {t}" for n, t in zip(self.names, topics)), self.sync,
                               "in a window" if self.window else "off-screen", self.fps,
                               f", writing {video}" if video else "")

    def _skeleton(self, trial: str, model: str):
        if model:
            from sparsemocap.model import load_model

            m = load_model(model)
            m = m.get("ours", next(iter(m.values()))) if isinstance(m, dict) else m
            return np.asarray(m.clips_.parents), None, float(np.percentile(m.clips_.positions[..., 1].min(-1), 5))
        from sparsemocap.pipeline.sim import load_trial_parameter

        motion = load_trial_parameter(self, trial)
        floor = float(np.percentile(motion.fk()[0][..., 1].min(-1), 5))  # as render_sequence: robust lowest joint
        return np.asarray(motion.skeleton.parents), list(motion.skeleton.joint_names), floor

    # ---------------------------------------------------------------- input
    def on_pose(self, name: str, msg) -> None:
        now = time.time_ns()
        self.received[name] += 1
        self.last_msg_wall = time.monotonic()
        stamp = stamp_of(msg)
        if name != "truth" and name == self._hud_source():
            self.latency_ms.append((now - stamp) / 1e6)
        if self.t0_ns is None:
            self.t0_ns = stamp
        # rendering happens in the timer, so a callback only files the pose (and its latency stays honest)
        if self.sync == "latest":
            self.current[name] = msg
            self._dirty = True
        else:
            self.queues[name].append((stamp, msg))

    def _on_stop_signal(self, signum, frame) -> None:
        self._stop_signals += 1  # a flag, never an exception (see the module docstring)
        self.request_shutdown()

    def on_state(self, msg) -> None:
        state, _, rest = msg.data.partition("|")
        progress, _, text = rest.partition("|")
        try:
            p = float(progress)
        except ValueError:
            p = None
        self.scene.set_state(state or None, p, text or None)
        self._dirty = True

    def _hud_source(self) -> str:
        return next((n for n in self.names if n != "truth"), self.names[0])

    # ---------------------------------------------------------------- output
    def _advance(self, flush: bool = False) -> None:
        """Render the next video frame if all live topics have reached its time (stamp clock).

        One frame per call (timer tick), so incoming poses are taken in between renders;
        ``flush`` renders every frame left.
        """
        while self.t0_ns is not None:
            if flush and self._stop_signals > 1:
                return  # asked twice to stop: the frames left are skipped
            T = self.t0_ns + int(round(self.frame / self.fps * 1e9))
            newest = [q[-1][0] for q in self.queues.values() if q]
            heard = [n for n in self.names if self.queues[n] or n in self.current]
            if not newest:
                return
            ahead = max(newest)
            ready = all(self.queues[n] and self.queues[n][-1][0] >= T for n in heard)
            if not (ready or ahead - T > self.max_lag_ns or (flush and ahead >= T)):
                return
            for n, q in self.queues.items():
                while q and q[0][0] <= T:
                    self.current[n] = q.popleft()[1]
            self._render(stream_time=(T - self.t0_ns) / 1e9)
            self.frame += 1
            if not flush:
                return

    def _render(self, stream_time: float | None = None) -> None:
        if not self.current or self.scene.closed:
            return
        self._dirty = False
        for n, msg in self.current.items():
            self.scene.update(n, np.asarray(msg.positions, float).reshape(-1, 3))
        src = self.current.get(self._hud_source())
        t = time.perf_counter()
        self._render_times.append(t)
        fps = (len(self._render_times) - 1) / (t - self._render_times[0]) if len(self._render_times) > 1 else 0.0
        info = {"fps": round(fps, 1)}
        if self.latency_ms:
            info["latency_ms"] = round(float(np.median(self.latency_ms)), 1)
        if src is not None:
            info["clip"] = int(src.clip)
            if src.category:
                info["category"] = src.category
            if src.stopped:
                info["stopped"] = "yes"
        self.scene.set_info(info)
        want_image = self.writer is not None or bool(self.png)
        # a window follows the wall clock (smooth camera whatever the rate); a video its own frame clock
        dt = None if self.window and self.sync == "latest" else 1.0 / self.fps
        img = self.scene.render(dt=dt, return_image=want_image)
        if self.window and not self._window_events():
            return
        self.frames_rendered += 1
        if img is not None:
            self._output(img, stream_time)
        if self.frames_rendered == 1:  # after the frame is stored: the PNG exists if the node stops now
            self.get_logger().info("first frame rendered%s", " in the window" if self.window else "")

    def _output(self, img, stream_time: float | None) -> None:
        """The rendered frame to the video, the PNG and ``last_image``."""
        if self.writer is not None:
            h, w = self.scene.window_size[1], self.scene.window_size[0]
            if img.shape[:2] != (h, w) and not self._resized_warned:
                self._resized_warned = True  # the user resized the window; the video keeps its size
                self.get_logger().info("window resized to %dx%d; the video stays %dx%d", img.shape[1],
                                       img.shape[0], w, h)
            from sparsemocap.viz import fit_frame

            self.writer.write(fit_frame(img, h, w))
        self.last_image = img
        if self.png and not self.png_written and self.png_at_s >= 0 and stream_time is not None \
                and stream_time >= self.png_at_s:
            self._write_png(img)

    def _write_png(self, img) -> None:
        import imageio.v3 as iio

        Path(self.png).parent.mkdir(parents=True, exist_ok=True)
        iio.imwrite(self.png, img)
        self.png_written = True
        self.get_logger().info("wrote %s", self.png)

    def _window_events(self) -> bool:
        """Handle the window's pending events; on its closing, finish and stop the node. False once closed."""
        if self.scene.process_events():
            return True
        if not self._closed_logged:
            self._closed_logged = True
            self.get_logger().info("window closed by the user: finishing and exiting")
            self.finish()
            self.request_shutdown()
        return False

    def on_timer(self) -> None:
        if self.sync == "latest":
            if self._dirty or self.writer is not None:
                self._render()
            elif self.window:
                self._window_events()  # nothing new to draw, but stay responsive (expose, mouse, close)
        else:
            self._advance()
            if self.window:
                self._window_events()
        if self.scene.closed:
            return
        if self.exit_idle_s > 0 and self.last_msg_wall is not None \
                and time.monotonic() - self.last_msg_wall > self.exit_idle_s:
            self.finish()
            self.request_shutdown()

    def finish(self) -> None:
        """Render what is left, write the PNG and close the video (idempotent).

        Nothing is left to render once the window has been closed: the video then ends
        with the last frame shown.
        """
        if self._finished:
            return
        self._finished = True
        if self.sync == "stamp" and not self.scene.closed:
            self._advance(flush=True)
        if self.png and not self.png_written and self.last_image is not None:
            self._write_png(self.last_image)
        if self.writer is not None:
            self.writer.close()
            self.get_logger().info("wrote %s (%d frames)", self.writer.path, self.writer.n_frames)
            self.writer = None
        print(f"visualiser: rendered {self.frames_rendered} frame(s); poses received: "
              + ", ".join(f"{n} {k}" for n, k in self.received.items()), flush=True)

    def destroy_node(self) -> None:
        try:
            self.finish()
        except Exception as exc:  # never lose the socket cleanup to a failed flush
            self.get_logger().warning("could not finish the output: %r", exc)
        try:
            self.scene.close()
        except Exception:
            pass
        for sig, handler in self._old_handlers.items():
            try:
                signal.signal(sig, handler)
            except ValueError:  # not the main thread
                pass
        self._old_handlers = {}
        super().destroy_node()
