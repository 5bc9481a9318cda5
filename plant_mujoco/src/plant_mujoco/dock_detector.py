"""Docking detector: has the UUV arrived in the HOV's cradle?

Docked when the UUV moves slowly relative to the HOV (relative speed of G below
``speed_tolerance``) AND either its nose probe is within ``probe_tolerance`` of the
funnel throat (the probe tip's place when G is at O), or it touches the cradle
(rails, stop plate, funnel petals). Contact alone is not enough: a collision at
speed is not a docking.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .checks import check_field_types


@dataclass(frozen=True)
class DockCriteria:
    probe_tolerance: float = 0.05  # m
    speed_tolerance: float = 0.05  # m/s

    def validate(self) -> None:
        check_field_types(self)
        for name in ("probe_tolerance", "speed_tolerance"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number, got {v}")


@dataclass(frozen=True)
class DockStatus:
    docked: bool
    probe_distance: float  # m, probe tip to throat
    relative_speed: float  # m/s, |v_G - v_O|
    cradle_contact: bool


def detect(
    probe_ned: np.ndarray,
    throat_ned: np.ndarray,
    uuv_velocity_ned: np.ndarray,
    hov_velocity_ned: np.ndarray,
    cradle_contact: bool,
    criteria: DockCriteria = DockCriteria(),
) -> DockStatus:
    """Evaluate the docking condition from positions and velocities (NED)."""
    dist = float(np.linalg.norm(np.asarray(probe_ned) - np.asarray(throat_ned)))
    speed = float(np.linalg.norm(np.asarray(uuv_velocity_ned) - np.asarray(hov_velocity_ned)))
    slow = speed < criteria.speed_tolerance
    docked = slow and (dist < criteria.probe_tolerance or cradle_contact)
    return DockStatus(docked=docked, probe_distance=dist, relative_speed=speed,
                      cradle_contact=bool(cradle_contact))
