<?xml version="1.0"?>
<package format="3">
  <name>progetto_esame</name>
  <version>0.1.0</version>
  <description>
    A differential-drive robot simulated in pybullet explores an unknown four-room
    world, finds QR markers with its camera, maps it with a gmapping-style
    Rao-Blackwellized particle filter written in Python, drives with an artificial
    potential field planner and a nonlinear tracking controller, returns home and
    saves the map (map_server format).
  </description>
  <maintainer email="dev@progetto-esame.invalid">progetto_esame developers</maintainer>
  <license>BSD</license>

  <buildtool_depend>catkin</buildtool_depend>

  <build_depend>message_generation</build_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <exec_depend>message_runtime</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>cv_bridge</exec_depend>
  <exec_depend>robot_state_publisher</exec_depend>
  <exec_depend>rosbag</exec_depend>
  <exec_depend>python3-rospkg</exec_depend>
  <exec_depend>rviz</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>  <!-- the global planner: Dijkstra, distance transform -->
  <exec_depend>python3-numba</exec_depend>  <!-- slam: the per-beam match loop (slam/kernels.py) -->
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-pyzbar</exec_depend>
  <exec_depend>python3-qrcode</exec_depend>
  <!-- From PyPI (not packaged by Debian 12; scripts/setup.sh installs them into the system
       Python, pinned there): pybullet, the simulator. The pip key is rosdep's name. -->
  <exec_depend>python3-pybullet-pip</exec_depend>
  <!-- graphics for the camera's EGL renderer (Mesa llvmpipe) -->
  <exec_depend>libegl1</exec_depend>
  <exec_depend>libgl1-mesa-dri</exec_depend>
  <!-- zxing-cpp 3.1.1 (the QR detector's first stage) comes from PyPI too (pip, by
       scripts/setup.sh): Debian 12's python3-zxing-cpp 1.4 decodes fewer foreign frames
       (35 % against 55 %) at twice the CPU (bench/bench_qr.py) -->

  <test_depend>rostest</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-matplotlib</test_depend>
  <!-- rviz's screenshot rostest: a virtual screen and imagemagick's import -->
  <test_depend>xvfb</test_depend>
  <test_depend>imagemagick</test_depend>
  <!-- ruff, the linter make test runs first, comes from PyPI (scripts/setup.sh pins it);
       Debian 12 has no package of it and rosdep no key, so it is not listed here -->

  <export>
  </export>
</package>
