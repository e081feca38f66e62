# A narrow dead-end room (1.5 m wide, 4 m deep, 0.9 m doorway) with no marker is listed first; the wanted marker is in the other room.
# Written by test/worlds/generate.py (edit that, run it again).
name: dead_end
bounds: [-0.5, -0.5, 10.5, 6.5]
start: {x: 1.0, y: 1.0, yaw: 0.0}
wall_thickness: 0.1
wall_height: 1.0
walls:
- segment: [0, 0, 10, 0]
- segment: [0, 6, 10, 6]
- segment: [0, 0, 0, 6]
- segment: [10, 0, 10, 6]
- segment: [0, 2.0, 0.7, 2.0]
- segment: [1.7, 2.0, 6.55, 2.0]
- segment: [7.45, 2.0, 10, 2.0]
- segment: [6.25, 2, 6.25, 6]
- segment: [7.75, 2, 7.75, 6]
obstacles: []
rooms:
- name: dead_end
  reference: [7.0, 4.0]
  bounds: [6.25, 2, 7.75, 6]
- name: office
  reference: [3.0, 4.0]
  bounds: [0, 2, 6.25, 6]
markers:
- id: id1
  position: [0.05, 5.0]
  height: 0.3
  size: 0.16
  facing: 0.0
mission:
  rooms: [dead_end, office]
  wanted_marker: id1
