<!--
  HOV (manned submersible) with its docking cradle, for the ETQMPC plant (SPEC §4, §9).

  Body "hov", whose frame IS the dock origin O (MuJoCo frame FLU: x forward, y port,
  z up; the plant converts to NED/FRD in plant_mujoco/frames.py). dm_control's attach
  puts this model inside an attachment frame ("hov/"); the scene gives that frame slides
  along world x, y, z, and "hov" is welded to it at the frame's origin. The plant moves
  it kinematically, prescribing the slides' position and velocity at every step (not as
  a mocap body: MuJoCo's contacts with one miss its velocity, so friction on the moving
  cradle would act against the UUV's motion over the ground): constant depth, heading
  (set on "hov") and body speed (plant_mujoco/hov.py; SPEC §9: O starts at NED [8, 4, 3],
  heading pi/3, 0.5 m/s). Its bodies' weight is compensated (gravcomp), and its mass
  (36 t, the hull's default density) makes what a contact does to it negligible.

  Where O is: the controller docks the UUV's centre of gravity G onto O with the
  HOV's heading (SPEC §4), so O is where G sits when the UUV lies in the cradle:
  - the UUV rides on the HOV's back, above its hull (the SPEC §9 approach comes from
    above, behind and to starboard, so nothing of the HOV is in its way);
  - two cradle rails (0.04 m wide) run under the UUV hull at y = +-0.12 m, their tops
    at z = -0.353 m, 50 mm below the hull surface at their inner edges (hull semi-axes
    0.8, 0.2, 0.35: surface at y = +-0.10 m is z = -0.303 m). The clearance is for the
    6-DOF approach: the UUV arrives with a few degrees of roll and pitch (its passive
    trim, models/uuv.xml); with 5 mm its hull caught the rails' aft ends 13 cm short
    of O and was pitched off the cradle, with 25 mm it still did in one of the tried
    fin settings (measured in closed loop). Docking is the probe in the throat;
  - a probe-and-drogue funnel ahead of O receives the UUV's nose probe (tip 0.95 m
    ahead of G): 12 petals form a cone opening aft, mouth radius 0.26 m at x = 0.80 m,
    throat radius 0.035 m at x = 0.955 m; a stop plate closes the throat, its face at
    x = 0.955 m, 5 mm ahead of the probe tip when G is at O. The petals are smooth
    (friction 0.1; MuJoCo uses the larger friction of two geoms unless one has a higher
    priority, hence priority 1), as a funnel's are. (They were made smooth when the HOV
    was a mocap body, with which the default friction 1 held the probe on a petal for
    6 s in Case I; with the dock's velocity known to the contacts, friction 1 captures
    at 14.85 s.)
  Site "throat" (x = 0.95 m) is where the probe tip sits when docked; the docking
  detector compares the probe with it. Site "O" marks the dock origin.

  The HOV hull (ellipsoid 8 m x 2.8 m x 3 m) lies below the cradle. Geoms of this
  model collide with the UUV (default contype/conaffinity 1).
-->
<mujoco model="hov">
  <compiler angle="radian"/>

  <default>
    <default class="cradle">
      <geom type="box" rgba="0.35 0.35 0.4 1" density="2000"/>
    </default>
    <default class="funnel">
      <geom type="box" size="0.1366108 0.055 0.005" rgba="0.2 0.6 0.9 0.8" density="2000" priority="1" friction="0.1 0.005 0.0001"/>
    </default>
  </default>

  <worldbody>
    <body name="hov" pos="0 0 0">
      <site name="O" pos="0 0 0" size="0.04" rgba="1 0 1 1"/>
      <site name="throat" pos="0.95 0 0" size="0.015" rgba="0 1 1 1"/>

      <geom name="hov_hull" type="ellipsoid" size="4.0 1.4 1.5" pos="-1.0 0 -2.2"
            rgba="0.95 0.95 0.95 1"/>
      <geom name="hov_sail" type="box" size="0.8 0.3 0.5" pos="-2.8 0 -0.55"
            rgba="0.9 0.4 0.1 1"/>

      <geom name="rail_port" class="cradle" size="0.5 0.02 0.271" pos="0 0.12 -0.624"/>
      <geom name="rail_starboard" class="cradle" size="0.5 0.02 0.271" pos="0 -0.12 -0.624"/>
      <geom name="stop_plate" class="cradle" size="0.01 0.06 0.06" pos="0.965 0 0"/>
      <geom name="funnel_post" class="cradle" size="0.02 0.02 0.42" pos="0.985 0 -0.48"/>

      <body name="petal0" euler="0.0000000 0 0">
        <geom class="funnel" pos="0.8775 0 0.1475" euler="0 0.9675665 0"/>
      </body>
      <body name="petal1" euler="0.5235988 0 0">
        <geom class="funnel" pos="0.8775 0 0.1475" euler="0 0.9675665 0"/>
      </body>
      <body name="petal2" euler="1.0471976 0 0">
        <geom class="funnel" pos="0.8775 0 0.1475" euler="0 0.9675665 0"/>
      </body>
      <body name="petal3" euler="1.5707963 0 0">
        <geom class="funnel" pos="0.8775 0 0.1475" euler="0 0.9675665 0"/>
      </body>
      <body name="petal4" euler="2.0943951 0 0">
        <geom class="funnel" pos="0.8775 0 0.1475" euler="0 0.9675665 0"/>
      </body>
      <body name="petal5" euler="2.6179939 0 0">
        <geom class="funnel" pos="0.8775 0 0.1475" euler="0 0.9675665 0"/>
      </body>
      <body name="petal6" euler="3.1415927 0 0">
        <geom class="funnel" pos="0.8775 0 0.1475" euler="0 0.9675665 0"/>
      </body>
      <body name="petal7" euler="3.6651914 0 0">
        <geom class="funnel" pos="0.8775 0 0.1475" euler="0 0.9675665 0"/>
      </body>
      <body name="petal8" euler="4.1887902 0 0">
        <geom class="funnel" pos="0.8775 0 0.1475" euler="0 0.9675665 0"/>
      </body>
      <body name="petal9" euler="4.7123890 0 0">
        <geom class="funnel" pos="0.8775 0 0.1475" euler="0 0.9675665 0"/>
      </body>
      <body name="petal10" euler="5.2359878 0 0">
        <geom class="funnel" pos="0.8775 0 0.1475" euler="0 0.9675665 0"/>
      </body>
      <body name="petal11" euler="5.7595865 0 0">
        <geom class="funnel" pos="0.8775 0 0.1475" euler="0 0.9675665 0"/>
      </body>

      <camera name="dock_cam" pos="-3 -14 6" xyaxes="1 0 0 0 0.417 0.909" fovy="60"/>
      <camera name="close_cam" pos="-1.5 -3.5 1.5" xyaxes="1 0 0 0 0.394 0.919" fovy="50"/>
    </body>
  </worldbody>
</mujoco>
