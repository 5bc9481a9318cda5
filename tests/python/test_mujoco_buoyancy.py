"""Buoyancy by gravcomp: neutral, with a restoring roll moment (fluid fidelity)."""

import math

import numpy as np
import pytest

from plant_mujoco import Plant, PlantConfig
from plant_mujoco.hov import HovMotion

FAR = HovMotion(pose0=(1e3, 1e3, 1e3, 0.0), body_velocity=(0.0, 0.0))


def test_neutral_at_rest():
    # Within 1 mm in 10 s (the brief). A 0.1 % buoyancy error (0.116 kg, 1.1 N) moves it
    # about 0.1 m in 10 s, so this catches the gravcomp / mass bookkeeping.
    plant = Plant(PlantConfig())
    start = plant.reset(np.array([1.0, 2.0, 3.0, 0.5, 0, 0, 0, 0]), FAR)
    for _ in range(1000):
        s = plant.step(np.zeros(6), 0.01)
    assert np.linalg.norm(s.x[:3] - start.x[:3]) < 1e-3
    assert abs(s.roll) < 1e-6 and abs(s.pitch) < 1e-6


@pytest.mark.parametrize("axis", ["roll", "pitch"])
def test_righting_moment_is_w_times_bg(axis):
    # BG = 20 cm (models/uuv.xml): W BG sin(angle) = 116 * 9.81 * 0.2 * sin(10 deg)
    # = 39.5 N m from gravcomp about the tilted axis. 1 %: BG 19.8 cm or a mass
    # bookkeeping slip of 1 kg on either point mass fails; BG 15 cm is 25 % off.
    plant = Plant(PlantConfig())
    angle = math.radians(10)
    plant.reset(np.zeros(8), FAR, **{axis: angle})
    dof = plant._free_dofs()[3 + (0 if axis == "roll" else 1)]
    moment = abs(float(plant.physics.data.qfrc_gravcomp[dof]))
    assert moment == pytest.approx(116 * 9.81 * 0.2 * math.sin(angle), rel=0.01)


def test_roll_returns_toward_zero():
    # BG = 20 cm: restoring 228 N m/rad against 9.3 + 11.6 kg m^2 (period ~1.9 s).
    plant = Plant(PlantConfig())
    roll0 = math.radians(10)
    plant.reset(np.zeros(8), FAR, roll=roll0)
    rolls = []
    for _ in range(2000):
        rolls.append(plant.step(np.zeros(6), 0.01).roll)
    rolls = np.abs(np.array(rolls))
    assert rolls[:200].min() < 0.5 * roll0       # swings back through upright within 2 s
    assert rolls[-500:].max() < 0.9 * roll0      # and the swing decays (fluid drag)
    assert rolls.max() <= roll0 * 1.001          # never past the start: it is restoring


def test_pitch_returns_toward_zero():
    plant = Plant(PlantConfig())
    pitch0 = math.radians(10)
    plant.reset(np.zeros(8), FAR, pitch=pitch0)
    pitches = np.abs([plant.step(np.zeros(6), 0.01).pitch for _ in range(300)])
    assert pitches.min() < 0.5 * pitch0
