<launch>
  <!-- slam_gmapping (the project's Python port) with the report's parameters.
       The laser scan topic is remappable: the mission passes scan:=/my_robot/laser/scan.
       Needs tf odom -> base_link (the odometry node) and base_link -> laser
       (robot_state_publisher); publishes /map, /map_metadata and tf map -> odom. -->
  <arg name="scan" default="scan" doc="the sensor_msgs/LaserScan topic"/>
  <arg name="params" default="$(find progetto_esame)/config/gmapping.yaml" doc="parameter file"/>
  <arg name="particles" default="" doc="overrides the file's particles when set"/>
  <arg name="seed" default="-1" doc="random seed (-1: from the system)"/>
  <arg name="output" default="screen"/>
  <arg name="tf_per_scan" default="false" doc="map -> odom once per scan, stamped with it (the simulator's lockstep)"/>

  <node pkg="progetto_esame" type="slam_gmapping" name="slam_gmapping" output="$(arg output)">
    <rosparam command="load" file="$(arg params)"/>
    <param name="particles" value="$(arg particles)" if="$(eval arg('particles') != '')"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="tf_per_scan" value="$(arg tf_per_scan)"/>
    <remap from="scan" to="$(arg scan)"/>
  </node>
</launch>
