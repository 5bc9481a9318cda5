"""Closed loop of the two FMUs in fmpy: etqmpc.fmu (controller) and uuv_plant.fmu (plant).

    .venv/bin/python fmu/examples/fmpy_closed_loop.py [--case 1|2] [--jacobi] [--fmu-dir target/fmu]

Gauss-Seidel (default): at each step the controller reads the plant's state at t, then the
plant integrates [t, t+h] with that command (the in-process runner's order, SPEC §10).
Jacobi (--jacobi): both FMUs read the other's outputs of the previous step, as libcosim's
fixed-step algorithm does. The tests in tests/python/test_fmu_*.py import this module.
"""

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

STATE = ["x", "y", "z", "psi", "u", "v", "w", "r"]
THRUST = [f"thrust[{i}]" for i in range(1, 7)]
HOV = ["hov.x", "hov.y", "hov.z", "hov.psi", "hov.u", "hov.v"]
DIST = ["dist.X", "dist.Y", "dist.Z", "dist.N"]
COUNTERS = ["solves", "transmissions", "solverFailures", "rejectedSamples"]

# SPEC §9: dock origin O at [8, 4, 3, pi/3], body velocity [0.5, 0]; UUV starts at rest at 0
# (the start values of the controller's hov.* inputs). pi/3 is Rust's FRAC_PI_3, the double
# nearest pi/3: `math.pi / 3` is one ulp below it, which moves the planned reference by
# 2e-16 rad and, through the bang-bang NMPC, changes the run after the first solve.
DOCK_POSE0 = (8.0, 4.0, 3.0, 1.0471975511965979)
DOCK_UV = (0.5, 0.0)
CURRENT = {1: (0.0, 0.0, 0.0, 0.0), 2: (100.0, 100.0, 100.0, 0.0)}


def dock_at(t):
    """hov.* inputs at time t: constant depth, heading and body velocity (DockMotion::pose_at)."""
    x0, y0, z0, psi = DOCK_POSE0
    u, v = DOCK_UV
    c, s = math.cos(psi), math.sin(psi)
    vn, ve = c * u - s * v, s * u + c * v
    return [x0 + vn * t, y0 + ve * t, z0 + 0.0 * t, psi, u, v]


class Fmu:
    """One FMI 2.0 CS instance with its value references by name."""

    def __init__(self, path, name):
        self.md = read_model_description(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.dir = extract(str(path))
        self.slave = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=self.dir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.slave.instantiate()

    def vrs(self, names):
        return [self.vr[n] for n in names]

    def set(self, names, values):
        self.slave.setReal(self.vrs(names), [float(v) for v in values])

    def get(self, names):
        return self.slave.getReal(self.vrs(names))

    def get_int(self, names):
        return self.slave.getInteger(self.vrs(names))

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()


@dataclass
class Result:
    """Per step k: plant state x at t_k (before the step) and the command applied over it."""

    t: np.ndarray
    x: np.ndarray
    thrust: np.ndarray
    x_end: np.ndarray
    t_end: float
    counters: dict = field(default_factory=dict)
    thrust_max: float = 0.0

    def docking_error(self):
        """Distance of the UUV from the dock origin O at the end of the run, m."""
        return float(np.linalg.norm(self.x_end[:3] - np.array(dock_at(self.t_end)[:3])))


def run(fmu_dir, case=1, duration=20.0, h=0.01, jacobi=False, moving_dock=True, ns_clock=False):
    """Runs the two FMUs in closed loop; returns a Result.

    `moving_dock=False` holds the hov.* inputs at their t = 0 values (what a libcosim run
    with initial values does). `ns_clock=True` steps on libcosim's clock: times are integer
    nanoseconds, t_k = k h_ns / 1e9 in double, and each step is h_k = t_(k+1) - t_k, which
    differs from h by an ulp now and then (the plant integrates exactly that h_k)."""
    fmu_dir = Path(fmu_dir)
    ctrl = Fmu(fmu_dir / "etqmpc.fmu", "controller")
    plant = Fmu(fmu_dir / "uuv_plant.fmu", "plant")
    try:
        for f in (ctrl, plant):
            f.slave.setupExperiment(startTime=0.0)
            f.slave.enterInitializationMode()
        plant.set(DIST, CURRENT[case])
        x = plant.get(STATE)  # initial state (init.* defaults: 0)
        ctrl.set([f"uuv.{n}" for n in STATE], x)
        ctrl.set(HOV, dock_at(0.0))
        for f in (ctrl, plant):
            f.slave.exitInitializationMode()
        u = ctrl.get(THRUST)  # zero until the first step
        steps = int(round(duration / h))
        ts, xs, us = [], [], []
        h_ns = int(round(h * 1e9))
        for k in range(steps):
            t = k * h_ns / 1e9 if ns_clock else k * h
            hk = (k + 1) * h_ns / 1e9 - t if ns_clock else h
            x = plant.get(STATE)
            ctrl.set([f"uuv.{n}" for n in STATE], x)
            ctrl.set(HOV, dock_at(t) if moving_dock else dock_at(0.0))
            if jacobi:
                # Both read outputs of the previous step: the plant gets the command
                # computed from x(t - h), then the controller computes u(x(t)).
                plant.set(THRUST, u)
                applied = u
                ctrl.slave.doStep(currentCommunicationPoint=t, communicationStepSize=hk)
                plant.slave.doStep(currentCommunicationPoint=t, communicationStepSize=hk)
                u = ctrl.get(THRUST)
            else:
                ctrl.slave.doStep(currentCommunicationPoint=t, communicationStepSize=hk)
                u = applied = ctrl.get(THRUST)
                plant.set(THRUST, u)
                plant.slave.doStep(currentCommunicationPoint=t, communicationStepSize=hk)
            ts.append(t)
            xs.append(x)
            us.append(applied)
        counters = dict(zip(COUNTERS, ctrl.get_int(COUNTERS)))
        thrust_max = ctrl.get(["thrustMax"])[0]
        x_end = np.array(plant.get(STATE))
    finally:
        ctrl.close()
        plant.close()
    return Result(np.array(ts), np.array(xs), np.array(us), x_end, steps * h, counters, thrust_max)


DEFAULT_FMU_DIR = Path(__file__).resolve().parents[2] / "target" / "fmu"


def fmu_paths(fmu_dir):
    """The two FMUs in `fmu_dir` by instance (`controller`, `plant`), checked to exist: a
    missing file crashes libcosim, and ecos's message would not say which file it was."""
    fmu_dir = Path(fmu_dir)
    paths = {"controller": fmu_dir / "etqmpc.fmu", "plant": fmu_dir / "uuv_plant.fmu"}
    for p in paths.values():
        if not p.is_file():
            raise FileNotFoundError(f"{p}: no such file (run `make fmu` first)")
    return paths


def argument(check):
    """An argparse type that runs `check(text)` when the command line is parsed, before any
    run: its OSError or ValueError becomes the flag's error (exit status 2, no traceback)."""

    def parse(text):
        try:
            check(text)
        except (OSError, ValueError) as e:
            raise argparse.ArgumentTypeError(str(e)) from None
        return text

    return parse


def engine_main(doc, tool, run_loop, argv=None):
    """The command line of a hand-wired engine example (libcosim, ecos): `--case`, `--fmu-dir`;
    `run_loop(fmu_dir, case=...)` returns a Result."""
    p = argparse.ArgumentParser(description=doc.splitlines()[0])
    p.add_argument("--case", type=int, choices=(1, 2), default=1)
    p.add_argument("--fmu-dir", type=argument(fmu_paths), default=str(DEFAULT_FMU_DIR))
    a = p.parse_args(argv)
    r = run_loop(a.fmu_dir, case=a.case)
    print(f"{tool} closed loop, Case {a.case}: final docking error {100 * r.docking_error():.2f} cm, "
          f"{r.counters['solves']} solves")
    return 0


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--case", type=int, choices=(1, 2), default=1)
    p.add_argument("--jacobi", action="store_true", help="Jacobi order (libcosim's) instead of Gauss-Seidel")
    p.add_argument("--fmu-dir", type=argument(fmu_paths), default=str(DEFAULT_FMU_DIR))
    a = p.parse_args(argv)
    r = run(a.fmu_dir, case=a.case, jacobi=a.jacobi)
    order = "Jacobi" if a.jacobi else "Gauss-Seidel"
    print(f"fmpy closed loop, Case {a.case}, {order}, h = 0.01 s, {len(r.t)} steps")
    print(f"  final docking error  {100 * r.docking_error():.2f} cm")
    print(f"  solves               {r.counters['solves']}")
    print(f"  transmissions        {r.counters['transmissions']}")
    print(f"  max |thrust|         {np.abs(r.thrust).max():.1f} N (thrustMax {r.thrust_max:.0f} N)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
