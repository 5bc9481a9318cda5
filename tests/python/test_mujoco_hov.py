"""The HOV dock moves at constant depth, heading pi/3 and 0.5 m/s (SPEC §9)."""

import math

import numpy as np
import pytest

from plant_mujoco import HovMotion, Plant, PlantConfig, frames


def test_hov_motion_kinematics():
    hov = HovMotion()
    assert hov.pose(0.0) == pytest.approx([8, 4, 3, math.pi / 3])
    v = hov.velocity_ned()
    assert np.linalg.norm(v) == pytest.approx(0.5)
    assert math.atan2(v[1], v[0]) == pytest.approx(math.pi / 3)
    assert hov.pose(10.0)[:3] == pytest.approx([8 + 2.5, 4 + 5 * math.sin(math.pi / 3), 3])


def test_dock_origin_in_mujoco_moves_with_the_hov():
    # Read O back from MuJoCo (site position, orientation and velocity) after 4 s of
    # stepping: 1e-9: the pose and velocity are prescribed exactly; a frame mix-up shows up
    # as metres. The velocity is what the cradle's contacts see (test_mujoco_current.py).
    plant = Plant(PlantConfig(scene=PlantConfig().scene))
    plant.reset()
    for _ in range(400):
        plant.step(np.zeros(6), 0.01)
    t = plant.time
    site = plant.physics.named.data
    o_ned = frames.flip(site.site_xpos["hov/O"])
    assert o_ned == pytest.approx(HovMotion().pose(t)[:3], abs=1e-9)
    q = np.zeros(4)
    import mujoco
    mujoco.mju_mat2Quat(q, site.site_xmat["hov/O"])
    roll, pitch, psi = frames.ned_euler_from_mj_quat(q)
    assert psi == pytest.approx(math.pi / 3, abs=1e-9)
    assert o_ned[2] == pytest.approx(3.0, abs=1e-12)  # constant depth
    vel = np.zeros(6)  # [angular, linear] in the world frame
    model = plant.physics.model
    mujoco.mj_objectVelocity(model.ptr, plant.physics.data.ptr, mujoco.mjtObj.mjOBJ_SITE,
                             model.name2id("hov/O", "site"), vel, 0)
    assert frames.flip(vel[3:]) == pytest.approx(HovMotion().velocity_ned(), abs=1e-9)
    assert vel[:3] == pytest.approx(np.zeros(3), abs=1e-12)


def test_bad_hov_parameters_are_rejected():
    with pytest.raises(ValueError, match="body_velocity"):
        HovMotion(body_velocity=(9.0, 0.0)).validate()
