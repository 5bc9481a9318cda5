"""Matched fidelity against an independent integration of SPEC §2 (oracle.py)."""

import math

import numpy as np
import pytest

import oracle
from plant_mujoco import Plant, PlantConfig, SceneConfig
from plant_mujoco.hov import HovMotion

DT = 0.01
N = 2000  # 20 s
FAR = HovMotion(pose0=(1e3, 1e3, 1e3, 0.0), body_velocity=(0.0, 0.0))


def rich_thrust(seed=7):
    """Steps (held 0.5-2 s) plus sinusoids in surge, sway, heave and yaw, allocated with
    pinv(Theta), plus null-space thrust (must cancel); explicit seeded random state."""
    rng = np.random.default_rng(seed)
    t = np.arange(N) * DT

    def signal(amp, step_amp):
        edges = np.cumsum(rng.uniform(0.5, 2.0, 40))
        levels = rng.uniform(-step_amp, step_amp, 41)
        return levels[np.searchsorted(edges, t)] + amp * np.sin(2 * np.pi * t / rng.uniform(2, 8) + rng.uniform(0, 6.3))

    tau = np.stack([signal(150, 200), signal(150, 200), signal(150, 200), signal(20, 25)], axis=1)
    u = tau @ np.linalg.pinv(oracle.THETA).T
    u[:, :4] += signal(60, 60)[:, None] * np.array([1, 1, -1, -1])  # horizontal null space
    u[:, 4:] += signal(60, 60)[:, None] * np.array([1, -1])         # pitch only: locked
    return np.clip(u, -500, 500)


@pytest.fixture(scope="module")
def thrust():
    return rich_thrust()


@pytest.fixture(scope="module")
def reference(thrust):
    ref = oracle.integrate(np.zeros(8), thrust, DT)
    # The sequence stays inside SPEC §5's state box, where the controller operates.
    assert np.all(np.abs(ref[:, 4:7]) <= 2.0) and np.all(np.abs(ref[:, 7]) <= 1.0)
    assert np.abs(ref[:, 4:]).max() > 0.5  # and it does move
    return ref


def errors(timestep, thrust, reference):
    plant = Plant(PlantConfig(scene=SceneConfig(fidelity="matched", timestep=timestep)))
    xs = [plant.reset(np.zeros(8), FAR).x]
    for u in thrust:
        xs.append(plant.step(u, DT).x)
    e = np.array(xs) - reference
    pos = np.linalg.norm(e[:, :3], axis=1).max()
    psi = np.abs((e[:, 3] + math.pi) % (2 * math.pi) - math.pi).max()
    return pos, math.degrees(psi)


@pytest.fixture(scope="module")
def coarse(thrust, reference):
    return errors(0.01, thrust, reference)


def test_matched_plant_tracks_spec_model(coarse):
    # 0.15 m / 3 deg over 20 s (the brief's bounds). Observed 0.008 m, 0.45 deg.
    # A 10 % error in M11 alone moves the oracle by 0.39 m and 17 deg; a wrong Munk
    # sign by metres: both fail.
    pos, psi = coarse
    assert pos < 0.15
    assert psi < 3.0


def test_difference_is_step_size_error(coarse, thrust, reference):
    # Five times smaller steps: MuJoCo's semi-implicit Euler is first order, so the
    # difference must shrink ~5x (required: 4x). A modelling error would not shrink.
    fine = errors(0.002, thrust, reference)
    assert fine[0] < coarse[0] / 4
    assert fine[1] < coarse[1] / 4
