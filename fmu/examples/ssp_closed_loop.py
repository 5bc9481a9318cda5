"""The docking loop from its SSP package (target/fmu/docking.ssp) in fmpy, libcosim and ecos.

    .venv/bin/python fmu/examples/ssp_closed_loop.py [--tool fmpy|libcosim|ecos] [--case 1|2]
        [--ssp PATH]

`make fmu` packs fmu/ssp/docking/SystemStructure.ssd with both FMUs: the connections are in
the package, so no tool is told how to wire the loop. All three run it in Jacobi order (every
FMU steps on the others' outputs of the step before). fmpy's `simulate_ssp` and ecos step
each FMU by exactly 0.01 s; libcosim on its integer-nanosecond clock, so each tool's run
equals its own hand-wired Jacobi run (fmpy_closed_loop.py --jacobi, libcosim_closed_loop.py,
ecos_closed_loop.py) bit for bit, and fmpy's equals ecos's. Case II applies the package's
resources/case2.ssv (the current on the plant): fmpy as a parameter set, libcosim as
initial values, ecos as values set before its initialization. (fmpy's runner starts every
connector at 0.0, not at the FMUs' start values: right for these cases, which start at
rest at the origin; a start elsewhere would reach the controller one step late.)
"""

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from fmpy_closed_loop import STATE, THRUST, Result, argument  # noqa: E402

DEFAULT_SSP = Path(__file__).resolve().parents[2] / "target" / "fmu" / "docking.ssp"
CASE2 = "resources/case2.ssv"


def check_ssp(ssp):
    ssp = Path(ssp)
    if not ssp.is_file():  # libcosim would crash on a missing file
        raise FileNotFoundError(f"{ssp}: no such file (run `make fmu` first)")
    return ssp


def case2_parameters(ssp):
    """The package's Case II parameter set (fmpy's ParameterSet: plant.dist.X = 100, ...)."""
    from fmpy.ssp.ssd import read_ssv

    return read_ssv(str(ssp), resource=CASE2)


def run_fmpy(ssp=DEFAULT_SSP, case=1, duration=20.0):
    """fmpy's SSP runner (validates the SSD against the SSP 1.0 schema first)."""
    from fmpy.ssp.simulation import simulate_ssp

    ssp = check_ssp(ssp)
    params = case2_parameters(ssp) if case == 2 else None
    rows = simulate_ssp(str(ssp), stop_time=duration, step_size=0.01, parameter_set=params)
    # Row k: the connectors after step k. The state before step k is row k - 1's (the
    # initial state, zero, before the first); the command over step k is row k - 1's too
    # (the controller's outputs before its first step are zero).
    x_after = np.array([[r[f"plant.{n}"] for n in STATE] for r in rows])
    u_after = np.array([[r[f"controller.{n}"] for n in THRUST] for r in rows])
    x = np.vstack([np.zeros(8), x_after[:-1]])
    u = np.vstack([np.zeros(6), u_after[:-1]])
    counters = {"solves": int(rows[-1]["controller.solves"])}
    return Result(rows["time"], x, u, x_after[-1], len(rows) * 0.01, counters, 500.0)


def run_libcosim(ssp=DEFAULT_SSP, case=1, duration=20.0):
    """libcosim's SSP loader, on a fixed 10 ms step."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosim_closed_loop import STEP_NS, step_and_record

    ssp = check_ssp(ssp)
    log_output_level(CosimLogLevel.WARNING)  # its default, DEBUG, logs every FMI call
    execution = CosimExecution.from_ssp_file(str(ssp), step_size=STEP_NS)
    index = {s.name.decode(): s.index for s in execution.slave_infos()}
    refs = {name: {v.name.decode(): v.reference for v in execution.slave_variables(i)}
            for name, i in index.items()}
    if case == 2:
        for p in case2_parameters(ssp).parameters:
            slave, variable = p.name.split(".", 1)
            execution.real_initial_value(index[slave], refs[slave][variable], float(p.value))
    return step_and_record(execution, index["controller"], refs["controller"], index["plant"], refs["plant"],
                           duration)


def run_ecos(ssp=DEFAULT_SSP, case=1, duration=20.0):
    """ecos's SSP loader, on a fixed 10 ms step (its clock adds h in double: the same run
    as fmpy's, bit for bit)."""
    from ecospy import EcosLib, EcosSimulation
    from ecos_closed_loop import STEP, step_and_record

    ssp = check_ssp(ssp)
    EcosLib.set_log_level("warn")  # see ecos_closed_loop.py: errors show at "debug"
    with EcosSimulation(ssp_path=str(ssp), step_size=STEP) as sim:
        if case == 2:
            for p in case2_parameters(ssp).parameters:
                sim.set_real(p.name.replace(".", "::", 1), float(p.value))
        sim.init()
        result = step_and_record(sim, duration)
        sim.terminate()
    return result


RUNNERS = {"fmpy": run_fmpy, "libcosim": run_libcosim, "ecos": run_ecos}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tool", choices=tuple(RUNNERS), default="fmpy")
    p.add_argument("--case", type=int, choices=(1, 2), default=1)
    p.add_argument("--ssp", type=argument(check_ssp), default=str(DEFAULT_SSP))
    a = p.parse_args(argv)
    r = RUNNERS[a.tool](a.ssp, case=a.case)
    print(f"{a.tool} from {Path(a.ssp).name}, Case {a.case}: final docking error "
          f"{100 * r.docking_error():.2f} cm, {r.counters['solves']} solves")
    return 0


if __name__ == "__main__":
    sys.exit(main())
