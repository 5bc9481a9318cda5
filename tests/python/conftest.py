"""Shared fixtures for the MuJoCo plant tests."""

import os
import sys
from pathlib import Path

# Headless rendering backend (before dm_control is imported); a user's choice wins.
os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, str(Path(__file__).parent))  # the oracle module
sys.path.insert(0, str(Path(__file__).parents[2] / "fmu" / "examples"))  # FMU closed-loop drivers
