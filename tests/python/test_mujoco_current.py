"""The plant against Galilean invariance. In a uniform, constant sea current (`current_ned`,
the medium's velocity) a vehicle moves relative to the water exactly as it does in still
water, so every force of the water (drag, the added mass and its Munk moment, MuJoCo's fluid
model) must see the velocity relative to it (Fossen's relative-velocity model). And with the
HOV moving too, at the water's velocity, a docking must go as it does with both at rest, so
the cradle's contacts must see the HOV's velocity."""

import numpy as np
import pytest

from oracle import body_to_ned
from plant_mujoco import HovMotion, Plant, PlantConfig, SceneConfig

DT = 0.01
FAR = HovMotion(pose0=(1e3, 1e3, 1e3, 0.0), body_velocity=(0.0, 0.0))
CURRENT = np.array([0.4, -0.3, 0.2])  # NED, m/s
PSI0 = 0.7


def seen_from_the_water(s, t, current=CURRENT):
    """State [x..r, roll, pitch] relative to water that has moved `current` t since t = 0."""
    x = s.x.copy()
    x[:3] -= current * t
    x[4:7] -= body_to_ned(s.roll, s.pitch, x[3]).T @ current
    return np.concatenate([x, [s.roll, s.pitch]])


def runs(fidelity, seconds=4.0, seed=11):
    """The same thrust (random steps held 0.5 s) twice: in the current, starting at rest
    over the ground, seen from the water; and in still water, starting at minus the
    current (the first vehicle's velocity relative to its water)."""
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


def docking_runs(fidelity, seconds=3.0, seed=12):
    """The same thrust twice, the UUV 0.4 m behind the dock origin and driven into the
    cradle: the HOV still in still water, and the HOV, the water and the UUV all moving
    at the dock's 0.5 m/s; the second seen from the water (which moves with the HOV)."""
    moving = HovMotion()
    still = HovMotion(pose0=moving.pose0, body_velocity=(0.0, 0.0))
    v_dock = moving.velocity_ned()
    rng = np.random.default_rng(seed)
    # Forward into the funnel, with random sway, heave and yaw that make it slide on the
    # petals and rails.
    tau = np.repeat(rng.uniform(-1, 1, size=(round(seconds / 0.25), 6)), round(0.25 / DT), axis=0)
    thrust = 150.0 * tau + np.array([120.0, 120.0, 120.0, 120.0, 0.0, 0.0])
    x, y, z, psi = moving.pose0
    behind = body_to_ned(0.0, 0.0, psi) @ np.array([-0.4, 0.0, 0.0])
    x0 = np.array([x + behind[0], y + behind[1], z, psi, 0.0, 0.0, 0.0, 0.0])
    a_plant = Plant(PlantConfig(scene=SceneConfig(fidelity=fidelity)))
    b_plant = Plant(PlantConfig(scene=SceneConfig(fidelity=fidelity, current_ned=tuple(v_dock))))
    s = a_plant.reset(x0, still)
    a = [np.concatenate([s.x, [s.roll, s.pitch]])]
    x0[4:7] = body_to_ned(0.0, 0.0, psi).T @ v_dock
    b = [seen_from_the_water(b_plant.reset(x0, moving), 0.0, v_dock)]
    contact = 0
    for k, u in enumerate(thrust):
        s = a_plant.step(u, DT)
        a.append(np.concatenate([s.x, [s.roll, s.pitch]]))
        b.append(seen_from_the_water(b_plant.step(u, DT), (k + 1) * DT, v_dock))
        contact += a_plant.cradle_contact()
    return np.array(a), np.array(b), contact


@pytest.mark.parametrize("fidelity", ["matched", "fluid"])
def test_a_docking_with_the_hov_and_the_water_moving_is_the_docking_at_rest(fidelity):
    a, b, contact = docking_runs(fidelity)
    e = np.abs(a - b).max(axis=0)
    print(f"{fidelity}: {contact} steps in contact with the cradle; max |moving - at rest| per state "
          f"[x..r, roll, pitch]:", np.array2string(e, precision=2))
    assert contact > 50  # it does slide on the cradle
    # Only rounding differs (observed 4e-13 at most). Measured with the HOV as a mocap
    # body, as before 2026-12-21, whose contacts miss its velocity: 15 cm, 0.18 rad and
    # 1.1 rad/s apart (matched), 0.58 m/s in surge (fluid).
    assert e.max() < 1e-9, e
