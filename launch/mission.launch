<launch>
  <!-- The whole mission: the pybullet simulation, robot_state_publisher, odometry,
       slam_gmapping, the QR node, planner and control (and rviz with rviz:=true).
       The planner is required: when the mission ends (map saved) the launch ends.

       roslaunch progetto_esame mission.launch                       # the report's run
       roslaunch progetto_esame mission.launch wanted_marker:=id2 rviz:=true
       rosparam set /x_f 3.0; rosparam set /y_f 8.0                   # explore there next
  -->
  <arg name="world" default="$(find progetto_esame)/config/world.yaml"/>
  <arg name="planner_world" default="$(arg world)" doc="the world file the planner reads its rooms from (its walls, obstacles and doors are never used: a stripped copy drives the same mission)"/>
  <arg name="mission" default="" doc="a mission file for the planner (rooms, bounds, start, room order, wanted marker: planning/mission_file.py) instead of planner_world; its order and wanted marker replace rooms and wanted_marker"/>
  <arg name="wanted_marker" default="id1" doc="the QR text that ends the exploration"/>
  <arg name="rooms" default="[room3, room2, room1]" doc="rooms to explore, in order"/>
  <arg name="map_folder" default="" doc="where map.pgm + map.yaml go; empty: the package's maps/"/>
  <arg name="gui" default="false" doc="pybullet's own window"/>
  <arg name="rviz" default="false"/>
  <arg name="profile" default="fast" doc="simulator profile: fast (camera 2 Hz) or report (all sensors at the report's rates)"/>
  <arg name="real_time_factor" default="0" doc="1 = real time, 0 = as fast as the machine allows"/>
  <arg name="command_latency" default="0.0" doc="s of sim time after its odometry step a wheel command takes effect (0.01: the simulation runs on while the control computes)"/>
  <arg name="lockstep" default="true" doc="the simulation waits, after each input it publishes, for every node that answers it (docs/interfaces.md): same seed, same run"/>
  <arg name="x0" default="" doc="start pose; empty: the world file's"/>
  <arg name="y0" default=""/>
  <arg name="yaw0" default=""/>
  <arg name="wheel_slip_stddev" default="0.0"/>
  <arg name="wheel_slip_bias_stddev" default="0.0"/>
  <arg name="seed" default="0"/>
  <arg name="planner_required" default="true" doc="end the launch when the planner exits (rostests set false)"/>
  <arg name="record" default="false" doc="record a rosbag for tools/plot_run.py"/>
  <arg name="bag" default="mission.bag" doc="a relative path is in ROS_HOME (~/.ros)"/>

  <include file="$(find progetto_esame)/launch/sim.launch">
    <arg name="world" value="$(arg world)"/>
    <arg name="profile" value="$(arg profile)"/>
    <arg name="gui" value="$(arg gui)"/>
    <arg name="real_time_factor" value="$(arg real_time_factor)"/>
    <arg name="lockstep" value="$(arg lockstep)"/>
    <arg name="command_latency" value="$(arg command_latency)"/>
    <!-- every node whose output feeds back: the control's stamped wheel speeds (each
         10 ms odometry slot), the odometry's tf, the planner and the SLAM at every
         scan, the QR node at every image (~lockstep, docs/interfaces.md). The start
         waits for all of them (a node that dies later is reported and not waited for). -->
    <arg name="sync_topics" value="[{topic: /control/wheel_speeds, input: joint_states, period: 0.01, kind: header, max_lag: $(arg command_latency)},
                                    {topic: /odom/lockstep, input: joint_states, period: 0.025},
                                    {topic: /planner/lockstep, input: scan},
                                    {topic: /slam_gmapping/lockstep, input: scan},
                                    {topic: /opencv/lockstep, input: image}]"/>
    <arg name="startup_subscribers" value="{joint_states: 1, scan: 2, image: 1}"/>
    <arg name="x0" value="$(arg x0)"/>
    <arg name="y0" value="$(arg y0)"/>
    <arg name="yaw0" value="$(arg yaw0)"/>
    <arg name="wheel_slip_stddev" value="$(arg wheel_slip_stddev)"/>
    <arg name="wheel_slip_bias_stddev" value="$(arg wheel_slip_bias_stddev)"/>
    <arg name="seed" value="$(arg seed)"/>
  </include>

  <include file="$(find progetto_esame)/launch/control.launch">
    <arg name="world" value="$(arg world)"/>
    <!-- with the lockstep every input a node uses is taken by its stamp and waited for
         (docs/interfaces.md): the planner's stamped command 10 ms (one odometry period)
         after its scan -->
    <arg name="planner_stamped" value="$(arg lockstep)"/>
    <arg name="planner_latency" value="0.01" if="$(arg lockstep)"/>
    <arg name="x0" value="$(arg x0)"/>
    <arg name="y0" value="$(arg y0)"/>
    <arg name="yaw0" value="$(arg yaw0)"/>
  </include>

  <include file="$(find progetto_esame)/launch/slam.launch">
    <arg name="scan" value="/my_robot/laser/scan"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="tf_per_scan" value="$(arg lockstep)"/>
  </include>

  <include file="$(find progetto_esame)/launch/qr.launch"/>

  <include file="$(find progetto_esame)/launch/planner.launch">
    <arg name="world" value="$(arg planner_world)"/>
    <arg name="mission_file" value="$(arg mission)"/>
    <arg name="rooms" value="$(arg rooms)"/>
    <arg name="wanted_marker" value="$(arg wanted_marker)"/>
    <arg name="map_folder" value="$(arg map_folder)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="required" value="$(arg planner_required)"/>
    <!-- the SLAM's map -> odom and /map 0.1 s (4 scans) after their scan, the QR
         verdicts 0.65 s after their frame (> the camera's 0.1 s latency + the fast
         profile's 0.5 s frame period), each waited for until it is in: the planner knows
         the same at the same scan on any machine -->
    <arg name="slam_latency" value="0.1" if="$(arg lockstep)"/>
    <arg name="qr_latency" value="0.65" if="$(arg lockstep)"/>
  </include>

  <group if="$(arg rviz)">
    <node pkg="rviz" type="rviz" name="rviz" args="-d $(find progetto_esame)/config/mission.rviz"/>
  </group>

  <group if="$(arg record)">
    <node pkg="rosbag" type="record" name="recorder" args="-O $(arg bag) --lz4
          /my_robot/ground_truth /my_robot/odom /my_robot/cmd_planner /my_robot/collisions
          /my_robot/joint_left_controller/command /my_robot/joint_right_controller/command
          /control/tracking_error /control/cmd_vel /control/desired_pose
          /opencv/qr_data /map /tf /tf_static /planner/result /planner/status
          /my_robot/laser/scan"/>
  </group>
</launch>
