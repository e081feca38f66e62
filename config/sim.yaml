# sim_bridge parameters; defaults are the report's Gazebo set-up.
dt: 0.001                 # physics step (s): Gazebo's 1 ms
solver_iterations: 50     # pybullet's default; 20 or 30 cost 30 % less but double the odometry error (figure-eight 1.7 -> 4.0 -> 5.8 mm)
real_time_factor: 1.0     # 1 = locked to real time, 0 = as fast as the machine allows (profiles set it)
clock_rate: 100.0         # /clock (Hz of sim time); every message carries its exact stamp anyway
joint_states_rate: 1000.0 # wheel encoders: the odometry integrates at the report's 1000 Hz
joint_states_display_rate: 20.0  # the same for robot_state_publisher (it only draws the wheels)
laser_rate: 40.0
camera_rate: 30.0
ground_truth_rate: 100.0
camera_width: 1280
camera_height: 720
camera_hfov: 1.39         # rad
renderer: auto            # egl (Mesa llvmpipe, ~50 ms a frame) when it loads, else tiny (~250 ms)
camera_process: true      # render in a child process, in parallel with the physics
camera_latency: 0.1       # s of sim time: a frame is published exactly this long after it was taken (the renderer is waited for)
laser_noise_stddev: 0.01  # m, Gaussian, as the original model's laser
wheel_max_torque: 0.5     # N m per wheel motor
max_wheel_speed: 30.0     # rad/s: commands beyond this are refused as absurd
wheel_slip_stddev: 0.0    # relative encoder error, white, redrawn every 0.1 s
wheel_slip_bias_stddev: 0.0  # relative encoder error, constant per wheel (a wrong wheel radius)
seed: 0
publish_world_frame: true # static tf world -> map (identity: the map is anchored at the world origin)
# frames of the messages and the static tf world -> map
world_frame: world
map_frame: map
laser_frame: laser
camera_frame: camera_optical
base_frame: base_link
# lockstep (docs/interfaces.md): ~sync_topics and ~startup_subscribers come from the launch files
sync_max_lag: 0.02        # s: how far a plain header-stamped ~sync_topics entry may lag the simulation
sync_timeout: 5.0         # wall s without an answer while waited for: the node is reported gone
startup_timeout: 60.0     # wall s to wait at t = 0 for the answer publishers and input subscribers
startup_grace: 5.0        # wall s more for the optional entries once the others are there
command_latency: 0.0       # s: a stamped wheel_speeds command applies this long after its odometry stamp (0: at the next step)
