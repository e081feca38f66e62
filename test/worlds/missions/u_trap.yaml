# The mission on u_trap for the planner: rooms, bounds, start, room order, wanted marker (no walls, obstacles, doors or markers).
# Written by test/worlds/generate.py (edit that, run it again).
name: u_trap
bounds: [-0.5, -0.5, 9.5, 6.5]
start: {x: 1.2, y: 3.0, yaw: 0.0}
rooms:
- name: west_side
  reference: [1.2, 3.0]
  bounds: [0, 0, 6.5, 6]
- name: east_side
  reference: [7.7, 3.0]
  bounds: [6.5, 0, 9, 6]
order: [east_side]
wanted_marker: id1
