<!-- SPDX-License-Identifier: MIT -->
<!-- "Lift the cube": a table, a red cube on a free joint, a blue distractor cylinder, a
     free-floating parallel-jaw hand (three slide joints driven by position actuators, two slide
     fingers), an agentview camera and a robot0_eye_in_hand camera (the authors' LIBERO names) (docs/sim.md). World frame: z up,
     the table top at z = 0, the table centre at the origin. Units: metres, kilograms, seconds. -->
<mujoco model="adapt3r_lift_cube">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.002" gravity="0 0 -9.81" integrator="implicit" cone="elliptic" impratio="10"/>
  <default>
    <geom solref="0.004 1" solimp="0.95 0.99 0.001" friction="1.5 0.01 0.001"/>
    <default class="finger">
      <geom type="box" size="0.006 0.004 0.03" rgba="0.25 0.25 0.28 1" friction="2.0 0.02 0.002" condim="4"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1"/>
    <geom name="floor" type="plane" pos="0 0 -0.75" size="2 2 0.1" rgba="0.35 0.33 0.30 1"/>
    <geom name="table" type="box" pos="0 0 -0.025" size="0.35 0.45 0.025" rgba="0.78 0.70 0.56 1"/>
    <geom name="wall" type="box" pos="-0.6 0 0.25" size="0.02 1.0 1.0" rgba="0.55 0.57 0.60 1"/>

    <!-- agentview: in front of the table, looking at its centre from 0.6 m away and 0.45 m up -->
    <camera name="agentview" pos="0.62 0 0.42" xyaxes="0 1 0 -0.56 0 0.83" fovy="45"/>

    <body name="cube" pos="0 0 0.02">
      <freejoint name="cube_joint"/>
      <geom name="cube" type="box" size="0.02 0.02 0.02" rgba="0.85 0.12 0.10 1" mass="0.05" condim="4"/>
    </body>
    <body name="distractor" pos="0.1 0.15 0.03">
      <freejoint name="distractor_joint"/>
      <geom name="distractor" type="cylinder" size="0.025 0.03" rgba="0.12 0.25 0.80 1" mass="0.1"/>
    </body>

    <!-- The hand: its frame is the end-effector frame (robot0_eef_pos is its origin), fingers
         along y, the eye-in-hand camera looking down between them. -->
    <body name="hand_base" pos="0 0 0">
      <joint name="hand_x" type="slide" axis="1 0 0" range="-0.4 0.4" damping="40"/>
      <joint name="hand_y" type="slide" axis="0 1 0" range="-0.4 0.4" damping="40"/>
      <joint name="hand_z" type="slide" axis="0 0 1" range="0.0 0.6" damping="40"/>
      <body name="hand" pos="0 0 0">
        <inertial pos="0 0 0.04" mass="0.8" diaginertia="0.002 0.002 0.002"/>
        <!-- robosuite's eef convention: +z out along the fingers (down), so the authors' hand box
             (0 < z_hand < 1 m) keeps what lies in front of the gripper. -->
        <site name="eef" pos="0 0 0" quat="0 1 0 0" size="0.005"/>
        <geom name="palm" type="box" pos="0 0 0.055" size="0.02 0.05 0.01" rgba="0.30 0.30 0.33 1" contype="0" conaffinity="0"/>
        <camera name="robot0_eye_in_hand" pos="0.05 0 0.07" xyaxes="0 -1 0 0.866 0 -0.5" fovy="75"/>
        <body name="finger_left" pos="0 0.04 0.025">
          <joint name="finger_left" type="slide" axis="0 -1 0" range="0 0.04" damping="2"/>
          <geom name="finger_left" class="finger"/>
        </body>
        <body name="finger_right" pos="0 -0.04 0.025">
          <joint name="finger_right" type="slide" axis="0 1 0" range="0 0.04" damping="2"/>
          <geom name="finger_right" class="finger"/>
        </body>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint joint1="finger_left" joint2="finger_right" polycoef="0 1 0 0 0"/>
  </equality>
  <actuator>
    <position name="hand_x" joint="hand_x" kp="2000" ctrlrange="-0.4 0.4"/>
    <position name="hand_y" joint="hand_y" kp="2000" ctrlrange="-0.4 0.4"/>
    <position name="hand_z" joint="hand_z" kp="2000" ctrlrange="0.0 0.6"/>
    <position name="gripper" joint="finger_left" kp="400" ctrlrange="0 0.04" forcerange="-20 20"/>
  </actuator>
</mujoco>
