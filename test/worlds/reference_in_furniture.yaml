# The meeting room's reference point (6.5, 3.0) is inside its table: the robot explores from the nearest free place instead.
# Written by test/worlds/generate.py (edit that, run it again).
name: reference_in_furniture
bounds: [-0.5, -0.5, 9.5, 6.5]
start: {x: 1.5, y: 3.0, yaw: 0.0}
wall_thickness: 0.1
wall_height: 1.0
walls:
- segment: [0, 0, 9, 0]
- segment: [0, 6, 9, 6]
- segment: [0, 0, 0, 6]
- segment: [9, 0, 9, 6]
- segment: [3.5, 0, 3.5, 1.0]
- segment: [3.5, 2.0, 3.5, 6]
obstacles:
- name: meeting_table
  type: box
  centre: [6.5, 3.0]
  size: [2.0, 1.0, 0.75]
rooms:
- name: start_room
  reference: [1.5, 3.0]
  bounds: [0, 0, 3.5, 6]
- name: meeting
  reference: [6.5, 3.0]
  bounds: [3.5, 0, 9, 6]
markers:
- id: id1
  position: [8.95, 5.0]
  height: 0.3
  size: 0.16
  facing: 3.1415927
mission:
  rooms: [meeting]
  wanted_marker: id1
