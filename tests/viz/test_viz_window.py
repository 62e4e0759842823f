"""The visualiser's interactive window, as real processes against a real X server (Xvfb).

A test publisher sends a CMU walk (02_02) as ``truth/pose`` and ``pose`` on a private
graph; the visualiser node runs as ``sparsemocap run visualiser`` with ``DISPLAY`` set.
What it shows is read back from the X server's framebuffer (``xserver.XDisplay.grab``),
not from the program, and checked by colour: truth blue in the left lane, ours red in
the right one, both redrawn as the poses move, the HUD changing. Then the user closes
the window, or the node gets SIGTERM or SIGINT: it must exit 0 without a traceback.

Skipped, with how to install it, where there is no Xvfb.
"""

from __future__ import annotations

import os
import queue
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import uuid

import numpy as np
import pytest

from graph.graph_helpers import stop
from pixels import is_blue, is_red
from xserver import XVFB_MISSING, XDisplay, start_xvfb, stop_xvfb

pytestmark = pytest.mark.timeout(120)

W, H = 320, 240
TITLE = "sparsemocap /visualiser"
POSE_HZ = 60.0


# ------------------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def xvfb():
    """A private Xvfb on a display number of its own choosing: (display name, client connection)."""
    if shutil.which("Xvfb") is None:
        pytest.skip(XVFB_MISSING)
    proc, display = start_xvfb(640, 480)
    x = XDisplay(display)
    try:
        yield display, x
    finally:
        x.close()
        stop_xvfb(proc)


@pytest.fixture
def graph():
    """A private graph daemon (IPC socket under the temp folder)."""
    from sparsemocap.graph.daemon import daemon_command, is_running

    address = f"ipc://{tempfile.gettempdir()}/smv-{uuid.uuid4().hex[:10]}"
    env = dict(os.environ, SPARSEMOCAP_GRAPH=address)
    env.pop("SPARSEMOCAP_KEYS", None)
    proc = subprocess.Popen(daemon_command(address), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 15
        while not is_running(address, 0.2):
            assert proc.poll() is None and time.monotonic() < deadline, "graph daemon did not come up"
        yield address
    finally:
        stop(proc, signal.SIGTERM, timeout=20.0)


@pytest.fixture(scope="module")
def walk(shared_data):
    """FK joint positions of CMU 02_02, (F, 31, 3) metres, every other frame (120 -> 60 fps)."""
    from sparsemocap.motion import load_motion

    pos, _ = load_motion(shared_data / "cmu" / "02" / "02_02.amc").fk()
    return pos[::2]


@pytest.fixture(scope="module")
def yaw(walk):
    """Scene yaw (rad) turning the walk towards the camera, as the demo does: the strides then stay in
    their lanes (walking across them, a stride reaches into the neighbour's half of the picture)."""
    from sparsemocap.viz import travel_yaw

    return travel_yaw(walk[:, 0])   # joint 0 is the ASF root


class Visualiser:
    """``sparsemocap run visualiser`` on ``graph`` and ``display``; its output lines are read by a thread."""

    def __init__(self, graph, display, shared_data, yaw, *params):
        env = dict(os.environ, SPARSEMOCAP_GRAPH=graph, PYTHONUNBUFFERED="1", SPARSEMOCAP_DATA=str(shared_data))
        env["DISPLAY"] = display
        for k in ("SPARSEMOCAP_KEYS", "SPARSEMOCAP_OFF_SCREEN", "WAYLAND_DISPLAY",
                  "VTK_DEFAULT_OPENGL_WINDOW"):  # set in this process by earlier off-screen tests
            env.pop(k, None)
        args = ["topics:=[truth/pose, pose]", "trial:=02_02", f"width:={W}", f"height:={H}", "fps:=20.0",
                f"yaw:={yaw!r}", *params]
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "sparsemocap", "run", "visualiser", "--ros-args",
             *[a for p in args for a in ("-p", p)]],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, start_new_session=True)
        self.lines: list[str] = []
        self._q: queue.Queue = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self._q.put(line.rstrip("\n"))
        self._q.put(None)

    def poll_line(self, pattern, spin=None, timeout=60.0):
        """Wait for an output line matching ``pattern``, calling ``spin()`` meanwhile; the match or an error."""
        rx, deadline = re.compile(pattern), time.monotonic() + timeout
        while time.monotonic() < deadline:
            if spin is not None:
                spin()
            try:
                line = self._q.get(timeout=0.01)
            except queue.Empty:
                continue
            if line is None:
                break
            self.lines.append(line)
            if rx.search(line):
                return rx.search(line)
        raise AssertionError(f"no line matching {pattern!r}; output:\n" + "\n".join(self.lines))

    def wait(self, timeout=30.0) -> int:
        try:
            code = self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            code = None
        while True:
            try:
                line = self._q.get(timeout=5)
            except queue.Empty:
                break
            if line is None:
                break
            self.lines.append(line)
        if code is None:
            raise AssertionError(f"the visualiser did not exit within {timeout} s; output:\n" + self.output())
        return code

    def output(self) -> str:
        return "\n".join(self.lines)

    def kill(self):
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()


class PosePublisher:
    """A node publishing the walk as ``truth/pose`` and ``pose`` at 60 Hz of wall time (stamped now)."""

    def __init__(self, graph, walk):
        from sparsemocap.graph.args import NodeOptions
        from sparsemocap.graph.node import Node
        from sparsemocap.pipeline.messages import SkeletonPose

        self.node = Node("_pose_publisher", options=NodeOptions(graph=graph))
        self.pubs = [self.node.create_publisher(SkeletonPose, t, 100) for t in ("truth/pose", "pose")]
        self.cls, self.walk, self.k = SkeletonPose, walk, 0
        self.next_t = time.monotonic()

    def spin(self):
        """Publish the frames that are due, then serve the node briefly."""
        from sparsemocap.pipeline.messages import header

        now = time.monotonic()
        while self.next_t <= now and all(p.get_subscription_count() for p in self.pubs):
            f = self.walk[self.k % len(self.walk)]
            for p, method in zip(self.pubs, ("truth", "hmm")):
                p.publish(self.cls(header=header(time.time_ns(), "world"), method=method, positions=f.ravel(),
                                   clip=self.k, category="walking"))
            self.k += 1
            self.next_t += 1.0 / POSE_HZ
        if self.next_t < now - 0.5:  # the machine stalled: don't burst to catch up
            self.next_t = now
        self.node.spin_once(0.005)

    def spin_for(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.spin()

    def close(self):
        self.node.destroy_node()


def _grab_window(x: XDisplay, window: int) -> np.ndarray:
    gx, gy, gw, gh = x.geometry(window)
    return x.grab()[gy:gy + gh, gx:gx + gw]


def _wait_still(x: XDisplay, window: int, timeout: float = 20.0) -> None:
    """Wait until three grabs of the window 0.2 s apart are identical (nothing new to draw)."""
    deadline, same, last = time.monotonic() + timeout, 0, None
    while same < 2:
        assert time.monotonic() < deadline, "the window kept changing without new poses"
        time.sleep(0.2)
        img = _grab_window(x, window)
        same = same + 1 if last is not None and np.array_equal(img, last) else 0
        last = img


def _assert_lanes(img):
    """Truth (blue) in the left half of the window, ours (red) in the right half, both person-sized."""
    h, w = img.shape[:2]
    body = img[int(0.15 * h):]  # below the legend (whose swatches are red and blue too)
    red, blue = is_red(body), is_blue(body)
    assert red.sum() > 150 and blue.sum() > 150, (red.sum(), blue.sum())
    assert red[:, w // 2:].sum() >= 0.97 * red.sum()
    assert blue[:, : w // 2].sum() >= 0.97 * blue.sum()
    for mask in (red, blue):
        rows, cols = np.nonzero(mask)
        assert rows.max() - rows.min() > 1.5 * (cols.max() - cols.min())  # upright
        assert rows.max() - rows.min() > 0.3 * h


# --------------------------------------------------------------------------------- tests
@pytest.mark.parametrize("close", ["close_button", "q_key"])
def test_window_shows_the_avatars_and_closes_cleanly(xvfb, graph, walk, yaw, shared_data, close):
    display, x = xvfb
    vis = Visualiser(graph, display, shared_data, yaw)
    pub = PosePublisher(graph, walk)
    try:
        vis.poll_line(r"first frame rendered in the window", pub.spin)
        window = x.find_window(TITLE, timeout=10)
        assert window is not None, f"no window titled {TITLE!r} on {display}: {x.windows()}"
        assert x.geometry(window)[2:] == (W, H)
        pub.spin_for(1.0)
        first = _grab_window(x, window)
        pub.spin_for(1.0)  # a second of walking later
        second = _grab_window(x, window)
        for img in (first, second):
            _assert_lanes(img)
        # redrawn as the poses arrive: the avatars moved, and the HUD (clip = frame count) changed
        moved = is_red(first[int(0.15 * H):]) ^ is_red(second[int(0.15 * H):])
        assert moved.sum() > 30
        hud = (slice(0, int(0.2 * H)), slice(0, W // 3))
        assert np.abs(first[hud].astype(int) - second[hud].astype(int)).max() > 60
        assert (first[hud].min(axis=2) > 180).sum() > 20  # light HUD text on the dark background

        # publishing stops; once the picture holds still, the last pose has been drawn
        sent = pub.k
        _wait_still(x, window)
        if close == "close_button":
            x.request_close(window)  # what the window manager sends when the user clicks it
        else:
            x.press_key(window, "q")
        vis.poll_line(r"window closed by the user", timeout=30)
        assert vis.wait(30) == 0, vis.output()
        assert "Traceback" not in vis.output(), vis.output()
        m = re.search(r"rendered (\d+) frame\(s\); poses received: truth (\d+), ours (\d+)", vis.output())
        assert m and int(m.group(1)) >= 10, vis.output()
        # the window never held up the executor: every pose sent was taken in, none dropped
        assert int(m.group(2)) == sent and int(m.group(3)) == sent, (sent, vis.output())
        assert window not in x.windows()  # the window is gone, not left frozen on the screen
    finally:
        vis.kill()
        pub.close()


def test_window_with_video_stops_on_sigterm(xvfb, graph, walk, yaw, shared_data, tmp_path):
    """With a display and a video (as the demo runs): the window shows the frames the MP4 gets; SIGTERM
    (the launcher's stop; SIGINT takes the same handler, tested below) ends the node cleanly, the MP4
    closed and readable, the PNG written."""
    display, x = xvfb
    mp4, png = tmp_path / "w.mp4", tmp_path / "w.png"
    vis = Visualiser(graph, display, shared_data, yaw, f"video:={mp4}", f"png:={png}")
    pub = PosePublisher(graph, walk)
    try:
        vis.poll_line(r"first frame rendered in the window", pub.spin)
        window = x.find_window(TITLE, timeout=10)
        assert window is not None, x.windows()
        pub.spin_for(1.0)
        _assert_lanes(_grab_window(x, window))
        vis.proc.send_signal(signal.SIGTERM)
        assert vis.wait(30) == 0, vis.output()
    finally:
        vis.kill()
        pub.close()
    out = vis.output()
    assert "Traceback" not in out, out
    m = re.search(r"wrote .*w\.mp4 \((\d+) frames\)", out)
    assert m and int(m.group(1)) >= 5, out
    import imageio.v3 as iio

    frames = iio.imread(mp4, index=None)
    assert frames.shape[0] == int(m.group(1)) and frames.shape[1:] == (H, W, 3)
    _assert_lanes(iio.imread(png))  # the same picture as in the window


def test_unreachable_display_falls_back_to_off_screen(graph, walk, yaw, shared_data, tmp_path):
    """DISPLAY names no X server: a warning, then the frames are rendered off-screen (the PNG is written)."""
    png = tmp_path / "f.png"
    vis = Visualiser(graph, f":{900 + os.getpid() % 9000}", shared_data, yaw, f"png:={png}", "off_screen:=false")
    pub = PosePublisher(graph, walk)
    try:
        vis.poll_line(r"could not connect to the X server", pub.spin)
        vis.poll_line(r"first frame rendered$", pub.spin)
        pub.spin_for(0.5)
        vis.proc.send_signal(signal.SIGINT)
        assert vis.wait(30) == 0, vis.output()
    finally:
        vis.kill()
        pub.close()
    assert "Traceback" not in vis.output(), vis.output()
    assert png.exists(), vis.output()
    import imageio.v3 as iio

    _assert_lanes(iio.imread(png))
