# For long runs (the mission, tests): every sensor as the report has it, but the
# camera at 2 Hz of sim time. During a 360 deg exploration spin (0.275 rad/s) a
# marker stays in the 1.39 rad field of view for ~5 s, so it is still seen in ~10
# frames. Camera cost drops from ~1.5 s to ~0.1 s of CPU per simulated second.
camera_rate: 2.0
laser_rate: 40.0
joint_states_rate: 1000.0
real_time_factor: 0.0
