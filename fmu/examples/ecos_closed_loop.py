"""Closed loop of etqmpc.fmu and uuv_plant.fmu in ecos (ecospy 0.7.2, a C++ co-simulation engine).

    .venv/bin/python fmu/examples/ecos_closed_loop.py [--case 1|2] [--fmu-dir target/fmu]

ecos loads FMUs through its own importer (fmi4c), not fmpy's or libcosim's. Its fixed-step
algorithm steps every model, then transfers outputs to inputs: the Jacobi order, as
libcosim's. Its clock adds the step size in double (t_k = t_(k-1) + h), while each FMU is
stepped by exactly h = 0.01 s, so its run equals fmpy's Jacobi loop on an exact 0.01 s
(fmpy_closed_loop.py --jacobi) bit for bit. ecos logs FMU messages at its debug level and
steps on after an fmi2Error, so `run` sets the level to "warn" unless told otherwise and the
caller should check the counters (a controller stopped by an error never solves). The
shared library needs libtbb.so.12 (Debian: libtbb12).
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fmpy_closed_loop import CURRENT, DIST, HOV, STATE, THRUST, Result, dock_at, engine_main, fmu_paths  # noqa: E402

STEP = 0.01  # h, s


def wire(ss, paths, controller="controller", plant="plant"):
    """Adds one docking loop to the EcosSimulationStructure `ss`: the two FMUs of `paths`
    as the instances `controller` and `plant`, the state fed back, the thrusts forward."""
    ss.add_model(controller, str(paths["controller"]))
    ss.add_model(plant, str(paths["plant"]))
    for n in STATE:
        ss.make_real_connection(f"{plant}::{n}", f"{controller}::uuv.{n}")
    for n in THRUST:
        ss.make_real_connection(f"{controller}::{n}", f"{plant}::{n}")


def structure(fmu_dir):
    """An EcosSimulationStructure of the two FMUs as `controller` and `plant`, wired."""
    from ecospy import EcosSimulationStructure

    paths = fmu_paths(fmu_dir)
    ss = EcosSimulationStructure()
    wire(ss, paths)
    return ss


def set_case(sim, case, controller="controller", plant="plant"):
    """The scenario's inputs, set before `init`: the dock at t = 0 (hov.* held there, as in
    libcosim's run; with the default absolute quantizer frame they only enter the planning)
    and the current of `case` on the plant."""
    for n, v in zip(HOV, dock_at(0.0)):
        sim.set_real(f"{controller}::{n}", v)
    for n, v in zip(DIST, CURRENT[case]):
        sim.set_real(f"{plant}::{n}", v)


def step_and_record(sim, duration):
    """Steps an initialized EcosSimulation of the two FMUs for `duration` s; returns a Result."""
    steps = int(round(duration / STEP))
    xs, us = [], []
    applied = [0.0] * 6  # the controller's outputs after initialization
    for _ in range(steps):
        xs.append([sim.get_real(f"plant::{n}") for n in STATE])
        us.append(applied)
        sim.step()
        applied = [sim.get_real(f"controller::{n}") for n in THRUST]
    x_end = np.array([sim.get_real(f"plant::{n}") for n in STATE])
    counters = {"solves": sim.get_integer("controller::solves")}
    t = np.arange(steps) * STEP
    return Result(t, np.array(xs), np.array(us), x_end, steps * STEP, counters, 500.0)


def run(fmu_dir, case=1, duration=20.0, log_level="warn"):
    """Runs the two FMUs in ecos; returns a Result."""
    from ecospy import EcosLib, EcosSimulation

    EcosLib.set_log_level(log_level)
    with structure(fmu_dir) as ss, EcosSimulation(structure=ss, step_size=STEP) as sim:
        set_case(sim, case)
        sim.init()
        result = step_and_record(sim, duration)
        sim.terminate()
    return result


def main(argv=None):
    return engine_main(__doc__, "ecos", run, argv)


if __name__ == "__main__":
    sys.exit(main())
