# Desired acceleration computed by the planner's artificial potential field.
# acceleration along x and y of the world frame (m/s^2)
float64 acc_x
float64 acc_y
# desired angular acceleration / turn-in-place command (rad/s^2)
float64 theta_acc
# when true the control node stops the wheels and holds its reference
bool stay_still
