# The mission on reference_in_furniture for the planner: rooms, bounds, start, room order, wanted marker (no walls, obstacles, doors or markers).
# Written by test/worlds/generate.py (edit that, run it again).
name: reference_in_furniture
bounds: [-0.5, -0.5, 9.5, 6.5]
start: {x: 1.5, y: 3.0, yaw: 0.0}
rooms:
- name: start_room
  reference: [1.5, 3.0]
  bounds: [0, 0, 3.5, 6]
- name: meeting
  reference: [6.5, 3.0]
  bounds: [3.5, 0, 9, 6]
order: [meeting]
wanted_marker: id1
