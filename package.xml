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
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>  <!-- the global planner: Dijkstra, distance transform -->
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-pyzbar</exec_depend>
  <exec_depend>python3-qrcode</exec_depend>
  <!-- pybullet is not packaged by Debian: scripts/setup.sh installs it from PyPI -->

  <test_depend>rostest</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-matplotlib</test_depend>

  <export>
  </export>
</package>
