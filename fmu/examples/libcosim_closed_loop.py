"""Closed loop of etqmpc.fmu and uuv_plant.fmu in libcosim (Open Simulation Platform).

    .venv/bin/python fmu/examples/libcosim_closed_loop.py [--case 1|2] [--fmu-dir target/fmu]

libcosim's fixed-step algorithm steps every slave, then transfers outputs to inputs: the
Jacobi order (each FMU reads the other's outputs of the previous step). Step sizes are
integer nanoseconds (libcosimpy 0.0.6 truncates a float step to 0 and crashes), and a bad
FMU path crashes the process, so the paths are checked first.
"""

import sys
from pathlib import Path

import numpy as np
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fmpy_closed_loop import CURRENT, DIST, HOV, STATE, THRUST, Result, dock_at, engine_main, fmu_paths  # noqa: E402

STEP_NS = 10_000_000  # h = 0.01 s


def value_references(execution, index):
    return {v.name.decode(): v.reference for v in execution.slave_variables(index)}


def run(fmu_dir, case=1, duration=20.0):
    """Runs the two FMUs in libcosim; returns a Result (hov.* held at their t = 0 values:
    with the default absolute quantizer frame the dock inputs only enter the planning at
    initialization; a moving dock for the other frames needs a manipulator)."""
    paths = fmu_paths(fmu_dir)  # libcosim would crash on a missing file
    log_output_level(CosimLogLevel.WARNING)  # its default, DEBUG, logs every FMI call
    execution = CosimExecution.from_step_size(step_size=STEP_NS)
    ctrl = execution.add_local_slave(CosimLocalSlave(fmu_path=str(paths["controller"]), instance_name="controller"))
    plant = execution.add_local_slave(CosimLocalSlave(fmu_path=str(paths["plant"]), instance_name="plant"))
    vc, vp = value_references(execution, ctrl), value_references(execution, plant)
    for n in STATE:
        execution.connect_real_variables(plant, vp[n], ctrl, vc[f"uuv.{n}"])
    for n in THRUST:
        execution.connect_real_variables(ctrl, vc[n], plant, vp[n])
    for n, v in zip(HOV, dock_at(0.0)):
        execution.real_initial_value(ctrl, vc[n], v)
    for n, v in zip(DIST, CURRENT[case]):
        execution.real_initial_value(plant, vp[n], v)
    return step_and_record(execution, ctrl, vc, plant, vp, duration)


def step_and_record(execution, ctrl, vc, plant, vp, duration):
    """Steps a set-up execution of the two FMUs (slave indices `ctrl`, `plant`, their
    value references by name `vc`, `vp`) for `duration` s at 10 ms; returns a Result."""
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    steps = int(round(duration / 0.01))
    xs, us = [], []
    x_refs, u_refs = [vp[n] for n in STATE], [vc[n] for n in THRUST]
    applied = [0.0] * 6  # the controller's outputs after initialization
    for _ in range(steps):
        xs.append(observer.last_real_values(plant, x_refs) if xs else [0.0] * 8)
        us.append(applied)
        assert execution.step(), "libcosim step failed"
        applied = observer.last_real_values(ctrl, u_refs)
    x_end = np.array(observer.last_real_values(plant, x_refs))
    counters = dict(zip(["solves"], observer.last_integer_values(ctrl, [vc["solves"]])))
    t = np.arange(steps) * 0.01
    return Result(t, np.array(xs), np.array(us), x_end, steps * 0.01, counters, 500.0)


def main(argv=None):
    return engine_main(__doc__, "libcosim", run, argv)


if __name__ == "__main__":
    sys.exit(main())
