"""MuJoCo plant for the ETQMPC UUV docking project (UUV + moving HOV dock)."""

from .dock_detector import DockCriteria, DockStatus, detect
from .hov import HovMotion
from .plant import Plant, PlantConfig, PlantError, PlantState
from .scene import SceneConfig, build_scene

__all__ = [
    "DockCriteria", "DockStatus", "detect", "HovMotion", "Plant", "PlantConfig",
    "PlantError", "PlantState", "SceneConfig", "build_scene",
]
