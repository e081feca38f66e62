# The planner's command (planner_msg's fields) stamped with the scan it answers: the
# control uses it by stamp under the lockstep and knows when it has it.
Header header        # stamp: the scan's
float64 acc_x        # m/s^2, world frame
float64 acc_y
float64 theta_acc    # rad/s^2
bool stay_still
duration period      # the next command is stamped at least this much later (the scan period); 0: unknown
