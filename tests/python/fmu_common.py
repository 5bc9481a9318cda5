"""Shared by the FMU cross-tool tests: where the packed FMUs are (built by `make fmu`; a
missing one fails the test, it is never skipped). conftest.py puts fmu/examples/ (the
closed-loop drivers) on the path."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FMU_DIR = ROOT / "target" / "fmu"
ETQMPC_CLI = ROOT / "target" / "release" / "etqmpc"


def fmu_path(name):
    """Path of target/fmu/<name>.fmu; fails (not skips) with the fix if it is missing."""
    p = FMU_DIR / f"{name}.fmu"
    assert p.is_file(), f"{p} is missing: run `make fmu` (make test and make py-test do)"
    return p
