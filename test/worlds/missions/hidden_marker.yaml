# The mission on hidden_marker for the planner: rooms, bounds, start, room order, wanted marker (no walls, obstacles, doors or markers).
# Written by test/worlds/generate.py (edit that, run it again).
name: hidden_marker
bounds: [-0.5, -0.5, 10.5, 6.5]
start: {x: 1.5, y: 3.0, yaw: 0.0}
rooms:
- name: start_room
  reference: [1.5, 3.0]
  bounds: [0, 0, 4, 6]
- name: store
  reference: [6.0, 4.5]
  bounds: [4, 0, 10, 6]
order: [store]
wanted_marker: id1
