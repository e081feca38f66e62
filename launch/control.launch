<launch>
  <!-- Wheel odometry (odom) and trajectory-tracking control (control) of the robot.
       Needs the simulation (sim.launch) or the robot, and a planner publishing
       my_robot/cmd_planner. The start pose defaults to the world file's start, as
       the simulator's: pass the same x0/y0/yaw0 (or world) to both. -->
  <arg name="world" default="$(find progetto_esame)/config/world.yaml"/>
  <arg name="x0" default="" doc="start pose of the odometry; empty: the world file's"/>
  <arg name="y0" default=""/>
  <arg name="yaw0" default=""/>
  <arg name="planner_timeout" default="0.5" doc="s of sim time without planner_msg before the robot stops"/>

  <node pkg="progetto_esame" type="odom" name="odom" output="screen">
    <rosparam command="load" file="$(find progetto_esame)/config/odom.yaml"/>
    <param name="world" value="$(arg world)"/>
    <param name="x0" value="$(arg x0)" if="$(eval arg('x0') != '')"/>
    <param name="y0" value="$(arg y0)" if="$(eval arg('y0') != '')"/>
    <param name="yaw0" value="$(arg yaw0)" if="$(eval arg('yaw0') != '')"/>
  </node>

  <node pkg="progetto_esame" type="control" name="control" output="screen">
    <rosparam command="load" file="$(find progetto_esame)/config/control.yaml"/>
    <param name="planner_timeout" value="$(arg planner_timeout)"/>
  </node>
</launch>
