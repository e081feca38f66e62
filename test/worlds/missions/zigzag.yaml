# The mission on zigzag for the planner: rooms, bounds, start, room order, wanted marker (no walls, obstacles, doors or markers).
# Written by test/worlds/generate.py (edit that, run it again).
name: zigzag
bounds: [-0.5, -0.5, 12.5, 8.5]
start: {x: 6.0, y: 4.0, yaw: 0.0}
rooms:
- name: south_w
  reference: [2.0, 1.5]
  bounds: [0, 0, 4, 3]
- name: south_e
  reference: [10.0, 1.5]
  bounds: [8, 0, 12, 3]
- name: north_w
  reference: [2.0, 6.5]
  bounds: [0, 5, 4, 8]
- name: north_e
  reference: [10.0, 6.5]
  bounds: [8, 5, 12, 8]
order: [south_e, north_w, south_w, north_e]
wanted_marker: id1
