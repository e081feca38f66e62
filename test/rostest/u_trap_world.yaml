# A small closed world with a U-shaped obstacle between the start and the goal:
# the potential field's textbook local minimum (used by the planner's tests).
# Robot starts at (1.5, 3.0) facing +x; the goal (6.5, 3.0) lies behind the U's
# bottom, so the attractive force pulls the robot into the U.
name: u_trap
bounds: [-0.2, -0.2, 8.2, 6.2]
start: {x: 1.5, y: 3.0, yaw: 0.0}
wall_thickness: 0.1
wall_height: 1.0
walls:
  - {name: south,    segment: [0.0, 0.0, 8.0, 0.0]}
  - {name: north,    segment: [0.0, 6.0, 8.0, 6.0]}
  - {name: west,     segment: [0.0, 0.0, 0.0, 6.0]}
  - {name: east,     segment: [8.0, 0.0, 8.0, 6.0]}
  - {name: u_bottom, segment: [4.0, 1.9, 4.0, 4.1]}
  - {name: u_south,  segment: [2.8, 1.9, 4.0, 1.9]}
  - {name: u_north,  segment: [2.8, 4.1, 4.0, 4.1]}
rooms:
  - {name: west_side, reference: [1.5, 3.0], bounds: [0.0, 0.0, 2.8, 6.0]}
  - {name: east_side, reference: [6.5, 3.0], bounds: [4.0, 0.0, 8.0, 6.0]}
markers: []
