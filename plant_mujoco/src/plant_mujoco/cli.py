"""Command line: ``plant_mujoco dock | open-loop | render | calibrate`` (also ``python -m plant_mujoco``).

``dock`` runs the controller FMU against the MuJoCo plant in closed loop (master.py).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from .checks import prepare_output
from .hov import HovMotion
from .open_loop import run_open_loop, text_progress
from .plant import Plant, PlantConfig, PlantError
from .scene import FIDELITIES, SceneConfig
from .trajectory import CsvFormatError, read_thrust_csv, read_trajectory_csv, write_trajectory_csv


def vector(n: int, bound: float, unit: str):
    """argparse type: n comma-separated finite numbers, each |value| <= bound."""

    def parse(text: str) -> tuple[float, ...]:
        parts = text.split(",")
        try:
            values = tuple(float(p) for p in parts)
        except ValueError:
            values = ()
        if len(values) != n or not all(math.isfinite(v) and abs(v) <= bound for v in values):
            raise argparse.ArgumentTypeError(
                f"needs {n} comma-separated finite numbers with |value| <= {bound:g} {unit}, got {text!r}"
            )
        return values

    return parse


def bounded(lo: float, hi: float, unit: str, kind=float):
    # Integer bounds print exactly (:g would give 2.14748e+09 for 2**31 - 1).
    allowed = f"an integer in [{lo}, {hi}]" if kind is int else f"a number in [{lo:g}, {hi:g}]"
    allowed += f" {unit}" if unit else ""

    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            v = None
        if v is None or not math.isfinite(v) or not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"needs {allowed}, got {text!r}")
        return v

    return parse


def existing_file(text: str) -> Path:
    p = Path(text)
    if not p.is_file():
        raise argparse.ArgumentTypeError(f"no such file: {text}")
    return p


def fmu_file(text: str) -> Path:
    """argparse type: an existing FMI 2.0 co-simulation FMU with the SPEC §10 variables."""
    from .controller_fmu import FmuError, check_fmu_file

    try:
        check_fmu_file(Path(text))
    except FmuError as e:
        raise argparse.ArgumentTypeError(str(e)) from e
    return Path(text)


def control_step_divisor(text: str) -> float:
    """argparse type: a MuJoCo timestep in [1e-4, 0.01] s that divides the 0.01 s control step."""
    from .master import TICK

    v = bounded(1e-4, TICK, "s")(text)
    n = round(TICK / v)
    if abs(n * v - TICK) > 1e-9 * TICK:
        raise argparse.ArgumentTypeError(f"needs a step that divides the {TICK:g} s control step "
                                         f"(e.g. 0.01, 0.005, 0.002, 0.001), got {text!r}")
    return v


def _add_plant_options(p: argparse.ArgumentParser, timestep_type=None) -> None:
    p.add_argument("--fidelity", choices=FIDELITIES, default="fluid",
                   help="fluid: MuJoCo fluid model, 6 DOF (default); matched: SPEC §2 4-DOF model")
    p.add_argument("--current", type=vector(3, 3.0, "m/s"), default=(0.0, 0.0, 0.0),
                   help="sea current, NED m/s, e.g. 0.2,0.1,0 (|c| <= 3)")
    p.add_argument("--timestep", type=timestep_type or bounded(1e-4, 0.01, "s"), default=0.002,
                   help="MuJoCo time step, s (default 0.002)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="plant_mujoco", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    dk = sub.add_parser("dock", help="closed loop: the controller FMU docks the UUV in the MuJoCo plant")
    dk.add_argument("--fmu", type=fmu_file, required=True, help="controller FMU (target/fmu/etqmpc.fmu)")
    dk.add_argument("--case", type=int, choices=(1, 2), default=1,
                    help="SPEC §9: 1 no disturbance, 2 a 100 N current force per NED axis (default 1)")
    dk.add_argument("--out", type=Path, required=True, help="folder for trajectory.csv, summary.json, PNGs")
    _add_plant_options(dk, timestep_type=control_step_divisor)
    dk.add_argument("--controller", choices=("etqmpc", "mpc", "bsc"), default="etqmpc",
                    help="the FMU's control law (default etqmpc)")
    dk.add_argument("--duration", type=bounded(0.01, 600, "s"), default=20.0,
                    help="simulated time, s (default 20)")
    dk.add_argument("--loss", type=bounded(0.0, 1.0, ""), default=0.0,
                    help="acoustic link between the sensors and the FMU: mean fraction of messages lost "
                         "(default 0; with --latency and --bandwidth 0 there is no link)")
    dk.add_argument("--burst", type=bounded(0.0, 1e6, "messages"), default=0.0,
                    help="mean loss burst in messages (Gilbert model); 0: independent loss (default)")
    dk.add_argument("--latency", type=bounded(0.0, 10.0, "s"), default=0.0, help="link latency, s (default 0)")
    dk.add_argument("--bandwidth", type=bounded(0.0, 1e9, "bit/s"), default=0.0,
                    help="link capacity, bit/s (default 0: unlimited)")
    dk.add_argument("--link-seed", type=bounded(0, 2**31 - 1, "", int), default=1,
                    help="seed of the link's loss draws (default 1)")
    dk.add_argument("--no-latency-compensation", action="store_true",
                    help="act on the delivered state as is (default: rolled forward over its age)")
    dk.add_argument("--no-render", action="store_true", help="no PNG renders")
    dk.add_argument("--quiet", action="store_true", help="no progress bar")

    ol = sub.add_parser("open-loop", help="replay a thrust CSV (t,u1..u6) through the plant")
    ol.add_argument("--thrust", type=existing_file, required=True, help="CSV with header t,u1,...,u6 (N)")
    ol.add_argument("--out", type=Path, required=True, help="trajectory CSV to write")
    _add_plant_options(ol)
    ol.add_argument("--state0", type=vector(8, 1e4, "(SI units)"), default=(0.0,) * 8,
                    help="initial state x,y,z,psi,u,v,w,r (NED/FRD, default 0)")
    ol.add_argument("--hov-pose", type=vector(4, 1e4, "m or rad"), default=HovMotion().pose0,
                    help="dock O pose at t = 0: x,y,z,psi (default 8,4,3,pi/3)")
    ol.add_argument("--hov-velocity", type=vector(2, 5.0, "m/s"), default=HovMotion().body_velocity,
                    help="dock body velocity u,v (default 0.5,0)")
    ol.add_argument("--quiet", action="store_true", help="no progress bar")

    rd = sub.add_parser("render", help="PNGs of a trajectory's start, middle and capture")
    rd.add_argument("--trajectory", type=existing_file, required=True, help="trajectory CSV")
    rd.add_argument("--out", type=Path, required=True, help="folder for the PNGs")
    rd.add_argument("--fidelity", choices=FIDELITIES, default="fluid")
    rd.add_argument("--camera", default="hov/dock_cam", help="camera name (hov/dock_cam, hov/close_cam)")
    rd.add_argument("--width", type=bounded(16, 1280, "px", int), default=640)
    rd.add_argument("--height", type=bounded(16, 960, "px", int), default=480)

    sub.add_parser("calibrate", help="fluid calibration: fitted fluidcoef and steady speeds")
    return parser


def _open_loop(args: argparse.Namespace) -> int:
    t, thrust = read_thrust_csv(args.thrust)
    prepare_output(args.out, "--out", folder=False)
    scene = SceneConfig(fidelity=args.fidelity, timestep=args.timestep, current_ned=args.current)
    plant = Plant(PlantConfig(scene=scene))
    hov = HovMotion(pose0=args.hov_pose, body_velocity=args.hov_velocity)
    rows = run_open_loop(plant, thrust, float(t[1] - t[0]), np.array(args.state0), hov,
                         progress=None if args.quiet else text_progress)
    write_trajectory_csv(args.out, rows)
    return 0


def _render(args: argparse.Namespace) -> int:
    from .render import docking_samples, render_frames

    samples = docking_samples(read_trajectory_csv(args.trajectory))
    prepare_output(args.out, "--out", folder=True)
    plant = Plant(PlantConfig(scene=SceneConfig(fidelity=args.fidelity)))
    # The cameras are the model's: known once it is built, so checked here, not by argparse.
    model = plant.physics.model
    cameras = [model.id2name(i, "camera") for i in range(model.ncam)]
    if args.camera not in cameras:
        raise ValueError(f"argument --camera: invalid choice {args.camera!r} (choose from {', '.join(cameras)})")
    plant.reset()
    for path in render_frames(plant, samples, args.out, camera=args.camera, size=(args.width, args.height)):
        print(path)
    return 0


def _dock(args: argparse.Namespace) -> int:
    from .master import ClosedLoopError, DockRunConfig, LinkConfig, run_dock, text_progress_line, write_outputs

    link = LinkConfig(loss=args.loss, burst_length=args.burst, latency=args.latency, bandwidth=args.bandwidth,
                      seed=args.link_seed, compensate_latency=not args.no_latency_compensation)
    config = DockRunConfig(fmu=args.fmu, case=args.case, fidelity=args.fidelity, current_ned=args.current,
                           duration=args.duration, timestep=args.timestep, controller=args.controller,
                           link=link)
    prepare_output(args.out, "--out", folder=True)  # before the run, so that its results are not lost
    try:
        run = run_dock(config, progress=None if args.quiet else text_progress_line)
    except ClosedLoopError as e:
        if not args.quiet:
            sys.stderr.write("\n")
        write_outputs(e.run, args.out, render=False)
        print(f"plant_mujoco dock: error: {e} (partial run written to {args.out})", file=sys.stderr)
        return 1
    s = write_outputs(run, args.out, render=not args.no_render)
    capture = "never" if s["capture_time_s"] is None else f"{s['capture_time_s']:.2f} s"
    print(f"MuJoCo {s['fidelity']} plant, Case {s['case']}, {s['controller']} FMU: "
          f"{'docked' if s['docked'] else 'NOT docked'} (capture {capture})")
    print(f"  final position error {100 * s['final_position_error']:.2f} cm, velocity error "
          f"{100 * s['final_velocity_error']:.2f} cm/s, solves {s['solves']}, "
          f"max |thrust| {s['max_abs_thrust']:.1f} N, max roll {s['max_roll_deg']:.2f} deg, "
          f"pitch {s['max_pitch_deg']:.2f} deg, wall {s['wall_time_s']:.1f} s")
    if not config.link.is_ideal():
        print(f"  link: {s['link_messages_lost']} messages lost, {s['link_bits_per_second']:.0f} bit/s, "
              f"{s['rejected_samples']} ticks without a sample")
    if s["frozen_samples"] or s["gated_samples"]:
        print(f"  measurement guard: {s['frozen_samples']} ticks on a frozen sample, {s['gated_samples']} on one"
              " the plausibility gate rejected (the model's prediction used instead)")
    print(f"  {s['render_note'] or 'renders: ' + ', '.join(s['renders'])}; results in {args.out}/")
    return 0


def _calibrate(_args: argparse.Namespace) -> int:
    from .calibration import calibration_table

    print(calibration_table())
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    handlers = {"dock": _dock, "open-loop": _open_loop, "render": _render, "calibrate": _calibrate}
    try:
        return handlers[args.command](args)
    except (PlantError, CsvFormatError, ValueError, OSError) as e:  # OSError: e.g. an unreadable --thrust
        print(f"plant_mujoco {args.command}: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
