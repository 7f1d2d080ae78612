<!--
  crto: drawer-close (Meta-World v1 numbers, sawyer_drawer.xml / sawyer_drawer_close.py).
  Fixture `drawer` is a mocap body placed per episode via data->mocap_pos
  (rand_vec in (-0.1, 0.9, 0.04)..(0.1, 0.9, 0.04)). It carries the fixed cover and the
  sliding drawer (`drawer_box`, joint goal_slidey, reset q = -0.2 = fully open).
  object = site handle (drawer + (0, -0.2, 0.05) + q*y); goal = site goal (drawer + (0, -0.2, 0.05)).
  success: |handle.y - goal.y| <= 0.06, i.e. q >= -0.06.
-->
<mujoco model="crto_drawer_close">
  <include file="sawyer.xml"/>
  <worldbody>
    <body name="drawer" mocap="true" pos="0 0.9 0.04">
      <site name="goal" pos="0 -0.2 0.05" size="0.01" rgba="0 1 0 1"/>
      <!-- cover (v1 drawer_cover body at drawer - (0, 0, 0.02)) -->
      <geom name="cover_top" class="fixture" type="box" size="0.105 0.105 0.001" pos="0 0 0.18"/>
      <geom name="cover_back" class="fixture" type="box" size="0.105 0.001 0.1" pos="0 0.105 0.082"/>
      <geom name="cover_right" class="fixture" type="box" size="0.001 0.105 0.1" pos="0.105 0 0.082"/>
      <geom name="cover_left" class="fixture" type="box" size="0.001 0.105 0.1" pos="-0.106 0 0.082"/>

      <body name="drawer_box" pos="0 0 0">
        <joint name="goal_slidey" type="slide" axis="0 1 0" range="-0.2 0" damping="1"/>
        <!-- v1: mass 1000 on five geoms (5000 kg in all, docs/tasks.md D) -->
        <geom name="drawer_bottom" class="fixture" type="box" size="0.1 0.1 0.001" pos="0 0 0.005" mass="1000"/>
        <geom name="drawer_front" class="fixture" type="box" size="0.1 0.001 0.05" pos="0 -0.1 0.054" mass="1000"/>
        <geom name="drawer_back" class="fixture" type="box" size="0.1 0.001 0.05" pos="0 0.1 0.054" mass="1000"/>
        <geom name="drawer_right" class="fixture" type="box" size="0.001 0.1 0.05" pos="0.1 0 0.054" mass="1000"/>
        <geom name="drawer_left" class="fixture" type="box" size="0.001 0.1 0.05" pos="-0.101 0 0.054" mass="1000"/>
        <geom name="handle" class="fixture_handle" type="box" size="0.05 0.005 0.02" pos="0 -0.2 0.05"
              mass="0.04"/>
        <geom name="handle_arm_right" class="fixture_handle" type="box" size="0.005 0.05 0.02" pos="0.045 -0.15 0.05"
              mass="0.04"/>
        <geom name="handle_arm_left" class="fixture_handle" type="box" size="0.005 0.05 0.02" pos="-0.045 -0.15 0.05"
              mass="0.04"/>
        <site name="handle" pos="0 -0.2 0.05" size="0.005" rgba="1 1 0 1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
