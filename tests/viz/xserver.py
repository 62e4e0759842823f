"""A private X server for the window tests: Xvfb on a free display, screen grabs and a
"user closes the window" event, all through Xlib by ctypes (no VTK, no extra packages).

The grab reads the X server's own framebuffer (``XGetImage`` on the root window), so
it shows what a person would see on the screen, independently of how the program under
test rendered it.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import select
import shutil
import subprocess
import time

import numpy as np

XVFB_MISSING = ("Xvfb is not installed; the window tests need an X server "
                "(Debian/Ubuntu: `sudo apt-get install -y xvfb`; Fedora: `sudo dnf install xorg-x11-server-Xvfb`)")

_ZPIXMAP = 2
_ALL_PLANES = ctypes.c_ulong(~0 & 0xFFFFFFFFFFFFFFFF)
_CLIENT_MESSAGE = 33
_KEY_PRESS, _KEY_RELEASE = 2, 3
_NO_EVENT_MASK = 0
_KEY_PRESS_MASK, _KEY_RELEASE_MASK = 1 << 0, 1 << 1


class _XImage(ctypes.Structure):
    # the leading fields of Xlib's XImage (X11/Xlib.h), enough to read a ZPixmap
    _fields_ = [("width", ctypes.c_int), ("height", ctypes.c_int), ("xoffset", ctypes.c_int),
                ("format", ctypes.c_int), ("data", ctypes.POINTER(ctypes.c_ubyte)),
                ("byte_order", ctypes.c_int), ("bitmap_unit", ctypes.c_int),
                ("bitmap_bit_order", ctypes.c_int), ("bitmap_pad", ctypes.c_int), ("depth", ctypes.c_int),
                ("bytes_per_line", ctypes.c_int), ("bits_per_pixel", ctypes.c_int),
                ("red_mask", ctypes.c_ulong), ("green_mask", ctypes.c_ulong), ("blue_mask", ctypes.c_ulong)]


class _XClientMessageEvent(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("serial", ctypes.c_ulong), ("send_event", ctypes.c_int),
                ("display", ctypes.c_void_p), ("window", ctypes.c_ulong), ("message_type", ctypes.c_ulong),
                ("format", ctypes.c_int), ("l", ctypes.c_long * 5)]


class _XKeyEvent(ctypes.Structure):
    _fields_ = [("type", ctypes.c_int), ("serial", ctypes.c_ulong), ("send_event", ctypes.c_int),
                ("display", ctypes.c_void_p), ("window", ctypes.c_ulong), ("root", ctypes.c_ulong),
                ("subwindow", ctypes.c_ulong), ("time", ctypes.c_ulong), ("x", ctypes.c_int), ("y", ctypes.c_int),
                ("x_root", ctypes.c_int), ("y_root", ctypes.c_int), ("state", ctypes.c_uint),
                ("keycode", ctypes.c_uint), ("same_screen", ctypes.c_int)]


class _XEvent(ctypes.Union):
    _fields_ = [("xclient", _XClientMessageEvent), ("xkey", _XKeyEvent), ("pad", ctypes.c_long * 24)]


def _xlib():
    path = ctypes.util.find_library("X11")
    if path is None:
        return None
    x = ctypes.CDLL(path)
    x.XOpenDisplay.restype = ctypes.c_void_p
    x.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x.XCloseDisplay.argtypes = [ctypes.c_void_p]
    x.XDefaultRootWindow.restype = ctypes.c_ulong
    x.XDefaultRootWindow.argtypes = [ctypes.c_void_p]
    x.XGetImage.restype = ctypes.POINTER(_XImage)
    x.XGetImage.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_int, ctypes.c_int, ctypes.c_uint,
                            ctypes.c_uint, ctypes.c_ulong, ctypes.c_int]
    x.XFree.argtypes = [ctypes.c_void_p]
    x.XQueryTree.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.POINTER(ctypes.c_ulong),
                             ctypes.POINTER(ctypes.c_ulong), ctypes.POINTER(ctypes.POINTER(ctypes.c_ulong)),
                             ctypes.POINTER(ctypes.c_uint)]
    x.XFetchName.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.POINTER(ctypes.c_char_p)]
    x.XInternAtom.restype = ctypes.c_ulong
    x.XInternAtom.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int]
    x.XSendEvent.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.c_int, ctypes.c_long, ctypes.POINTER(_XEvent)]
    x.XFlush.argtypes = [ctypes.c_void_p]
    x.XStringToKeysym.restype = ctypes.c_ulong
    x.XStringToKeysym.argtypes = [ctypes.c_char_p]
    x.XKeysymToKeycode.restype = ctypes.c_ubyte
    x.XKeysymToKeycode.argtypes = [ctypes.c_void_p, ctypes.c_ulong]
    return x


class XDisplay:
    """A client connection to display ``name`` (e.g. ":99") for grabbing and closing windows."""

    def __init__(self, name: str):
        self._x = _xlib()
        if self._x is None:
            raise RuntimeError("libX11 not found (Debian: apt-get install libx11-6)")
        self._d = self._x.XOpenDisplay(name.encode())
        if not self._d:
            raise RuntimeError(f"cannot open X display {name!r}")
        self.root = self._x.XDefaultRootWindow(self._d)

    def close(self) -> None:
        if self._d:
            self._x.XCloseDisplay(self._d)
            self._d = None

    def grab(self, x: int = 0, y: int = 0, width: int | None = None, height: int | None = None,
             window: int | None = None) -> np.ndarray:
        """Pixels of the screen (or of ``window``): ndarray of shape (height, width, 3), uint8 RGB."""
        if width is None or height is None:
            g = self.geometry(self.root)
            width, height = g[2], g[3]
        img = self._x.XGetImage(self._d, self.root if window is None else window, x, y, width, height,
                                _ALL_PLANES, _ZPIXMAP)
        if not img:
            raise RuntimeError("XGetImage failed")
        try:
            im = img.contents
            if im.bits_per_pixel != 32:
                raise RuntimeError(f"expected a 32-bit TrueColor screen; got {im.bits_per_pixel} bits per pixel")
            raw = np.ctypeslib.as_array(im.data, shape=(im.height * im.bytes_per_line,)).copy()
            words = raw.view("<u4" if im.byte_order == 0 else ">u4").reshape(im.height, -1)[:, : im.width]
            out = np.empty((im.height, im.width, 3), np.uint8)
            for k, mask in enumerate((im.red_mask, im.green_mask, im.blue_mask)):
                shift = (mask & -mask).bit_length() - 1
                out[..., k] = (words & mask) >> shift
            return out
        finally:
            self._x.XFree(img.contents.data)
            self._x.XFree(img)

    def geometry(self, window: int) -> tuple[int, int, int, int]:
        """(x, y, width, height) of a window in its parent."""
        root, xy, wh, bd, depth = ctypes.c_ulong(), [ctypes.c_int() for _ in range(2)], \
            [ctypes.c_uint() for _ in range(2)], ctypes.c_uint(), ctypes.c_uint()
        self._x.XGetGeometry(ctypes.c_void_p(self._d), ctypes.c_ulong(window), ctypes.byref(root),
                             ctypes.byref(xy[0]), ctypes.byref(xy[1]), ctypes.byref(wh[0]), ctypes.byref(wh[1]),
                             ctypes.byref(bd), ctypes.byref(depth))
        return xy[0].value, xy[1].value, wh[0].value, wh[1].value

    def windows(self) -> dict[int, str]:
        """Top-level windows (children of the root; there is no window manager) → WM_NAME."""
        root, parent = ctypes.c_ulong(), ctypes.c_ulong()
        children, n = ctypes.POINTER(ctypes.c_ulong)(), ctypes.c_uint()
        if not self._x.XQueryTree(self._d, self.root, ctypes.byref(root), ctypes.byref(parent),
                                  ctypes.byref(children), ctypes.byref(n)):
            return {}
        out = {}
        try:
            for i in range(n.value):
                name = ctypes.c_char_p()
                if self._x.XFetchName(self._d, children[i], ctypes.byref(name)) and name.value is not None:
                    out[int(children[i])] = name.value.decode(errors="replace")
                    self._x.XFree(name)
        finally:
            if children:
                self._x.XFree(children)
        return out

    def find_window(self, title: str, timeout: float = 30.0) -> int | None:
        """The first top-level window whose WM_NAME is ``title``, waiting up to ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while True:
            hits = [w for w, name in self.windows().items() if name == title]
            if hits:
                return hits[0]
            if time.monotonic() > deadline:
                return None
            time.sleep(0.1)

    def request_close(self, window: int) -> None:
        """What a window manager sends when the user clicks the window's close button."""
        ev = _XEvent()
        ev.xclient.type = _CLIENT_MESSAGE
        ev.xclient.window = window
        ev.xclient.message_type = self._x.XInternAtom(self._d, b"WM_PROTOCOLS", 0)
        ev.xclient.format = 32
        ev.xclient.l[0] = self._x.XInternAtom(self._d, b"WM_DELETE_WINDOW", 0)
        self._x.XSendEvent(self._d, window, 0, _NO_EVENT_MASK, ctypes.byref(ev))
        self._x.XFlush(self._d)

    def press_key(self, window: int, key: str) -> None:
        """Press and release ``key`` (an X keysym name such as "q") in ``window``."""
        code = self._x.XKeysymToKeycode(self._d, self._x.XStringToKeysym(key.encode()))
        for kind, mask in ((_KEY_PRESS, _KEY_PRESS_MASK), (_KEY_RELEASE, _KEY_RELEASE_MASK)):
            ev = _XEvent()
            k = ev.xkey
            k.type, k.window, k.root, k.subwindow = kind, window, self.root, 0
            k.x = k.y = k.x_root = k.y_root = 10
            k.keycode, k.same_screen = code, 1
            self._x.XSendEvent(self._d, window, 1, mask, ctypes.byref(ev))
        self._x.XFlush(self._d)


def start_xvfb(width: int = 1024, height: int = 768, timeout: float = 20.0):
    """Start Xvfb on a display number it picks itself (``-displayfd``); return (process, ":N").

    Raises RuntimeError if it does not come up within ``timeout`` seconds.
    """
    exe = shutil.which("Xvfb")
    if exe is None:
        raise FileNotFoundError(XVFB_MISSING)
    r, w = os.pipe()
    proc = subprocess.Popen([exe, "-displayfd", str(w), "-screen", "0", f"{width}x{height}x24", "-nolisten", "tcp",
                             "-noreset"], pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            start_new_session=True)
    os.close(w)
    text, deadline = b"", time.monotonic() + timeout
    try:
        # read up to the newline: Xvfb may write the number and the newline separately, and
        # dies ("Cannot write display number") if the pipe is closed in between
        while not text.endswith(b"\n") and time.monotonic() < deadline:
            ready, _, _ = select.select([r], [], [], max(0.0, deadline - time.monotonic()))
            chunk = os.read(r, 64) if ready else b""
            if not chunk:
                break
            text += chunk
    finally:
        os.close(r)
    number = text.decode().strip()
    if not number.isdigit():
        stop_xvfb(proc)
        err = proc.stderr.read().decode(errors="replace")[-500:] if proc.stderr else ""
        raise RuntimeError(f"Xvfb did not report a display number within {timeout} s: {err}")
    return proc, f":{number}"


def stop_xvfb(proc) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    if proc.stderr:
        proc.stderr.close()
