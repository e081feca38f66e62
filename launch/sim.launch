<launch>
  <!-- The pybullet simulation of the robot and its world, on simulated time:
       the sim_bridge node plus robot_state_publisher for the sensor frames. -->
  <arg name="world" default="$(find progetto_esame)/config/world.yaml"/>
  <arg name="profile" default="report" doc="config/profiles/NAME.yaml: report (full sensor rates) or fast"/>
  <arg name="gui" default="false"/>
  <arg name="real_time_factor" default="" doc="1 = real time, 0 = as fast as possible; empty: the profile's"/>
  <arg name="x0" default="" doc="start pose; empty: the world file's"/>
  <arg name="y0" default=""/>
  <arg name="yaw0" default=""/>
  <arg name="wheel_slip_stddev" default="0.0"/>
  <arg name="wheel_slip_bias_stddev" default="0.0"/>
  <arg name="laser_noise_stddev" default="0.01"/>
  <arg name="seed" default="0"/>
  <arg name="lockstep" default="false" doc="hold the simulation until the nodes of sync_topics have answered each input (docs/interfaces.md)"/>
  <arg name="command_latency" default="0.0" doc="s of sim time after its odometry stamp a stamped wheel command takes effect (0: the next step)"/>
  <!-- the default: the control's stamped wheel speeds for every 10 ms odometry slot,
       the odometry's tf at every scan, the planner's answer to every scan (its
       ~lockstep, or its ~force arrow; optional: not waited for until it answers) -->
  <arg name="sync_topics" doc="the lockstep answers waited for (YAML list, see sim_bridge); used when lockstep is true"
       default="[{topic: /control/wheel_speeds, input: joint_states, period: 0.01, kind: header, max_lag: $(arg command_latency)},
                 {topic: /odom/lockstep, input: joint_states, period: 0.025},
                 {topic: /planner/lockstep, input: scan, optional: true},
                 {topic: /planner/force, input: scan, kind: header, optional: true}]"/>
  <arg name="startup_subscribers" default="{}" doc="{joint_states: N, scan: N, image: N}: subscribers to wait for at t = 0"/>

  <param name="/use_sim_time" value="true"/>
  <param name="robot_description" textfile="$(find progetto_esame)/urdf/my_robot.urdf"/>

  <node pkg="progetto_esame" type="sim_bridge" name="sim_bridge" output="screen" required="true">
    <rosparam command="load" file="$(find progetto_esame)/config/sim.yaml"/>
    <rosparam command="load" file="$(find progetto_esame)/config/profiles/$(arg profile).yaml"/>
    <param name="world" value="$(arg world)"/>
    <param name="urdf" value="$(find progetto_esame)/urdf/my_robot.urdf"/>
    <param name="gui" value="$(arg gui)"/>
    <param name="real_time_factor" value="$(arg real_time_factor)" if="$(eval arg('real_time_factor') != '')"/>
    <param name="x0" value="$(arg x0)" if="$(eval arg('x0') != '')"/>
    <param name="y0" value="$(arg y0)" if="$(eval arg('y0') != '')"/>
    <param name="yaw0" value="$(arg yaw0)" if="$(eval arg('yaw0') != '')"/>
    <param name="wheel_slip_stddev" value="$(arg wheel_slip_stddev)"/>
    <param name="wheel_slip_bias_stddev" value="$(arg wheel_slip_bias_stddev)"/>
    <param name="laser_noise_stddev" value="$(arg laser_noise_stddev)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="command_latency" value="$(arg command_latency)"/>
    <rosparam if="$(arg lockstep)" param="sync_topics" subst_value="true">$(arg sync_topics)</rosparam>
    <rosparam if="$(arg lockstep)" param="startup_subscribers" subst_value="true">$(arg startup_subscribers)</rosparam>
    <remap from="joint_states" to="/my_robot/joint_states"/>
    <remap from="joint_states_display" to="/my_robot/joint_states_display"/>
    <remap from="laser/scan" to="/my_robot/laser/scan"/>
    <remap from="camera1/image_raw" to="/my_robot/camera1/image_raw"/>
    <remap from="camera1/camera_info" to="/my_robot/camera1/camera_info"/>
    <remap from="ground_truth" to="/my_robot/ground_truth"/>
    <remap from="collisions" to="/my_robot/collisions"/>
    <remap from="joint_left_controller/command" to="/my_robot/joint_left_controller/command"/>
    <remap from="joint_right_controller/command" to="/my_robot/joint_right_controller/command"/>
    <remap from="wheel_speeds" to="/control/wheel_speeds"/>
  </node>

  <node pkg="robot_state_publisher" type="robot_state_publisher" name="robot_state_publisher">
    <remap from="joint_states" to="my_robot/joint_states_display"/>
    <param name="publish_frequency" value="20.0"/>
  </node>
</launch>
