"""PNG renders of a docking (start, middle, capture)."""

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
