"""fmpy closed loop of etqmpc.fmu and uuv_plant.fmu (Gauss-Seidel, h = 0.01 s, Case I)
against the Rust in-process run of the same case (`etqmpc dock`); the examples' command lines
refuse a missing FMU or SSP before running."""

import numpy as np
import pytest

import ecos_closed_loop
import fmpy_closed_loop
import libcosim_closed_loop
import ssp_closed_loop
from fmu_common import FMU_DIR, fmu_path, rust_dock


@pytest.fixture(scope="module")
def rust_run(tmp_path_factory):
    run, summary = rust_dock(tmp_path_factory.mktemp("rust_case1"), "--case", "1")
    return {"x": run.x, "thrust": run.thrust, "solves": summary["controllers"]["etqmpc"]["solves"]}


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


@pytest.mark.parametrize("module, flag, missing", [
    (fmpy_closed_loop, "--fmu-dir", "/nope/etqmpc.fmu"),
    (libcosim_closed_loop, "--fmu-dir", "/nope/etqmpc.fmu"),
    (ecos_closed_loop, "--fmu-dir", "/nope/etqmpc.fmu"),
    (ssp_closed_loop, "--ssp", "/nope.ssp"),
])
def test_a_missing_input_is_named_before_the_run(run_main, module, flag, missing):
    value = "/nope" if flag == "--fmu-dir" else missing
    code, err = run_main(module.main, [flag, value])
    assert code == 2 and "Traceback" not in err, err
    assert f"argument {flag}: {missing}: no such file" in err, err
