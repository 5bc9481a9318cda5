"""Docking detector: pure cases and the cradle geometry in the composed scene."""

import numpy as np
import pytest

from plant_mujoco import DockCriteria, HovMotion, Plant, PlantConfig, detect
from plant_mujoco.frames import yaw_rotation

ZERO = np.zeros(3)


@pytest.mark.parametrize(
    "probe_offset, rel_speed, contact, docked",
    [
        (0.0, 0.0, False, True),     # probe at throat, same velocity
        (0.049, 0.049, False, True),  # just inside both tolerances
        (0.051, 0.0, False, False),  # probe 5.1 cm off
        (0.0, 0.051, False, False),  # too fast
        (0.3, 0.01, True, True),     # resting against the cradle, slow
        (0.3, 0.5, True, False),     # hitting the cradle at speed is no docking
    ],
)
def test_detect_cases(probe_offset, rel_speed, contact, docked):
    s = detect(np.array([probe_offset, 0, 0]), ZERO, np.array([0.5 + rel_speed, 0, 0]),
               np.array([0.5, 0, 0]), contact, DockCriteria())
    assert s.docked is docked


def _state_at_dock(t, offset_body=np.zeros(3), extra_velocity=np.zeros(3)):
    hov = HovMotion()
    x, y, z, psi = hov.pose(t)
    p = np.array([x, y, z]) + yaw_rotation(psi) @ offset_body
    nu = yaw_rotation(psi).T @ (hov.velocity_ned() + extra_velocity)
    return np.array([*p, psi, *nu, 0.0])


@pytest.fixture(scope="module")
def plant():
    p = Plant(PlantConfig())
    p.reset()
    return p


def test_uuv_with_g_at_o_is_docked_and_rests_clear_of_the_cradle(plant):
    plant.set_state(_state_at_dock(5.0), 5.0)
    s = plant.dock_status()
    assert s.docked and s.probe_distance < 1e-9 and s.relative_speed < 1e-9
    assert plant.physics.data.ncon == 0  # O is placed so the docked UUV touches nothing


def test_uuv_behind_the_dock_is_not_docked(plant):
    plant.set_state(_state_at_dock(5.0, offset_body=np.array([-0.2, 0, 0])), 5.0)
    s = plant.dock_status()
    assert not s.docked and s.probe_distance == pytest.approx(0.2, abs=1e-9)


def test_uuv_in_place_but_moving_is_not_docked(plant):
    plant.set_state(_state_at_dock(5.0, extra_velocity=np.array([0.1, 0, 0])), 5.0)
    assert not plant.dock_status().docked


def test_uuv_pushed_down_touches_the_cradle(plant):
    # The rails sit 50 mm below the hull (models/hov_dock.xml): 4 cm lower (NED +z) it
    # is still clear, 6 cm lower the hull meets the rails and that is cradle contact.
    plant.set_state(_state_at_dock(5.0, offset_body=np.array([0, 0, 0.04])), 5.0)
    assert not plant.cradle_contact()
    plant.set_state(_state_at_dock(5.0, offset_body=np.array([0, 0, 0.06])), 5.0)
    assert plant.cradle_contact()
