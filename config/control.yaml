# control node (progetto_esame/nodes/control.py). The report's values; rho and D
# default to the URDF's (0.033 m, 0.24 m).
v_max: 0.066              # m/s, output limit
omega_max: 0.275          # rad/s, output limit
xi: 0.7                   # k1 = k3 = 2 xi sqrt(omega_d^2 + b v_d^2)
b: 10.0                   # k2 = b
# feasibility of the reference (added to the report's law, see progetto_esame.control.tracking)
v_ref_max: 0.0594         # m/s: 0.9 v_max, the feedback keeps 10 % to catch up
omega_ref_max: 0.2475     # rad/s: 0.9 omega_max
a_ref_max: 0.4            # m/s^2: reference tangential acceleration
alpha_ref_max: 2.5        # rad/s^2: reference heading acceleration (also caps theta_acc)
tau_heading: 0.1          # s: pace at which the reference heading joins the velocity's direction
tau_omega_ff: 0.05        # s: low-pass of the velocity direction's turning rate (40 Hz planner steps)
a_max: 0.5                # m/s^2: slew limit of the commanded v (no wheel slip)
alpha_max: 3.0            # rad/s^2: slew limit of the commanded omega
max_slew_dt: 0.05         # s: largest change of a command per step is a_max, alpha_max times this
stay_still_ramp: false    # true: stay_still ramps the wheels down (~0.13 s) instead of at once
max_lag: 0.03             # m: a robot further behind makes the reference wait
max_lag_yaw: 0.35         # rad
max_dt: 0.5               # s: longest control interval integrated at once (= odom_timeout)
planner_timeout: 0.5      # s of sim time without planner_msg: stop the robot
odom_timeout: 0.5         # s of sim time without odometry: stop the robot
watchdog_rate: 10.0       # Hz of sim time of the odometry timeout check
planner_wait: 5.0         # wall s the control waits for the planner's stamped command (planner_stamped: true in mission.launch, with planner_latency 0.01) before one warning
stop_on_stay_still_message: false  # false: stay_still zeroes the wheels at the next odometry step (<= 10 ms, the same sim instant on any machine)
