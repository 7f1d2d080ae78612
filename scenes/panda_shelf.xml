<!--
  crto: panda-shelf. A Franka Emika Panda in front of a table and a tall shelf,
  with the numbers of Motion Planning Diffusion's shelf environment
  (torch_robotics `EnvTableShelf`). Every number and every deviation is in
  scenes/README.md.

  Frame: the robot base (link0) is the origin, z up, at table-top height.
  - table: 0.90 (x) x 0.56 (y) x 0.80 (z), its near edge 0.10 m in front of the
    base, top at z = 0;
  - shelf: 0.80 wide (x), 2.05 high, 0.28 deep (y), 0.02 side and back panels,
    0.015 boards; it stands on the floor (z = -0.80) beside the table, its
    corner at (0.10, 0.43, -0.80) and its open side facing -y (the robot);
    board tops at z = -0.785, 0.035, 0.265, 0.520, 0.745, 0.970, 1.25.

  Arm: Franka's published kinematics (modified DH: d1 0.333, d3 0.316,
  a4 0.0825, a5 -0.0825, d5 0.384, a7 0.088, flange 0.107) and joint limits,
  built from capsules. As in the Sawyer scenes the hand is welded to the
  `mocap` body, which the env moves by the action: the weld's relpose puts the
  tool centre point (site `tcp`, 0.1034 m beyond the hand) on the mocap.

  Collision bits (contype / conaffinity):
    obstacles (table, shelf)  1 / 0   collide with the arm only
    arm, hand, fingers        4 / 1   collide with obstacles, never with itself
  Obstacle geoms carry margin = gap = 0.03: MuJoCo reports arm-obstacle pairs
  closer than 3 cm as contacts (so the env can measure clearance) but only
  pairs that touch (distance < 0) push back.
-->
<mujoco model="crto_panda_shelf">
  <compiler angle="radian" inertiafromgeom="true" autolimits="true"/>
  <!-- gravity off: a Panda's own controller compensates gravity, and with the
       hand on the mocap only the elbow's null space is free; posture springs
       (stiffness, springref) keep it near a nominal posture -->
  <option timestep="0.0025" iterations="50" tolerance="1e-10" solver="Newton"
          jacobian="dense" cone="elliptic" gravity="0 0 0"/>
  <size nconmax="200" njmax="600" nstack="300000"/>
  <visual>
    <headlight ambient="0.5 0.5 0.5"/>
  </visual>

  <default>
    <joint limited="true" damping="10" armature="0.1" stiffness="2"/>
    <geom solref="0.02 1" solimp="0.99 0.99 0.001" contype="4" conaffinity="1"
          rgba="0.95 0.95 0.95 1"/>
    <default class="link">
      <geom type="capsule"/>
    </default>
    <default class="finger">
      <joint type="slide" axis="0 1 0" range="-0.02 0.02" damping="100" armature="1" stiffness="0"/>
      <geom type="box" size="0.01 0.008 0.025" rgba="0.2 0.2 0.2 1" mass="0.015"/>
    </default>
    <default class="obstacle">
      <geom type="box" contype="1" conaffinity="0" margin="0.03" gap="0.03"
            rgba="0.55 0.45 0.35 1"/>
    </default>
  </default>

  <worldbody>
    <light diffuse=".8 .8 .8" dir="0 -.15 -1" directional="false" pos="1 1 4"
           specular="0.3 0.3 0.3" castshadow="false"/>
    <camera name="front" pos="1.9 -0.9 1.1" xyaxes="0.42 0.91 0 -0.35 0.16 0.92"/>
    <geom name="floor" type="plane" pos="0 0 -0.8" size="2 2 0.1" rgba="0.3 0.3 0.3 1"
          contype="0" conaffinity="0"/>

    <!-- table: x in [0.10, 1.00], y in [-0.28, 0.28], z in [-0.80, 0] -->
    <body name="table" pos="0.55 0 -0.4">
      <geom name="table" class="obstacle" size="0.45 0.28 0.4"/>
    </body>

    <!-- shelf: corner (0.10, 0.43, -0.80); x in [0.10, 0.90], y in [0.43, 0.73] -->
    <body name="shelf" pos="0.10 0.43 -0.80">
      <geom name="shelf_left" class="obstacle" size="0.01 0.14 1.025" pos="0.01 0.14 1.025"/>
      <geom name="shelf_right" class="obstacle" size="0.01 0.14 1.025" pos="0.79 0.14 1.025"/>
      <geom name="shelf_back" class="obstacle" size="0.38 0.01 1.025" pos="0.40 0.29 1.025"/>
      <geom name="shelf_bottom" class="obstacle" size="0.38 0.14 0.0075" pos="0.40 0.14 0.0075"/>
      <geom name="shelf_top" class="obstacle" size="0.38 0.14 0.0075" pos="0.40 0.14 2.0425"/>
      <geom name="board_1" class="obstacle" size="0.38 0.14 0.0075" pos="0.40 0.14 0.8275"/>
      <geom name="board_2" class="obstacle" size="0.38 0.14 0.0075" pos="0.40 0.14 1.0575"/>
      <geom name="board_3" class="obstacle" size="0.38 0.14 0.0075" pos="0.40 0.14 1.3125"/>
      <geom name="board_4" class="obstacle" size="0.38 0.14 0.0075" pos="0.40 0.14 1.5375"/>
      <geom name="board_5" class="obstacle" size="0.38 0.14 0.0075" pos="0.40 0.14 1.7625"/>
    </body>

    <!-- the goal marker: a mocap body the env places at the configuration's goal -->
    <body name="goal_marker" mocap="true" pos="0.4 0.55 0.35">
      <site name="goal" size="0.015" rgba="0 1 0 0.6"/>
    </body>

    <body name="link0" pos="0 0 0">
      <geom name="link0" class="link" fromto="-0.04 0 0.03 -0.04 0 0.14" size="0.09" mass="0.63"/>
      <body name="link1" pos="0 0 0.333">
        <joint name="panda_joint1" axis="0 0 1" range="-2.8973 2.8973" springref="0"/>
        <geom name="link1" class="link" fromto="0 0 -0.19 0 0 -0.03" size="0.07" mass="4.97"/>
        <body name="link2" quat="0.707107 -0.707107 0 0">
          <joint name="panda_joint2" axis="0 0 1" range="-1.7628 1.7628" springref="0"/>
          <geom name="link2" class="link" fromto="0 0 -0.06 0 -0.2 0" size="0.07" mass="0.65"/>
          <body name="link3" pos="0 -0.316 0" quat="0.707107 0.707107 0 0">
            <joint name="panda_joint3" axis="0 0 1" range="-2.8973 2.8973" springref="-0.3"/>
            <geom name="link3" class="link" fromto="0 0 -0.12 0 0 0" size="0.06" mass="3.23"/>
            <geom name="link3_elbow" class="link" fromto="0 0 0 0.0825 0 0" size="0.06" mass="0.1"/>
            <body name="link4" pos="0.0825 0 0" quat="0.707107 0.707107 0 0">
              <joint name="panda_joint4" axis="0 0 1" range="-3.0718 -0.0698" springref="-2.3"/>
              <geom name="link4" class="link" fromto="0 0 0 -0.0825 0.12 0" size="0.06" mass="3.59"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="0.707107 -0.707107 0 0">
                <joint name="panda_joint5" axis="0 0 1" range="-2.8973 2.8973" springref="1.3"/>
                <geom name="link5" class="link" fromto="0 0 -0.25 0 0 -0.06" size="0.055" mass="1.23"/>
                <geom name="link5_wrist" class="link" fromto="0 0.08 -0.25 0 0.08 -0.14" size="0.03" mass="0.1"/>
                <body name="link6" quat="0.707107 0.707107 0 0">
                  <joint name="panda_joint6" axis="0 0 1" range="-0.0175 3.7525" springref="1.4"/>
                  <geom name="link6" class="link" fromto="0 0 -0.03 0.088 0 0" size="0.05" mass="1.67"/>
                  <body name="link7" pos="0.088 0 0" quat="0.707107 0.707107 0 0">
                    <joint name="panda_joint7" axis="0 0 1" range="-2.8973 2.8973" springref="-1.8"/>
                    <geom name="link7" class="link" fromto="0 0 -0.02 0 0 0.09" size="0.045" mass="0.74"/>
                    <!-- flange 0.107 m; Franka's hand turned -45 degrees about z -->
                    <body name="hand" pos="0 0 0.107" quat="0.92388 0 0 -0.382683">
                      <geom name="hand" class="link" fromto="0 -0.085 0.03 0 0.085 0.03" size="0.025" mass="0.73"/>
                      <site name="tcp" pos="0 0 0.1034" size="0.01" rgba="1 0 0 1"/>
                      <body name="finger_left" pos="0 0.02 0.0834">
                        <joint name="finger_left" class="finger"/>
                        <geom name="finger_left" class="finger"/>
                      </body>
                      <body name="finger_right" pos="0 -0.02 0.0834">
                        <joint name="finger_right" class="finger"/>
                        <geom name="finger_right" class="finger"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- the tool centre point's target, moved by the env (data->mocap_pos / mocap_quat) -->
    <body name="mocap" mocap="true" pos="0.4 0.1 0.3">
      <site name="mocap" size="0.01" rgba="0 0.5 0.5 0"/>
    </body>
  </worldbody>

  <equality>
    <!-- the hand 0.1034 m behind the mocap along its z: the TCP sits on the mocap -->
    <weld name="mocap_weld" body1="mocap" body2="hand" solref="0.02 1"
          relpose="0 0 -0.1034 1 0 0 0"/>
  </equality>

  <actuator>
    <!-- grip u in [-1, 1]: the env sends u to finger_right and -u to finger_left;
         +1 closes (each finger 2 cm inward), -1 opens -->
    <position name="finger_right" joint="finger_right" gear="50" kp="2" ctrlrange="-1 1"/>
    <position name="finger_left" joint="finger_left" gear="50" kp="2" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
