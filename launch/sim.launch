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
  <arg name="lockstep" default="false" doc="hold the simulation while the odometry (or the planner, when it runs) lags behind: results independent of machine load"/>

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
    <!-- the odometry within 20 ms (1 kHz encoders), the planner within two laser scans
         (its force arrow answers each scan; not waited for until it publishes) -->
    <rosparam if="$(arg lockstep)" param="sync_topics">
      [my_robot/odom, {topic: planner/force, max_lag: 0.05}]
    </rosparam>
  </node>

  <node pkg="robot_state_publisher" type="robot_state_publisher" name="robot_state_publisher">
    <remap from="joint_states" to="my_robot/joint_states_display"/>
    <param name="publish_frequency" value="20.0"/>
  </node>
</launch>
