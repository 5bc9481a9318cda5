"""PNG renders of a docking (start, middle, capture)."""

import ctypes.util
import os
import subprocess
import sys

import numpy as np
import pytest

from plant_mujoco import HovMotion, Plant, PlantConfig
from plant_mujoco.frames import yaw_rotation


def _gl_works():
    try:
        import mujoco
        model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
        with mujoco.Renderer(model, 8, 8):
            return None
    except Exception as e:  # noqa: BLE001 - any backend failure means: skip
        return f"no OpenGL backend for MuJoCo (set MUJOCO_GL=egl or osmesa): {e}"


def test_render_frames_writes_pngs(tmp_path):
    reason = _gl_works()
    if reason:
        pytest.skip(reason)
    from plant_mujoco.render import render_frames

    plant = Plant(PlantConfig())
    plant.reset()
    hov = HovMotion()
    x, y, z, psi = hov.pose(15.0)
    capture = np.array([x, y, z, psi, *(yaw_rotation(psi).T @ hov.velocity_ned()), 0.0])
    middle = 0.5 * capture
    samples = {"start": (0.0, np.zeros(8), 0.0, 0.0), "middle": (7.5, middle, 0.0, 0.0),
               "capture": (15.0, capture, 0.0, 0.0)}
    paths = render_frames(plant, samples, tmp_path, size=(160, 120))
    assert [p.name for p in paths] == ["start.png", "middle.png", "capture.png"]
    for p in paths:
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 1000
    assert paths[0].read_bytes() != paths[2].read_bytes()  # the scene did change


def _headless_env(**extra):
    dropped = ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY", "WAYLAND_DISPLAY")
    env = {k: v for k, v in os.environ.items() if k not in dropped}
    return {**env, **extra}


def test_headless_import_picks_a_backend_and_keeps_a_users_choice():
    """Without a display and without MUJOCO_GL the package picks EGL (else OSMesa) before
    dm_control loads, so GLFW does not warn on every command; a MUJOCO_GL set is kept."""
    code = "import os, plant_mujoco, dm_control.mujoco; print(os.environ.get('MUJOCO_GL'))"
    out = subprocess.run([sys.executable, "-c", code], env=_headless_env(), capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    expected = "egl" if ctypes.util.find_library("EGL") else "osmesa" if ctypes.util.find_library("OSMesa") else "None"
    assert out.stdout.strip() == expected and "GLFWError" not in out.stderr, out.stderr
    out = subprocess.run([sys.executable, "-c", code], env=_headless_env(MUJOCO_GL="off"), capture_output=True,
                         text=True, timeout=120)
    assert out.stdout.strip() == "off", out.stderr


def test_headless_render_command_writes_pngs_without_mujoco_gl(tmp_path):
    if not (ctypes.util.find_library("EGL") or ctypes.util.find_library("OSMesa")):
        pytest.skip("neither libEGL nor libOSMesa here")
    from plant_mujoco.cli import main

    thrust, traj = tmp_path / "thrust.csv", tmp_path / "traj.csv"
    thrust.write_text("t,u1,u2,u3,u4,u5,u6\n" + "".join(f"{k * 0.01},100,100,0,0,0,0\n" for k in range(20)))
    assert main(["open-loop", "--thrust", str(thrust), "--out", str(traj), "--fidelity", "matched", "--quiet"]) == 0
    cli = [sys.executable, "-m", "plant_mujoco", "render", "--trajectory", str(traj), "--out", str(tmp_path / "png"),
           "--fidelity", "matched", "--width", "64", "--height", "48"]
    out = subprocess.run(cli, env=_headless_env(), capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and "GLFWError" not in out.stderr, out.stderr
    for name in ("start.png", "middle.png", "capture.png"):
        assert (tmp_path / "png" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
