<launch>
  <!-- Wheel odometry (odom) and trajectory-tracking control (control) of the robot.
       Needs the simulation (sim.launch) or the robot, and a planner publishing
       /my_robot/cmd_planner. The start pose defaults to the world file's start, as
       the simulator's: pass the same x0/y0/yaw0 (or world) to both. Both answer the
       simulator's lockstep on ~lockstep (the control also on /control/wheel_speeds). -->
  <arg name="world" default="$(find progetto_esame)/config/world.yaml"/>
  <arg name="x0" default="" doc="start pose of the odometry; empty: the world file's"/>
  <arg name="y0" default=""/>
  <arg name="yaw0" default=""/>
  <arg name="planner_timeout" default="0.5" doc="s of sim time without planner_msg before the robot stops"/>
  <arg name="planner_stamped" default="false" doc="true: the planner's command from /planner/cmd_stamped by stamp, waited for (the lockstep); false: /my_robot/cmd_planner as it arrives"/>
  <arg name="planner_latency" default="0.0" doc="with planner_stamped: s of sim time after its scan a planner command takes effect (at least the odometry period, 0.01)"/>

  <node pkg="progetto_esame" type="odom" name="odom" output="screen">
    <rosparam command="load" file="$(find progetto_esame)/config/odom.yaml"/>
    <param name="world" value="$(arg world)"/>
    <param name="x0" value="$(arg x0)" if="$(eval arg('x0') != '')"/>
    <param name="y0" value="$(arg y0)" if="$(eval arg('y0') != '')"/>
    <param name="yaw0" value="$(arg yaw0)" if="$(eval arg('yaw0') != '')"/>
    <remap from="joint_states" to="/my_robot/joint_states"/>
    <remap from="odom" to="/my_robot/odom"/>
    <remap from="odometry" to="/my_robot/odometry"/>
  </node>

  <node pkg="progetto_esame" type="control" name="control" output="screen">
    <rosparam command="load" file="$(find progetto_esame)/config/control.yaml"/>
    <param name="planner_timeout" value="$(arg planner_timeout)"/>
    <param name="planner_latency" value="$(arg planner_latency)"/>
    <param name="planner_stamped" value="$(arg planner_stamped)"/>
    <remap from="odom" to="/my_robot/odom"/>
    <remap from="cmd_planner" to="/my_robot/cmd_planner"/>
    <remap from="cmd_stamped" to="/planner/cmd_stamped"/>
    <remap from="joint_left_controller/command" to="/my_robot/joint_left_controller/command"/>
    <remap from="joint_right_controller/command" to="/my_robot/joint_right_controller/command"/>
    <remap from="wheel_speeds" to="/control/wheel_speeds"/>
  </node>
</launch>
