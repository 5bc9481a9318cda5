"""MuJoCo plant for the ETQMPC UUV docking project (UUV + moving HOV dock)."""

import ctypes.util
import os
import sys


def _headless_gl_default() -> None:
    """On a Linux machine without a display, pick EGL (or OSMesa) for MuJoCo's renders
    when MUJOCO_GL is not set. dm_control would otherwise try GLFW first, which warns
    that DISPLAY is missing on every import and cannot render. A MUJOCO_GL the user set
    is kept; so is a machine with neither library (renders then fail with a note)."""
    if (os.environ.get("MUJOCO_GL") or not sys.platform.startswith("linux")
            or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return
    for backend, library in (("egl", "EGL"), ("osmesa", "OSMesa")):
        if ctypes.util.find_library(library):
            os.environ["MUJOCO_GL"] = backend
            return


# Before dm_control is first imported: it reads MUJOCO_GL once, at import.
_headless_gl_default()

from .dock_detector import DockCriteria, DockStatus, detect  # noqa: E402
from .hov import HovMotion  # noqa: E402
from .plant import Plant, PlantConfig, PlantError, PlantState  # noqa: E402
from .scene import SceneConfig, build_scene  # noqa: E402

__all__ = [
    "DockCriteria", "DockStatus", "detect", "HovMotion", "Plant", "PlantConfig",
    "PlantError", "PlantState", "SceneConfig", "build_scene",
]
