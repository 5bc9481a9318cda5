"""Kinematic motion of the HOV's dock origin O (SPEC §4, §9).

Constant depth and heading, constant body velocity [u_m, v_m]; all NED.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .checks import check_field_types
from .frames import wrap_angle, yaw_rotation


#: SPEC §9's dock heading pi/3 as the controller has it (Rust's FRAC_PI_3, the double
#: nearest pi/3). ``math.pi / 3`` is one ulp below it; the bang-bang NMPC turns that
#: 2e-16 rad into a different run, so the plant and the controller FMU share this value.
DOCK_HEADING = 1.0471975511965979


@dataclass(frozen=True)
class HovMotion:
    """O's pose at t = 0 (NED x, y, z in m, heading psi in rad) and body velocity (m/s)."""

    pose0: tuple[float, float, float, float] = (8.0, 4.0, 3.0, DOCK_HEADING)
    body_velocity: tuple[float, float] = (0.5, 0.0)

    def validate(self) -> None:
        check_field_types(self, prefix="hov ")
        p = np.asarray(self.pose0, dtype=float)
        v = np.asarray(self.body_velocity, dtype=float)
        if p.shape != (4,) or not np.all(np.isfinite(p)):
            raise ValueError(f"hov pose0 must be 4 finite numbers [x, y, z, psi], got {self.pose0}")
        if v.shape != (2,) or not np.all(np.isfinite(v)) or np.any(np.abs(v) > 5.0):
            raise ValueError(f"hov body_velocity must be 2 finite numbers with |v| <= 5 m/s, got {self.body_velocity}")

    def velocity_ned(self) -> np.ndarray:
        """O's NED velocity (constant)."""
        u, v = self.body_velocity
        return yaw_rotation(self.pose0[3]) @ np.array([u, v, 0.0])

    def pose(self, t: float) -> np.ndarray:
        """[x, y, z, psi] of O at time t (psi wrapped to (-pi, pi])."""
        x0, y0, z0, psi = self.pose0
        p = np.array([x0, y0, z0]) + self.velocity_ned() * t
        return np.array([p[0], p[1], p[2], wrap_angle(psi)])
