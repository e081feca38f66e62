# The mission on corridor for the planner: rooms, bounds, start, room order, wanted marker (no walls, obstacles, doors or markers).
# Written by test/worlds/generate.py (edit that, run it again).
name: corridor
bounds: [-0.5, -0.5, 14.5, 5.5]
start: {x: 1.0, y: 0.8, yaw: 0.0}
rooms:
- name: room_a
  reference: [2.3, 3.3]
  bounds: [0, 1.6, 4.65, 5]
- name: room_b
  reference: [7.0, 3.3]
  bounds: [4.65, 1.6, 9.35, 5]
- name: room_c
  reference: [11.7, 3.3]
  bounds: [9.35, 1.6, 14, 5]
order: [room_a, room_b, room_c]
wanted_marker: id1
