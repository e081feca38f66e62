# odom node (progetto_esame/nodes/odom.py). rho and D default to the URDF's
# (0.033 m, 0.24 m); the start pose to the world file's start.
publish_rate: 100.0       # Hz of sim time: my_robot/odom and my_robot/odometry (0 = every reading)
tf_rate: 40.0             # Hz of sim time: tf odom -> base_link, at the laser's stamps (0 = every reading)
frame_id: odom
child_frame_id: base_link
left_joint: joint_left_wheel
right_joint: joint_right_wheel
max_wheel_speed: 50.0     # rad/s: a faster angle change is an encoder jump, not motion
# covariance of my_robot/odometry: a random walk growing with the path (m) and rotation (rad)
var_xy0: 1.0e-6           # m^2
var_xy_per_m: 1.0e-5      # m^2 per m travelled
var_yaw0: 1.0e-6          # rad^2
var_yaw_per_m: 1.0e-4     # rad^2 per m travelled
var_yaw_per_rad: 1.0e-4   # rad^2 per rad turned
var_v: 1.0e-6             # (m/s)^2
var_omega: 1.0e-5         # (rad/s)^2
stats_period: 30.0        # s of sim time between statistics lines (0 = never)
