"""CSV files of thrust inputs and state trajectories."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

THRUST_COLUMNS = ("t", "u1", "u2", "u3", "u4", "u5", "u6")
STATE_COLUMNS = ("x", "y", "z", "psi", "u", "v", "w", "r")
TRAJECTORY_COLUMNS = (
    ("t",) + STATE_COLUMNS + ("roll", "pitch", "hov_x", "hov_y", "hov_z", "hov_psi")
    + tuple(f"thrust{i}" for i in range(1, 7)) + ("probe_distance", "relative_speed", "docked")
)


class CsvFormatError(ValueError):
    pass


def read_thrust_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(t, U) from a CSV with header t,u1..u6; row k's thrust holds from t_k to t_k+1."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = [h.strip() for h in next(reader, [])]
        if tuple(header) != THRUST_COLUMNS:
            raise CsvFormatError(f"{path}: header must be {','.join(THRUST_COLUMNS)}, got {','.join(header)}")
        rows = []
        for line, row in enumerate(reader, start=2):
            if not row:
                continue
            try:
                values = [float(v) for v in row]
            except ValueError as e:
                raise CsvFormatError(f"{path}:{line}: {e}") from e
            if len(values) != 7 or not np.all(np.isfinite(values)):
                raise CsvFormatError(f"{path}:{line}: need 7 finite numbers, got {row}")
            rows.append(values)
    if len(rows) < 2:
        raise CsvFormatError(f"{path}: need at least two rows to define the sample period")
    data = np.array(rows)
    t = data[:, 0]
    dt = np.diff(t)
    if np.any(dt <= 0) or np.ptp(dt) > 1e-9 * max(1.0, abs(t[-1])):
        raise CsvFormatError(f"{path}: t must increase with a constant step")
    return t, data[:, 1:]


def write_trajectory_csv(path: Path, rows: list[list[float]], columns: tuple[str, ...] = TRAJECTORY_COLUMNS) -> None:
    """Rows of `columns` (TRAJECTORY_COLUMNS, or a closed-loop table that starts with them)."""
    if columns[: len(TRAJECTORY_COLUMNS)] != TRAJECTORY_COLUMNS:
        raise ValueError("a trajectory table must start with TRAJECTORY_COLUMNS")
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([f"{v:.9g}" for v in row])


def read_trajectory_csv(path: Path) -> dict[str, np.ndarray]:
    """Column name -> values of a trajectory CSV (open loop, or closed loop with more columns)."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = tuple(next(reader, []))
        if header[: len(TRAJECTORY_COLUMNS)] != TRAJECTORY_COLUMNS:
            raise CsvFormatError(f"{path}: not a plant_mujoco trajectory (header {','.join(header)})")
        data = np.array([[float(v) for v in row] for row in reader if row])
    return {name: data[:, i] for i, name in enumerate(header)}
