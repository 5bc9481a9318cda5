"""Calibration of MuJoCo's ellipsoid fluid model against SPEC §2 damping.

MuJoCo's ellipsoid model (computation/fluid.rst) has, with viscosity 0, only
quadratic drag. For motion along one semi-axis i of an ellipsoid with semi-axes
r = (rx, ry, rz) it reduces to ``f_i = -k_i |v_i| v_i`` with

    k_i = rho * (C_blunt * A_i + C_slender * (A_max - A_i)),
    A_i = pi * r_j * r_k,  A_max = pi * r_max * r_mid,

and for rotation about z (when rz's swept inertia is the largest, as here)
``g_z = -rho * C_angular * I_Dz |w_z| w_z`` with ``I_Dz = 8 pi / 15 rz max(rx, ry)^4``.

SPEC §2 has linear + quadratic damping, so a purely quadratic model can match it
only approximately: ``fit_fluidcoef`` picks (C_blunt, C_slender) that minimise the
largest relative error of the steady speed ``sqrt(F / k_i)`` against the SPEC
root of ``lin s + quad s^2 = F`` over the calibration forces for surge, sway and
heave, and C_angular the same way for yaw. The hull semi-axes are a design choice
(models/uuv.xml): with the SPEC's sway drag about twice its heave drag, the
ellipsoid must be taller than wide, or no coefficients reach 15 %.

The hull is not the only drag: the horizontal tail fins (models/uuv.xml) are thin
ellipsoids of their own with fixed coefficients, and their drag along each axis
(``fin_drag_coefficients``, mostly heave: about 106 |w| w N for the pair) is part of
the total the fit matches, ``k_i = k_hull_i + k_fins_i``.

``measure_steady_speeds`` checks the result by simulation in the full plant, attitude
free: under pure heave thrust the fins' drag at the tail pitches the vehicle against
its BG (13 deg at 800 N), which leaves the heave speed within 0.2 % of the level one.

The hull's Kutta lift coefficient is 0, not MuJoCo's default 1: Kutta-Joukowski
lift needs a sharp trailing edge, which the fins have and a bluff ellipsoid hull does
not; with 1, the hull under pure heave thrust is unstable in surge (it starts to glide:
0.6 m/s surge and 0.68 m/s heave at 400 N, SPEC 1.23 m/s).
Run ``python -m plant_mujoco calibrate`` to print both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from .spec_model import SpecParams, steady_speed

#: Forces (N) for surge, sway, heave and moments (N m) for yaw used in the fit.
CALIBRATION_FORCES = (100.0, 400.0, 800.0)
CALIBRATION_MOMENTS = (10.0, 30.0, 60.0)
#: Index into SpecParams.lin_damping / quad_damping for each calibrated axis.
AXES = {"surge": 0, "sway": 1, "heave": 2}


@dataclass(frozen=True)
class FluidCoef:
    """The five MuJoCo fluidcoef entries."""

    blunt: float
    slender: float
    angular: float
    kutta: float = 0.0
    magnus: float = 1.0

    def as_tuple(self) -> tuple[float, float, float, float, float]:
        return (self.blunt, self.slender, self.angular, self.kutta, self.magnus)


def axis_drag_coefficients(
    semi_axes: tuple[float, float, float], blunt: float, slender: float, density: float
) -> np.ndarray:
    """k_i (N s^2/m^2) of MuJoCo's ellipsoid drag for motion along each body axis."""
    r = np.asarray(semi_axes, dtype=float)
    r_sorted = np.sort(r)
    a_max = math.pi * r_sorted[2] * r_sorted[1]
    a_proj = math.pi * np.array([r[1] * r[2], r[0] * r[2], r[0] * r[1]])
    return density * (blunt * a_proj + slender * (a_max - a_proj))


def yaw_drag_coefficient(
    semi_axes: tuple[float, float, float], angular: float, slender: float, density: float
) -> float:
    """k_r (N m s^2) of MuJoCo's angular drag for rotation about the body z axis."""
    return float(angular_drag_coefficients(semi_axes, angular, slender, density)[2])


def angular_drag_coefficients(
    semi_axes: tuple[float, float, float], angular: float, slender: float, density: float
) -> np.ndarray:
    """k (N m s^2) of MuJoCo's angular drag for rotation about each body axis (roll, pitch, yaw)."""
    rx, ry, rz = semi_axes
    i_d = (8 * math.pi / 15) * np.array(
        [rx * max(ry, rz) ** 4, ry * max(rx, rz) ** 4, rz * max(rx, ry) ** 4]
    )
    return density * (angular * i_d + slender * (i_d.max() - i_d))


def spec_speed(axis: str, force: float, spec: SpecParams = SpecParams()) -> float:
    """SPEC §2 steady speed along `axis` ('surge', 'sway', 'heave', 'yaw') under `force`."""
    i = 3 if axis == "yaw" else AXES[axis]
    return steady_speed(spec.lin_damping[i], spec.quad_damping[i], force)


def fin_drag_coefficients(model) -> np.ndarray:
    """Summed k_i (N s^2/m^2) along the hull axes of the UUV's fin geoms (names ``*fin*``)
    in a compiled MuJoCo model (fins are aligned with the hull axes)."""
    total = np.zeros(3)
    for g in range(model.ngeom):
        name = model.id2name(g, "geom") or ""
        if name.startswith("uuv/") and "fin" in name and model.geom_fluid[g, 0] > 0:
            c = model.geom_fluid[g]
            total += axis_drag_coefficients(tuple(model.geom_size[g]), c[1], c[2], float(model.opt.density))
    return total


def _relative_errors(k: np.ndarray, spec: SpecParams) -> np.ndarray:
    errs = []
    for axis, i in AXES.items():
        for f in CALIBRATION_FORCES:
            errs.append(math.sqrt(f / k[i]) / spec_speed(axis, f, spec) - 1.0)
    return np.array(errs)


def fit_fluidcoef(
    semi_axes: tuple[float, float, float],
    density: float = 1025.0,
    spec: SpecParams = SpecParams(),
    extra_drag: np.ndarray = np.zeros(3),
) -> FluidCoef:
    """Minimax fit of (blunt, slender) for surge/sway/heave and angular for yaw;
    `extra_drag` is the fixed drag of other geoms (the fins) along each axis."""

    def worst(p: np.ndarray) -> float:
        if p[0] <= 0 or p[1] < 0:
            return 1e9
        k = axis_drag_coefficients(semi_axes, p[0], p[1], density) + extra_drag
        return float(np.abs(_relative_errors(k, spec)).max())

    lin = minimize(worst, x0=[0.5, 0.25], method="Nelder-Mead",
                   options={"xatol": 1e-7, "fatol": 1e-10, "maxiter": 4000})
    blunt, slender = (float(v) for v in lin.x)

    def worst_yaw(p: np.ndarray) -> float:
        if p[0] <= 0:
            return 1e9
        k = yaw_drag_coefficient(semi_axes, p[0], slender, density)
        return max(abs(math.sqrt(n / k) / spec_speed("yaw", n, spec) - 1.0)
                   for n in CALIBRATION_MOMENTS)

    ang = minimize(worst_yaw, x0=[1.0], method="Nelder-Mead",
                   options={"xatol": 1e-7, "fatol": 1e-10})
    return FluidCoef(blunt=blunt, slender=slender, angular=float(ang.x[0]))


def axis_thrust(axis: str, force: float, layout=None) -> np.ndarray:
    """Thruster forces giving a pure body force `force` along `axis` (SPEC §3 layout)."""
    from .spec_model import ThrusterLayout

    layout = layout or ThrusterLayout()
    c, s, cb = math.cos(layout.chi), math.sin(layout.chi), math.cos(layout.beta)
    if axis == "surge":
        return np.array([1, 1, 1, 1, 0, 0]) * force / (4 * c)
    if axis == "sway":
        return np.array([-1, 1, 1, -1, 0, 0]) * force / (4 * s)
    if axis == "heave":
        return np.array([0, 0, 0, 0, 1, 1]) * force / (2 * cb)
    raise ValueError(f"axis must be surge, sway or heave, got {axis!r}")


def measure_steady_speeds(plant, settle_time: float = 8.0, average_time: float = 1.0,
                          dt: float = 0.01) -> dict[tuple[str, float], float]:
    """Simulated steady body speed for each (axis, force) of the calibration set.

    Each run starts at rest, holds the thrust for `settle_time` and averages the body
    velocity along the axis over the last `average_time`. The dock is put far away.
    """
    from .hov import HovMotion

    far = HovMotion(pose0=(1e3, 1e3, 1e3, 0.0), body_velocity=(0.0, 0.0))
    n_total = round(settle_time / dt)
    n_avg = round(average_time / dt)
    out = {}
    for axis, i in AXES.items():
        for f in CALIBRATION_FORCES:
            plant.reset(np.zeros(8), far)
            u = axis_thrust(axis, f)
            speeds = []
            for k in range(n_total):
                s = plant.step(u, dt)
                if k >= n_total - n_avg:
                    speeds.append(s.x[4 + i])
            out[(axis, f)] = float(np.mean(speeds))
    return out


def calibration_table() -> str:
    """Text table: fitted fluidcoef for the model's hull, and simulated vs SPEC speeds."""
    from .plant import Plant, PlantConfig

    plant = Plant(PlantConfig())
    hull = plant.physics.named.model.geom_size["uuv/hull"]
    density = float(plant.physics.model.opt.density)
    fins = fin_drag_coefficients(plant.physics.model)
    fit = fit_fluidcoef(tuple(hull), density, extra_drag=fins)
    used = plant.physics.named.model.geom_fluid["uuv/hull"][1:6]
    lines = [
        f"hull semi-axes {tuple(round(float(v), 4) for v in hull)} m, density {density:g} kg/m^3",
        f"fin drag k (surge, sway, heave) {' '.join(f'{v:.2f}' for v in fins)} N s^2/m^2",
        f"fit fluidcoef   {' '.join(f'{v:.4f}' for v in fit.as_tuple())}",
        f"model fluidcoef {' '.join(f'{v:.4f}' for v in used)}",
        "",
        f"{'axis':6} {'F (N)':>6} {'MuJoCo (m/s)':>13} {'SPEC (m/s)':>11} {'error':>7}",
    ]
    for (axis, f), speed in measure_steady_speeds(plant).items():
        ref = spec_speed(axis, f)
        lines.append(f"{axis:6} {f:6.0f} {speed:13.4f} {ref:11.4f} {speed / ref - 1:+7.1%}")
    return "\n".join(lines)
