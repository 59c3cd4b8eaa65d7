<!--
  fbperl point-mass maze (SPEC §5).

  A 0.6 x 0.6 arena (outer walls at x, y = ±0.3) split into four rooms by two
  dividers that cross at the centre. Each divider is 0.36 long and 0.04 thick,
  so a 0.12-wide doorway is left between each divider end and the outer wall.
  A sphere (radius 0.01, mass 0.3) slides in x and y (joint limits ±0.29, so it
  touches the outer walls at the limits); each slide joint is driven by a motor
  (gear 0.1, ctrl in [-1, 1]) through a one-joint fixed tendon.

  The dynamics (timestep, damping, geometry, contacts with floor and walls) are
  those of the maze used to collect ExoRL's point_mass_maze data, so stored
  ExoRL physics states replay exactly; the test-suite checks this on real files.
  The target sphere is visual only (no contacts); the task moves it.
-->
<mujoco model="fbperl point_mass_maze">
  <include file="./common/skybox.xml"/>
  <include file="./common/visual.xml"/>
  <include file="./common/materials.xml"/>

  <option timestep="0.02"/>

  <default>
    <joint type="slide" limited="true" range="-0.29 0.29" damping="1"/>
    <motor gear="0.1" ctrllimited="true" ctrlrange="-1 1"/>
    <default class="outer_wall">
      <geom type="plane" material="decoration"/>
    </default>
    <default class="divider">
      <geom type="box" material="site"/>
    </default>
  </default>

  <worldbody>
    <light name="overhead" pos="0 0 1"/>
    <!-- camera 0: straight down on the whole arena -->
    <camera name="top_down" pos="0 0 0.75"/>
    <geom name="floor" type="plane" size="0.3 0.3 0.1" material="grid"/>

    <!-- Outer walls: planes whose normals point into the arena. -->
    <geom name="wall_west" class="outer_wall" pos="-0.3 0 0.02" zaxis="1 0 0" size="0.02 0.3 0.02"/>
    <geom name="wall_south" class="outer_wall" pos="0 -0.3 0.02" zaxis="0 1 0" size="0.3 0.02 0.02"/>
    <geom name="wall_east" class="outer_wall" pos="0.3 0 0.02" zaxis="-1 0 0" size="0.02 0.3 0.02"/>
    <geom name="wall_north" class="outer_wall" pos="0 0.3 0.02" zaxis="0 -1 0" size="0.3 0.02 0.02"/>

    <!-- Dividers: half-sizes, so each spans 0.36 along its axis and 0.04 across. -->
    <geom name="divider_east_west" class="divider" pos="0 0 0.02" size="0.18 0.02 0.02"/>
    <geom name="divider_north_south" class="divider" pos="0 0 0.02" size="0.02 0.18 0.02"/>

    <body name="pointmass" pos="0 0 0.01">
      <camera name="follow" pos="0 -0.3 0.3" xyaxes="1 0 0 0 0.7 0.7"/>
      <joint name="root_x" axis="1 0 0"/>
      <joint name="root_y" axis="0 1 0"/>
      <geom name="pointmass" type="sphere" size="0.01" mass="0.3" material="self"/>
    </body>

    <geom name="target" type="sphere" pos="0 0 0.01" size="0.015" material="target"
          contype="0" conaffinity="0"/>
  </worldbody>

  <tendon>
    <fixed name="drive_x">
      <joint joint="root_x" coef="1"/>
    </fixed>
    <fixed name="drive_y">
      <joint joint="root_y" coef="1"/>
    </fixed>
  </tendon>

  <actuator>
    <motor name="drive_x" tendon="drive_x"/>
    <motor name="drive_y" tendon="drive_y"/>
  </actuator>
</mujoco>
