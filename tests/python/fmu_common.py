"""Shared by the FMU cross-tool tests: where the packed FMUs are (built by `make fmu`; a
missing one fails the test, it is never skipped). conftest.py puts fmu/examples/ (the
closed-loop drivers) on the path."""

import json
import subprocess
from pathlib import Path

import numpy as np

from crosstool import read_rust_csv

ROOT = Path(__file__).resolve().parents[2]
FMU_DIR = ROOT / "target" / "fmu"
ETQMPC_CLI = ROOT / "target" / "release" / "etqmpc"


def fmu_path(name):
    """Path of target/fmu/<name>.fmu; fails (not skips) with the fix if it is missing."""
    p = FMU_DIR / f"{name}.fmu"
    assert p.is_file(), f"{p} is missing: run `make fmu` (make test and make py-test do)"
    return p


def assert_same_run(a, b):
    """Two closed-loop Results are the same run bit for bit: one ulp anywhere changes a
    bang-bang run within seconds, so any difference in order, clock or start values shows."""
    assert np.array_equal(a.x, b.x) and np.array_equal(a.thrust, b.thrust)
    assert np.array_equal(a.x_end, b.x_end) and a.counters["solves"] == b.counters["solves"]


def rust_dock(out, *selector):
    """`etqmpc dock <selector> --controller etqmpc --out <out>` (selector: `--case N` or
    `--config FILE`) with the release CLI: its ETQMPC run as a Result, and its summary."""
    assert ETQMPC_CLI.is_file(), f"{ETQMPC_CLI} is missing: run `make build` (make test does)"
    subprocess.run([str(ETQMPC_CLI), "dock", *selector, "--controller", "etqmpc", "--out", str(out)],
                   check=True, capture_output=True)
    return read_rust_csv(out / "etqmpc.csv"), json.loads((out / "summary.json").read_text())
