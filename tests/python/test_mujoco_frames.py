"""Frame conventions (SPEC §1) and thruster layout (SPEC §3) in the MuJoCo plant."""

import math

import numpy as np
import pytest

from plant_mujoco import Plant, PlantConfig, SceneConfig, frames
from plant_mujoco.spec_model import ThrusterLayout
from plant_mujoco.hov import HovMotion

FAR = HovMotion(pose0=(1e3, 1e3, 1e3, 0.0), body_velocity=(0.0, 0.0))
FIDELITIES = ("fluid", "matched")


def test_wrap_angle_half_open():
    assert frames.wrap_angle(math.pi) == math.pi
    assert frames.wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert frames.wrap_angle(7.0) == pytest.approx(7.0 - 2 * math.pi, abs=1e-15)


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (0.1, -0.2, 2.5), (-0.3, 0.4, -3.0)])
def test_euler_round_trip_through_mujoco_quaternion(rpy):
    # 1e-12: pure floating point; a wrong sign in the flip would give O(1) errors.
    q = frames.mj_quat_from_ned_euler(*rpy)
    assert np.allclose(frames.ned_euler_from_mj_quat(q), rpy, atol=1e-12)


def test_ned_heading_is_negative_mujoco_yaw():
    # NED heading +90 deg (east) is a -90 deg turn about MuJoCo's up axis: body x -> -y_mj.
    q = frames.mj_quat_from_ned_euler(0.0, 0.0, math.pi / 2)
    rot = np.zeros(9)
    import mujoco
    mujoco.mju_quat2Mat(rot, q)
    assert np.allclose(rot.reshape(3, 3) @ [1, 0, 0], [0, -1, 0], atol=1e-12)
    assert np.allclose(frames.flip([0, -1, 0]), [0, 1, 0])  # = NED east


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_thruster_wrench_equals_spec_theta(fidelity):
    # MuJoCo's actuator geometry, converted to FRD, must be SPEC §3's Theta (1e-6: the
    # XML writes cos 45 deg with 8 digits); a swapped thruster breaks it by O(0.1-1).
    plant = Plant(PlantConfig(scene=SceneConfig(fidelity=fidelity)))
    w = plant.thrust_wrench_matrix()
    force_frd = np.array([frames.flip(w[:3, i]) for i in range(6)]).T
    torque_frd = np.array([frames.flip(w[3:, i]) for i in range(6)]).T
    tau = np.vstack([force_frd, torque_frd[2]])  # X, Y, Z, N
    assert np.allclose(tau, ThrusterLayout().theta(), atol=1e-6)
    assert np.allclose(torque_frd[0], 0.0, atol=1e-12)  # no roll moment from any thruster


def _run(fidelity, thrust, psi0=0.0, seconds=1.0):
    # Without the tail fins: they make the fluid hull fore-aft asymmetric on purpose
    # (heave pitches it, yaw drags it sideways), and these tests check the frame
    # conventions by exact symmetry.
    plant = Plant(PlantConfig(scene=SceneConfig(fidelity=fidelity, tail_fins=False)))
    plant.reset(np.array([0, 0, 0, psi0, 0, 0, 0, 0]), FAR)
    for _ in range(round(seconds / 0.01)):
        s = plant.step(thrust, 0.01)
    return s


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_surge_moves_north_at_heading_zero(fidelity):
    s = _run(fidelity, [100, 100, 100, 100, 0, 0])
    assert s.x[0] > 0.1 and s.x[4] > 0.1          # north, surge
    assert abs(s.x[1]) < 1e-9 and abs(s.x[2]) < 1e-6 and abs(s.x[3]) < 1e-9


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_surge_moves_east_at_heading_90(fidelity):
    s = _run(fidelity, [100, 100, 100, 100, 0, 0], psi0=math.pi / 2)
    assert s.x[1] > 0.1 and abs(s.x[0]) < 1e-6


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_positive_yaw_thrust_turns_clockwise(fidelity):
    # Yaw row of Theta is [-Z, Z, -Z, Z]: this thrust is a pure positive N.
    s = _run(fidelity, [-50, 50, -50, 50, 0, 0])
    assert s.x[7] > 0.05 and s.x[3] > 0.02       # r > 0, psi increasing (NED)
    assert np.linalg.norm(s.x[:3]) < 1e-6


@pytest.mark.parametrize("fidelity", FIDELITIES)
def test_vertical_thrusters_push_down(fidelity):
    s = _run(fidelity, [0, 0, 0, 0, 100, 100])
    assert s.x[2] > 0.1 and s.x[6] > 0.1          # +z NED, +w
    assert abs(s.pitch) < 1e-6
