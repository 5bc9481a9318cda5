"""Independent integration of the SPEC §2 4-DOF model (test oracle).

Written from SPEC §2 and §3 alone; shares no code with plant_mujoco.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

M = np.array([116 + 167.6, 116 + 477.2, 116 + 383.0, 13.1 + 15.9])
LIN = np.array([26.9, 35.8, 0.0, 3.5])
QUAD = np.array([241.3, 503.8, 265.6, 76.9])
CHI, A, B = math.pi / 4, 0.4, 0.8
_c, _s = math.cos(CHI), math.sin(CHI)
_Z = B / 2 * _s + A / 2 * _c
THETA = np.array([
    [_c, _c, _c, _c, 0, 0],
    [-_s, _s, _s, -_s, 0, 0],
    [0, 0, 0, 0, 1, 1],
    [-_Z, _Z, -_Z, _Z, 0, 0],
])


def rhs(_t, x, tau):
    psi = x[3]
    u, v, w, r = x[4:]
    nu = x[4:]
    kin = [u * math.cos(psi) - v * math.sin(psi), u * math.sin(psi) + v * math.cos(psi), w, r]
    cor = np.array([-M[1] * v * r, M[0] * u * r, 0.0, (M[1] - M[0]) * u * v])
    damp = (LIN + QUAD * np.abs(nu)) * nu
    return np.concatenate([kin, (tau - cor - damp) / M])


def integrate(x0, thrusts, dt):
    """State after each ZOH interval of length dt (rows: thrust vectors)."""
    x = np.asarray(x0, dtype=float)
    out = [x]
    for u in thrusts:
        sol = solve_ivp(rhs, (0.0, dt), x, method="DOP853", rtol=1e-11, atol=1e-12,
                        args=(THETA @ u,))
        x = sol.y[:, -1]
        out.append(x)
    return np.array(out)
