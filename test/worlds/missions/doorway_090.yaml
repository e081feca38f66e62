# The mission on doorway_090 for the planner: rooms, bounds, start, room order, wanted marker (no walls, obstacles, doors or markers).
# Written by test/worlds/generate.py (edit that, run it again).
name: doorway_090
bounds: [-0.5, -0.5, 8.5, 5.5]
start: {x: 1.2, y: 4.0, yaw: 0.0}
rooms:
- name: west
  reference: [2.0, 2.5]
  bounds: [0, 0, 4, 5]
- name: east
  reference: [6.0, 2.5]
  bounds: [4, 0, 8, 5]
order: [east]
wanted_marker: id1
