# A dining room 6 x 6 m with three tables (boxes) and six chairs (cylinders), entered by a 1.0 m doorway from the start room.
# Written by test/worlds/generate.py (edit that, run it again).
name: cluttered
bounds: [-0.5, -0.5, 9.5, 6.5]
start: {x: 1.5, y: 1.0, yaw: 0.0}
wall_thickness: 0.1
wall_height: 1.0
walls:
- segment: [0, 0, 9, 0]
- segment: [0, 6, 9, 6]
- segment: [0, 0, 0, 6]
- segment: [9, 0, 9, 6]
- segment: [3.0, 0, 3.0, 2.5]
- segment: [3.0, 3.5, 3.0, 6]
obstacles:
- name: table_0
  type: box
  centre: [5.0, 1.6]
  size: [1.2, 0.8, 0.75]
- name: chair_0_0
  type: cylinder
  centre: [4.1, 1.6]
  radius: 0.22
  height: 0.45
- name: chair_0_1
  type: cylinder
  centre: [5.9, 1.6]
  radius: 0.22
  height: 0.45
- name: table_1
  type: box
  centre: [5.0, 4.4]
  size: [1.2, 0.8, 0.75]
- name: chair_1_0
  type: cylinder
  centre: [4.1, 4.4]
  radius: 0.22
  height: 0.45
- name: chair_1_1
  type: cylinder
  centre: [5.9, 4.4]
  radius: 0.22
  height: 0.45
- name: table_2
  type: box
  centre: [7.6, 3.0]
  size: [1.2, 0.8, 0.75]
- name: chair_2_0
  type: cylinder
  centre: [6.7, 3.0]
  radius: 0.22
  height: 0.45
- name: chair_2_1
  type: cylinder
  centre: [8.5, 3.0]
  radius: 0.22
  height: 0.45
rooms:
- name: start_room
  reference: [1.5, 3.0]
  bounds: [0, 0, 3, 6]
- name: dining
  reference: [6.3, 3.0]
  bounds: [3, 0, 9, 6]
markers:
- id: id1
  position: [8.95, 5.2]
  height: 0.3
  size: 0.16
  facing: 3.1415927
mission:
  rooms: [dining]
  wanted_marker: id1
