"""Replay a thrust sequence through the plant (open loop)."""

from __future__ import annotations

import sys
from collections.abc import Callable

import numpy as np

from .hov import HovMotion
from .plant import Plant


def trajectory_row(plant: Plant, thrust: np.ndarray) -> list[float]:
    """One row of TRAJECTORY_COLUMNS: state now and the thrust applied from now on."""
    s = plant.state()
    dock = plant.dock_status()
    return [s.t, *s.x, s.roll, s.pitch, *plant.hov_pose(), *thrust,
            dock.probe_distance, dock.relative_speed, float(dock.docked)]


def run_open_loop(
    plant: Plant,
    thrust: np.ndarray,
    dt: float,
    state0: np.ndarray = np.zeros(8),
    hov: HovMotion = HovMotion(),
    progress: Callable[[int, int], None] | None = None,
) -> list[list[float]]:
    """Reset the plant, apply each thrust row for dt, return trajectory rows (N + 1)."""
    plant.reset(state0, hov)
    rows = []
    n = len(thrust)
    for k, u in enumerate(thrust):
        rows.append(trajectory_row(plant, u))
        plant.step(u, dt)
        if progress is not None:
            progress(k + 1, n)
    rows.append(trajectory_row(plant, np.full(6, np.nan)))
    return rows


def text_progress(done: int, total: int, width: int = 40) -> None:
    """A progress bar on stderr."""
    if done != total and done % max(1, total // 100):
        return
    filled = int(width * done / total)
    sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total}")
    if done == total:
        sys.stderr.write("\n")
    sys.stderr.flush()
