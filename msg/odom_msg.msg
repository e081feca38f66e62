# Robot pose and velocity estimated by the odometry node from the wheel encoders.
Header header
string child_frame_id
# world position of the robot (m)
geometry_msgs/Point position
# heading (rad)
float64 yaw
# linear velocity along x and y of the world frame (m/s)
float64 vel_x
float64 vel_y
# angular velocity (rad/s)
float64 w
