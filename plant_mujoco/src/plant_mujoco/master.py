"""Closed loop: the controller FMU (``etqmpc.fmu``) drives the MuJoCo plant (an fmpy master).

Each tick t_k = k h (h = 0.01 s, the controller's Ts), Gauss-Seidel as SPEC §10's step
contract has it:

1. the FMU's inputs are set to the plant's SPEC §1 state at t_k and to the dock origin
   O's pose and body velocity at t_k (``uuv.*``, ``hov.*``);
2. ``fmi2DoStep(t_k, h)``; its outputs ``thrust[1..6]`` are the command for [t_k, t_k + h);
3. the MuJoCo plant is stepped with that thrust held for h (h / timestep MuJoCo steps).

Case II (SPEC §9) puts the 100 N per NED axis current force on the plant through its
disturbance; ``current_ned`` is the medium velocity (MuJoCo's wind). The reference is
planned by the FMU in ``fmi2ExitInitializationMode`` from the plant's initial state and
the dock at t = 0. A failed FMI call (``FmuError``) or bad physics (``PlantError``) stops
the run: ``ClosedLoopError`` carries the message and the run up to that point.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .checks import check_field_types
from .controller_fmu import CONTROLLERS, ControllerFmu, FmuError
from .frames import wrap_angle, yaw_rotation
from .hov import HovMotion
from .open_loop import trajectory_row
from .plant import Plant, PlantConfig, PlantError
from .scene import FIDELITIES, SceneConfig
from .trajectory import TRAJECTORY_COLUMNS

#: Communication step = the controller's sample period Ts (SPEC §5), s.
TICK = 0.01
#: SPEC §9 Case II: constant current force on the plant, NED N (and 0 N m in yaw).
CASE_DISTURBANCE = {1: (0.0, 0.0, 0.0), 2: (100.0, 100.0, 100.0)}
#: trajectory.csv: the open-loop columns, then what the controller reported for the tick.
CLOSED_LOOP_COLUMNS = TRAJECTORY_COLUMNS + tuple(f"ref_{n}" for n in ("x", "y", "z", "psi", "u", "v", "w", "r")) + (
    "triggered", "local_mode", "solves", "cradle_contact")
_NAN_TAIL = [math.nan] * (len(CLOSED_LOOP_COLUMNS) - len(TRAJECTORY_COLUMNS))


@dataclass(frozen=True)
class LinkConfig:
    """The acoustic link between the plant's sensors and the controller, inside the FMU
    (its ``link.*`` parameters, controller::link): all zero is no link."""

    loss: float = 0.0  # mean fraction of messages lost
    burst_length: float = 0.0  # mean loss burst (messages); 0: independent loss
    latency: float = 0.0  # s
    bandwidth: float = 0.0  # bit/s; 0: unlimited
    seed: int = 1
    compensate_latency: bool = True

    def validate(self) -> None:
        check_field_types(self, prefix="link ")
        if not (math.isfinite(self.loss) and 0.0 <= self.loss <= 1.0):
            raise ValueError(f"link loss must be in [0, 1], got {self.loss}")
        b = self.burst_length
        if not (b == 0.0 or (math.isfinite(b) and 1.0 <= b <= 1e6)):
            raise ValueError(f"link burst length must be 0 (independent loss) or in [1, 1e6] messages, got {b}")
        if b > 0.0 and self.loss > b / (1.0 + b):
            raise ValueError(f"link loss must be at most burst / (1 + burst) = {b / (1.0 + b):.6f} with bursts "
                             f"of {b:g} messages, got {self.loss}")
        if not (math.isfinite(self.latency) and 0.0 <= self.latency <= 10.0):
            raise ValueError(f"link latency must be in [0, 10] s, got {self.latency}")
        if not (self.bandwidth == 0.0 or (math.isfinite(self.bandwidth) and 1.0 <= self.bandwidth <= 1e9)):
            raise ValueError(f"link bandwidth must be 0 (unlimited) or in [1, 1e9] bit/s, got {self.bandwidth}")
        if not 0 <= self.seed <= 2**31 - 1:
            raise ValueError(f"link seed must be an integer in [0, 2147483647], got {self.seed!r}")

    def is_ideal(self) -> bool:
        return self.loss == 0.0 and self.latency == 0.0 and self.bandwidth == 0.0


@dataclass(frozen=True)
class DockRunConfig:
    """What a closed-loop docking run depends on (all validated by ``validate``)."""

    fmu: Path
    case: int = 1
    fidelity: str = "fluid"
    current_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    duration: float = 20.0  # s
    timestep: float = 0.002  # MuJoCo step, s; must divide TICK
    controller: str = "etqmpc"
    hov: HovMotion = field(default_factory=HovMotion)
    state0: tuple[float, ...] = (0.0,) * 8  # SPEC §1, the UUV starts at rest at 0
    link: LinkConfig = field(default_factory=LinkConfig)

    def validate(self) -> None:
        check_field_types(self)
        if self.case not in CASE_DISTURBANCE:
            raise ValueError(f"case must be 1 or 2, got {self.case!r}")
        if self.fidelity not in FIDELITIES:
            raise ValueError(f"fidelity must be one of {', '.join(FIDELITIES)}, got {self.fidelity!r}")
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, got {self.controller!r}")
        if not (math.isfinite(self.duration) and TICK <= self.duration <= 600.0):
            raise ValueError(f"duration must be in [{TICK}, 600] s, got {self.duration}")
        if not (math.isfinite(self.timestep) and 1e-4 <= self.timestep <= TICK) or not _divides(self.timestep, TICK):
            raise ValueError(f"timestep must be in [1e-4, {TICK}] s and divide the {TICK} s control step, "
                             f"got {self.timestep}")
        if len(self.state0) != 8 or not all(math.isfinite(v) for v in self.state0):
            raise ValueError(f"state0 must be 8 finite numbers, got {self.state0}")
        self.hov.validate()
        self.link.validate()
        self.scene().validate()

    def scene(self) -> SceneConfig:
        return SceneConfig(fidelity=self.fidelity, timestep=self.timestep, current_ned=tuple(self.current_ned))

    def steps(self) -> int:
        return int(round(self.duration / TICK))


def _divides(step: float, interval: float) -> bool:
    n = round(interval / step)
    return n >= 1 and abs(n * step - interval) <= 1e-9 * interval


@dataclass
class DockRun:
    """A closed-loop run: one CSV row per tick (CLOSED_LOOP_COLUMNS) plus the final state."""

    config: DockRunConfig
    rows: list[list[float]] = field(default_factory=list)
    counters: dict[str, int] = field(default_factory=dict)
    thrust_max: float = math.nan
    plant_time_s: float = 0.0
    fmu_time_s: float = 0.0
    wall_time_s: float = 0.0
    fmu_warnings: list[str] = field(default_factory=list)
    error: str | None = None

    def column(self, name: str) -> np.ndarray:
        i = CLOSED_LOOP_COLUMNS.index(name)
        return np.array([row[i] for row in self.rows])


class ClosedLoopError(RuntimeError):
    """The run stopped (FMU status or bad physics); ``run`` holds what was done."""

    def __init__(self, message: str, run: DockRun):
        super().__init__(message)
        self.run = run


Progress = Callable[[int, int, str], None]


def dock_inputs(hov: HovMotion, t: float) -> np.ndarray:
    """The FMU's hov.* inputs at t: O's NED pose and its body velocity [u, v]."""
    return np.array([*hov.pose(t), *hov.body_velocity])


def _row(plant: Plant, command=None) -> list[float]:
    """A CSV row: the plant now and the command applied from now on (NaN: none)."""
    contact = float(plant.cradle_contact())
    if command is None:
        return trajectory_row(plant, np.full(6, math.nan)) + _NAN_TAIL[:-1] + [contact]
    return trajectory_row(plant, command.thrust) + [
        *command.reference, float(command.triggered), float(command.local_mode), float(command.solves), contact]


def _progress_info(plant: Plant, solves: int) -> str:
    dist = float(np.linalg.norm(plant.state().x[:3] - plant.hov_pose()[:3]))
    return f"t {plant.time:6.2f} s | to dock {dist:6.3f} m | solves {solves}"


def run_dock(config: DockRunConfig, progress: Progress | None = None) -> DockRun:
    """Run the closed loop; raises ClosedLoopError (with the partial run) when it stops early."""
    config.validate()
    run = DockRun(config)
    start = time.perf_counter()
    plant = Plant(PlantConfig(scene=config.scene()))
    plant.reset(np.array(config.state0), config.hov)
    plant.set_disturbance(CASE_DISTURBANCE[config.case], 0.0)
    ctrl = ControllerFmu(config.fmu)
    try:
        ctrl.set_controller(config.controller)
        ctrl.set_link(config.link)
        ctrl.initialize(plant.state().x, dock_inputs(config.hov, 0.0))
        run.thrust_max = ctrl.thrust_max()
        _loop(plant, ctrl, run, progress)
        run.rows.append(_row(plant))
    except (FmuError, PlantError) as e:
        run.error = str(e)
    finally:
        try:
            run.counters = ctrl.counters()
        except FmuError:
            pass
        run.fmu_warnings = ctrl.warnings()
        ctrl.close()
        run.wall_time_s = time.perf_counter() - start
    if run.error is not None:
        raise ClosedLoopError(run.error, run)
    return run


def _loop(plant: Plant, ctrl: ControllerFmu, run: DockRun, progress: Progress | None) -> None:
    steps = run.config.steps()
    hov = run.config.hov
    for k in range(steps):
        t = k * TICK
        t0 = time.perf_counter()
        command = ctrl.step(t, TICK, plant.state().x, dock_inputs(hov, t))
        t1 = time.perf_counter()
        run.rows.append(_row(plant, command))
        plant.step(command.thrust, TICK)
        run.fmu_time_s += t1 - t0
        run.plant_time_s += time.perf_counter() - t1
        if progress is not None:
            progress(k + 1, steps, _progress_info(plant, command.solves))


# ---- summary --------------------------------------------------------------------


def docking_outcome(docked: np.ndarray, probe: np.ndarray, contact: np.ndarray, tol) -> tuple[bool, int | None]:
    """(docked, capture row): captured when the detector first fires, docked when the probe
    then stays within the probe tolerance of the throat, or the hull on the cradle, to the
    end (held in the dock).

    The relative speed is part of the capture only: after it the bang-bang NMPC keeps
    chattering by a few cm/s (SPEC §9's final velocity error, about 9 cm/s in the Rust run
    on the nominal model), which is not the UUV leaving the dock."""
    captured = np.flatnonzero(docked)
    if not captured.size:
        return False, None
    k = int(captured[0])
    return bool(np.all((probe[k:] < tol.probe_tolerance) | contact[k:])), k


def _dock_reason(held: bool, capture: int | None, run: DockRun, tol) -> str:
    probe, speed = run.column("probe_distance"), run.column("relative_speed")
    contact = run.column("cradle_contact") > 0.5
    if capture is None:
        return (f"never captured: closest probe approach {100 * probe.min():.1f} cm (limit "
                f"{100 * tol.probe_tolerance:.0f} cm), final relative speed {100 * speed[-1]:.1f} cm/s "
                f"(limit {100 * tol.speed_tolerance:.0f} cm/s)")
    how = "probe in the throat" if probe[capture] < tol.probe_tolerance else "cradle contact"
    t = run.column("t")[capture]
    if not held:
        return (f"captured at t = {t:.2f} s ({how}) but the probe left the throat afterwards "
                f"(max {100 * probe[capture:].max():.1f} cm)")
    return (f"captured at t = {t:.2f} s ({how}), held to the end: probe within {100 * probe[capture:].max():.1f} cm "
            f"of the throat, cradle contact on {100 * contact[capture:].mean():.0f} % of the ticks")


def final_errors(run: DockRun) -> dict[str, float]:
    """Position, velocity and heading error of the last row against the dock (O, HOV velocity)."""
    last = dict(zip(CLOSED_LOOP_COLUMNS, run.rows[-1]))
    hov = run.config.hov
    pose = hov.pose(last["t"])
    dp = np.array([last["x"], last["y"], last["z"]]) - pose[:3]
    # The UUV's body velocity against the HOV's velocity in the UUV's (heading) frame; for
    # t >= Td this is the reference's, so it matches `etqmpc dock`'s final errors.
    hov_body = yaw_rotation(last["psi"]).T @ hov.velocity_ned()
    dv = np.array([last["u"], last["v"], last["w"]]) - hov_body
    return {
        "final_position_error": float(np.linalg.norm(dp)),
        "final_velocity_error": float(np.linalg.norm(dv)),
        "final_heading_error_deg": math.degrees(abs(wrap_angle(last["psi"] - pose[3]))),
    }


def summarize(run: DockRun, plant_config: PlantConfig | None = None) -> dict:
    """summary.json's content."""
    cfg = run.config
    if not run.rows:
        return {"completed": False, "error": run.error, "fmu": str(cfg.fmu), "case": cfg.case,
                "fidelity": cfg.fidelity, "steps": 0, "docked": False, "wall_time_s": run.wall_time_s}
    tol = (plant_config or PlantConfig()).dock
    docked = run.column("docked") > 0.5
    probe, speed = run.column("probe_distance"), run.column("relative_speed")
    held, capture = docking_outcome(docked, probe, run.column("cradle_contact") > 0.5, tol)
    thrust = np.array([run.column(f"thrust{i}") for i in range(1, 7)])
    commanded = ~np.isnan(thrust[0])  # the final row (state at the end) has no command
    ref_err = np.linalg.norm(np.array([run.column(c) - run.column(f"ref_{c}") for c in ("x", "y", "z")]), axis=0)
    ref_err = ref_err[commanded]
    summary = {
        "completed": run.error is None,
        "error": run.error,
        "fmu": str(cfg.fmu),
        "controller": cfg.controller,
        "case": cfg.case,
        "fidelity": cfg.fidelity,
        "current_ned": list(cfg.current_ned),
        "disturbance_ned": list(CASE_DISTURBANCE[cfg.case]),
        "duration_s": cfg.duration,
        "control_step_s": TICK,
        "mujoco_timestep_s": cfg.timestep,
        "steps": int(commanded.sum()),
        "docked": held,
        "capture_time_s": float(run.column("t")[capture]) if capture is not None else None,
        "detector_at_end": bool(docked[-1]),
        "dock_reason": _dock_reason(held, capture, run, tol),
        **final_errors(run),
        "final_probe_distance": float(probe[-1]),
        "final_relative_speed": float(speed[-1]),
        "rms_tracking_error": float(np.sqrt(np.mean(ref_err ** 2))) if ref_err.size else math.nan,
        "solves": run.counters.get("solves"),
        "transmissions": run.counters.get("transmissions"),
        "solver_failures": run.counters.get("solverFailures"),
        "rejected_samples": run.counters.get("rejectedSamples"),
        # The measurement guard's verdicts: ticks on a frozen or implausible sample.
        "frozen_samples": run.counters.get("guard.frozenSamples"),
        "gated_samples": run.counters.get("guard.gatedSamples"),
        "link": {"loss": cfg.link.loss, "burst_length": cfg.link.burst_length, "latency_s": cfg.link.latency,
                 "bandwidth_bps": cfg.link.bandwidth, "seed": cfg.link.seed,
                 "compensate_latency": cfg.link.compensate_latency, "ideal": cfg.link.is_ideal()},
        "link_messages_lost": run.counters.get("link.messagesLost"),
        "link_bits_per_second": (run.counters["link.bitsSent"] / (int(commanded.sum()) * TICK)
                                 if run.counters.get("link.bitsSent") and commanded.any() else 0.0),
        "triggers": int(np.nansum(run.column("triggered"))),
        "local_mode_ticks": int(np.nansum(run.column("local_mode"))),
        "max_abs_thrust": float(np.abs(thrust[:, commanded]).max()) if commanded.any() else 0.0,
        "thrust_max": run.thrust_max,
        "max_roll_deg": math.degrees(float(np.abs(run.column("roll")).max())),
        "max_pitch_deg": math.degrees(float(np.abs(run.column("pitch")).max())),
        "wall_time_s": run.wall_time_s,
        "fmu_time_s": run.fmu_time_s,
        "plant_time_s": run.plant_time_s,
        "fmu_warnings": run.fmu_warnings[:20],
    }
    return summary


# ---- outputs ----------------------------------------------------------------------


def render_docking(run: DockRun, out_dir: Path, size: tuple[int, int] = (640, 480)) -> tuple[list[str], str | None]:
    """PNGs of the start, middle and capture (first docked tick, else the last) into out_dir.

    Returns (file names, None), or ([], note) when MuJoCo cannot render here (no GL backend:
    set MUJOCO_GL=egl, or osmesa after `apt-get install -y libosmesa6`)."""
    from .render import docking_samples, render_frames

    traj = {name: run.column(name) for name in TRAJECTORY_COLUMNS}
    try:
        plant = Plant(PlantConfig(scene=run.config.scene()))
        plant.reset(np.array(run.config.state0), run.config.hov)
        paths = render_frames(plant, docking_samples(traj), out_dir, size=size)
    except Exception as e:  # noqa: BLE001 - any GL backend failure: no renders, a clear note
        return [], (f"no renders: MuJoCo could not render ({type(e).__name__}: {e}); set MUJOCO_GL=egl, "
                    "or MUJOCO_GL=osmesa after `apt-get install -y libosmesa6`")
    return [p.name for p in paths], None


def write_outputs(run: DockRun, out_dir: Path, render: bool = True) -> dict:
    """out_dir/trajectory.csv, out_dir/summary.json and (render) the PNGs; returns the summary."""
    import json

    from .trajectory import write_trajectory_csv

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_trajectory_csv(out / "trajectory.csv", run.rows, columns=CLOSED_LOOP_COLUMNS)
    summary = summarize(run)
    if render and run.rows:
        summary["renders"], summary["render_note"] = render_docking(run, out)
    else:
        summary["renders"], summary["render_note"] = [], "renders not requested"
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def text_progress_line(done: int, total: int, info: str, width: int = 30) -> None:
    """A progress bar with the run's status on stderr (every 1 %)."""
    import sys

    if done != total and done % max(1, total // 100):
        return
    filled = int(width * done / total)
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {100 * done // total:3d}% | {info}")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()
