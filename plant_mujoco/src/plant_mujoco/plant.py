"""The UUV plant: the composed MuJoCo scene stepped through dm_control's Physics.

State in and out is SPEC §1: NED position, heading psi, FRD body velocity
[u, v, w, r]; roll and pitch are reported beside it. All conversion to MuJoCo's
frames goes through frames.py.

Per MuJoCo step (``PlantConfig.scene.timestep``; ``step(thrust, dt)`` runs
dt / timestep of them with the thrust held):

1. applied forces are computed from the state (``xfrc_applied`` on the hull):
   matched: SPEC §2 body-frame damping and the Coriolis terms MuJoCo's inertia does
   not produce; both fidelities: the added-mass remainder (added_mass.py, fixed-point
   iteration warm started from the previous step) and the optional NED disturbance
   (SPEC §9 Case II). The water's forces (these, and MuJoCo's fluid model through
   ``option/wind``) see the velocity relative to the sea current, so a vehicle moves
   through a current as through still water (test_mujoco_current.py);
2. dm_control's ``Physics.step`` advances, then the HOV is put at its pose and
   velocity for the new time (prescribed on its slides, so that its contacts know
   its velocity) and the data brought up to date (so contacts, sensors
   and the dock status always describe one instant). dm_control raises
   ``PhysicsError`` on any MuJoCo warning (check_invalid_state); the plant re-raises
   it as ``PlantError`` with the time, as it does for non-finite or diverging states.

Velocity-dependent applied forces are evaluated at the step's midpoint velocity
``nu + h/2 nudot`` (nudot from the same fixed-point iteration). MuJoCo's
semi-implicit Euler is a leapfrog whose velocities live at half steps, so this is
where they belong; it is still first order overall (tests: 5x smaller steps give
5x smaller differences from the SPEC model).

There is no randomness in the plant (no noise model), so two runs from the same
reset give identical arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from dm_control import mjcf
from dm_control.rl.control import PhysicsError

from . import frames
from .added_mass import AddedMassRemainder
from .checks import check_field_types
from .dock_detector import DockCriteria, DockStatus, detect
from .hov import HovMotion
from .scene import SceneConfig, build_scene, joints, translational_armature
from .spec_model import SpecParams, ThrusterLayout

THRUSTERS = tuple(f"uuv/T{i}" for i in range(1, 7))
HULL_BODY = "uuv/hull"
HOV_BODY = "hov/hov"
CRADLE_GEOM_PREFIXES = ("hov/rail_", "hov/stop_plate", "hov/petal", "hov/funnel_post")


class PlantError(RuntimeError):
    """Bad input to the plant or bad physics (NaN, divergence, MuJoCo warning)."""


@dataclass(frozen=True)
class PlantConfig:
    scene: SceneConfig = field(default_factory=SceneConfig)
    #: Fixed-point iterations per MuJoCo step for the added-mass remainder (>= 0;
    #: 0 uses the previous step's acceleration alone).
    added_mass_iterations: int = 4
    #: Divergence limits: the run stops when a speed or rate exceeds these.
    max_speed: float = 20.0  # m/s
    max_rate: float = 20.0  # rad/s
    max_distance: float = 1.0e4  # m from the NED origin
    dock: DockCriteria = field(default_factory=DockCriteria)

    def validate(self) -> None:
        check_field_types(self)
        self.scene.validate()
        self.dock.validate()
        if not 0 <= self.added_mass_iterations <= 50:
            raise ValueError(f"added_mass_iterations must be an integer in [0, 50], got {self.added_mass_iterations}")
        for name in ("max_speed", "max_rate", "max_distance"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number, got {v}")


@dataclass(frozen=True)
class PlantState:
    t: float
    #: SPEC §1 state [x, y, z, psi, u, v, w, r] (NED, FRD, psi in (-pi, pi]).
    x: np.ndarray
    roll: float
    pitch: float


class Plant:
    """UUV + moving HOV dock in MuJoCo. Construct, ``reset``, then ``step``."""

    def __init__(self, config: PlantConfig = PlantConfig(), spec: SpecParams = SpecParams(),
                 thrusters: ThrusterLayout = ThrusterLayout()):
        config.validate()
        self.config = config
        self.spec = spec
        self.u_max = thrusters.u_max
        self.fidelity = config.scene.fidelity
        self.mjcf_model = build_scene(config.scene, spec)
        self.physics = mjcf.Physics.from_mjcf_model(self.mjcf_model)
        # fluid: [free]; matched: [x, y, z, yaw] (world slides and yaw hinge).
        self._joints = joints(self.mjcf_model, "uuv")
        self._hov_joints = joints(self.mjcf_model, "hov")  # slides along MuJoCo world x, y, z
        self._current_mj = frames.flip(config.scene.current_ned)
        self._use_hov(HovMotion())
        self._disturbance = np.zeros(4)  # NED X, Y, Z (N) and N (N m)
        self._accel = np.zeros(6)
        self._added = self._setup_added_mass()
        self._rp_damping = self._setup_roll_pitch_damping()
        self._hull_geoms, self._cradle_geoms = self._contact_geom_ids()

    # ---- set-up ---------------------------------------------------------------

    def _setup_added_mass(self) -> AddedMassRemainder | None:
        spec = self.spec
        arm = translational_armature(spec)
        m_iso = spec.mass + arm
        if self.fidelity == "matched":
            # Armature (scene.py): x, y slides 477.2, z slide 383, yaw hinge 15.9.
            delta = np.array([spec.added_mass[0] - arm, 0.0, 0.0])
            return AddedMassRemainder(delta, m_iso)
        if not self.config.scene.fluid_added_mass:
            return None
        # One added-mass model: the SPEC's (inertia as armature + remainder, with its
        # Kirchhoff/Munk terms below). MuJoCo's ellipsoid model would add the Munk and
        # gyroscopic terms of its own potential-flow virtual mass (28, 330, 111 kg for
        # this hull) on top; zeroing its virtual mass and inertia (geom_fluid[6:12],
        # computed at compile time and again by mj_setConst, so zeroed after it) leaves
        # its drag, Kutta and Magnus lift only.
        # Free joint: 3 world-frame translational dofs, 3 body-frame rotational dofs.
        dofs = self._free_dofs()
        self.physics.model.dof_armature[dofs[:3]] = arm
        self.physics.model.dof_armature[dofs[3:]] = spec.added_inertia
        mujoco.mj_setConst(self.physics.model.ptr, self.physics.data.ptr)
        for g in self._uuv_geom_ids():
            self.physics.model.geom_fluid[g, 6:12] = 0.0
        delta = np.array(spec.added_mass) - arm
        return AddedMassRemainder(delta, m_iso, rot_armature=np.array(spec.added_inertia))

    def _uuv_geom_ids(self) -> list[int]:
        model = self.physics.model
        return [g for g in range(model.ngeom) if (model.id2name(g, "geom") or "").startswith("uuv/")]

    def _setup_roll_pitch_damping(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Fluid fidelity: SPEC 6-DOF roll/pitch damping not already in MuJoCo's hull drag.

        Linear Kp = 3.0, Mq = 4.9 N m s (MuJoCo's inviscid model has none) and the part
        of K|p|p = 101.6, M|q|q = 59.9 N m s^2 that the hull's angular drag (k = 38.7
        and 62.8 N m s^2 for the fitted coefficients, so 62.9 and 0 remain) does not
        already give. The fins add their own drag on top (their heave drag at the tail
        damps pitch), which is the 6-DOF plant's and not the SPEC's.
        """
        if self.fidelity != "fluid" or not self.config.scene.roll_pitch_damping:
            return None
        from .calibration import angular_drag_coefficients

        named = self.physics.named.model
        coef = named.geom_fluid["uuv/hull"][1:4]
        k_mj = angular_drag_coefficients(tuple(named.geom_size["uuv/hull"]), coef[2], coef[1],
                                         float(self.physics.model.opt.density))[:2]
        lin = np.array(self.spec.lin_damping_rp)
        quad = np.maximum(0.0, np.array(self.spec.quad_damping_rp) - k_mj)
        return lin, quad

    def _free_dofs(self) -> np.ndarray:
        jid = self.physics.model.name2id(self._joints[0], "joint")
        adr = self.physics.model.jnt_dofadr[jid]
        return np.arange(adr, adr + 6)

    def thrust_wrench_matrix(self) -> np.ndarray:
        """6 x 6: body-frame (FLU) force and torque about G per newton of each thruster."""
        model = self.physics.model
        w = np.zeros((6, len(THRUSTERS)))
        for i, name in enumerate(THRUSTERS):
            aid = model.name2id(name, "actuator")
            site = model.actuator_trnid[aid, 0]
            direction = model.site_quat[site]
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, direction)
            force = rot.reshape(3, 3) @ model.actuator_gear[aid, :3]
            w[:3, i] = force
            w[3:, i] = np.cross(model.site_pos[site], force) + rot.reshape(3, 3) @ model.actuator_gear[aid, 3:]
        return w

    def _contact_geom_ids(self) -> tuple[frozenset[int], frozenset[int]]:
        model = self.physics.model
        hull_body = model.name2id(HULL_BODY, "body")
        hull, cradle = set(), set()
        for g in range(model.ngeom):
            name = model.id2name(g, "geom") or ""
            if model.geom_bodyid[g] == hull_body:
                hull.add(g)
            elif name.startswith(CRADLE_GEOM_PREFIXES):
                cradle.add(g)
        return frozenset(hull), frozenset(cradle)

    # ---- public API -----------------------------------------------------------

    @property
    def time(self) -> float:
        return float(self.physics.data.time)

    @property
    def hov(self) -> HovMotion:
        return self._hov

    def reset(self, state0=np.zeros(8), hov: HovMotion = HovMotion(),
              roll: float = 0.0, pitch: float = 0.0) -> PlantState:
        """Put the UUV at SPEC §1 state `state0` (NED/FRD) and the dock at `hov`'s t = 0 pose."""
        x0 = np.asarray(state0, dtype=float)
        if x0.shape != (8,) or not np.all(np.isfinite(x0)):
            raise PlantError(f"state0 must be 8 finite numbers [x, y, z, psi, u, v, w, r], got {state0}")
        self._check_start(x0)
        if not (math.isfinite(roll) and math.isfinite(pitch)):
            raise PlantError(f"roll and pitch must be finite, got {roll}, {pitch}")
        if self.fidelity == "matched" and (roll != 0.0 or pitch != 0.0):
            raise PlantError("the matched fidelity has no roll or pitch: both must be 0")
        try:
            hov.validate()
        except ValueError as e:
            raise PlantError(str(e)) from e
        self._use_hov(hov)
        self._disturbance = np.zeros(4)
        self._accel = np.zeros(6)
        self.physics.reset()
        self._set_uuv_state(x0, roll, pitch)
        self._place_hov(0.0)
        self._forward()
        return self.state()

    def _limits(self, x: np.ndarray, rate: float) -> tuple:
        """(what, value, PlantConfig field, its limit, unit) of the divergence checks for the
        SPEC §1 state `x` and the body rate `rate` (|r| at a start, the gyro's norm in a run)."""
        c = self.config
        return (("speed |(u, v, w)|", float(np.linalg.norm(x[4:7])), "max_speed", c.max_speed, "m/s"),
                ("rate", rate, "max_rate", c.max_rate, "rad/s"),
                ("distance |(x, y, z)|", float(np.linalg.norm(x[:3])), "max_distance", c.max_distance, "m"))

    def _check_start(self, x0: np.ndarray) -> None:
        """A start beyond the divergence limits is refused here, naming the limit: the run
        would stop at its first step with "diverged" (the CLI took speeds up to 1e4 m/s)."""
        for what, value, name, limit, unit in self._limits(x0, abs(float(x0[7]))):
            if value > limit:
                raise PlantError(f"state0 {what} is {value:g} {unit}, beyond the plant's limit "
                                 f"PlantConfig.{name} = {limit:g} {unit}")

    def set_state(self, x, t: float, roll: float = 0.0, pitch: float = 0.0) -> PlantState:
        """Place the UUV at state `x` and the dock at its pose for time `t` (for replay and
        rendering; the run's dynamics history, e.g. the added-mass warm start, is cleared)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (8,) or not np.all(np.isfinite(x)) or not math.isfinite(t):
            raise PlantError(f"state must be 8 finite numbers and t finite, got {x}, {t}")
        self._accel = np.zeros(6)
        self._set_uuv_state(x, roll, pitch)
        self.physics.data.time = t
        self._place_hov(t)
        self._forward()
        return self.state()

    def set_disturbance(self, force_ned=(0.0, 0.0, 0.0), moment_n: float = 0.0) -> None:
        """Constant disturbance on the plant: NED force (N) at G and yaw moment (N m)."""
        f = np.asarray(force_ned, dtype=float)
        if f.shape != (3,) or not np.all(np.isfinite(f)) or not math.isfinite(moment_n):
            raise PlantError(f"disturbance must be a finite NED force (3) and moment, got {force_ned}, {moment_n}")
        self._disturbance = np.array([*f, moment_n])

    def step(self, thrust, dt: float) -> PlantState:
        """Apply `thrust` (6 forces, N, clipped to +-u_max) for `dt` seconds."""
        u = np.asarray(thrust, dtype=float)
        if u.shape != (6,):
            raise PlantError(f"thrust must have 6 entries, got shape {u.shape}")
        bad = np.flatnonzero(~np.isfinite(u))
        if bad.size:
            raise PlantError(f"thrust[{bad[0] + 1}] is {u[bad[0]]} at t = {self.time:.4f} s: thrust must be finite")
        h = self.physics.model.opt.timestep
        n = round(dt / h)
        if not (math.isfinite(dt) and n >= 1 and abs(n * h - dt) <= 1e-9 * max(1.0, dt)):
            raise PlantError(f"dt must be a positive integer multiple of the timestep {h} s, got {dt}")
        self.physics.named.data.ctrl[list(THRUSTERS)] = np.clip(u, -self.u_max, self.u_max)
        for _ in range(n):
            self._substep()
        return self.state()

    def state(self) -> PlantState:
        sd = self.physics.named.data.sensordata
        pos = frames.flip(sd["uuv/pos"])
        roll, pitch, psi = frames.ned_euler_from_mj_quat(sd["uuv/quat"])
        nu = frames.flip(sd["uuv/vel"])
        omega = frames.flip(sd["uuv/gyro"])
        x = np.array([pos[0], pos[1], pos[2], psi, nu[0], nu[1], nu[2], omega[2]])
        return PlantState(t=self.time, x=x, roll=roll, pitch=pitch)

    def hov_pose(self) -> np.ndarray:
        """Dock origin O: NED [x, y, z, psi] now."""
        return self._hov.pose(self.time)

    def uuv_velocity_ned(self) -> np.ndarray:
        """Velocity of G in NED."""
        rot = self.physics.named.data.xmat[HULL_BODY].reshape(3, 3)
        return frames.flip(rot @ self.physics.named.data.sensordata["uuv/vel"])

    def dock_status(self) -> DockStatus:
        sd = self.physics.named.data.sensordata
        throat = frames.flip(self.physics.named.data.site_xpos["hov/throat"])
        return detect(
            probe_ned=frames.flip(sd["uuv/probe_pos"]),
            throat_ned=throat,
            uuv_velocity_ned=self.uuv_velocity_ned(),
            hov_velocity_ned=self._hov.velocity_ned(),
            cradle_contact=self.cradle_contact(),
            criteria=self.config.dock,
        )

    def cradle_contact(self) -> bool:
        data = self.physics.data
        for i in range(data.ncon):
            g1, g2 = int(data.contact.geom1[i]), int(data.contact.geom2[i])
            if (g1 in self._hull_geoms and g2 in self._cradle_geoms) or (
                g2 in self._hull_geoms and g1 in self._cradle_geoms
            ):
                return True
        return False

    # ---- internals ------------------------------------------------------------

    def _set_uuv_state(self, x0: np.ndarray, roll: float, pitch: float) -> None:
        named = self.physics.named.data
        p_mj = frames.flip(x0[:3])
        nu_flu = frames.flip(x0[4:7])
        omega_flu = frames.flip([0.0, 0.0, x0[7]])
        quat = frames.mj_quat_from_ned_euler(roll, pitch, x0[3])
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, quat)
        v_world = rot.reshape(3, 3) @ nu_flu
        if self.fidelity == "fluid":
            named.qpos[self._joints[0]] = np.concatenate([p_mj, quat])
            named.qvel[self._joints[0]] = np.concatenate([v_world, omega_flu])
        else:
            named.qpos[self._joints] = [*p_mj, -x0[3]]
            named.qvel[self._joints] = [*v_world, omega_flu[2]]

    def _use_hov(self, hov: HovMotion) -> None:
        """Move the HOV by `hov` from now on. Its heading is constant: set once on its body,
        relative to its slides' frame, which does not turn (physics.reset resets the data,
        not the model); its velocity too."""
        self._hov = hov
        self._hov_velocity_mj = frames.flip(hov.velocity_ned())
        self.physics.named.model.body_quat[HOV_BODY] = frames.mj_quat_from_ned_euler(0.0, 0.0, hov.pose(0.0)[3])

    def _place_hov(self, t: float) -> None:
        """The HOV's slides at its position and velocity for time `t` (its heading is set
        by ``reset``)."""
        named = self.physics.named.data
        named.qpos[self._hov_joints] = frames.flip(self._hov.pose(t)[:3])
        named.qvel[self._hov_joints] = self._hov_velocity_mj

    def _forward(self) -> None:
        try:
            self.physics.forward()
        except PhysicsError as e:
            raise PlantError(f"MuJoCo reported an invalid state at t = {self.time:.4f} s: {e}") from e

    def _base_wrench_body(self, nu_r: np.ndarray, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Matched fidelity: SPEC §2 damping on `nu_r`, the velocity relative to the water.
        Fluid fidelity: the roll/pitch damping remainder (``_setup_roll_pitch_damping``)."""
        if self.fidelity != "matched":
            if self._rp_damping is None:
                return np.zeros(3), np.zeros(3)
            lin, quad = self._rp_damping
            pq = omega[:2]
            t = -(lin + quad * np.abs(pq)) * pq  # same form in FLU and FRD
            return np.zeros(3), np.array([t[0], t[1], 0.0])
        spec = self.spec
        lin = np.array(spec.lin_damping)
        quad = np.array(spec.quad_damping)
        vel = np.array([nu_r[0], nu_r[1], nu_r[2], omega[2]])
        damping = -(lin + quad * np.abs(vel)) * vel
        # Damping is written in FRD; the FLU versions of u, w... flip sign together with
        # the force, so the same formula holds component-wise in FLU.
        return damping[:3], np.array([0.0, 0.0, damping[3]])

    def _apply(self, force_body: np.ndarray, torque_body: np.ndarray, rot: np.ndarray) -> None:
        """Body-frame (FLU) wrench at G plus the NED disturbance, into xfrc_applied."""
        d = self._disturbance
        f_world = rot @ force_body + frames.flip(d[:3])
        t_world = rot @ torque_body + frames.flip([0.0, 0.0, d[3]])
        self.physics.named.data.xfrc_applied[HULL_BODY] = np.concatenate([f_world, t_world])

    def _substep(self) -> None:
        # Invariant: on entry (and on return) mjData is up to date at self.time with
        # the dock at its pose for that time.
        named = self.physics.named.data
        rot = named.xmat[HULL_BODY].reshape(3, 3).copy()
        nu = np.array(named.sensordata["uuv/vel"])  # FLU
        omega = np.array(named.sensordata["uuv/gyro"])  # FLU
        # The forces of the water see the velocity relative to it (Fossen's model for a
        # constant, irrotational current c): nu_r = nu - R'c. `_accel` holds its body-frame
        # derivative, R'a - omega x nu_r (R'c turns with the vehicle).
        nu_r = nu - rot.T @ self._current_mj
        if self.fidelity == "fluid" and self._added is None and self._rp_damping is None:
            self._apply(np.zeros(3), np.zeros(3), rot)
        else:
            half_h = 0.5 * self.physics.model.opt.timestep
            iterations = self.config.added_mass_iterations
            for k in range(iterations + 1):
                # Velocity-dependent forces at the step's estimated midpoint velocity.
                nu_m = nu_r + half_h * self._accel[:3]
                omega_m = omega + half_h * self._accel[3:]
                f, t = self._base_wrench_body(nu_m, omega_m)
                if self._added is not None:
                    fa, ta = self._added.wrench(nu_m, omega_m, self._accel[:3])
                    f, t = f + fa, t + ta
                self._apply(f, t, rot)
                if k < iterations:
                    self._forward()
                    self._accel = self._body_accel(rot, nu_r, omega)
        try:
            self.physics.step()
        except PhysicsError as e:
            raise PlantError(f"MuJoCo reported an invalid state at t = {self.time:.4f} s: {e}") from e
        # Warm start of the next step: this step's acceleration (mj_step2 computed it).
        self._accel = self._body_accel(rot, nu_r, omega)
        self._place_hov(self.time)
        self._forward()
        self._check_state()

    def _body_accel(self, rot: np.ndarray, nu: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """[nudot, omegadot] in the body frame (FLU) from MuJoCo's qacc, for the body-frame
        velocity `nu` (the plant passes the one relative to the water, whose derivative
        this then is: the current is constant in the world frame)."""
        qacc = self.physics.named.data.qacc
        if self.fidelity == "fluid":
            q = np.array(qacc[self._joints[0]])  # world linear, body angular
            a_world, omegadot = q[:3], q[3:]
        else:
            q = np.array(qacc[self._joints])
            a_world, omegadot = q[:3], np.array([0.0, 0.0, q[3]])
        nudot = AddedMassRemainder.body_acceleration(rot, a_world, nu, omega)
        return np.concatenate([nudot, omegadot])

    def _check_state(self) -> None:
        data = self.physics.data
        if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
            raise PlantError(f"non-finite state at t = {self.time:.4f} s")
        rate = float(np.linalg.norm(self.physics.named.data.sensordata["uuv/gyro"]))
        limits = self._limits(self.state().x, rate)
        if any(value > limit for _, value, _, limit, _ in limits):
            raise PlantError(f"plant diverged at t = {self.time:.4f} s: " + ", ".join(
                f"{what} {value:.3g} {unit} (limit {limit})" for what, value, _, limit, unit in limits))
