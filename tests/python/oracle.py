"""Independent integrations (test oracles): the SPEC §2 4-DOF model, and the 6-DOF
rigid body with SPEC §2's added mass and models/uuv.xml's buoyancy couple in an inviscid
fluid (Kirchhoff's equations).

Written from SPEC §2 and §3 and uuv.xml's documented masses alone; shares no code with
plant_mujoco.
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


# 6-DOF, inviscid: uuv.xml's rigid body (116 kg at G: the hull's inertia plus two 49.3617 kg
# point masses 0.235 m above and below G) with SPEC §2's added mass and inertia, and the
# buoyancy couple those point masses make (net lift above G, net weight below: W BG with
# BG = 0.2 m). Body frame FRD, NED world, no damping.
_POINT_INERTIA = 2 * 49.3617 * 0.235 ** 2
M6_TRANSLATION = np.array([116 + 167.6, 116 + 477.2, 116 + 383.0])
M6_ROTATION = np.array([3.848 + _POINT_INERTIA + 11.6, 9.448 + _POINT_INERTIA + 15.5, 13.1 + 15.9])
W_BG = 2 * 49.3617 * 9.81 * 0.235  # N m


def quat_from_euler(roll, pitch, psi):
    """Body (FRD) to NED quaternion (w, x, y, z) of the ZYX Euler angles."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def euler_from_quat(q):
    w, x, y, z = q / np.linalg.norm(q)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, psi


def body_to_ned(roll, pitch, psi):
    """Rz(psi) Ry(pitch) Rx(roll): the rotation from the body (FRD) to NED."""
    return rotation(quat_from_euler(roll, pitch, psi))


def rotation(q):
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def rhs6(_t, s):
    """[p NED, q, v FRD, omega FRD]: Kirchhoff's equations with the couple."""
    q, v, w = s[3:7], s[7:10], s[10:13]
    r = rotation(q)
    down = r.T @ np.array([0.0, 0.0, 1.0])
    couple = W_BG * np.array([-down[1], down[0], 0.0])
    qw, qx, qy, qz = q
    qdot = 0.5 * np.array([-qx * w[0] - qy * w[1] - qz * w[2], qw * w[0] + qy * w[2] - qz * w[1],
                           qw * w[1] + qz * w[0] - qx * w[2], qw * w[2] + qx * w[1] - qy * w[0]])
    vdot = -np.cross(w, M6_TRANSLATION * v) / M6_TRANSLATION
    wdot = (couple - np.cross(w, M6_ROTATION * w) - np.cross(v, M6_TRANSLATION * v)) / M6_ROTATION
    return np.concatenate([r @ v, qdot, vdot, wdot])


def integrate6_inviscid(x0, roll, pitch, seconds, dt):
    """Rows [x, y, z, psi, u, v, w, r, roll, pitch] every dt from SPEC §1 state x0 (its
    p and q zero) with roll and pitch, no thrust."""
    s0 = np.concatenate([x0[:3], quat_from_euler(roll, pitch, x0[3]), x0[4:7], [0.0, 0.0, x0[7]]])
    t = np.linspace(0.0, seconds, round(seconds / dt) + 1)
    sol = solve_ivp(rhs6, (0.0, seconds), s0, t_eval=t, method="DOP853", rtol=1e-11, atol=1e-12)
    rows = []
    for s in sol.y.T:
        roll, pitch, psi = euler_from_quat(s[3:7])
        rows.append([*s[:3], psi, *s[7:10], s[12], roll, pitch])
    return np.array(rows)
