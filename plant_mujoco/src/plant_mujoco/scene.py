"""Composition of the docking scene with dm_control's mjcf.

``build_scene`` loads models/uuv.xml and models/hov_dock.xml, attaches both to an
arena, adds the UUV's joints for the chosen fidelity and sets the medium
(density, current via option/wind). Everything the plant later reads by name is
named here:

* joints (on the UUV's attachment frame; ``joints(scene, "uuv")`` gives their full names):
  ``free`` (fluid) or ``x``, ``y``, ``z``, ``yaw`` (matched)
* UUV: body ``uuv/hull``, sites ``uuv/G``, ``uuv/probe``, actuators ``uuv/T1..T6``,
  sensors ``uuv/pos``, ``uuv/quat``, ``uuv/vel``, ``uuv/gyro``, ``uuv/probe_pos``
* HOV: the attachment frame ``hov/`` with slides along world x, y, z
  (``joints(scene, "hov")``; the plant prescribes their position and velocity), body ``hov/hov`` (its heading set
  by the plant), sites ``hov/O``, ``hov/throat``, cradle geoms ``hov/rail_port``,
  ``hov/rail_starboard``, ``hov/stop_plate``, ``hov/petal*``

Fidelities:

``fluid``   free joint, MuJoCo's ellipsoid fluid model (density 1025 by default),
            buoyancy by gravcomp, contacts with the dock.
``matched`` the SPEC §2 4-DOF model: slide joints along MuJoCo world x, y, z and a
            hinge about world z (roll and pitch do not exist), no fluid model
            (density 0); the SPEC added mass goes into joint armature where it is
            constant (see added_mass.py for the part that is not) and damping and
            Coriolis terms are applied forces (plant.py).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from dm_control import mjcf

from . import frames
from .checks import check_field_types
from .spec_model import SpecParams

FIDELITIES = ("fluid", "matched")
MATCHED_JOINTS = ("x", "y", "z", "yaw")
FREE_JOINT = "free"

#: Isotropic part of the translational added mass put into the joints' armature:
#: the largest of the three (sway, 477.2 kg). What remains (surge -309.6 kg, heave
#: -94.2 kg in fluid; surge -309.6 kg in matched, where heave has its own joint) is
#: non-positive, which is what makes its explicit treatment a contraction.
def translational_armature(spec: SpecParams) -> float:
    return max(spec.added_mass[0], spec.added_mass[1])


@dataclass(frozen=True)
class SceneConfig:
    """What the composed model depends on."""

    fidelity: str = "fluid"
    timestep: float = 0.002
    #: Sea current, NED m/s (MuJoCo's medium velocity, option/wind).
    current_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    density: float = 1025.0
    #: Fluid fidelity only: add the SPEC §2 added mass / inertia (MuJoCo's ellipsoid
    #: model has no added-mass inertia term, only its gyroscopic terms).
    fluid_added_mass: bool = True
    #: Fluid fidelity only: SPEC 6-DOF roll/pitch damping (Kp, Mq, K|p|p, M|q|q) beyond
    #: what MuJoCo's hull drag gives, as applied torques (plant.py).
    roll_pitch_damping: bool = True
    #: Fluid fidelity only: keep the horizontal tail fins of models/uuv.xml (Kutta-lift
    #: weathervane moment against the SPEC pitch Munk moment 215 u w). The hull's
    #: fluidcoef is fitted with the fins' drag included, so turning them off leaves
    #: the heave drag about 25 % low and the pitch unstable (for studies only).
    tail_fins: bool = True

    def validate(self) -> None:
        check_field_types(self)
        if self.fidelity not in FIDELITIES:
            raise ValueError(f"fidelity must be one of {FIDELITIES}, got {self.fidelity!r}")
        if not (np.isfinite(self.timestep) and 1e-5 <= self.timestep <= 0.05):
            raise ValueError(f"timestep must be in [1e-5, 0.05] s, got {self.timestep}")
        c = np.asarray(self.current_ned, dtype=float)
        if c.shape != (3,) or not np.all(np.isfinite(c)) or np.any(np.abs(c) > 3.0):
            raise ValueError(f"current_ned must be three finite numbers with |c| <= 3 m/s, got {self.current_ned}")
        if not (np.isfinite(self.density) and 0.0 <= self.density <= 2000.0):
            raise ValueError(f"density must be in [0, 2000] kg/m^3, got {self.density}")


def models_dir() -> Path:
    """models/ of this repository, or $PLANT_MUJOCO_MODELS."""
    env = os.environ.get("PLANT_MUJOCO_MODELS")
    if env:
        return Path(env)
    for parent in Path(__file__).resolve().parents:
        if (parent / "models" / "uuv.xml").is_file():
            return parent / "models"
    raise FileNotFoundError(
        "models/uuv.xml not found above the package; install it editable from the "
        "repository (pip install -e plant_mujoco) or set PLANT_MUJOCO_MODELS"
    )


def _arena() -> mjcf.RootElement:
    arena = mjcf.RootElement(model="docking_scene")
    arena.compiler.angle = "radian"
    arena.visual.headlight.ambient = [0.35, 0.35, 0.4]
    arena.visual.headlight.diffuse = [0.5, 0.5, 0.5]
    getattr(arena.visual, "global").offwidth = 1280
    getattr(arena.visual, "global").offheight = 960
    arena.visual.map.zfar = 200
    arena.asset.add("texture", name="sea", type="skybox", builtin="gradient",
                    rgb1=[0.1, 0.35, 0.55], rgb2=[0.0, 0.05, 0.15], width=256, height=256)
    arena.worldbody.add("light", name="sun", pos=[0, 0, 30], dir=[0, 0, -1],
                        directional=True, diffuse=[0.6, 0.6, 0.6])
    return arena


def build_scene(config: SceneConfig = SceneConfig(), spec: SpecParams = SpecParams()) -> mjcf.RootElement:
    """The composed docking scene for `config` (an mjcf model, not yet compiled)."""
    config.validate()
    mdir = models_dir()
    arena = _arena()
    uuv = mjcf.from_path(str(mdir / "uuv.xml"))
    if config.fidelity != "fluid" or not config.tail_fins:
        for name in ("fin_port", "fin_starboard"):
            uuv.find("geom", name).remove()
    hov = mjcf.from_path(str(mdir / "hov_dock.xml"))
    hov_frame = arena.attach(hov)
    # The HOV moves kinematically: the plant sets its slides' position and velocity at
    # every step. Not a mocap body, whose contacts MuJoCo computes without the body's
    # velocity: friction on the moving cradle would then act against the UUV's motion
    # over the ground, not relative to the cradle (a box on a mocap platform moving at
    # 0.5 m/s stays where it was). Its weight is compensated and its mass (tonnes) makes
    # a contact with the UUV move it by nothing that lasts to the next step.
    for name, axis in zip(("x", "y", "z"), np.eye(3)):
        hov_frame.add("joint", name=name, type="slide", axis=axis)
    for body in hov.find_all("body"):
        body.gravcomp = 1.0
    uuv_frame = arena.attach(uuv)

    opt = arena.option
    opt.timestep = config.timestep
    opt.integrator = "implicitfast"
    opt.wind = frames.flip(config.current_ned)
    opt.viscosity = 0.0

    if config.fidelity == "fluid":
        opt.density = config.density
        uuv_frame.add("freejoint", name=FREE_JOINT)
    else:
        opt.density = 0.0  # no MuJoCo fluid model in matched mode
        arm_xy = translational_armature(spec)
        for name, axis, armature in (
            ("x", [1, 0, 0], arm_xy),
            ("y", [0, 1, 0], arm_xy),
            ("z", [0, 0, 1], spec.added_mass[2]),
        ):
            uuv_frame.add("joint", name=name, type="slide", axis=axis, armature=armature)
        uuv_frame.add("joint", name="yaw", type="hinge", axis=[0, 0, 1],
                      armature=spec.added_inertia[2])
    return arena


def joints(scene: mjcf.RootElement, model: str) -> list[str]:
    """Full names of the joints of `model` ("uuv" or "hov") in `scene`, in the order they
    were added."""
    return [j.full_identifier for j in scene.find_all("joint") if j.full_identifier.startswith(f"{model}/")]
