<!--
  crto: shared Sawyer arm, table and physics options for the Meta-World v1 tasks.

  Built from primitives with Meta-World's numbers (docs/tasks.md; Meta-World
  commit 0875192, assets_v1/sawyer_xyz_base.xml + shared_config.xml). Meshes are
  replaced by collision primitives; the link inertials are Meta-World's.

  Usage (each task scene):
    <mujoco model="...">
      <include file="sawyer.xml"/>
      <worldbody> fixture </worldbody>
    </mujoco>

  Collision bits (contype / conaffinity), so that only useful pairs are tested:
    table   1 / 0   collides with the arm (arm conaffinity has bit 1)
    fixture 2 / 0   collides with the arm only (never with the table or itself)
    arm     4 / 3   collides with table and fixtures, never with itself
  A pair (a, b) collides iff (a.contype & b.conaffinity) | (b.contype & a.conaffinity).
-->
<mujoco model="crto_sawyer">
  <compiler angle="radian" inertiafromgeom="auto" autolimits="true"/>
  <option timestep="0.0025" iterations="50" tolerance="1e-10" solver="Newton"
          jacobian="dense" cone="elliptic"/>
  <!-- measured peaks over expert and random rollouts: 13 contacts, 60 constraint rows,
       830 stack words; MuJoCo's default stack would be 15 MB per mjData -->
  <size nconmax="100" njmax="400" nstack="200000"/>
  <visual>
    <headlight ambient="0.5 0.5 0.5"/>
  </visual>

  <default>
    <!-- Meta-World v1 defaults -->
    <joint limited="true" damping="1" stiffness="0" armature="0.1"/>
    <geom solref="0.02 1" solimp="0.9999 0.9999 0.001" contype="4" conaffinity="3"/>
    <position ctrllimited="true"/>
    <default class="arm_joint">
      <joint type="hinge" axis="0 0 1" damping="10"/>
    </default>
    <default class="arm_col">
      <geom rgba="0.5 0.1 0.1 1" contype="4" conaffinity="3"/>
    </default>
    <default class="finger">
      <geom type="box" size="0.045 0.003 0.015" condim="4" margin="0.001"
            contype="4" conaffinity="3"/>
    </default>
    <default class="pad">
      <geom type="box" size="0.045 0.003 0.015" condim="4" margin="0.001"
            friction="2 0.1 0.002" solref="0.01 1" solimp="0.9 0.9 0.01"
            contype="4" conaffinity="3"/>
    </default>
    <default class="fixture">
      <!-- fixture geoms: touch the arm only -->
      <geom contype="2" conaffinity="0" solref="0.01 1" solimp="0.99 0.99 0.01"
            rgba="0.55 0.45 0.35 1"/>
      <!-- v1 handles carry no solver parameters: Meta-World's geom defaults -->
      <default class="fixture_handle">
        <geom solref="0.02 1" solimp="0.9999 0.9999 0.001" rgba="0.2 0.2 0.2 1"/>
      </default>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" density="0"/>
    </default>
  </default>

  <worldbody>
    <light diffuse=".8 .8 .8" dir="0 -.15 -1" directional="false" pos="1 1 4"
           specular="0.3 0.3 0.3" castshadow="false"/>
    <camera name="topview" pos="0 0 3.2"/>

    <!-- table: collision plane at z = 0 (v1 tableTop) + a visual slab -->
    <geom name="tableTop" type="plane" pos="0 0.6 0" size="0.4 0.4 0.5"
          rgba=".6 .6 .5 1" contype="1" conaffinity="0" friction="2 0.1 0.002"/>
    <geom name="table_visual" class="visual" type="box" pos="0 0.6 -0.027"
          size="0.7 0.4 0.027" rgba=".6 .55 .45 1"/>
    <geom name="pedestal_visual" class="visual" type="cylinder" pos="-0.02 0 -0.29"
          size="0.18 0.31" rgba="0.2 0.2 0.2 1"/>

    <body name="base" pos="0 0 0">
      <body name="right_arm_base_link" pos="0 0 0">
        <inertial pos="-0.0006241 -2.8025e-05 0.065404" quat="-0.209285 0.674441 0.227335 0.670558"
                  mass="2.0687" diaginertia="0.00740351 0.00681776 0.00672942"/>
        <geom class="arm_col" type="cylinder" size="0.08 0.12" pos="0 0 0.12"/>

        <body name="right_l0" pos="0 0 0.08">
          <inertial pos="0.024366 0.010969 0.14363" quat="0.894823 0.00899958 -0.170275 0.412573"
                    mass="5.3213" diaginertia="0.0651588 0.0510944 0.0186218"/>
          <joint name="right_j0" class="arm_joint" range="-3.0503 3.0503"/>
          <geom class="arm_col" type="sphere" size="0.07" pos="0.08 0 0.23"/>
          <!-- the head is fixed on l0: it only adds its inertia to right_j0 -->
          <body name="head" pos="0 0 0.2965">
            <inertial pos="0.0053207 -2.6549e-05 0.1021" quat="0.999993 7.08405e-05 -0.00359857 -0.000626247"
                      mass="1.5795" diaginertia="0.0118334 0.00827089 0.00496574"/>
            <geom name="head_visual" class="visual" type="sphere" size="0.12" pos="0 0 0.08"
                  rgba="0.2 0.2 0.2 1"/>
          </body>

          <body name="right_l1" pos="0.081 0.05 0.237" quat="0.5 -0.5 0.5 0.5">
            <inertial pos="-0.0030849 -0.026811 0.092521" quat="0.424888 0.891987 0.132364 -0.0794296"
                      mass="4.505" diaginertia="0.0224339 0.0221624 0.0097097"/>
            <joint name="right_j1" class="arm_joint" range="-3.8 -0.5"/>
            <geom class="arm_col" type="sphere" size="0.07" pos="0 0 0.1225"/>
            <geom class="arm_col" type="cylinder" size="0.07 0.07" pos="0 0 0.035"/>

            <body name="right_l2" pos="0 -0.14 0.1425" quat="0.707107 0.707107 0 0">
              <inertial pos="-0.00016044 -0.014967 0.13582" quat="0.707831 -0.0524761 0.0516007 0.702537"
                        mass="1.745" diaginertia="0.0257928 0.025506 0.00292515"/>
              <joint name="right_j2" class="arm_joint" range="-3.0426 3.0426"/>
              <geom class="arm_col" type="cylinder" size="0.06 0.17" pos="0 0 0.08"/>

              <body name="right_l3" pos="0 -0.042 0.26" quat="0.707107 -0.707107 0 0">
                <inertial pos="-0.0048135 -0.0281 -0.084154" quat="0.902999 0.385391 -0.0880901 0.168247"
                          mass="2.5097" diaginertia="0.0102404 0.0096997 0.00369622"/>
                <joint name="right_j3" class="arm_joint" range="-3.0439 3.0439"/>
                <geom class="arm_col" type="sphere" size="0.06" pos="0 -0.01 -0.12"/>

                <body name="right_l4" pos="0 -0.125 -0.1265" quat="0.707107 0.707107 0 0">
                  <inertial pos="-0.0018844 0.0069001 0.1341" quat="0.803612 0.031257 -0.0298334 0.593582"
                            mass="1.1136" diaginertia="0.0136549 0.0135493 0.00127353"/>
                  <joint name="right_j4" class="arm_joint" range="-2.9761 2.9761"/>
                  <geom class="arm_col" type="cylinder" size="0.045 0.15" pos="0 0 0.11"/>

                  <body name="right_l5" pos="0 0.031 0.275" quat="0.707107 -0.707107 0 0">
                    <inertial pos="0.0061133 -0.023697 0.076416" quat="0.404076 0.9135 0.0473125 0.00158335"
                              mass="1.5625" diaginertia="0.00474131 0.00422857 0.00190672"/>
                    <joint name="right_j5" class="arm_joint" range="-2.9761 2.9761"/>
                    <geom class="arm_col" type="sphere" size="0.06" pos="0 0 0.1"/>

                    <body name="right_l6" pos="0 -0.11 0.1053" quat="0.0616248 0.06163 -0.704416 0.704416">
                      <inertial pos="-8.0726e-06 0.0085838 -0.0049566" quat="0.479044 0.515636 -0.513069 0.491322"
                                mass="0.3292" diaginertia="0.000360258 0.000311068 0.000214974"/>
                      <joint name="right_j6" class="arm_joint" range="-4.7124 4.7124"/>
                      <geom class="arm_col" type="cylinder" size="0.055 0.025" pos="0 0.015 -0.01"/>
                      <!-- bounding box of Meta-World's l6 mesh -->
                      <geom name="right_l6_box" class="arm_col" type="box" size="0.0326 0.0415 0.0561"
                            pos="-0.00015 0.0111 -0.0008" quat="0.4917 0.5031 -0.5113 0.4937"/>

                      <body name="right_hand" pos="0 0 0.0245" quat="0.707107 0 0 0.707107">
                        <inertial pos="0 0 0" mass="1e-08" diaginertia="1e-08 1e-08 1e-08"/>
                        <geom class="arm_col" type="cylinder" size="0.035 0.014" pos="0 0 0.015"
                              rgba="0 0 0 1"/>
                        <!-- bounding box of Meta-World's eGripperBase mesh -->
                        <geom name="gripper_base_box" class="arm_col" type="box" size="0.0290 0.0398 0.0533"
                              pos="0.0051 0.0004 0.0544" quat="0.5367 0.5506 -0.4463 0.4578"/>

                        <body name="hand" pos="0 0 0.12" quat="-1 0 1 0">
                          <site name="endEffector" pos="0.04 0 0" size="0.01" rgba="1 1 1 0"/>
                          <!-- rail: density 7850 gives Meta-World's hand mass 0.086 -->
                          <geom name="rail" type="box" pos="-0.05 0 0" size="0.005 0.055 0.005"
                                density="7850" condim="3" friction="2 0.1 0.002" rgba="0.5 0.5 0.5 1"/>

                          <body name="rightclaw" pos="0 -0.05 0">
                            <joint name="r_close" type="slide" axis="0 1 0" range="0 0.04"
                                   armature="100" damping="1000"/>
                            <geom name="rightclaw_it" class="finger" rgba="1 1 1 1"/>
                            <site name="rightEndEffector" pos="0.045 0 0" size="0.01" rgba="1 0 0 1"/>
                            <body name="rightpad" pos="0 0.003 0">
                              <geom name="rightpad_geom" class="pad" rgba="1 1 1 1"/>
                            </body>
                          </body>

                          <body name="leftclaw" pos="0 0.05 0">
                            <joint name="l_close" type="slide" axis="0 1 0" range="-0.03 0"
                                   armature="100" damping="1000"/>
                            <geom name="leftclaw_it" class="finger" rgba="0 1 1 1"/>
                            <site name="leftEndEffector" pos="0.045 0 0" size="0.01" rgba="1 0 0 1"/>
                            <body name="leftpad" pos="0 -0.003 0">
                              <geom name="leftpad_geom" class="pad" rgba="0 1 1 1"/>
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
        </body>
      </body>
    </body>

    <!-- the hand's target, moved by the env through data->mocap_pos / mocap_quat -->
    <body name="mocap" mocap="true" pos="0 0 0">
      <site name="mocap" size="0.01" rgba="0 0.5 0.5 0"/>
    </body>
  </worldbody>

  <equality>
    <!-- relpose is required on MuJoCo >= 2.2: without it the compiler takes the
         qpos0 offset and holds the hand ~1.2 m away from the mocap -->
    <weld name="mocap_weld" body1="mocap" body2="hand" solref="0.02 1" relpose="0 0 0 1 0 0 0"/>
  </equality>

  <actuator>
    <position name="r_close" joint="r_close" kp="400" ctrlrange="-1 1"/>
    <position name="l_close" joint="l_close" kp="400" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
