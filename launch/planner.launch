<launch>
  <!-- The planner node: global planner on the SLAM map + the report's potential field,
       exploration routine + frontiers, mission, map saving. Needs odometry
       (control.launch), the laser (sim.launch), the SLAM (/map and tf map -> odom; it
       drives on odometry alone until they come) and for the mission the QR node.
       mode:=goto only drives to /x_f, /y_f (goal:="[x, y]" to start with).
       Topics are relative in the node, remapped here to the report's names. -->
  <arg name="world" default="$(find progetto_esame)/config/world.yaml"/>
  <arg name="mission_file" default="" doc="a mission file (rooms, bounds, start, order, wanted marker: planning/mission_file.py); the planner then reads no world file, and rooms / wanted_marker are the file's"/>
  <arg name="mode" default="mission" doc="mission (rooms, markers, home, map) or goto"/>
  <arg name="goal" default="" doc="goto mode: first destination, e.g. [3.0, 2.0]"/>
  <arg name="rooms" default="" doc="rooms in order, e.g. [room1, room3]; empty: mission.yaml's"/>
  <arg name="wanted_marker" default="" doc="empty: mission.yaml's (id1)"/>
  <arg name="map_folder" default="" doc="empty: the package's maps/ folder"/>
  <arg name="seed" default="0"/>
  <arg name="required" default="false" doc="end the launch when the planner exits"/>
  <arg name="slam_latency" default="0.0" doc="s: act on the SLAM's map and map -> odom this long after their stamps, from its per-scan /slam_gmapping/scan_state (the lockstep's 0.1; 0: as they arrive)"/>
  <arg name="qr_latency" default="0.0" doc="s: act on the QR node's per-frame verdicts (/opencv/verdict) this long after their frame (the lockstep's 0.65 at the fast profile's 2 Hz; 0: /opencv/qr_data as it arrives)"/>

  <node pkg="progetto_esame" type="planner" name="planner" output="screen" required="$(arg required)">
    <remap from="odom" to="/my_robot/odom"/>
    <remap from="scan" to="/my_robot/laser/scan"/>
    <remap from="qr_data" to="/opencv/qr_data"/>
    <remap from="qr_verdict" to="/opencv/verdict"/>
    <remap from="slam_state" to="/slam_gmapping/scan_state"/>
    <remap from="map" to="/map"/>
    <remap from="cmd_planner" to="/my_robot/cmd_planner"/>
    <rosparam command="load" file="$(find progetto_esame)/config/planner.yaml"/>
    <rosparam command="load" file="$(find progetto_esame)/config/mission.yaml"/>
    <param name="world" value="$(arg world)"/>
    <param name="mode" value="$(arg mode)"/>
    <param name="mission_file" value="$(arg mission_file)" if="$(eval arg('mission_file') != '')"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="slam_latency" value="$(arg slam_latency)"/>
    <param name="qr_latency" value="$(arg qr_latency)"/>
    <rosparam param="goal" subst_value="true" if="$(eval arg('goal') != '')">$(arg goal)</rosparam>
    <rosparam param="rooms" subst_value="true" if="$(eval arg('rooms') != '')">$(arg rooms)</rosparam>
    <param name="wanted_marker" value="$(arg wanted_marker)" if="$(eval arg('wanted_marker') != '')"/>
    <param name="map_folder" value="$(arg map_folder)" if="$(eval arg('map_folder') != '')"/>
  </node>
</launch>
