# A corridor 14 m long, 1.6 m wide, along the south; three rooms north of it with 1.0 m doorways; the wanted marker is in the farthest room.
# Written by test/worlds/generate.py (edit that, run it again).
name: corridor
bounds: [-0.5, -0.5, 14.5, 5.5]
start: {x: 1.0, y: 0.8, yaw: 0.0}
wall_thickness: 0.1
wall_height: 1.0
walls:
- segment: [0, 0, 14, 0]
- segment: [0, 5, 14, 5]
- segment: [0, 0, 0, 5]
- segment: [14, 0, 14, 5]
- segment: [0, 1.6, 1.8, 1.6]
- segment: [2.8, 1.6, 6.5, 1.6]
- segment: [7.5, 1.6, 11.2, 1.6]
- segment: [12.2, 1.6, 14, 1.6]
- segment: [4.65, 1.6, 4.65, 5]
- segment: [9.35, 1.6, 9.35, 5]
obstacles: []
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
markers:
- id: id3
  position: [0.05, 4.2]
  height: 0.3
  size: 0.16
  facing: 0.0
- id: id2
  position: [9.3, 4.3]
  height: 0.3
  size: 0.16
  facing: 3.1415927
- id: id1
  position: [13.95, 4.2]
  height: 0.3
  size: 0.16
  facing: 3.1415927
mission:
  rooms: [room_a, room_b, room_c]
  wanted_marker: id1
