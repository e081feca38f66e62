# slam_gmapping's word on one scan it answered (the lockstep: one per scan, integrated
# or skipped), published before its ~lockstep answer: the map -> odom it holds after
# that scan and which /map is current, so the planner uses them by the scan's stamp.
Header header        # stamp: the scan's; frame_id: the map frame
string child_frame_id  # the odometry frame
float64 x            # map -> odom translation (m)
float64 y
float64 yaw          # map -> odom rotation (rad)
time map_stamp       # header stamp of the newest /map published so far (0: none yet)
bool integrated      # the scan went into the filter
