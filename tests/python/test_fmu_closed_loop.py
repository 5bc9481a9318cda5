"""fmpy closed loop of etqmpc.fmu and uuv_plant.fmu (Gauss-Seidel, h = 0.01 s, Case I)
against the Rust in-process run of the same case (`etqmpc dock`)."""

import csv
import json
import subprocess

import numpy as np
import pytest

import fmpy_closed_loop
from fmu_common import ETQMPC_CLI, FMU_DIR, fmu_path

STATE = fmpy_closed_loop.STATE


@pytest.fixture(scope="module")
def rust_run(tmp_path_factory):
    assert ETQMPC_CLI.is_file(), f"{ETQMPC_CLI} is missing: run `make build` (make test does)"
    out = tmp_path_factory.mktemp("rust_case1")
    subprocess.run([str(ETQMPC_CLI), "dock", "--case", "1", "--controller", "etqmpc", "--out", str(out)],
                   check=True, capture_output=True)
    with open(out / "etqmpc.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    summary = json.loads((out / "summary.json").read_text())
    return {
        "x": np.array([[float(r[n]) for n in STATE] for r in rows]),
        "thrust": np.array([[float(r[f"u{i}"]) for i in range(1, 7)] for r in rows]),
        "solves": summary["controllers"]["etqmpc"]["solves"],
    }


@pytest.fixture(scope="module")
def fmpy_run():
    fmu_path("etqmpc"), fmu_path("uuv_plant")
    return fmpy_closed_loop.run(FMU_DIR, case=1)


def test_fmpy_gauss_seidel_reproduces_the_rust_run(rust_run, fmpy_run):
    assert fmpy_run.x.shape == rust_run["x"].shape == (2000, 8)
    dx = np.abs(fmpy_run.x - rust_run["x"]).max()
    du = np.abs(fmpy_run.thrust - rust_run["thrust"]).max()
    print(f"fmpy vs Rust: max |state diff| {dx:.3g}, max |thrust diff| {du:.3g} N")
    assert dx <= 1e-9 and du <= 1e-9
    assert fmpy_run.counters["solves"] == rust_run["solves"]
    assert fmpy_run.counters["solverFailures"] == 0


def test_fmpy_closed_loop_docks_within_bounds(fmpy_run):
    assert np.abs(fmpy_run.thrust).max() <= fmpy_run.thrust_max == 500.0
    assert fmpy_run.docking_error() < 0.03
    assert np.isfinite(fmpy_run.x).all()
