<!--
  crto: button-press (Meta-World v1 numbers, sawyer_button_press.xml / sawyer_button_press.py).
  Fixture `box` is a mocap body: the env places it per episode via data->mocap_pos
  (rand_vec in (-0.1, 0.8, 0.05)..(0.1, 0.9, 0.05)); the model stays immutable.
  object = site buttonStart (button + (0, -0.03, 0)); goal = site hole (box + (0, -0.1, 0.05)).
  success: |buttonStart.y - hole.y| <= 0.02, i.e. goal_slidey q >= 0.03.
-->
<mujoco model="crto_button_press">
  <include file="sawyer.xml"/>
  <worldbody>
    <body name="box" mocap="true" pos="0 0.9 0.05">
      <!-- mass is irrelevant on a mocap body; the v1 walls are kept as colliding boxes -->
      <geom name="box_bottom" class="fixture" type="box" size="0.1 0.1 0.05" pos="0 0 0"/>
      <geom name="box_top" class="fixture" type="box" size="0.1 0.1 0.05" pos="0 0 0.16"/>
      <geom name="box_left" class="fixture" type="box" size="0.035 0.1 0.03" pos="0.065 0 0.08"/>
      <geom name="box_right" class="fixture" type="box" size="0.035 0.1 0.03" pos="-0.065 0 0.08"/>
      <site name="hole" pos="0 -0.1 0.05" size="0.01" rgba="0 1 0 1"/>

      <body name="button" pos="0 -0.12 0.07">
        <inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
        <joint name="goal_slidey" type="slide" axis="0 1 0" range="0 0.05" damping="1"/>
        <geom name="button_geom" class="fixture" type="cylinder" fromto="0 -0.03 0 0 0.03 0"
              size="0.03" solref="0.02 1" rgba="0.8 0.1 0.1 1"/>
        <site name="buttonStart" pos="0 -0.03 0" size="0.005" rgba="1 1 0 1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
