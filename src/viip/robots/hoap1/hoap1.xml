<!--
  HOAP-1-class small humanoid (6 kg, 20 actuated joints) for viip.
  No public HOAP-1 model exists: masses / COMs are the HOAP-2 Webots model
  (cyberbotics/webots, projects/robots/fujitsu/hoap2/protos/Hoap2.proto) mapped onto the
  HOAP-1 joint structure and scaled uniformly to 6 kg; inertias are box/cylinder
  approximations. Every number and its source: docs/robot-hoap1.md.
  Read by MuJoCo (mujoco.MjModel.from_xml_path) and pinocchio (pinocchio.buildModelFromMJCF):
  - all angles in radians; every joint in its own body; the robot is the first worldbody body;
  - frames: x forward, y left, z up; every body frame is world-aligned at q = 0;
  - q = 0 is straight legs, arms hanging down; the soles are then exactly at z = 0.
-->
<mujoco model="hoap1">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.0005" integrator="implicitfast"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.5 0.5 0.5"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.65 0.78" rgb2="0.08 0.09 0.12" width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512" rgb1="0.32 0.36 0.40" rgb2="0.22 0.25 0.28" mark="edge" markrgb="0.6 0.6 0.6"/>
    <material name="grid" texture="grid" texrepeat="20 20" texuniform="true" reflectance="0.05"/>
    <material name="body" rgba="0.82 0.82 0.86 1"/>
    <material name="dark" rgba="0.25 0.25 0.28 1"/>
    <material name="head" rgba="0.40 0.50 0.94 1"/>
    <material name="sole" rgba="0.95 0.45 0.10 1"/>
  </asset>

  <default>
    <joint armature="0.002" damping="0.01" frictionloss="0"/>
    <default class="col">
      <!-- robot collision geoms: collide with the floor (conaffinity 1), never with each other -->
      <geom contype="1" conaffinity="0" condim="3" group="0"/>
    </default>
    <default class="vis">
      <geom contype="0" conaffinity="0" group="1"/>
    </default>
    <default class="sole">
      <geom contype="1" conaffinity="0" condim="3" friction="1.0 0.005 0.0001" solref="0.01 1" priority="1" material="sole"/>
    </default>
  </default>

  <worldbody>
    <!-- the robot must be the FIRST body of worldbody (pinocchio builds its tree from it) -->
    <body name="waist" pos="0 0 0.295">
      <freejoint name="root"/>
      <inertial mass="2.5158" pos="0.0048 0 0.0594" diaginertia="1.0557e-02 8.8892e-03 5.8610e-03"/>
      <geom name="torso_geom" class="col" type="box" size="0.050 0.067 0.0675" pos="0.013 0 0.056" material="body"/>
      <geom name="pelvis_geom" class="col" type="box" size="0.022 0.067 0.022" pos="0 0 -0.004" material="body"/>
      <geom name="backpack_geom" class="col" type="box" size="0.030 0.060 0.060" pos="-0.066 0 0.080" material="dark"/>
      <geom name="neck_geom" class="col" type="cylinder" size="0.012 0.006" pos="0.004 0 0.128" material="dark"/>
      <geom name="head_geom" class="col" type="sphere" size="0.036" pos="0.008 0 0.164" material="head"/>
      <site name="imu" pos="0 0 0" size="0.005" rgba="0 1 0 1"/>
      <camera name="track" mode="trackcom" pos="0 -1.1 0.05" xyaxes="1 0 0 0 0 1"/>
      <!-- ============ left leg ============ -->
      <body name="l_hip_yaw_link" pos="0 0.039 -0.055">
        <joint name="l_hip_yaw" axis="0 0 1" range="-0.541052 1.58825" actuatorfrcrange="-4 4"/>
        <inertial mass="0.0335" pos="0 0 0.015" diaginertia="4.3969e-06 4.3969e-06 3.7688e-06"/>
        <geom name="l_hip_yaw_geom" class="col" type="cylinder" size="0.015 0.015" pos="0 0 0.015" material="body"/>
        <body name="l_hip_roll_link">
          <joint name="l_hip_roll" axis="1 0 0" range="-0.36652 0.541052" actuatorfrcrange="-6 6"/>
          <inertial mass="0.3725" pos="0 0 0" diaginertia="1.5676e-04 1.2572e-04 1.5676e-04"/>
          <geom name="l_hip_roll_geom" class="col" type="box" size="0.0215 0.027 0.015" material="body"/>
          <body name="l_thigh">
            <joint name="l_hip_pitch" axis="0 1 0" range="-1.43117 1.23918" actuatorfrcrange="-10 10"/>
            <inertial mass="0.1467" pos="0.0035 0 -0.0033" diaginertia="8.8020e-05 7.4573e-05 7.4573e-05"/>
            <geom name="l_thigh_geom" class="col" type="capsule" size="0.024" fromto="0.008 0 -0.025 0.008 0 -0.075" material="body"/>
            <body name="l_shank" pos="0 0 -0.1">
              <joint name="l_knee" axis="0 1 0" range="0 2.53073" actuatorfrcrange="-10 10"/>
              <inertial mass="0.2428" pos="0.0117 0 -0.0429" diaginertia="2.7517e-04 2.5292e-04 1.2342e-04"/>
              <geom name="l_knee_geom" class="col" type="cylinder" size="0.022 0.03" pos="0.008 0 0" euler="1.5708 0 0" material="dark"/>
              <geom name="l_shank_geom" class="col" type="capsule" size="0.024" fromto="0.008 0 -0.025 0.008 0 -0.072" material="body"/>
              <body name="l_ankle_link" pos="0 0 -0.1">
                <joint name="l_ankle_pitch" axis="0 1 0" range="-1.309 1.309" actuatorfrcrange="-10 10"/>
                <inertial mass="0.1454" pos="0.0047 0 0.0032" diaginertia="5.1496e-05 3.4230e-05 5.6040e-05"/>
                <geom name="l_ankle_geom" class="col" type="capsule" size="0.010" fromto="-0.025 0 0.004 0.030 0 0.004" material="dark"/>
                <body name="l_foot">
                  <joint name="l_ankle_roll" axis="1 0 0" range="-0.43633 0.43633" actuatorfrcrange="-6 6"/>
                  <inertial mass="0.1332" pos="0.0047 0 -0.0259" diaginertia="4.9606e-05 1.0712e-04 1.4285e-04"/>
                  <geom name="l_foot_geom" class="vis" type="box" size="0.040 0.026 0.012" pos="0.01 0 -0.020" material="body"/>
                  <geom name="l_sole" class="sole" type="box" size="0.0475 0.031 0.004" pos="0.01 0 -0.036"/>
                  <site name="l_sole_site" pos="0.01 0 -0.04" size="0.005" rgba="1 0 0 1"/>
                  <site name="l_ankle_ft" pos="0 0 0" size="0.004" rgba="0 0 1 1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <!-- ============ right leg ============ -->
      <body name="r_hip_yaw_link" pos="0 -0.039 -0.055">
        <joint name="r_hip_yaw" axis="0 0 1" range="-1.58825 0.541052" actuatorfrcrange="-4 4"/>
        <inertial mass="0.0335" pos="0 0 0.015" diaginertia="4.3969e-06 4.3969e-06 3.7688e-06"/>
        <geom name="r_hip_yaw_geom" class="col" type="cylinder" size="0.015 0.015" pos="0 0 0.015" material="body"/>
        <body name="r_hip_roll_link">
          <joint name="r_hip_roll" axis="1 0 0" range="-0.541052 0.36652" actuatorfrcrange="-6 6"/>
          <inertial mass="0.3725" pos="0 0 0" diaginertia="1.5676e-04 1.2572e-04 1.5676e-04"/>
          <geom name="r_hip_roll_geom" class="col" type="box" size="0.0215 0.027 0.015" material="body"/>
          <body name="r_thigh">
            <joint name="r_hip_pitch" axis="0 1 0" range="-1.43117 1.23918" actuatorfrcrange="-10 10"/>
            <inertial mass="0.1467" pos="0.0035 0 -0.0033" diaginertia="8.8020e-05 7.4573e-05 7.4573e-05"/>
            <geom name="r_thigh_geom" class="col" type="capsule" size="0.024" fromto="0.008 0 -0.025 0.008 0 -0.075" material="body"/>
            <body name="r_shank" pos="0 0 -0.1">
              <joint name="r_knee" axis="0 1 0" range="0 2.53073" actuatorfrcrange="-10 10"/>
              <inertial mass="0.2428" pos="0.0117 0 -0.0429" diaginertia="2.7517e-04 2.5292e-04 1.2342e-04"/>
              <geom name="r_knee_geom" class="col" type="cylinder" size="0.022 0.03" pos="0.008 0 0" euler="1.5708 0 0" material="dark"/>
              <geom name="r_shank_geom" class="col" type="capsule" size="0.024" fromto="0.008 0 -0.025 0.008 0 -0.072" material="body"/>
              <body name="r_ankle_link" pos="0 0 -0.1">
                <joint name="r_ankle_pitch" axis="0 1 0" range="-1.309 1.309" actuatorfrcrange="-10 10"/>
                <inertial mass="0.1454" pos="0.0047 0 0.0032" diaginertia="5.1496e-05 3.4230e-05 5.6040e-05"/>
                <geom name="r_ankle_geom" class="col" type="capsule" size="0.010" fromto="-0.025 0 0.004 0.030 0 0.004" material="dark"/>
                <body name="r_foot">
                  <joint name="r_ankle_roll" axis="1 0 0" range="-0.43633 0.43633" actuatorfrcrange="-6 6"/>
                  <inertial mass="0.1332" pos="0.0047 0 -0.0259" diaginertia="4.9606e-05 1.0712e-04 1.4285e-04"/>
                  <geom name="r_foot_geom" class="vis" type="box" size="0.040 0.026 0.012" pos="0.01 0 -0.020" material="body"/>
                  <geom name="r_sole" class="sole" type="box" size="0.0475 0.031 0.004" pos="0.01 0 -0.036"/>
                  <site name="r_sole_site" pos="0.01 0 -0.04" size="0.005" rgba="1 0 0 1"/>
                  <site name="r_ankle_ft" pos="0 0 0" size="0.004" rgba="0 0 1 1"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <!-- ============ left arm ============ -->
      <body name="l_shoulder_pitch_link" pos="0 0.0995 0.09">
        <joint name="l_shoulder_pitch" axis="0 1 0" range="-3.159 1.0646" actuatorfrcrange="-3 3"/>
        <inertial mass="0.1691" pos="0 0 0" diaginertia="5.2139e-05 3.3820e-05 5.2139e-05"/>
        <geom name="l_shoulder_geom" class="col" type="cylinder" size="0.018 0.025" euler="1.5708 0 0" material="dark"/>
        <body name="l_shoulder_roll_link">
          <joint name="l_shoulder_roll" axis="1 0 0" range="-0.0175 1.6755" actuatorfrcrange="-3 3"/>
          <inertial mass="0.1711" pos="0 0 -0.0099" diaginertia="7.4143e-05 7.8934e-05 5.0417e-05"/>
          <geom name="l_shoulder_roll_geom" class="col" type="capsule" size="0.020" fromto="0 0 -0.005 0 0 -0.035" material="body"/>
          <body name="l_upper_arm" pos="0 0 -0.045">
            <joint name="l_elbow_yaw" axis="0 0 1" range="-1.5882 1.5882" actuatorfrcrange="-3 3"/>
            <inertial mass="0.1854" pos="0 0 -0.0234" diaginertia="9.6609e-05 8.8281e-05 4.6180e-05"/>
            <geom name="l_upper_arm_geom" class="col" type="capsule" size="0.018" fromto="0 0 0 0 0 -0.045" material="body"/>
            <body name="l_forearm" pos="0 0 -0.056">
              <joint name="l_elbow_pitch" axis="0 1 0" range="-2.0071 0.01745" actuatorfrcrange="-3 3"/>
              <inertial mass="0.1424" pos="-0.0053 0 -0.0463" diaginertia="9.6879e-05 8.8098e-05 3.3084e-05"/>
              <geom name="l_forearm_geom" class="col" type="capsule" size="0.018" fromto="0 0 -0.01 0 0 -0.085" material="body"/>
              <geom name="l_hand_geom" class="col" type="box" size="0.014 0.008 0.022" pos="0 0 -0.11" material="dark"/>
            </body>
          </body>
        </body>
      </body>
      <!-- ============ right arm ============ -->
      <body name="r_shoulder_pitch_link" pos="0 -0.0995 0.09">
        <joint name="r_shoulder_pitch" axis="0 1 0" range="-3.159 1.0646" actuatorfrcrange="-3 3"/>
        <inertial mass="0.1691" pos="0 0 0" diaginertia="5.2139e-05 3.3820e-05 5.2139e-05"/>
        <geom name="r_shoulder_geom" class="col" type="cylinder" size="0.018 0.025" euler="1.5708 0 0" material="dark"/>
        <body name="r_shoulder_roll_link">
          <joint name="r_shoulder_roll" axis="1 0 0" range="-1.6755 0.0175" actuatorfrcrange="-3 3"/>
          <inertial mass="0.1711" pos="0 0 -0.0099" diaginertia="7.4143e-05 7.8934e-05 5.0417e-05"/>
          <geom name="r_shoulder_roll_geom" class="col" type="capsule" size="0.020" fromto="0 0 -0.005 0 0 -0.035" material="body"/>
          <body name="r_upper_arm" pos="0 0 -0.045">
            <joint name="r_elbow_yaw" axis="0 0 1" range="-1.5882 1.5882" actuatorfrcrange="-3 3"/>
            <inertial mass="0.1854" pos="0 0 -0.0234" diaginertia="9.6609e-05 8.8281e-05 4.6180e-05"/>
            <geom name="r_upper_arm_geom" class="col" type="capsule" size="0.018" fromto="0 0 0 0 0 -0.045" material="body"/>
            <body name="r_forearm" pos="0 0 -0.056">
              <joint name="r_elbow_pitch" axis="0 1 0" range="-2.0071 0.01745" actuatorfrcrange="-3 3"/>
              <inertial mass="0.1424" pos="-0.0053 0 -0.0463" diaginertia="9.6879e-05 8.8098e-05 3.3084e-05"/>
              <geom name="r_forearm_geom" class="col" type="capsule" size="0.018" fromto="0 0 -0.01 0 0 -0.085" material="body"/>
              <geom name="r_hand_geom" class="col" type="box" size="0.014 0.008 0.022" pos="0 0 -0.11" material="dark"/>
            </body>
          </body>
        </body>
      </body>
    </body>

    <!-- floor: AFTER the robot. A mocap body, so data.mocap_pos / mocap_quat move the contact surface -->
    <body name="floor" mocap="true" pos="0 0 0">
      <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="0" conaffinity="1" condim="3" friction="1.0 0.005 0.0001" solref="0.01 1"/>
    </body>
    <light name="sun" pos="0.5 -0.5 2.0" dir="-0.25 0.25 -1" directional="true" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1" castshadow="true"/>
    <camera name="side" pos="0 -1.0 0.24" xyaxes="1 0 0 0 0 1" fovy="40"/>
    <camera name="front" pos="1.0 0 0.24" xyaxes="0 1 0 0 0 1" fovy="40"/>
  </worldbody>

  <actuator>
    <!-- PD position servos, one per joint, same names and order as the joints; the simulator
         harness rewrites gainprm[0] = kp, biasprm[1] = -kp, biasprm[2] = -kd at run time -->
    <general name="l_hip_yaw" joint="l_hip_yaw" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-4 4"/>
    <general name="l_hip_roll" joint="l_hip_roll" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-6 6"/>
    <general name="l_hip_pitch" joint="l_hip_pitch" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-10 10"/>
    <general name="l_knee" joint="l_knee" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-10 10"/>
    <general name="l_ankle_pitch" joint="l_ankle_pitch" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-10 10"/>
    <general name="l_ankle_roll" joint="l_ankle_roll" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-6 6"/>
    <general name="r_hip_yaw" joint="r_hip_yaw" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-4 4"/>
    <general name="r_hip_roll" joint="r_hip_roll" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-6 6"/>
    <general name="r_hip_pitch" joint="r_hip_pitch" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-10 10"/>
    <general name="r_knee" joint="r_knee" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-10 10"/>
    <general name="r_ankle_pitch" joint="r_ankle_pitch" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-10 10"/>
    <general name="r_ankle_roll" joint="r_ankle_roll" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-6 6"/>
    <general name="l_shoulder_pitch" joint="l_shoulder_pitch" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-3 3"/>
    <general name="l_shoulder_roll" joint="l_shoulder_roll" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-3 3"/>
    <general name="l_elbow_yaw" joint="l_elbow_yaw" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-3 3"/>
    <general name="l_elbow_pitch" joint="l_elbow_pitch" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-3 3"/>
    <general name="r_shoulder_pitch" joint="r_shoulder_pitch" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-3 3"/>
    <general name="r_shoulder_roll" joint="r_shoulder_roll" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-3 3"/>
    <general name="r_elbow_yaw" joint="r_elbow_yaw" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-3 3"/>
    <general name="r_elbow_pitch" joint="r_elbow_pitch" gaintype="fixed" biastype="affine" gainprm="100" biasprm="0 -100 -2" ctrllimited="false" forcelimited="true" forcerange="-3 3"/>
  </actuator>

  <sensor>
    <force name="l_ankle_force" site="l_ankle_ft"/>
    <torque name="l_ankle_torque" site="l_ankle_ft"/>
    <force name="r_ankle_force" site="r_ankle_ft"/>
    <torque name="r_ankle_torque" site="r_ankle_ft"/>
  </sensor>

  <keyframe>
    <!-- half_sitting: the robot standing with its COG 0.22 m above the soles (the paper's Section 4
         stance), as viip's posture search finds it from straight legs, at full precision. It is the
         seed of every posture search and defines hoap1's standing COG height (viip.model.seeds). -->
    <key name="half_sitting" qpos="0.004139221104957124 7.807106934251032e-20 0.22825660965268343 0.9999999999999999 -4.215911638371041e-22 3.283977919255748e-11 7.992216324719148e-22 -1.5953714447101873e-21 -3.0375864330348943e-17 -0.8101001609169399 1.6823044150691504 -0.8722042542074436 3.037670048480371e-17 -1.6031280188128744e-21 -1.1386906626189296e-17 -0.81010016091694 1.6823044150691506 -0.8722042542074436 1.1387734629022562e-17 -2.1842968681724113e-12 9.859165713241794e-25 -2.1058847761642744e-26 -2.986805526243767e-13 -2.184296868172825e-12 9.868078573533449e-25 -2.1029182608185144e-26 -2.9868055262445426e-13"/>
  </keyframe>

  <custom>
    <!-- joint speed limits, rad/s (not enforced by MuJoCo; read by viip.model.robot, clipped by the controller).
         5 rad/s = HOAP-2 Webots maxVelocity. Too slow for the 5 cm VIIP jump, which needs about
         16-20 rad/s at the knee and 8-10 at hip/ankle pitch at lift-off: see docs/robot-hoap1.md -->
    <numeric name="velocity_limit:l_hip_yaw" data="5"/>
    <numeric name="velocity_limit:l_hip_roll" data="8"/>
    <numeric name="velocity_limit:l_hip_pitch" data="12"/>
    <numeric name="velocity_limit:l_knee" data="20"/>
    <numeric name="velocity_limit:l_ankle_pitch" data="12"/>
    <numeric name="velocity_limit:l_ankle_roll" data="8"/>
    <numeric name="velocity_limit:r_hip_yaw" data="5"/>
    <numeric name="velocity_limit:r_hip_roll" data="8"/>
    <numeric name="velocity_limit:r_hip_pitch" data="12"/>
    <numeric name="velocity_limit:r_knee" data="20"/>
    <numeric name="velocity_limit:r_ankle_pitch" data="12"/>
    <numeric name="velocity_limit:r_ankle_roll" data="8"/>
    <numeric name="velocity_limit:l_shoulder_pitch" data="5"/>
    <numeric name="velocity_limit:l_shoulder_roll" data="5"/>
    <numeric name="velocity_limit:l_elbow_yaw" data="5"/>
    <numeric name="velocity_limit:l_elbow_pitch" data="5"/>
    <numeric name="velocity_limit:r_shoulder_pitch" data="5"/>
    <numeric name="velocity_limit:r_shoulder_roll" data="5"/>
    <numeric name="velocity_limit:r_elbow_yaw" data="5"/>
    <numeric name="velocity_limit:r_elbow_pitch" data="5"/>
  </custom>
</mujoco>
