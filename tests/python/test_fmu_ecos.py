"""The two FMUs in ecos (ecospy 0.7.2: a C++ co-simulation engine with its own FMI importer,
fmi4c): wired by hand they run Case I and II as fmpy's Jacobi loop on an exact 0.01 s, bit
for bit (ecos steps every FMU by exactly h; test_fmu_ssp.py ties its SSP run to this one),
two loops in one simulation each run as they do alone, and a parameter the controller
refuses shows in ecos's log on every later step, since ecos goes on stepping after an
fmi2Error."""

import numpy as np
import pytest

import ecos_closed_loop
import fmpy_closed_loop
from fmu_common import FMU_DIR, assert_same_run, fmu_path


@pytest.fixture(scope="module")
def fmus():
    return fmu_path("etqmpc"), fmu_path("uuv_plant")


@pytest.mark.parametrize("case", [1, 2])
def test_ecos_runs_the_loop_as_fmpys_jacobi_loop(fmus, case):
    ecos = ecos_closed_loop.run(FMU_DIR, case=case)
    fmpy = fmpy_closed_loop.run(FMU_DIR, case=case, jacobi=True, moving_dock=False, ns_clock=False)
    assert_same_run(ecos, fmpy)
    assert ecos.docking_error() < 0.03  # the docking tolerance of test_fmu_libcosim.py
    assert np.abs(ecos.thrust).max() <= 500.0


def test_a_refused_parameter_is_in_ecos_log_at_every_later_step(fmus, capfd):
    from ecospy import EcosLib, EcosSimulation

    steps = 3
    EcosLib.set_log_level("debug")  # where ecos logs the FMUs' messages
    try:
        with (ecos_closed_loop.structure(FMU_DIR) as ss,
              EcosSimulation(structure=ss, step_size=ecos_closed_loop.STEP) as sim):
            sim.set_integer("controller::N", 0)
            sim.init()  # ecos does not raise on the controller's fmi2Error
            for _ in range(steps):
                sim.step()
            solves = sim.get_integer("controller::solves")
            thrust = [sim.get_real(f"controller::{n}") for n in fmpy_closed_loop.THRUST]
            sim.terminate()
    finally:
        EcosLib.set_log_level("warn")
    log = "".join(capfd.readouterr())
    refusal = "fmi2ExitInitializationMode: parameter `N` (nmpc.horizon): must be an integer in [1, 200], got 0"
    assert refusal in log, log
    # Each later fmi2DoStep is refused and says why, not only "illegal call sequence".
    later = ("fmi2DoStep: illegal call sequence: not allowed in state Terminated, which an earlier "
             f"error put it in: {refusal}")
    assert log.count(later) == steps, log
    # The stopped controller never solved, and its outputs stay at their start values.
    assert solves == 0 and thrust == [0.0] * 6


def test_two_loops_in_one_simulation_each_run_as_alone(fmus):
    # Case I and Case II side by side: four instances of two shared libraries in one
    # engine share nothing, so each loop's end state after 20 s (where one ulp anywhere
    # would have grown to a visible difference) equals its run alone, bit for bit.
    from ecospy import EcosSimulation, EcosSimulationStructure

    paths = fmpy_closed_loop.fmu_paths(FMU_DIR)
    names = {case: (f"controller{case}", f"plant{case}") for case in (1, 2)}
    with EcosSimulationStructure() as ss:
        for ctrl, plant in names.values():
            ecos_closed_loop.wire(ss, paths, ctrl, plant)
        with EcosSimulation(structure=ss, step_size=ecos_closed_loop.STEP) as sim:
            for case, (ctrl, plant) in names.items():
                ecos_closed_loop.set_case(sim, case, ctrl, plant)
            sim.init()
            sim.step(2000)
            ends = {case: ([sim.get_real(f"{plant}::{n}") for n in fmpy_closed_loop.STATE],
                           sim.get_integer(f"{ctrl}::solves"))
                    for case, (ctrl, plant) in names.items()}
            sim.terminate()
    for case in (1, 2):
        alone = ecos_closed_loop.run(FMU_DIR, case=case)
        assert ends[case] == (list(alone.x_end), alone.counters["solves"]), case
