"""Shared fixtures for the MuJoCo plant tests."""

import os
import sys
from pathlib import Path

import pytest

# Headless rendering backend (before dm_control is imported); a user's choice wins.
os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).parent))  # the oracle module
sys.path.insert(0, str(Path(__file__).parents[2] / "fmu" / "examples"))  # FMU closed-loop drivers


@pytest.fixture()
def run_main(capsys):
    """`run_main(main, argv)`: a command line's main as its user sees it, (exit status, stderr);
    argparse's errors exit through SystemExit, a handler's return their status."""

    def run(main, argv):
        try:
            code = main(argv)
        except SystemExit as e:
            code = e.code
        return code, capsys.readouterr().err

    return run
