<!--
  crto: window-close (Meta-World v1 numbers, sawyer_window_horizontal.xml / sawyer_window_close.py),
  but sliding freely: v1's frames overlap its wall rails and clamp the pane (docs/tasks.md).
  Fixture `window_frame` is a mocap body placed per episode at p in (0, 0.75, 0.15)..(0, 0.9, 0.15).
  The pane (joint window_slidex, axis +x, range [-0.22, 0], q = 0 = open at reset) slides in -x
  to close. The wall rails sit behind the pane (+y) and clear of it, and fixture geoms never
  collide with each other (contype 2 / conaffinity 0), so nothing clamps the pane.
  object = site handleCloseStart (pane + (0.02, -0.055, 0)); goal = site goal (p - (0.18, 0, 0)).
  success: |handleCloseStart.x - goal.x| <= 0.05, i.e. q <= -0.15.
-->
<mujoco model="crto_window_close">
  <include file="sawyer.xml"/>
  <worldbody>
    <body name="window_frame" mocap="true" pos="0 0.825 0.15">
      <site name="goal" pos="-0.18 0 0" size="0.01" rgba="0 1 0 1"/>
      <!-- v1 wall (centre p - (0.1, 0, 0.12), opening x in [-0.3, 0.1], z in [0.06, 0.24] - p.z),
           moved 0.045 behind the pane (+y) so that it cannot touch or clamp it -->
      <geom name="wall_bottom" class="fixture" friction="1 0.1 0.002" type="box" size="0.4 0.03 0.03" pos="-0.1 0.045 -0.12"/>
      <geom name="wall_top" class="fixture" friction="1 0.1 0.002" type="box" size="0.4 0.03 0.03" pos="-0.1 0.045 0.12"/>
      <geom name="wall_right" class="fixture" friction="1 0.1 0.002" type="box" size="0.1 0.03 0.15" pos="0.2 0.045 0"/>
      <geom name="wall_left" class="fixture" friction="1 0.1 0.002" type="box" size="0.1 0.03 0.15" pos="-0.4 0.045 0"/>
      <!-- the fixed second pane (v1 window_another at p + (0, 0.03, 0)): visual only -->
      <geom name="window_another_glass" class="visual" type="box" size="0.1 0.015 0.1" pos="0 0.03 0"
            rgba="0.6 0.8 0.9 0.4"/>

      <body name="window" pos="0 0 0">
        <joint name="window_slidex" type="slide" axis="1 0 0" range="-0.22 0" damping="1"/>
        <geom name="frame_top" class="fixture" friction="1 0.1 0.002" type="box" size="0.1 0.015 0.01" pos="0 0 0.09" mass="0.1"/>
        <geom name="frame_bottom" class="fixture" friction="1 0.1 0.002" type="box" size="0.1 0.015 0.01" pos="0 0 -0.09" mass="0.1"/>
        <geom name="frame_right" class="fixture" friction="1 0.1 0.002" type="box" size="0.01 0.015 0.08" pos="0.09 0 0" mass="0.1"/>
        <geom name="frame_left" class="fixture" friction="1 0.1 0.002" type="box" size="0.01 0.015 0.08" pos="-0.09 0 0" mass="0.1"/>
        <geom name="glass" class="fixture" friction="1 0.1 0.002" type="box" size="0.08 0.015 0.08" pos="0 0 0" mass="0.1"
              rgba="0.6 0.8 0.9 0.4"/>
        <geom name="handle" class="fixture_handle" type="box" size="0.003 0.01 0.05" pos="0 -0.055 0"
              mass="0.1"/>
        <geom name="handle_conn_top" class="fixture_handle" type="box" size="0.003 0.015 0.01" pos="0 -0.03 0.04"
              mass="0.1"/>
        <geom name="handle_conn_bottom" class="fixture_handle" type="box" size="0.003 0.015 0.01" pos="0 -0.03 -0.04"
              mass="0.1"/>
        <site name="handleCloseStart" pos="0.02 -0.055 0" size="0.005" rgba="1 1 0 1"/>
      </body>
    </body>
  </worldbody>
</mujoco>
