"""The two FMUs connected in libcosim (libcosimpy 0.0.6, fixed step 10 ms in integer
nanoseconds) run Case I, dock, and match fmpy driving them in the same (Jacobi) order on
the same clock."""

import numpy as np
import pytest

import fmpy_closed_loop
import libcosim_closed_loop
from fmu_common import FMU_DIR, fmu_path


@pytest.fixture(scope="module")
def runs():
    fmu_path("etqmpc"), fmu_path("uuv_plant")  # libcosim would crash on a missing file
    cosim = libcosim_closed_loop.run(FMU_DIR, case=1)
    jacobi = fmpy_closed_loop.run(FMU_DIR, case=1, jacobi=True, moving_dock=False, ns_clock=True)
    return cosim, jacobi


def test_libcosim_docks(runs):
    cosim, _ = runs
    assert cosim.docking_error() < 0.03
    assert np.abs(cosim.thrust).max() <= 500.0


def test_libcosim_matches_fmpy_jacobi(runs):
    cosim, jacobi = runs
    dx = np.abs(cosim.x - jacobi.x).max()
    du = np.abs(cosim.thrust - jacobi.thrust).max()
    print(f"libcosim vs fmpy Jacobi: max |state diff| {dx:.3g}, max |thrust diff| {du:.3g} N")
    assert dx <= 1e-9 and du <= 1e-9
    assert np.abs(cosim.x_end - jacobi.x_end).max() <= 1e-9
    assert cosim.counters["solves"] == jacobi.counters["solves"]
