<!--
  UUV for the ETQMPC docking plant (SPEC §1-§3).

  Frames: MuJoCo body frame FLU (x forward, y port, z up), origin at the centre of
  gravity G; the SPEC's FRD frame is this one turned by pi about x
  (plant_mujoco/frames.py is the only place that converts).

  No joint here: the scene (plant_mujoco/scene.py) attaches this model with a free
  joint (fidelity "fluid") or with world slide joints x, y, z and a yaw hinge
  (fidelity "matched"), and sets density, current (option/wind) and armature.

  Mass and inertia: composite of the hull body and two point masses, total 116 kg,
  inertia about G diag(9.3, 14.9, 13.1) kg m^2 (SPEC §2):
    hull body        17.2766 kg, diag(3.848, 9.448, 13.1) at G
    buoyancy_centre  49.3617 kg at z = +0.235 m, gravcomp 2 (net lift 49.36 g)
    ballast_keel     49.3617 kg at z = -0.235 m, gravcomp 0 (net weight 49.36 g)
  Point masses add 2 * 49.36 * 0.235^2 = 5.452 kg m^2 to Ixx and Iyy (the hull body's
  inertia still satisfies A + B >= C). The composite centre of mass stays at G. Total
  gravcomp force 17.28 g + 2 * 49.36 g = 116 g, so buoyancy = weight (W = B, SPEC §2);
  its centre lies 2 * 49.36 * 0.235 / 116 = 0.20 m above G (BG = 20 cm), which gives
  roll and pitch a restoring moment of 116 * 9.81 * 0.2 * sin(angle) = 228 sin(angle) N m.

  Why BG = 20 cm (a hover-capable vehicle with its foam on top and its batteries
  low): no thruster acts in roll or pitch and the controller is 4-DOF, so both must be
  passively stable against the SPEC added-mass Munk moments, roll (477.2 - 383) v w
  and pitch (383 - 167.6) u w (plant_mujoco/added_mass.py), and against the cradle
  contacts. Measured in closed loop with etqmpc.fmu (README, "MuJoCo plant"), Case I
  and II: BG 2 cm reaches 35 deg roll and 41 deg pitch, not docked; 10 cm 16 deg pitch,
  Case I not docked; 15 cm docks with pitch up to 9.0 deg; 20 cm docks with roll 3.3
  and pitch 7.6 deg (limit 10).

  Tail fins: two horizontal thin ellipsoids (chord 0.3 m, span 0.44 m each) at the
  tail, x = -0.8 m. At 2 m/s the pitch Munk moment 215 u w alone would need a BG of
  about 0.75 m; the fins' normal force (MuJoCo's drag and Kutta lift on a thin
  ellipsoid at incidence) gives the weathervane moment that opposes it, as a torpedo
  vehicle's tail does. They do not collide (contype 0) and carry their own fixed
  fluidcoef (blunt 0.2, Kutta 1.5); their drag (mostly heave, 42.5 |w| w N for the
  pair) is part of the total the hull's fluidcoef is fitted to. The scene removes
  them in the matched fidelity.

  Hull: ellipsoid 1.6 m x 0.4 m x 0.7 m (semi-axes 0.8, 0.2, 0.35), a deep,
  hover-capable hull: SPEC §2's sway drag is about twice its heave drag, which an
  ellipsoid matches only if it is taller than wide. fluidcoef (blunt, slender,
  angular) comes from plant_mujoco.calibration.fit_fluidcoef for these semi-axes,
  density 1025 and the fins' drag; Kutta lift 0 (a bluff hull has no sharp trailing
  edge; calibration.py says what 1 does), Magnus 1 (MuJoCo's default);
  tests/python/test_mujoco_calibration.py checks it by simulation. MuJoCo's own
  potential-flow virtual mass of the ellipsoids is zeroed by the plant (plant.py),
  which applies the SPEC added mass instead, so that the Munk moments are counted once.

  Thrusters (SPEC §3, chi = 45 deg, beta = 0, a = 0.4 m, b = 0.8 m), positions and
  directions written in FLU (FRD (x, y, z) -> FLU (x, -y, -z)); each motor pushes
  along its gear direction at its site, ctrl in N, |ctrl| <= 500:
    T1 FRD (+b/2, +a/2) dir (c, -s, 0) -> site ( 0.4, -0.2, 0) gear ( c,  s, 0)
    T2 FRD (+b/2, -a/2) dir (c, +s, 0) -> site ( 0.4,  0.2, 0) gear ( c, -s, 0)
    T3 FRD (-b/2, +a/2) dir (c, +s, 0) -> site (-0.4, -0.2, 0) gear ( c, -s, 0)
    T4 FRD (-b/2, -a/2) dir (c, -s, 0) -> site (-0.4,  0.2, 0) gear ( c,  s, 0)
    T5 FRD (+b/4, 0)    dir (0, 0, 1)  -> site ( 0.2,  0,   0) gear ( 0,  0, -1)
    T6 FRD (-b/4, 0)    dir (0, 0, 1)  -> site (-0.2,  0,   0) gear ( 0,  0, -1)
  (positive T5 + T6 pushes down, +z NED).

  Nose probe: capsule on the bow axis, tip (site "probe") 0.95 m ahead of G.
-->
<mujoco model="uuv">
  <compiler angle="radian"/>

  <default>
    <default class="thruster">
      <site type="cylinder" size="0.03 0.02" rgba="0.9 0.5 0.1 1" group="3"/>
      <motor ctrllimited="true" ctrlrange="-500 500"/>
    </default>
  </default>

  <worldbody>
    <body name="hull" pos="0 0 0" gravcomp="1">
      <inertial pos="0 0 0" mass="17.2766" diaginertia="3.8480 9.4480 13.1"/>
      <geom name="hull" type="ellipsoid" size="0.8 0.2 0.35" rgba="0.95 0.8 0.1 1"
            fluidshape="ellipsoid" fluidcoef="0.5002 0.1541 0.3415 0.0 1.0"/>
      <geom name="probe" type="capsule" fromto="0.70 0 0 0.93 0 0" size="0.02"
            rgba="0.6 0.6 0.6 1"/>
      <site name="G" pos="0 0 0" size="0.03" rgba="1 0 0 1"/>
      <site name="probe" pos="0.95 0 0" size="0.015" rgba="0 1 0 1"/>

      <site name="t1" class="thruster" pos=" 0.4 -0.2 0"/>
      <site name="t2" class="thruster" pos=" 0.4  0.2 0"/>
      <site name="t3" class="thruster" pos="-0.4 -0.2 0"/>
      <site name="t4" class="thruster" pos="-0.4  0.2 0"/>
      <site name="t5" class="thruster" pos=" 0.2  0   0"/>
      <site name="t6" class="thruster" pos="-0.2  0   0"/>

      <!-- Horizontal tail fins (thin ellipsoids, chord 0.3 m, span 0.44 m each, 0.104 m^2)
           at the hull's aft tip, y from 0.10 to 0.54 m each side: MuJoCo's Kutta lift on
           them is the weathervane moment against the SPEC pitch Munk moment (see header).
           They do not collide (the cradle is sized for the hull). -->
      <geom name="fin_port" type="ellipsoid" size="0.15 0.22 0.005" pos="-0.8 0.32 0"
            rgba="0.2 0.2 0.2 1" contype="0" conaffinity="0"
            fluidshape="ellipsoid" fluidcoef="0.2 0.01 1.5 1.5 1.0"/>
      <geom name="fin_starboard" type="ellipsoid" size="0.15 0.22 0.005" pos="-0.8 -0.32 0"
            rgba="0.2 0.2 0.2 1" contype="0" conaffinity="0"
            fluidshape="ellipsoid" fluidcoef="0.2 0.01 1.5 1.5 1.0"/>

      <body name="buoyancy_centre" pos="0 0 0.235" gravcomp="2">
        <inertial pos="0 0 0" mass="49.3617" diaginertia="1e-6 1e-6 1e-6"/>
      </body>
      <body name="ballast_keel" pos="0 0 -0.235" gravcomp="0">
        <inertial pos="0 0 0" mass="49.3617" diaginertia="1e-6 1e-6 1e-6"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="T1" class="thruster" site="t1" gear="0.70710678  0.70710678  0 0 0 0"/>
    <motor name="T2" class="thruster" site="t2" gear="0.70710678 -0.70710678  0 0 0 0"/>
    <motor name="T3" class="thruster" site="t3" gear="0.70710678 -0.70710678  0 0 0 0"/>
    <motor name="T4" class="thruster" site="t4" gear="0.70710678  0.70710678  0 0 0 0"/>
    <motor name="T5" class="thruster" site="t5" gear="0 0 -1 0 0 0"/>
    <motor name="T6" class="thruster" site="t6" gear="0 0 -1 0 0 0"/>
  </actuator>

  <sensor>
    <framepos name="pos" objtype="site" objname="G"/>
    <framequat name="quat" objtype="site" objname="G"/>
    <velocimeter name="vel" site="G"/>
    <gyro name="gyro" site="G"/>
    <framepos name="probe_pos" objtype="site" objname="probe"/>
  </sensor>
</mujoco>
