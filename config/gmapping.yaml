# slam_gmapping parameters: the report's values (section "Gmapping node"), the rest
# slam_gmapping's defaults written out. Names and meanings are ROS's slam_gmapping's.
# Units: metres, radians, seconds.

# frames (docs/interfaces.md): the particles start at the first odometry pose, and
# odom starts at the world's start pose, so map = world
base_frame: base_link
odom_frame: odom
map_frame: map

# the report's changes
particles: 80                 # default 30
# odometry noise as C++ gmapping's motionmodel.cpp uses the names (docs/slam.md):
srr: 0.01                     # 0.1: translation error from translation (m/m)
srt: 0.02                     # 0.2: rotation error from translation (rad/m)
str: 0.01                     # 0.1: translation error from rotation (m/rad)
stt: 0.02                     # 0.2: rotation error from rotation (rad/rad)
linearUpdate: 0.5             # 1.0: integrate a scan after this much travel (m)
angularUpdate: 0.436          # 0.5: ... or this much rotation (rad)
minimumScore: 100             # 0: below this match score the odometry pose is kept
maxUrange: 6.0                # 80: beams used up to this range (the laser stops at 4 m)
maxRange: 8.0
map_update_interval: 1.0      # 5.0 (the report's "0.5 -> 1"): /map at most every s
transform_publish_period: 0.1 # 0.05: map -> odom every s

# slam_gmapping's defaults
temporalUpdate: -1.0          # s; < 0: never integrate on time alone
resampleThreshold: 0.5        # resample when Neff < 0.5 * particles
sigma: 0.05                   # scan matcher end-point kernel
kernelSize: 1
lstep: 0.05
astep: 0.05
iterations: 5
lsigma: 0.075
ogain: 3.0
lskip: 0
occ_thresh: 0.25
throttle_scans: 1

# the map: 5 cm cells over the 14 x 14 m world with a metre around it
# (slam_gmapping's default is +-100 m; the map grows past these if scans reach out)
delta: 0.05
xmin: -1.0
ymin: -1.0
xmax: 15.0
ymax: 15.0

# extensions (not slam_gmapping's; they default off, the mission turns them on):
# beams with no return (inf) clear free space up to the laser's range (ROS's node
# drops them; the original project's maps never cleared free space)
clear_no_return: true
# least-squares steps that settle each matched pose after gmapping's hill climbing
# (its score is flat at the cm scale; with the 4 m laser the climb alone drifts
# ~0.1 m over the start room -> room 3 drive, bench/bench_slam.py); 0: gmapping's
# climb alone. The residuals count in full along the surface normal (from the scan's
# neighbouring end points) and at 0.3 along the surface (gmapping/matcher.py): the
# bench drives end 0.026 m (clean) and 0.048 m (slip) off instead of 0.055 and 0.071.
# 10 steps (3 left the pose 6-7 cm off over a room's exploration: precision 0.84-0.88
# on a recorded 6-minute run, 1.00 with 10 and the odometry prior below)
# an odometry prior in those steps (the motion term of the improved proposal): the
# pose the odometry predicts holds the position where the walls leave it free
# (along a corridor); no heading part, which fights the walls when the encoders drift.
# 0.005 m is the report's motion model for one 0.5 m update (srr 0.01 m/m); a whole
# recorded mission replayed with 8 seeds drew maps of precision 0.91 on average
# (worst 0.84), with 0.02 m 0.82 (worst 0.66): a loose prior lets the matcher's
# cell-scale wander add up over a mission without loop closure
icp_iterations: 10
odom_prior_xy: 0.005          # m: std of the odometry's predicted position (0: none)
odom_prior_theta: 0.0         # rad (0: none)
# the likelihood's free-cell test (matcher.py): a beam whose matched wall point has an
# occupied cell in front of it counts as a miss. On the simulator's exact walls it keeps
# the best particle from switching to one a few cm off (mission_id1's saved map:
# precision 0.868 without it, docs/slam.md); on real data it is harmful (two-cell walls)
free_cell_test: true
# the particles' maps count free-space visits and /map is the best particle's own
# map (this port's former way; gmapping's particle maps hold end points only and
# its /map is ray-cast from the best trajectory, the default): kept for the mission,
# whose figures (docs/slam.md) were measured so
particle_free_space: true
# the climb's score against gmapping's exact closest mean hit point (off: the cell's
# cached field; docs/slam.md: level medians over seeds, fewer divergences, half the CPU)
exact_score: false
