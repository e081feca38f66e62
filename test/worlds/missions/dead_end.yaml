# The mission on dead_end for the planner: rooms, bounds, start, room order, wanted marker (no walls, obstacles, doors or markers).
# Written by test/worlds/generate.py (edit that, run it again).
name: dead_end
bounds: [-0.5, -0.5, 10.5, 6.5]
start: {x: 1.0, y: 1.0, yaw: 0.0}
rooms:
- name: dead_end
  reference: [7.0, 4.0]
  bounds: [6.25, 2, 7.75, 6]
- name: office
  reference: [3.0, 4.0]
  bounds: [0, 2, 6.25, 6]
order: [dead_end, office]
wanted_marker: id1
