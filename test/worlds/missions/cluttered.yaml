# The mission on cluttered for the planner: rooms, bounds, start, room order, wanted marker (no walls, obstacles, doors or markers).
# Written by test/worlds/generate.py (edit that, run it again).
name: cluttered
bounds: [-0.5, -0.5, 9.5, 6.5]
start: {x: 1.5, y: 1.0, yaw: 0.0}
rooms:
- name: start_room
  reference: [1.5, 3.0]
  bounds: [0, 0, 3, 6]
- name: dining
  reference: [6.3, 3.0]
  bounds: [3, 0, 9, 6]
order: [dining]
wanted_marker: id1
