# A U open towards the start lies on the straight line to the goal room: the potential field's textbook local minimum.
# Written by test/worlds/generate.py (edit that, run it again).
name: u_trap
bounds: [-0.5, -0.5, 9.5, 6.5]
start: {x: 1.2, y: 3.0, yaw: 0.0}
wall_thickness: 0.1
wall_height: 1.0
walls:
- segment: [0, 0, 9, 0]
- segment: [0, 6, 9, 6]
- segment: [0, 0, 0, 6]
- segment: [9, 0, 9, 6]
- segment: [4.5, 1.8, 4.5, 4.2]
- segment: [3.0, 1.8, 4.5, 1.8]
- segment: [3.0, 4.2, 4.5, 4.2]
- segment: [6.5, 0, 6.5, 4.5]
- segment: [6.5, 5.5, 6.5, 6]
obstacles: []
rooms:
- name: west_side
  reference: [1.2, 3.0]
  bounds: [0, 0, 6.5, 6]
- name: east_side
  reference: [7.7, 3.0]
  bounds: [6.5, 0, 9, 6]
markers:
- id: id1
  position: [8.95, 1.5]
  height: 0.3
  size: 0.16
  facing: 3.1415927
mission:
  rooms: [east_side]
  wanted_marker: id1
