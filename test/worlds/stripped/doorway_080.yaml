# doorway_080 without its walls and obstacles (for the planner only).
# Written by test/worlds/generate.py (edit that, run it again).
name: doorway_080
bounds: [-0.5, -0.5, 8.5, 5.5]
start: {x: 1.2, y: 4.0, yaw: 0.0}
wall_thickness: 0.1
wall_height: 1.0
walls: []
obstacles: []
rooms:
- name: west
  reference: [2.0, 2.5]
  bounds: [0, 0, 4, 5]
- name: east
  reference: [6.0, 2.5]
  bounds: [4, 0, 8, 5]
markers:
- id: id1
  position: [7.6, 4.95]
  height: 0.3
  size: 0.16
  facing: -1.5707963
mission:
  rooms: [east]
  wanted_marker: id1
