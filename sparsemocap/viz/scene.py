"""The 3D view: avatars side by side in the thesis's colours, with a legend,
a HUD, a ground grid and a camera that follows them.

One `AvatarScene` holds one pyvista plotter. Each pose stream is one avatar:
a single mesh (bone tubes, joint spheres, a head sphere) built once in
`add_avatar`; `update` only overwrites that mesh's points and normals, so a
frame costs a few vectorised numpy operations plus the render itself.

Placement (the "lane" choice)
-----------------------------
Avatar k (in the order added) stands in lane k, lanes ``lane_spacing`` metres
apart along world X, the first lane leftmost on screen. With
``root_motion="relative"`` (default) each avatar's root keeps its horizontal
displacement *from its own first pose* (the first `update`, or the last
`reset_origin`): walkers walk, but they all start on their lane's centre
line whatever the absolute position of their data, so methods with different
world offsets (the sensors carry no absolute position) still line up.
``"inplace"`` pins the root's horizontal position to the lane centre
(treadmill); ``"world"`` keeps world positions and only adds the lane
offset. Heights are never changed: feet stay on the floor at ``floor``.
A scene-wide ``yaw`` (radians about +Y) turns all streams alike before
placement; `render_sequence` sets it so the first stream's net travel points
at the camera, i.e. along the lanes rather than across them.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Mapping, Sequence

import numpy as np

from . import geometry as geo

__all__ = ["OFF_SCREEN_ENV", "PALETTE", "STATE_COLORS", "color_for", "default_off_screen", "AvatarScene", "exemplar_scene"]

#: The thesis's fixed colours (§4): method name → RGB in [0, 1].
PALETTE: dict[str, tuple[float, float, float]] = {
    "truth": (0.20, 0.45, 1.00),
    "ours": (0.92, 0.12, 0.12),
    "knn": (0.62, 0.28, 0.88),
    "pca": (1.00, 0.55, 0.05),
    "lda": (1.00, 0.45, 0.78),
    "polynomial": (0.98, 0.88, 0.10),
}
_ALIASES = {"ground_truth": "truth", "gt": "truth", "groundtruth": "truth", "hmm": "ours", "poly": "polynomial"}
# For streams that are none of the thesis's methods.
_EXTRA = [(0.15, 0.80, 0.45), (0.10, 0.80, 0.85), (0.85, 0.85, 0.85), (0.55, 0.40, 0.25)]

#: Colour of the big state label of the training-collection state machine.
STATE_COLORS: dict[str, tuple[float, float, float]] = {
    "WAITING": (1.00, 0.85, 0.20),
    "PAUSED": (1.00, 0.85, 0.20),
    "PLAYING": (0.30, 0.90, 0.40),
    "RECORDING": (1.00, 0.25, 0.25),
    "WARPING": (0.35, 0.75, 1.00),
    "DONE": (0.85, 0.85, 0.85),
}

_BACKGROUND = (0.11, 0.12, 0.14)
_FLOOR = (0.20, 0.21, 0.23)
_GRID = (0.36, 0.37, 0.40)
_TEXT = (0.92, 0.92, 0.92)


def color_for(name: str, index: int = 0) -> tuple[float, float, float]:
    """Colour of a stream by its name.

    The name itself, or any of its ``/``, ``_``, ``-`` or ``.`` separated parts
    (so ``/pose/knn`` and ``pose_truth`` work), is looked up in `PALETTE`
    (case-insensitive, with aliases ``gt``, ``ground_truth``, ``hmm``,
    ``poly``). Unknown names get an extra colour chosen by ``index``.
    """
    low = str(name).lower()
    parts = [low] + [p for p in low.replace("-", "/").replace("_", "/").replace(".", "/").split("/") if p]
    for p in parts:
        p = _ALIASES.get(p, p)
        if p in PALETTE:
            return PALETTE[p]
    return _EXTRA[index % len(_EXTRA)]


def _to_rgb(color) -> tuple[float, float, float]:
    import pyvista as pv

    return tuple(float(c) for c in pv.Color(color).float_rgb)


#: Environment variable that forces the choice of ``off_screen=None``: "1"/"true" off-screen, "0"/"false" a window.
OFF_SCREEN_ENV = "SPARSEMOCAP_OFF_SCREEN"

_SOFTWARE_GL = ("llvmpipe", "softpipe", "swrast", "swiftshader", "software rasterizer")


def _has_display() -> bool:
    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def default_off_screen() -> bool:
    """What ``off_screen=None`` means here: `OFF_SCREEN_ENV` if set, else True when there is no display.

    Raises
    ------
    ValueError
        `OFF_SCREEN_ENV` holds something other than 1/0/true/false/yes/no.
    """
    env = os.environ.get(OFF_SCREEN_ENV, "").strip().lower()
    if env in ("1", "true", "yes"):
        return True
    if env in ("0", "false", "no"):
        return False
    if env:
        raise ValueError(f"environment variable {OFF_SCREEN_ENV} must be 1, 0, true or false. Got {env!r} instead.")
    return not _has_display()


def format_info(info: Mapping | None) -> str:
    """HUD text: one ``key: value`` line per entry, floats to 1 decimal.

    A key ending in ``_ms`` is shown without the suffix and with " ms" after
    the value (``latency_ms=12.34`` → ``latency: 12.3 ms``).
    """
    if not info:
        return ""
    lines = []
    for key, value in info.items():
        key = str(key)
        unit = ""
        if key.endswith("_ms"):
            key, unit = key[:-3], " ms"
        if isinstance(value, (float, np.floating)):
            value = f"{value:.1f}"
        lines.append(f"{key}: {value}{unit}")
    return "\n".join(lines)


class _Avatar:
    """One pose stream's mesh and placement state."""

    def __init__(self, name, parents, color, label, joint_names, bone_radius, joint_radius, head_radius, sides):
        import pyvista as pv

        self.name, self.label, self.color = name, label, color
        self.parents = np.asarray(parents, dtype=np.int64).ravel()
        self.n_joints = self.parents.size
        self.start, self.end = geo.bones_of(self.parents)
        self.root = int(np.flatnonzero(self.parents < 0)[0]) if (self.parents < 0).any() else 0
        self.head = geo.find_head(self.parents, joint_names)
        self.sides = sides
        self.bone_radius, self.joint_radius = bone_radius, joint_radius
        self.tube_radii = None  # sized from the first pose (`geometry.joint_sizes`)
        self.template, tri = geo.sphere_template(8, 6)
        n_spheres = self.n_joints + (1 if self.head is not None else 0)
        self.radii = np.full(n_spheres, joint_radius)
        if self.head is not None:
            self.radii[-1] = head_radius
        n_tube = self.start.size * 2 * sides
        n_t = len(self.template)
        sphere_faces = (tri[None] + n_tube + n_t * np.arange(n_spheres)[:, None, None]).reshape(-1, 3)
        faces = np.concatenate(
            [geo.tube_faces(self.start.size, sides), np.hstack([np.full((len(sphere_faces), 1), 3), sphere_faces]).ravel()]
        )
        self.n_points = n_tube + n_spheres * n_t
        self.mesh = pv.PolyData(np.zeros((self.n_points, 3)), faces=faces)
        normals = np.zeros((self.n_points, 3))
        normals[n_tube:] = np.tile(self.template, (n_spheres, 1))  # unit sphere: normal = direction
        self.mesh.point_data["Normals"] = normals
        self.mesh.point_data.active_normals_name = "Normals"
        self.head_top = None  # top of the head sphere, metres
        self.origin: np.ndarray | None = None  # horizontal root position of the first pose
        self.placed: np.ndarray | None = None  # (J, 3) displayed joint positions
        self.actor = None
        self.text = None

    def place(self, positions, offset, yaw_R, mode):
        """Displayed positions (J, 3): yaw, then root handling, then lane offset."""
        p = positions @ yaw_R.T
        if mode == "relative":
            if self.origin is None:
                self.origin = p[self.root, [0, 2]].copy()
            shift = -self.origin
        elif mode == "inplace":
            shift = -p[self.root, [0, 2]]
        else:  # world
            shift = np.zeros(2)
        p = p.copy()
        p[:, 0] += shift[0] + offset
        p[:, 2] += shift[1]
        return p

    def set_pose(self, placed):
        self.placed = placed
        if self.tube_radii is None:
            self.tube_radii, self.radii[: self.n_joints] = geo.joint_sizes(
                placed, self.parents, self.bone_radius, self.joint_radius)
        pts, nrm = geo.tube_vertices(placed[self.start], placed[self.end], self.tube_radii, self.sides)
        centres = placed
        if self.head is not None:
            i, j = self.head
            centre = geo.head_centre(placed[i], placed[j], 0.9 * self.radii[-1])
            centres = np.vstack([placed, centre])
            self.head_top = centre + [0.0, self.radii[-1], 0.0]
        sph = geo.sphere_vertices(centres, self.radii, self.template)
        n_tube = len(pts)
        points = self.mesh.points
        points[:n_tube] = pts
        points[n_tube:] = sph
        self.mesh.point_data["Normals"][:n_tube] = nrm  # sphere normals never change
        self.mesh.Modified()


class AvatarScene:
    """Avatars side by side, thesis colours, legend, HUD; off-screen or in a window.

    Parameters
    ----------
    window_size : (int, int), default=(1280, 720)
        Width and height in pixels.
    off_screen : bool or None, default=None
        None renders off-screen when there is no display (no ``DISPLAY`` /
        ``WAYLAND_DISPLAY`` on Linux), in a window otherwise; the environment
        variable ``SPARSEMOCAP_OFF_SCREEN`` (1 or 0) overrides that guess.
        A window that cannot be opened (VTK could not connect to the X server
        and fell back to EGL) turns into off-screen rendering, with the reason
        in `display_error`.
    lane_spacing : float, default=1.0
        Distance between lanes, metres.
    root_motion : {"relative", "inplace", "world"}, default="relative"
        How each root's horizontal position is shown (module docstring).
    yaw : float, default=0.0
        Rotation of all streams about +Y before placement, radians.
    floor : float, default=0.0
        Height of the ground grid, metres (Y up).
    follow_time_constant : float, default=0.6
        Seconds the camera takes to catch up ~63 % of a move of the avatars.
    follow : bool, default=True
        Move the camera with the avatars. False frames them once, at the
        first render, and then leaves the camera to the user (mouse in a window).
    bone_radius, joint_radius, head_radius : float
        Sizes in metres.
    show_labels : bool, default=True
        Draw each avatar's label above its head.
    anti_aliasing : {"auto", "msaa", "ssaa", "fxaa"} or None, default="auto"
        "msaa" is 4× multisampling; None is fastest; "auto" is "msaa" in a
        window and None off-screen, where rendering is usually software GL
        (llvmpipe) and 4× multisampling costs ~50 ms a frame at 1280×720.
        (Headless EGL builds turn "fxaa" into the much slower "ssaa".)

    Examples
    --------
    >>> scene = AvatarScene(off_screen=True)                       # doctest: +SKIP
    >>> scene.add_avatar("truth", parents, joint_names=names)      # doctest: +SKIP
    >>> scene.update("truth", positions, {"fps": 60.0})            # doctest: +SKIP
    >>> image = scene.render()                                     # doctest: +SKIP
    """

    _ROOT_MODES = ("relative", "inplace", "world")

    def __init__(
        self,
        window_size: tuple[int, int] = (1280, 720),
        off_screen: bool | None = None,
        *,
        lane_spacing: float = 1.0,
        root_motion: str = "relative",
        yaw: float = 0.0,
        floor: float = 0.0,
        follow_time_constant: float = 0.6,
        follow: bool = True,
        bone_radius: float = 0.022,
        joint_radius: float = 0.03,
        head_radius: float = 0.085,
        show_labels: bool = True,
        anti_aliasing: str | None = "auto",
        title: str = "sparsemocap",
    ):
        if root_motion not in self._ROOT_MODES:
            raise ValueError(f"The 'root_motion' parameter of AvatarScene must be one of {self._ROOT_MODES}. Got {root_motion!r} instead.")
        if len(window_size) != 2 or min(window_size) < 16:
            raise ValueError(f"The 'window_size' parameter of AvatarScene must be (width, height) >= 16 pixels. Got {window_size!r} instead.")
        self.window_size = (int(window_size[0]), int(window_size[1]))
        self.off_screen = default_off_screen() if off_screen is None else bool(off_screen)
        self.display_error: str | None = None  # why a window was asked for but could not be opened
        self.lane_spacing = float(lane_spacing)
        self.root_motion = root_motion
        self.yaw = float(yaw)
        self.floor = float(floor)
        self.follow_time_constant = float(follow_time_constant)
        self.follow = bool(follow)
        self.bone_radius, self.joint_radius, self.head_radius = bone_radius, joint_radius, head_radius
        self.show_labels = show_labels
        self.title = title

        if self.off_screen and not _has_display():
            # Without X, VTK's default window tries X first and warns; EGL works headless.
            os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
        import pyvista as pv

        self._pv = pv
        self._avatars: dict[str, _Avatar] = {}
        self._info: dict = {}
        self._shown = False
        self._closed_by_user = False
        self._auto_msaa = False
        self._last_render_time: float | None = None
        self._cam_target: np.ndarray | None = None
        self._cam_distance: float | None = None
        self._cam_vfov = 30.0
        self._w2i = None
        self._cam_framed = False
        self._cam_velocity = np.zeros(3)

        if anti_aliasing not in (None, "auto", "msaa", "ssaa", "fxaa"):
            raise ValueError(f"The 'anti_aliasing' parameter of AvatarScene must be None, 'auto', 'msaa', 'ssaa' or 'fxaa'. Got {anti_aliasing!r} instead.")
        p = pv.Plotter(off_screen=self.off_screen, window_size=list(self.window_size), title=title)
        if not self.off_screen and sys.platform.startswith("linux") \
                and p.render_window.GetClassName() != "vtkXOpenGLRenderWindow":
            # VTK could not open the X display and fell back to a headless window; its X
            # interactor would refuse to process events, so render off-screen instead.
            self.display_error = (f"no window: VTK could not connect to the X server "
                                  f"(DISPLAY={os.environ.get('DISPLAY', '')!r}) and fell back to "
                                  f"{p.render_window.GetClassName()}; rendering off-screen")
            p.close()
            self.off_screen = True
            p = pv.Plotter(off_screen=True, window_size=list(self.window_size), title=title)
        if anti_aliasing == "auto":
            anti_aliasing = None if self.off_screen else "msaa"
            self._auto_msaa = anti_aliasing == "msaa"  # dropped at the first render if GL is software
        # pyvista's default of 8 multisamples costs ~30 ms a frame in software GL (llvmpipe).
        samples = 4 if anti_aliasing == "msaa" else 0
        p.render_window.SetMultiSamples(samples)
        p.set_background(_BACKGROUND)
        if anti_aliasing in ("ssaa", "fxaa"):
            p.enable_anti_aliasing(anti_aliasing)
        self._plotter = p
        self._build_ground()
        self._build_overlays()
        p.camera.view_angle = self._cam_vfov

    # ----------------------------------------------------------------- build
    def _build_ground(self, half: float = 12.0, step: float = 0.5):
        pv = self._pv
        plane = pv.Plane(center=(0.0, -0.003, 0.0), direction=(0.0, 1.0, 0.0), i_size=2 * half, j_size=2 * half)
        ticks = np.arange(-half, half + 1e-9, step)
        n = ticks.size
        pts = np.concatenate(
            [
                np.stack([ticks, np.zeros(n), np.full(n, -half)], 1), np.stack([ticks, np.zeros(n), np.full(n, half)], 1),
                np.stack([np.full(n, -half), np.zeros(n), ticks], 1), np.stack([np.full(n, half), np.zeros(n), ticks], 1),
            ]
        )
        idx = np.arange(n)
        lines = np.concatenate([np.stack([np.full(n, 2), idx, idx + n], 1), np.stack([np.full(n, 2), idx + 2 * n, idx + 3 * n], 1)]).ravel()
        grid = pv.PolyData(pts, lines=lines)
        self._floor_actor = self._plotter.add_mesh(plane, color=_FLOOR, lighting=False, reset_camera=False, pickable=False)
        self._grid_actor = self._plotter.add_mesh(grid, color=_GRID, line_width=1, lighting=False, reset_camera=False, pickable=False)
        for a in (self._floor_actor, self._grid_actor):
            a.SetPosition(0.0, self.floor, 0.0)

    def _text_actor(self, x, y, size, justify="left", vjustify="top", bold=False, color=_TEXT):
        from vtkmodules.vtkRenderingCore import vtkTextActor

        actor = vtkTextActor()
        actor.SetInput("")
        coord = actor.GetPositionCoordinate()
        coord.SetCoordinateSystemToNormalizedViewport()
        coord.SetValue(x, y)
        tp = actor.GetTextProperty()
        tp.SetFontSize(size)
        tp.SetColor(*color)
        tp.SetBold(bold)
        tp.SetShadow(True)
        {"left": tp.SetJustificationToLeft, "center": tp.SetJustificationToCentered, "right": tp.SetJustificationToRight}[justify]()
        {"top": tp.SetVerticalJustificationToTop, "center": tp.SetVerticalJustificationToCentered, "bottom": tp.SetVerticalJustificationToBottom}[vjustify]()
        self._plotter.renderer.AddViewProp(actor)
        return actor

    def _rect_actor(self, color, opacity=1.0):
        from vtkmodules.vtkRenderingCore import vtkActor2D, vtkCoordinate, vtkPolyDataMapper2D

        poly = self._pv.PolyData(np.zeros((4, 3)), faces=[4, 0, 1, 2, 3])
        coord = vtkCoordinate()
        coord.SetCoordinateSystemToNormalizedViewport()
        mapper = vtkPolyDataMapper2D()
        mapper.SetInputData(poly)
        mapper.SetTransformCoordinate(coord)
        actor = vtkActor2D()
        actor.SetMapper(mapper)
        actor.GetProperty().SetColor(*color)
        actor.GetProperty().SetOpacity(opacity)
        actor.SetVisibility(False)
        self._plotter.renderer.AddViewProp(actor)
        return actor, poly

    @staticmethod
    def _set_rect(poly, x0, y0, x1, y1):
        poly.points[:] = [[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]]

    def _build_overlays(self):
        h = self.window_size[1]
        self._hud = self._text_actor(0.012, 0.985, max(10, int(h * 0.026)))
        self._state_text = self._text_actor(0.5, 0.975, max(14, int(h * 0.075)), justify="center", bold=True)
        self._segment_text = self._text_actor(0.5, 0.095, max(10, int(h * 0.03)), justify="center", vjustify="bottom")
        self._bar_bg, bg = self._rect_actor((0.30, 0.31, 0.34), 0.85)
        self._bar_fg, self._bar_fg_poly = self._rect_actor(STATE_COLORS["PLAYING"])
        self._set_rect(bg, 0.2, 0.05, 0.8, 0.08)
        self._legend_actor = None

    def _rebuild_legend(self):
        p = self._plotter
        if self._legend_actor is not None:
            p.remove_legend(render=False)
        labels = [[a.label, a.color] for a in self._avatars.values()]
        n = len(labels)
        # Size the box to its text (VTK keeps the text's aspect inside a fixed
        # box, so a fixed width leaves gaps or clips long labels).
        entry_h = 0.032
        chars = max(len(str(lab)) for lab, _ in labels)
        w = min(0.5, (2.0 + 0.62 * chars) * entry_h * self.window_size[1] / self.window_size[0])
        h = min(entry_h * n, 0.5)
        leg = p.add_legend(
            labels=labels, bcolor=(0.16, 0.17, 0.20), background_opacity=0.75, border=False,
            size=(w, h), loc="upper right", face="rectangle",
        )
        leg.SetPosition(1.0 - w - 0.01, 1.0 - h - 0.015)
        leg.SetPosition2(w, h)
        self._legend_actor = leg

    # ------------------------------------------------------------------- API
    @property
    def plotter(self):
        """The underlying `pyvista.Plotter` (for inspection or extra actors)."""
        return self._plotter

    @property
    def names(self) -> list[str]:
        """Avatar names, in lane order (left to right)."""
        return list(self._avatars)

    def legend_labels(self) -> list[str]:
        """The legend's entries, top to bottom."""
        leg = self._legend_actor
        if leg is None:
            return []
        return [leg.GetEntryString(i) for i in range(leg.GetNumberOfEntries())]

    def add_avatar(
        self,
        name: str,
        parents: Sequence[int] | np.ndarray,
        color=None,
        label: str | None = None,
        joint_names: Sequence[str] | None = None,
    ) -> None:
        """Add one avatar (one pose stream) in the next lane to the right.

        Parameters
        ----------
        name : str
            Key used by `update`; also picks the colour when ``color`` is None
            (`color_for`).
        parents : array-like of shape (n_joints,)
            Parent index per joint, -1 for the root.
        color : color-like, optional
            Any pyvista colour (name, hex, RGB in [0, 1]); default by name.
        label : str, optional
            Legend and name-tag text; default ``name``.
        joint_names : sequence of str, optional
            Used to find the head joint (named "head", any case) for the head sphere.
        """
        if name in self._avatars:
            raise ValueError(f"AvatarScene.add_avatar: an avatar named {name!r} already exists (have {self.names}).")
        parents = np.asarray(parents)
        if joint_names is not None and len(joint_names) != parents.size:
            raise ValueError(
                f"AvatarScene.add_avatar({name!r}): joint_names must have one name per joint "
                f"({parents.size} from parents). Got {len(joint_names)} instead."
            )
        rgb = color_for(name, len(self._avatars)) if color is None else _to_rgb(color)
        av = _Avatar(name, parents, rgb, label if label is not None else name, joint_names,
                     self.bone_radius, self.joint_radius, self.head_radius, sides=8)
        av.actor = self._plotter.add_mesh(
            av.mesh, color=rgb, smooth_shading=True, ambient=0.25, diffuse=0.75, specular=0.2,
            reset_camera=False, name=f"avatar:{name}", pickable=False,
        )
        av.actor.SetVisibility(False)  # until its first pose
        if self.show_labels:
            # A 2D text actor anchored at a world point: far cheaper in software
            # GL than vtkBillboardTextActor3D (~4 ms each at 1280x720).
            t = self._text_actor(0.0, 0.0, max(10, int(self.window_size[1] * 0.026)),
                                 justify="center", vjustify="bottom", bold=True, color=rgb)
            t.GetPositionCoordinate().SetCoordinateSystemToWorld()
            t.SetInput(av.label)
            t.SetVisibility(False)
            av.text = t
        self._avatars[name] = av
        self._rebuild_legend()

    def update(self, name: str, positions: np.ndarray, info: Mapping | None = None) -> None:
        """Set avatar ``name``'s pose.

        Parameters
        ----------
        name : str
            As given to `add_avatar`.
        positions : ndarray of shape (n_joints, 3), metres
            World joint positions, Y up.
        info : dict, optional
            HUD entries to merge in (see `set_info`).
        """
        try:
            av = self._avatars[name]
        except KeyError:
            raise KeyError(f"AvatarScene.update: no avatar named {name!r} (have {self.names})") from None
        pos = np.asarray(positions, dtype=float)
        if pos.shape != (av.n_joints, 3):
            raise ValueError(f"AvatarScene.update({name!r}): positions must have shape ({av.n_joints}, 3). Got {pos.shape} instead.")
        if not np.isfinite(pos).all():
            return  # a bad pose must not wreck the view; keep the last good one
        k = list(self._avatars).index(name)
        offset = geo.lane_offsets(len(self._avatars), self.lane_spacing)[k]
        av.set_pose(av.place(pos, offset, geo.yaw_matrix(self.yaw), self.root_motion))
        av.actor.SetVisibility(True)
        if info:
            self.set_info(info, replace=False)

    def reset_origin(self, name: str | None = None) -> None:
        """Re-anchor the "relative" root origin of one avatar (all when None) at its next pose."""
        for av in self._avatars.values() if name is None else [self._avatars[name]]:
            av.origin = None

    def set_info(self, info: Mapping | None, replace: bool = True) -> None:
        """HUD contents: e.g. ``{"fps": 59.8, "latency_ms": 12.3, "clip": "02_01", "category": "walking"}``.

        ``replace=False`` merges into the current entries.
        """
        if replace:
            self._info = dict(info or {})
        else:
            self._info.update(info or {})
        self._hud.SetInput(format_info(self._info))

    def set_state(self, state: str | None, progress: float | None = None, text: str | None = None) -> None:
        """Training-collection overlay: a big state label, a progress bar, a segment line.

        Parameters
        ----------
        state : str or None
            E.g. "WAITING", "PLAYING", "RECORDING" (colour from `STATE_COLORS`);
            None hides the whole overlay.
        progress : float in [0, 1], optional
            Fill of the progress bar; None hides the bar.
        text : str, optional
            Line above the bar, e.g. "segment 3/12".
        """
        if state is None:
            self._state_text.SetInput("")
            self._segment_text.SetInput("")
            self._bar_bg.SetVisibility(False)
            self._bar_fg.SetVisibility(False)
            return
        color = STATE_COLORS.get(str(state).upper(), _TEXT)
        self._state_text.SetInput(str(state))
        self._state_text.GetTextProperty().SetColor(*color)
        self._segment_text.SetInput(text or "")
        show_bar = progress is not None
        self._bar_bg.SetVisibility(show_bar)
        self._bar_fg.SetVisibility(show_bar)
        if show_bar:
            f = float(np.clip(progress, 0.0, 1.0))
            self._set_rect(self._bar_fg_poly, 0.2, 0.05, 0.2 + 0.6 * f, 0.08)
            self._bar_fg.GetProperty().SetColor(*color)

    # ---------------------------------------------------------------- render
    def _update_camera(self, dt: float | None):
        placed = [a.placed for a in self._avatars.values() if a.placed is not None]
        if not self.follow and self._cam_framed:
            return
        first = not self._cam_framed  # snap, don't glide, onto the first poses
        self._cam_framed = bool(placed)
        if not placed:
            target, width = np.array([0.0, self.floor + 0.9, 0.0]), 1.0
        else:
            roots = np.array([a.placed[a.root] for a in self._avatars.values() if a.placed is not None])
            lo = min(float(p[:, 0].min()) for p in placed)
            hi = max(float(p[:, 0].max()) for p in placed)
            target = np.array([roots[:, 0].mean(), self.floor + 0.9, roots[:, 2].mean()])
            width = max(hi - lo, self.lane_spacing * (len(self._avatars) - 1)) + 0.6
        w, h = self.window_size
        distance = geo.framing_distance(width, 2.2, self._cam_vfov, w / h, margin=1.1)
        if first or dt is None or dt <= 0 or self.follow_time_constant <= 0:
            self._cam_target, self._cam_distance = target, distance
            self._cam_velocity = np.zeros(3)
        else:
            # Holt's double exponential smoothing: smooth like a first-order
            # lag, but with a velocity term so a steadily walking group is
            # followed without lagging behind (a plain lag trails by v * tau
            # and lets walkers towards the camera run out of the frame).
            a = 1.0 - math.exp(-dt / self.follow_time_constant)
            predicted = self._cam_target + self._cam_velocity * dt
            new = predicted + a * (target - predicted)
            self._cam_velocity = self._cam_velocity + a * ((new - self._cam_target) / dt - self._cam_velocity)
            self._cam_target = new
            self._cam_distance = self._cam_distance + a * (distance - self._cam_distance)
        az, el = math.radians(12.0), math.radians(15.0)
        direction = np.array([math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)])
        cam = self._plotter.camera
        cam.focal_point = tuple(self._cam_target)
        cam.position = tuple(self._cam_target + self._cam_distance * direction)
        cam.up = (0.0, 1.0, 0.0)
        self._plotter.renderer.ResetCameraClippingRange()
        # Keep the finite grid under the camera; a whole-metre step keeps lines on world positions.
        gx, gz = round(float(self._cam_target[0])), round(float(self._cam_target[2]))
        for actor in (self._floor_actor, self._grid_actor):
            actor.SetPosition(gx, self.floor, gz)

    def _update_labels(self):
        for av in self._avatars.values():
            if av.text is None or av.placed is None:
                continue
            top = max(av.placed[:, 1].max(), av.head_top[1] if av.head else -np.inf) + 0.06
            r = av.placed[av.root]
            av.text.GetPositionCoordinate().SetValue(float(r[0]), float(top), float(r[2]))
            av.text.SetVisibility(True)

    def render(self, dt: float | None = None, return_image: bool = True) -> np.ndarray | None:
        """Draw a frame and return it.

        Parameters
        ----------
        dt : float, optional
            Seconds since the previous frame, for the camera's smooth follow
            (pass ``1 / fps`` for reproducible videos). None uses wall-clock
            time since the previous `render`.
        return_image : bool, default=True
            False skips reading the pixels back (interactive use).

        Returns
        -------
        image : ndarray of shape (height, width, 3), uint8, or None
            None when ``return_image`` is False or the window has been closed. In a
            window the image has the window's current size (the user may resize it).
        """
        if self._closed_by_user:
            return None
        if not self.off_screen and not self._shown:
            # pyvista's show() draws once with its own reset camera: do it first, so that
            # the frame left in the window is this one
            self.show()
        now = time.perf_counter()
        if dt is None and self._last_render_time is not None:
            dt = min(now - self._last_render_time, 0.25)
        self._last_render_time = now
        self._update_camera(dt)
        self._update_labels()
        # pyvista's Plotter.render() does nothing before the first show() or
        # screenshot(); drive the VTK window directly instead.
        self._plotter._first_time = False
        self._plotter.render_window.Render()
        if self._auto_msaa:
            self._auto_msaa = False
            if self.software_gl():
                # 4x MSAA costs ~130 ms a frame at 1280x720 in llvmpipe in a window (~35 ms without):
                # "auto" is meant to be cheap, so drop it (VTK re-creates its framebuffer).
                self._plotter.render_window.SetMultiSamples(0)
        if not return_image:
            return None
        return self._grab()

    def _grab(self) -> np.ndarray:
        from vtkmodules.util.numpy_support import vtk_to_numpy

        if self._w2i is None:
            from vtkmodules.vtkRenderingCore import vtkWindowToImageFilter

            f = vtkWindowToImageFilter()
            f.SetInput(self._plotter.render_window)
            f.SetInputBufferTypeToRGB()
            f.ReadFrontBufferOn()  # as pyvista does: the frame just rendered and swapped
            f.ShouldRerenderOff()
            self._w2i = f
        self._w2i.Modified()
        self._w2i.Update()
        data = self._w2i.GetOutput()
        w, h, _ = data.GetDimensions()
        img = vtk_to_numpy(data.GetPointData().GetScalars()).reshape(h, w, 3)
        return np.ascontiguousarray(img[::-1])  # VTK rows go bottom-up

    def screenshot(self, path) -> np.ndarray:
        """Render and save a PNG (any format imageio knows by extension); returns the image."""
        import imageio.v3 as iio

        img = self.render()
        iio.imwrite(path, img)
        return img

    def software_gl(self) -> bool:
        """True if OpenGL is a software rasteriser (Mesa llvmpipe and the like); valid after a first render."""
        caps = self._plotter.render_window.ReportCapabilities() or ""
        line = next((ln for ln in caps.splitlines() if "renderer string" in ln.lower()), "")
        return any(k in line.lower() for k in _SOFTWARE_GL)

    # ----------------------------------------------------------- interactive
    @property
    def closed(self) -> bool:
        """True once the user has closed the window (close button, or the ``q``/``e`` keys)."""
        return self._closed_by_user

    def show(self) -> None:
        """Open the window without blocking (no-op off-screen); then call `spin_once` from a timer."""
        if self.off_screen or self._shown or self._closed_by_user:
            return
        self._plotter.show(title=self.title, interactive_update=True, auto_close=False)
        self._shown = True

    def process_events(self) -> bool:
        """Handle the window's pending events (mouse, keys, expose, close) once, without waiting.

        Returns False once the user has closed the window; the window is then destroyed
        and every later `render` returns None. Off-screen: nothing to do, True.
        """
        if self.off_screen:
            return True
        if self._closed_by_user:
            return False
        if not self._shown:
            self.render(return_image=False)  # opens the window with this scene's camera (no avatar yet)
        iren = self._plotter.iren
        if iren is not None and iren.interactor is not None:
            iren.process_events()
            # The X interactor turns the window manager's WM_DELETE_WINDOW (and the q/e keys)
            # into TerminateApp, which only sets Done: the window is still there.
            done = bool(iren.interactor.GetDone())
        else:
            done = True
        if done or self._plotter.render_window is None:
            self._closed_by_user = True
            self._plotter.close()
            return False
        return True

    def spin_once(self, return_image: bool = False):
        """Render, then process window events once: call it from a node timer.

        Returns
        -------
        alive : bool
            False once the user has closed the window (always True off-screen); with
            ``return_image=True``, ``(alive, image)`` where ``image`` is as from `render`.
        """
        img = self.render(return_image=return_image)
        alive = self.process_events()
        return (alive, img) if return_image else alive

    def close(self) -> None:
        """Release the window and GPU resources (idempotent)."""
        if not getattr(self._plotter, "_closed", False):
            self._plotter.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def exemplar_scene(parents, joint_names=None, window_size=(1280, 720), off_screen=None, label="exemplar", **kwargs) -> AvatarScene:
    """Scene for the training-collection state machine: one avatar (truth blue) named "exemplar".

    Drive it with ``scene.update("exemplar", positions)`` and
    ``scene.set_state("PLAYING", progress, "segment 3/12")``.
    """
    kwargs.setdefault("root_motion", "inplace")
    scene = AvatarScene(window_size, off_screen, **kwargs)
    scene.add_avatar("exemplar", parents, color=PALETTE["truth"], label=label, joint_names=joint_names)
    return scene
