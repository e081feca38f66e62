<?xml version="1.0"?>
<!--
  The report's differential-drive robot (a simplified Roomba, goncabrita/roomba_robot):
  base cylinder r 0.165 m, h 0.071 m, 2 kg; two wheels at +-0.12 m from the centre,
  r 0.033 m, width 0.023 m, 0.01 kg; front caster at 0.12 m, r 0.018 m, 0.01 kg;
  laser and camera on the front.

  base_link lies on the ground, under the middle of the wheel axle, x forward, z up:
  the frame odometry and SLAM estimate. The original model's base_link was 0.017 m
  above its base_footprint; its sensor offsets (laser x 0.1 z 0.1335, camera x 0.165
  z 0.06) are kept relative to that, hence the z values below. The same file feeds pybullet (the simulator
  bridge) and robot_state_publisher.
-->
<robot name="my_robot">

  <material name="grey"><color rgba="0.55 0.55 0.58 1"/></material>
  <material name="black"><color rgba="0.08 0.08 0.08 1"/></material>
  <material name="blue"><color rgba="0.15 0.3 0.8 1"/></material>

  <!-- base_link carries no inertia (KDL, hence robot_state_publisher, wants a
       massless root); the body is the fixed child link "chassis" -->
  <link name="base_link"/>

  <link name="chassis">
    <!-- centre of mass a little ahead of the axle, so the robot rests on its caster -->
    <inertial>
      <origin xyz="0.03 0 0.0525" rpy="0 0 0"/>
      <mass value="2.0"/>
      <!-- solid cylinder: ixx = iyy = m (3 r^2 + h^2) / 12, izz = m r^2 / 2 -->
      <inertia ixx="0.01445" ixy="0" ixz="0" iyy="0.01445" iyz="0" izz="0.027225"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0525" rpy="0 0 0"/>
      <geometry><cylinder radius="0.165" length="0.071"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0525" rpy="0 0 0"/>
      <geometry><cylinder radius="0.165" length="0.071"/></geometry>
    </collision>
  </link>
  <joint name="joint_chassis" type="fixed">
    <parent link="base_link"/>
    <child link="chassis"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="left_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="-1.5707963 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="3.1e-6" ixy="0" ixz="0" iyy="3.1e-6" iyz="0" izz="5.4e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="-1.5707963 0 0"/>
      <geometry><cylinder radius="0.033" length="0.023"/></geometry>
      <material name="black"/>
    </visual>
    <!-- a sphere of the wheel's radius: it touches the floor under the middle of the
         tread. A flat cylinder touches with one rim (+-11.5 mm, switching side), which
         moves the axle's effective centre and ruins the odometry on curves. -->
    <collision>
      <geometry><sphere radius="0.033"/></geometry>
    </collision>
  </link>
  <joint name="joint_left_wheel" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.12 0.033" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0.5" velocity="20.0"/>
  </joint>

  <link name="right_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="-1.5707963 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="3.1e-6" ixy="0" ixz="0" iyy="3.1e-6" iyz="0" izz="5.4e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="-1.5707963 0 0"/>
      <geometry><cylinder radius="0.033" length="0.023"/></geometry>
      <material name="black"/>
    </visual>
    <!-- a sphere of the wheel's radius: it touches the floor under the middle of the
         tread. A flat cylinder touches with one rim (+-11.5 mm, switching side), which
         moves the axle's effective centre and ruins the odometry on curves. -->
    <collision>
      <geometry><sphere radius="0.033"/></geometry>
    </collision>
  </link>
  <joint name="joint_right_wheel" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.12 0.033" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0.5" velocity="20.0"/>
  </joint>

  <link name="caster_wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1.3e-6" ixy="0" ixz="0" iyy="1.3e-6" iyz="0" izz="1.3e-6"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.018"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <geometry><sphere radius="0.018"/></geometry>
    </collision>
  </link>
  <joint name="joint_caster_wheel" type="fixed">
    <parent link="base_link"/>
    <child link="caster_wheel"/>
    <origin xyz="0.12 0 0.018" rpy="0 0 0"/>
  </joint>

  <!-- 2D laser (360 rays over +-3.14 rad, 0.15-4.0 m, 40 Hz): on the front, above the base -->
  <link name="laser">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.025" length="0.04"/></geometry>
      <material name="black"/>
    </visual>
  </link>
  <joint name="joint_laser" type="fixed">
    <parent link="base_link"/>
    <child link="laser"/>
    <origin xyz="0.1 0 0.1505" rpy="0 0 0"/>
  </joint>

  <!-- RGB camera (1280x720, 30 Hz, horizontal FOV 1.39 rad) on the front rim; x forward,
       pitched up 0.25 rad: level, 0.077 m above the floor and with a vertical half-FOV of
       25 deg, it lost the top of a marker (0.3 m high) closer than ~0.7 m; pitched, it sees
       the whole marker from 0.5 m and the floor from ~0.3 m ahead (the report does not say
       how the camera is mounted) -->
  <link name="camera">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <visual>
      <origin xyz="-0.01 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.04 0.02"/></geometry>
      <material name="blue"/>
    </visual>
  </link>
  <joint name="joint_camera" type="fixed">
    <parent link="base_link"/>
    <child link="camera"/>
    <origin xyz="0.165 0 0.077" rpy="0 -0.25 0"/>
  </joint>

  <!-- optical frame (z forward, x right, y down) for sensor_msgs/Image and CameraInfo -->
  <link name="camera_optical">
    <!-- a tiny mass: pybullet gives links without inertial 1 kg -->
    <inertial>
      <mass value="0.0001"/>
      <inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/>
    </inertial>
  </link>
  <joint name="joint_camera_optical" type="fixed">
    <parent link="camera"/>
    <child link="camera_optical"/>
    <origin xyz="0 0 0" rpy="-1.5707963 0 -1.5707963"/>
  </joint>

</robot>
