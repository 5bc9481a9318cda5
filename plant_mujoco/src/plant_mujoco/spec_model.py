"""SPEC §2 and §3 numbers the plant is built from and calibrated against.

Only constants and closed-form helpers live here; the plant never integrates
these equations itself (the matched plant reproduces them inside MuJoCo, and the
tests integrate them independently).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SpecParams:
    """SPEC §2 Appendix D parameters (damping given as positive magnitudes)."""

    mass: float = 116.0
    inertia: tuple[float, float, float] = (9.3, 14.9, 13.1)
    #: -Xudot, -Yvdot, -Zwdot (kg) and -Kpdot, -Mqdot, -Nrdot (kg m^2).
    added_mass: tuple[float, float, float] = (167.6, 477.2, 383.0)
    added_inertia: tuple[float, float, float] = (11.6, 15.5, 15.9)
    #: Linear damping Xu, Yv, Zw, Nr.
    lin_damping: tuple[float, float, float, float] = (26.9, 35.8, 0.0, 3.5)
    #: Quadratic damping X|u|u, Y|v|v, Z|w|w, N|r|r.
    quad_damping: tuple[float, float, float, float] = (241.3, 503.8, 265.6, 76.9)
    #: 6-DOF plant only: roll and pitch damping Kp, Mq (linear), K|p|p, M|q|q (quadratic).
    lin_damping_rp: tuple[float, float] = (3.0, 4.9)
    quad_damping_rp: tuple[float, float] = (101.6, 59.9)

    @property
    def m_diag(self) -> np.ndarray:
        """diag(M) of the 4-DOF model: [283.6, 593.2, 499.0, 29.0]."""
        m = self.mass
        return np.array(
            [
                m + self.added_mass[0],
                m + self.added_mass[1],
                m + self.added_mass[2],
                self.inertia[2] + self.added_inertia[2],
            ]
        )


@dataclass(frozen=True)
class ThrusterLayout:
    """SPEC §3 defaults: chi, beta (rad), a, b (m), thrust bound (N)."""

    chi: float = math.pi / 4
    beta: float = 0.0
    a: float = 0.4
    b: float = 0.8
    u_max: float = 500.0

    def theta(self) -> np.ndarray:
        """Thrust configuration matrix (4 x 6): tau = [X, Y, Z, N] = Theta U."""
        c, s = math.cos(self.chi), math.sin(self.chi)
        z = self.b / 2 * s + self.a / 2 * c
        cb = math.cos(self.beta)
        return np.array(
            [
                [c, c, c, c, 0, 0],
                [-s, s, s, -s, 0, 0],
                [0, 0, 0, 0, cb, cb],
                [-z, z, -z, z, 0, 0],
            ]
        )


def steady_speed(lin: float, quad: float, force: float) -> float:
    """Positive root s of lin*s + quad*s^2 = force (force > 0)."""
    if quad == 0.0:
        return force / lin
    return (-lin + math.sqrt(lin * lin + 4.0 * quad * force)) / (2.0 * quad)
