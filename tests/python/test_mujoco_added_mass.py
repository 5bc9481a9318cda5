"""Added mass: the plant's initial acceleration is F / M with SPEC §2's M, per axis, and the
fluid plant without drag follows Kirchhoff's 6-DOF equations (oracle.py)."""

import math

import numpy as np
import pytest

import oracle

from plant_mujoco import HovMotion, Plant, PlantConfig, SceneConfig
from plant_mujoco.added_mass import AddedMassRemainder
from plant_mujoco.calibration import axis_thrust

FAR = HovMotion(pose0=(1e3, 1e3, 1e3, 0.0), body_velocity=(0.0, 0.0))
M = {"surge": 283.6, "sway": 593.2, "heave": 499.0}
INDEX = {"surge": 4, "sway": 5, "heave": 6}


@pytest.mark.parametrize("fidelity", ["fluid", "matched"])
@pytest.mark.parametrize("axis", list(M))
def test_initial_acceleration_uses_spec_mass(fidelity, axis):
    # 100 N from rest for 0.02 s: du = F / M * t within 1 % (drag at 7 mm/s is < 0.1 %
    # of the thrust; after a thrust step the fixed point (4 iterations, factor 0.52)
    # lags by ~0.4 %; with 2 iterations it is 1.7 % and fails). Surge with only the
    # isotropic armature would be 593.2 kg (off by 52 %), without any added mass 116 kg.
    plant = Plant(PlantConfig(scene=SceneConfig(fidelity=fidelity)))
    plant.reset(np.zeros(8), FAR)
    for _ in range(2):
        s = plant.step(axis_thrust(axis, 100.0), 0.01)
    assert s.x[INDEX[axis]] == pytest.approx(100.0 / M[axis] * 0.02, rel=0.01)


@pytest.mark.parametrize("fidelity", ["fluid", "matched"])
def test_initial_yaw_acceleration_uses_spec_inertia(fidelity):
    # Iz - Nrdot = 29.0 kg m^2; 1 % as above (yaw damping at 0.01 rad/s is negligible).
    plant = Plant(PlantConfig(scene=SceneConfig(fidelity=fidelity)))
    plant.reset(np.zeros(8), FAR)
    n = 10.0  # N m from [-1, 1, -1, 1] * f: N = 4 Z f
    f = n / (4 * 0.42426407)
    for _ in range(2):
        s = plant.step(np.array([-f, f, -f, f, 0, 0]), 0.01)
    assert s.x[7] == pytest.approx(n / 29.0 * 0.02, rel=0.01)


def test_remainder_split_is_a_contraction():
    assert AddedMassRemainder(np.array([-309.6, 0, 0]), 593.2).contraction == pytest.approx(0.522, abs=1e-3)
    with pytest.raises(ValueError, match="non-positive"):
        AddedMassRemainder(np.array([309.6, 0, 0]), 283.6)


def test_munk_moments_are_counted_once():
    # The fluid plant carries one added-mass model, the SPEC's. MuJoCo's ellipsoid
    # model would add the Munk moment of its own virtual mass (rho * geom_fluid[6:9] =
    # 28, 330, 111 kg for this hull) on top: its fluid torque for a pure translation
    # must be zero (1e-9 N m: exactly zero when the virtual mass is zeroed; 55 N m at
    # v = w = 0.5 m/s when it is not), and the applied remainder torque must be SPEC's
    # Munk moments: roll (m33 - m22) v w, pitch (m11 - m33) u w in FRD (1e-9 relative).
    # Without the tail fins, whose lift at x = -0.8 m is a moment by design.
    plant = Plant(PlantConfig(scene=SceneConfig(tail_fins=False)))
    model, data = plant.physics.model, plant.physics.data
    for g in plant._uuv_geom_ids():
        assert np.all(model.geom_fluid[g, 6:12] == 0.0), model.id2name(g, "geom")
    plant.reset(np.zeros(8), FAR)
    dofs = plant._free_dofs()
    u, v, w = 1.0, 0.5, 0.5  # FRD body velocity; FLU is (u, -v, -w)
    data.qvel[dofs] = [u, -v, -w, 0.0, 0.0, 0.0]
    plant.physics.forward()
    assert np.abs(data.qfrc_fluid[dofs[3:]]).max() < 1e-9
    _, torque_flu = plant._added.wrench(np.array([u, -v, -w]), np.zeros(3), np.zeros(3))
    m11, m22, m33 = 283.6, 593.2, 499.0
    expected_frd = np.array([(m22 - m33) * v * w, (m33 - m11) * u * w, (m11 - m22) * u * v])
    # FRD -> FLU flips y and z components of a torque.
    expected_flu = expected_frd * np.array([1.0, -1.0, -1.0])
    assert torque_flu == pytest.approx(expected_flu, rel=1e-9)


def _inviscid_fluid_run(timestep, x0, roll, pitch, seconds):
    plant = Plant(PlantConfig(scene=SceneConfig(fidelity="fluid", density=0.0, roll_pitch_damping=False,
                                                timestep=timestep)))
    s = plant.reset(x0, FAR, roll=roll, pitch=pitch)
    rows = [np.concatenate([s.x, [s.roll, s.pitch]])]
    for _ in range(round(seconds / 0.01)):
        s = plant.step(np.zeros(6), 0.01)
        rows.append(np.concatenate([s.x, [s.roll, s.pitch]]))
    return np.array(rows)


def test_fluid_plant_without_drag_follows_kirchhoffs_equations():
    # With MuJoCo's fluid model off (density 0) and no roll/pitch damping, what is left of
    # the fluid plant is its 6-DOF added mass (isotropic armature, rotational armature and
    # the remainder's Kirchhoff terms, added_mass.py) and the buoyancy couple: the oracle's
    # equations. From a tumbling start (surge, sway, heave, yaw rate, roll and pitch; yaw
    # rate reaches 1.8 rad/s in the 3 s through the Munk moments) the two differ only by
    # MuJoCo's first-order integrator: max 0.021 over every channel (m, rad, m/s, rad/s) at
    # the plant's 0.002 s, 4.9x less than at 0.01 s (measured). A sign error in the
    # remainder's Munk torque gives 0.15-3.7 in every channel at both timesteps.
    x0 = np.array([0.0, 0.0, 0.0, 0.2, 0.8, 0.4, -0.3, 0.3])
    roll, pitch, seconds = 0.15, -0.1, 3.0
    ref = oracle.integrate6_inviscid(x0, roll, pitch, seconds, 0.01)
    assert np.abs(ref[:, 7]).max() > 1.0  # it does tumble

    def max_error(timestep):
        e = _inviscid_fluid_run(timestep, x0, roll, pitch, seconds) - ref
        e[:, 3] = (e[:, 3] + math.pi) % (2 * math.pi) - math.pi
        return np.abs(e).max()

    fine, coarse = max_error(0.002), max_error(0.01)
    print(f"fluid plant, no drag, vs Kirchhoff: max difference {fine:.4f} at 0.002 s, {coarse:.4f} at 0.01 s")
    assert fine < 0.05
    assert coarse / fine > 4.0  # first order: the model is the oracle's, the rest is the step
