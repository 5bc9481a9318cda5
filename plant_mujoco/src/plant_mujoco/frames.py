"""The one place where SPEC §1 frames (NED world, FRD body) meet MuJoCo's frames.

Convention
----------
MuJoCo works Z-up here (default gravity ``(0, 0, -9.81)``, default free camera).
We use:

* MuJoCo world = **NWU** (x north, y west, z up),
* MuJoCo body  = **FLU** (x forward, y port, z up), origin at G.

Both are the SPEC frame turned by pi about its x axis, so one constant proper
rotation ``S = diag(1, -1, -1)`` (``S = S^T = S^-1``) maps every vector either way:
``p_mj = S p_ned``, ``v_flu = S v_frd``, ``omega_flu = S omega_frd``,
``f_flu = S f_frd``. Rotations are conjugated: ``R_mj = S R_ned S``; with
``R_ned = Rz(psi) Ry(theta) Rx(phi)`` this is ``Rz(-psi) Ry(-theta) Rx(phi)``,
and for a quaternion ``(w, x, y, z)`` it is ``(w, x, -y, -z)``.

So a NED heading psi is a MuJoCo yaw of ``-psi`` (clockwise seen from above is
positive in NED and negative about MuJoCo's up axis).
"""

from __future__ import annotations

import math

import numpy as np

#: NED <-> NWU and FRD <-> FLU (its own inverse).
S = np.diag([1.0, -1.0, -1.0])
_S_DIAG = np.array([1.0, -1.0, -1.0])


def wrap_angle(a: float) -> float:
    """Wrap an angle to (-pi, pi] (SPEC §1)."""
    w = math.fmod(a, 2.0 * math.pi)
    if w <= -math.pi:
        w += 2.0 * math.pi
    elif w > math.pi:
        w -= 2.0 * math.pi
    return w


def flip(v: np.ndarray) -> np.ndarray:
    """Map a 3-vector NED->NWU, NWU->NED, FRD->FLU or FLU->FRD (all the same map)."""
    return np.asarray(v, dtype=float) * _S_DIAG


def flip_quat(q: np.ndarray) -> np.ndarray:
    """Map an attitude quaternion (w, x, y, z) between the SPEC and MuJoCo frames."""
    w, x, y, z = np.asarray(q, dtype=float)
    return np.array([w, x, -y, -z])


def quat_from_euler_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion (w, x, y, z) of ``Rz(yaw) Ry(pitch) Rx(roll)`` (same frame in and out)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def euler_zyx_from_quat(q: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a unit quaternion, ZYX convention, yaw wrapped to (-pi, pi]."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, wrap_angle(yaw)


def mj_quat_from_ned_euler(roll: float, pitch: float, psi: float) -> np.ndarray:
    """MuJoCo (NWU/FLU) body quaternion of a NED attitude (roll, pitch, heading)."""
    return flip_quat(quat_from_euler_zyx(roll, pitch, psi))


def ned_euler_from_mj_quat(q_mj: np.ndarray) -> tuple[float, float, float]:
    """NED (roll, pitch, heading) of a MuJoCo (NWU/FLU) body quaternion."""
    return euler_zyx_from_quat(flip_quat(q_mj))


def yaw_rotation(psi: float) -> np.ndarray:
    """Body (FRD) -> NED rotation for heading psi with zero roll and pitch."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
