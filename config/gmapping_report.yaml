# slam_gmapping parameters for real data: the report's values (section "Gmapping
# node") WITHOUT this port's extensions, i.e. what C++ slam_gmapping runs with the
# report's set (the "p80" rows of ../shared/data/slam/README.md). config/gmapping.yaml
# is the same plus the extensions the simulator mission wants (docs/slam.md).
# Names and meanings are ROS's slam_gmapping's. Units: metres, radians, seconds.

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
# (the score is at most 1 per beam: with 180 beams to 6 m, fhw's log scores 61-138 and
#  43-47 % of its updates keep the motion model's draw; the offline back end leaves those
#  steps out, docs/slam.md session 24)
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

# the map: 5 cm cells, initially over the mission's 14 x 14 m world with a metre around it
# (slam_gmapping's default is +-100 m; the map grows past these if scans reach out)
delta: 0.05
xmin: -1.0
ymin: -1.0
xmax: 15.0
ymax: 15.0

# extensions: all off, as in C++ slam_gmapping (these are the node's defaults, written
# out so that this file reads as the whole set)
clear_no_return: false
icp_iterations: 0
odom_prior_xy: 0.0
odom_prior_theta: 0.0
free_cell_test: false
particle_free_space: false
# the climb's score against gmapping's exact closest mean hit point (off: the cell's
# cached field; docs/slam.md: level medians over seeds, fewer divergences, half the CPU)
exact_score: false
