"""`matched` MuJoCo plant against the Rust plant (SPEC §2, RK4 at 0.01 s in `etqmpc dock`),
open loop with the thrust the ETQMPC run recorded: Case I, and Case II with its current
force (SPEC §9), which checks the MuJoCo plant's disturbance path against Rust's.

The replay is re-synchronised to the Rust state every SEGMENT ticks (1 s). Free running,
it cannot match over 20 s with any integrator: at 2 m/s the open-loop yaw dynamics are
unstable (the Munk moment (M22 - M11) u v, e-folding in well under a second), so a
1e-3 rad/s difference at t = 6 s becomes metres by t = 8 s (measured: about 10 m at both
timesteps). Over 1 s segments the difference is what the two integrators make of the
same model, and it shrinks with the MuJoCo timestep."""

import math
import re

import numpy as np
import pytest

from fmu_common import rust_dock
from plant_mujoco import HovMotion, Plant, PlantConfig, SceneConfig
from plant_mujoco.master import CASE_DISTURBANCE
from readme import rounds_to, section, table_row

DT = 0.01
SEGMENT = 100  # ticks between re-synchronisations (1 s)
# Far from the UUV: no cradle contact, so only the hydrodynamics are compared.
FAR = HovMotion(pose0=(1e3, 1e3, 1e3, 0.0), body_velocity=(0.0, 0.0))


@pytest.fixture(scope="module", params=[1, 2], ids=["case1", "case2"])
def rust_run(request, tmp_path_factory):
    """The Rust ETQMPC run of a case: (case, states, thrusts), row k the state at tick k
    and the thrust applied over it."""
    case = request.param
    run, _ = rust_dock(tmp_path_factory.mktemp(f"rust_case{case}_thrust"), "--case", str(case))
    assert run.x.shape == (2000, 8) and np.abs(run.thrust).max() > 400  # the saturated, bang-bang sequence
    return case, run.x, run.thrust


def differences(timestep, case, x_ref, thrust):
    """Max position (m) and heading (deg) difference over the 20 s, state k against row k,
    the plant put at the Rust state at the start of every SEGMENT, with the case's current force."""
    plant = Plant(PlantConfig(scene=SceneConfig(fidelity="matched", timestep=timestep)))
    xs = [plant.reset(x_ref[0], FAR).x]
    plant.set_disturbance(CASE_DISTURBANCE[case], 0.0)
    for k, u in enumerate(thrust[:-1]):
        if k % SEGMENT == 0:
            plant.set_state(x_ref[k], k * DT)
        xs.append(plant.step(u, DT).x)
    e = np.array(xs) - x_ref
    pos = float(np.linalg.norm(e[:, :3], axis=1).max())
    psi = float(np.abs((e[:, 3] + math.pi) % (2 * math.pi) - math.pi).max())
    return pos, math.degrees(psi)


@pytest.fixture(scope="module")
def coarse(rust_run):
    return differences(0.01, *rust_run)


@pytest.fixture(scope="module")
def fine(rust_run):
    return differences(0.002, *rust_run)


# Per case: the MuJoCo timestep checked, and the bounds on the max position (m) and heading
# (deg) difference there. Case I at 0.01 s: the bounds (observed 0.44 cm, 0.81 deg on
# this build's thrust; 0.24 cm, 0.55 deg on the thrust before the QP crossover moved the run);
# a 10 % error in one added mass or damping coefficient moves 1 s of this saturated sequence by
# centimetres and degrees. Case II checks the current force, at 0.002 s, where the integrators'
# difference is 5x smaller and a force error is not: observed 0.18 cm, 0.49 deg (0.87 cm,
# 2.25 deg at 0.01 s); with the plant's force 10 % larger along X 1.70 cm, 4.09 deg (1.71 cm,
# 5.90 deg at 0.01 s), one axis's sign flipped or no force at all 20-32 cm, 28-54 deg. Before
# the plan's age counted the local law's ticks, the Case II thrust gave 0.27 cm, 0.50 deg at
# 0.01 s and the check ran there with 1 cm / 2 deg: the new sequence's 2.25 deg showed that
# bound to sit on the integrators' difference, not above it.
BOUNDS = {1: (0.01, 0.15, 3.0), 2: (0.002, 0.006, 1.5)}


def test_matched_follows_the_rust_model(coarse, fine, rust_run):
    case = rust_run[0]
    timestep, pos_bound, psi_bound = BOUNDS[case]
    pos, psi = coarse if timestep == 0.01 else fine
    print(f"Case {case}, matched (timestep {timestep} s) vs Rust RK4: max position difference {100 * pos:.2f} cm, "
          f"heading {psi:.3f} deg")
    assert pos < pos_bound and psi < psi_bound


def test_difference_shrinks_with_the_mujoco_timestep(coarse, fine, rust_run):
    print(f"Case {rust_run[0]}, matched (timestep 0.002 s) vs Rust RK4: max position difference "
          f"{100 * fine[0]:.2f} cm, heading {fine[1]:.3f} deg (ratios {coarse[0] / fine[0]:.1f}, "
          f"{coarse[1] / fine[1]:.1f})")
    # First-order semi-implicit Euler: 5x smaller steps, ~5x smaller differences
    # (required 4x; observed 5.4x and 5.4x in Case I, 4.8x and 4.1x in Case II). A
    # modelling difference would not shrink.
    assert fine[0] < coarse[0] / 4 and fine[1] < coarse[1] / 4


README_ROW = {
    1: "`matched` vs Rust RK4, open loop on the Case I ETQMPC thrust, re-synchronised every 1 s",
    2: "`matched` vs Rust RK4, open loop on the Case II ETQMPC thrust and current force, re-synchronised every 1 s",
}


def test_readme_shows_these_differences(coarse, fine, rust_run):
    # Deterministic runs: README's figures must be these, rounded as printed.
    cell = table_row(section("MuJoCo plant and the FMU in closed loop"), README_ROW[rust_run[0]])[0]
    m = re.fullmatch(r"([0-9.]+) cm / ([0-9.]+) deg at timestep 0.01 s, ([0-9.]+) cm / ([0-9.]+) deg at "
                     r"0.002 s \(([0-9.]+)x, ([0-9.]+)x\)", cell)
    assert m, cell
    measured = (100 * coarse[0], coarse[1], 100 * fine[0], fine[1], coarse[0] / fine[0], coarse[1] / fine[1])
    for printed, value in zip(m.groups(), measured):
        assert rounds_to(printed, value), (printed, value)
