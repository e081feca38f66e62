# The report's sensors at their full rates: 30 Hz 1280x720 camera, 40 Hz laser,
# 1000 Hz joint states. The camera costs ~50 ms a frame with EGL on llvmpipe, so
# this profile runs at about 0.5x real time on a 2-core machine.
camera_rate: 30.0
laser_rate: 40.0
joint_states_rate: 1000.0
