"""CSV files of thrust inputs and state trajectories."""

from __future__ import annotations

import csv
import math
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


def numeric_rows(path: Path, reader, header: tuple[str, ...], finite: bool) -> np.ndarray:
    """The rows a csv.reader of `path` gives after its `header`, one number per header column
    (NaN allowed unless `finite`), as an array. An error names the file and line, and the
    column where one value is bad. Also read_rust_csv's in fmu/examples/crosstool.py."""
    rows = []
    for row in reader:
        if not row:
            continue
        line = reader.line_num  # the file's line, even after blank or multi-line rows
        if len(row) != len(header):
            raise CsvFormatError(f"{path}:{line}: needs {len(header)} values (one per header column), "
                                 f"got {len(row)}")
        values = []
        for col, (name, text) in enumerate(zip(header, row), start=1):
            try:
                v = float(text)
            except ValueError:
                v = None
            if v is None or (finite and not math.isfinite(v)):
                kind = "a finite number" if finite else "a number"
                raise CsvFormatError(f"{path}:{line}: column {col} ({name}) needs {kind}, got {text!r}")
            values.append(v)
        rows.append(values)
    if not rows:
        raise CsvFormatError(f"{path}: no data rows after the header")
    return np.array(rows)


def read_thrust_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(t, U) from a CSV with header t,u1..u6; row k's thrust holds from t_k to t_k+1."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = [h.strip() for h in next(reader, [])]
        if tuple(header) != THRUST_COLUMNS:
            raise CsvFormatError(f"{path}: header must be {','.join(THRUST_COLUMNS)}, got {','.join(header)}")
        data = numeric_rows(path, reader, THRUST_COLUMNS, finite=True)
    if len(data) < 2:
        raise CsvFormatError(f"{path}: need at least two rows to define the sample period")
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
        # NaN is allowed: a closed-loop table's last row has no command (NaN thrust).
        data = numeric_rows(path, reader, header, finite=False)
    return {name: data[:, i] for i, name in enumerate(header)}
