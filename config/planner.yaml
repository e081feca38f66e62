# planner node: potential field, local-minimum escape, exploration routine.
# Defaults are the report's numbers (section "Planner Node" and "Exploration routine");
# the rest are this project's choices, explained in progetto_esame.planning.potential_field
# and progetto_esame.planning.exploration.

# attractive force: k_a e/|e| when |e| > attractive_switch, k_a e otherwise
k_a: 20.0
attractive_switch: 1.0     # m
# repulsive force: sum_i k_r/eta_i^2 (1/eta_i - 1/eta_0)^(gamma-1), away from obstacle i
k_r: 4.0
eta_0: 1.2                 # m: range of influence; runs of rays closer than this are obstacles
gamma: 2.0
max_run: 20                # rays: a longer run is split in two (the corner fix)
corner_prominence: 0.05    # m: split a long run at a range peak this high (a corner), else mid-way

# driving to a goal
goal_tolerance: 0.15       # m
near_goal_radius: 0.6      # m: held this close by obstacles for near_goal_window s = arrived
near_goal_window: 5.0      # s
align_angle: 1.75          # rad: a target further off the heading is faced on the spot first
align_done: 0.3            # rad
spin_acc: 1.0              # rad/s^2: theta_acc of every turn on the spot

# local minima: no stuck_progress m closer in stuck_window s = stuck; then up to
# escape_goals random goals along a free main direction (heading, left, back, right),
# each driven to for at most escape_time s (the report's 60 s), then the goal again
stuck_window: 20.0         # s
stuck_progress: 0.2        # m
escape_time: 60.0          # s
escape_goals: 2
escape_min_clearance: 1.5  # m: a main direction is free when its corridor is clear this far
escape_min_distance: 1.0   # m
escape_max_distance: 2.5   # m
escape_margin: 0.5         # m kept short of the obstacle along the chosen direction
escape_far_fraction: 1.0   # the goal distance is drawn in [f, 1] of the free room (1: as far as it goes)
escape_tolerance: 0.25     # m
escape_stuck_window: 20.0  # s
max_escapes: 6             # for one goal, then it is given up as unreachable
corridor_half_width: 0.25  # m: robot radius 0.165 + margin

# exploration routine: spin 360 at the reference point, then "step forward, spin 360"
# until an obstacle is closer than obstacle_distance ahead, then left/right at random
step: 1.0                  # m
obstacle_distance: 2.2     # m
spin_timeout: 60.0         # s (a 360 deg spin takes 23 s at 0.275 rad/s)
turn_tolerance: 0.03       # rad
step_timeout: 45.0         # s
# when a room is done (the report leaves it open): max_cycles forward-and-spin cycles,
# or max_turns turns in a row with no free direction, or time_budget s in the room,
# or a step that ends where the routine has already looked around (revisit_radius)
max_cycles: 6
max_turns: 4
revisit_radius: 0.5        # m: a step ending this close to a point already spun at ends the routine (0: off)
time_budget: 480.0         # s of sim time
room_margin: 0.4           # m: the steps stay this far inside the room's bounds

# global planner on the SLAM map (planning/global_planner.py): Dijkstra on the grid
# pooled to plan_resolution, occupied cells inflated by the URDF's radius + margin
# (robot_radius is read from the URDF), unknown cells passable at unknown_cost
plan_resolution: 0.1       # m
margin: 0.08               # m: lethal closer than 0.165 + 0.08 m to an occupied cell
clearance_soft: 0.7        # m: cells closer than this to obstacles cost more (paths keep to the middle)
clearance_weight: 4.0
unknown_cost: 2.0
lookahead: 0.8             # m along the path: the potential field's attractive goal
eta_min: 0.3               # m: eta_0 shrinks to the path's clearance ahead, not below this
max_replans: 2             # stuck: replans with the path's next stretch blocked, then escapes
blocked_radius: 0.25       # m
blocked_time: 90.0         # s
# frontier exploration after the routine (planning/exploration.FrontierExplorer)
frontier_min_size: 3       # cells of 0.1 m
frontier_timeout: 120.0    # s per frontier
frontier_budget: 600.0     # s per room
frontier_spin: true        # 360 deg spin at each frontier, for the camera
# then the room's surfaces the camera has not looked at (planning/coverage.py): the
# laser maps 4 m all round, the camera reads a marker only in front and nearer
view_goals: true
view_range: 2.5            # m: a surface this near in the camera's view counts as looked at
camera_half_fov: 0.6       # rad (the camera's HFOV is 1.39 rad)

seed: 0                    # random choices (escape goals, left/right): same seed, same run
input_wait: 5.0           # wall s a scan waits for a stamped input (the SLAM's scan state, /map, a QR verdict: slam_latency, qr_latency set by mission.launch) before one warning
