"""The 3D view: pyvista avatars side by side (thesis colours, legend, HUD),
off-screen MP4/PNG output and the exemplar view of the training-collection
state machine. See ``docs/visualiser.md``.

pyvista/VTK are imported lazily by the scene, so importing this package is cheap.
"""

from .geometry import lane_offsets, travel_yaw
from .scene import (OFF_SCREEN_ENV, PALETTE, STATE_COLORS, AvatarScene, color_for, default_off_screen, exemplar_scene,
                    format_info)
from .video import VideoWriter, fit_frame, render_sequence

__all__ = [
    "OFF_SCREEN_ENV", "PALETTE", "STATE_COLORS", "AvatarScene", "VideoWriter", "color_for", "default_off_screen",
    "exemplar_scene", "fit_frame", "format_info", "lane_offsets", "render_sequence", "travel_yaw",
]
