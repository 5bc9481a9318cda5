"""PNG renders of the docking scene (needs MUJOCO_GL=egl or osmesa when headless)."""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .plant import Plant

DEFAULT_CAMERA = "hov/dock_cam"


def write_png(path: Path, rgb: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 image as an 8-bit RGB PNG (no extra dependency)."""
    img = np.ascontiguousarray(rgb, dtype=np.uint8)
    h, w, _ = img.shape
    raw = b"".join(b"\x00" + img[row].tobytes() for row in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    Path(path).write_bytes(png)


STATE_COLUMNS = ("x", "y", "z", "psi", "u", "v", "w", "r")


def docking_samples(traj: Mapping[str, np.ndarray]) -> dict[str, tuple[float, np.ndarray, float, float]]:
    """start, middle and capture (first docked row, else the last) of a trajectory table."""
    n = len(traj["t"])
    docked = np.flatnonzero(traj["docked"] > 0.5)
    picks = {"start": 0, "middle": n // 2, "capture": int(docked[0]) if docked.size else n - 1}
    return {
        label: (float(traj["t"][i]), np.array([traj[c][i] for c in STATE_COLUMNS]),
                float(traj["roll"][i]), float(traj["pitch"][i]))
        for label, i in picks.items()
    }


def render_frames(
    plant: Plant,
    samples: Mapping[str, tuple[float, np.ndarray, float, float]],
    out_dir: Path,
    camera: str = DEFAULT_CAMERA,
    size: tuple[int, int] = (640, 480),
) -> list[Path]:
    """Render one PNG per sample: label -> (t, SPEC §1 state, roll, pitch).

    Each sample is placed with ``plant.set_state`` (UUV state and the dock's pose at
    t), so this replays a recorded run, e.g. its start, middle and capture.
    Returns the written paths ``out_dir / f"{label}.png"``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    width, height = size
    paths = []
    for label, (t, x, roll, pitch) in samples.items():
        plant.set_state(x, t, roll, pitch)
        img = plant.physics.render(height=height, width=width, camera_id=camera)
        path = out / f"{label}.png"
        write_png(path, img)
        paths.append(path)
    return paths
