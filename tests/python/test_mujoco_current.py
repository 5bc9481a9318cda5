"""The sea current (`current_ned`, the medium's velocity) against Galilean invariance: in a
uniform, constant current a vehicle moves relative to the water exactly as it does in still
water, so every force of the water (drag, the added mass and its Munk moment, MuJoCo's fluid
model) must see the velocity relative to it (Fossen's relative-velocity model)."""

import math

import numpy as np
import pytest

from plant_mujoco import HovMotion, Plant, PlantConfig, SceneConfig

DT = 0.01
FAR = HovMotion(pose0=(1e3, 1e3, 1e3, 0.0), body_velocity=(0.0, 0.0))
CURRENT = np.array([0.4, -0.3, 0.2])  # NED, m/s
PSI0 = 0.7


def body_to_ned(roll, pitch, psi):
    """Rz(psi) Ry(pitch) Rx(roll): body (FRD) to NED, written here from the convention."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(psi), math.sin(psi))
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def seen_from_the_water(s, t):
    """State [x..r, roll, pitch] relative to water that has moved CURRENT t since t = 0."""
    x = s.x.copy()
    x[:3] -= CURRENT * t
    x[4:7] -= body_to_ned(s.roll, s.pitch, x[3]).T @ CURRENT
    return np.concatenate([x, [s.roll, s.pitch]])


def runs(fidelity, seconds=4.0, seed=11):
    """The same thrust (random steps held 0.5 s) twice: in the current, starting at rest
    relative to the ground, seen from the water; and in still water, starting at the
    water's velocity relative to that vehicle, minus the current."""
    rng = np.random.default_rng(seed)
    thrust = np.repeat(rng.uniform(-400, 400, size=(round(seconds / 0.5), 6)), round(0.5 / DT), axis=0)
    in_current = Plant(PlantConfig(scene=SceneConfig(fidelity=fidelity, current_ned=tuple(CURRENT))))
    still = Plant(PlantConfig(scene=SceneConfig(fidelity=fidelity)))
    x0 = np.array([0.0, 0.0, 0.0, PSI0, 0.0, 0.0, 0.0, 0.0])
    a = [seen_from_the_water(in_current.reset(x0, FAR), 0.0)]
    x0[4:7] = -body_to_ned(0.0, 0.0, PSI0).T @ CURRENT
    s = still.reset(x0, FAR)
    b = [np.concatenate([s.x, [s.roll, s.pitch]])]
    for k, u in enumerate(thrust):
        a.append(seen_from_the_water(in_current.step(u, DT), (k + 1) * DT))
        s = still.step(u, DT)
        b.append(np.concatenate([s.x, [s.roll, s.pitch]]))
    return np.array(a), np.array(b)


@pytest.mark.parametrize("fidelity", ["matched", "fluid"])
def test_a_vehicle_moves_through_a_current_as_through_still_water(fidelity):
    a, b = runs(fidelity)
    assert np.abs(a[0] - b[0]).max() < 1e-12  # the same start, seen from the water (to rounding)
    e = np.abs(a - b).max(axis=0)
    print(f"{fidelity}: max |in current - in still water| per state [x..r, roll, pitch]:",
          np.array2string(e, precision=2))
    assert np.abs(b[:, 4:8]).max() > 0.5  # the thrust does move it
    # Only rounding differs (observed 7e-15 at most). Measured with the added-mass
    # remainder on the velocity over the ground, as before 2026-12-21: 85 cm and 1.6 rad
    # (matched), 42 cm and 0.94 rad (fluid); with it on the relative velocity but its
    # midpoint and warm start from the ground velocity's derivative: 3 mm and 1 mm, then
    # with that midpoint mended, 1e-4 m.
    assert e.max() < 1e-9, e
