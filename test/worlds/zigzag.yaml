# A hall (y 3-5) with three rooms south and three north of it, 1.0 m doorways; the mission lists them south-east, north-west, south-west, north-east, so every leg crosses the hall.
# Written by test/worlds/generate.py (edit that, run it again).
name: zigzag
bounds: [-0.5, -0.5, 12.5, 8.5]
start: {x: 6.0, y: 4.0, yaw: 0.0}
wall_thickness: 0.1
wall_height: 1.0
walls:
- segment: [0, 0, 12, 0]
- segment: [0, 8, 12, 8]
- segment: [0, 0, 0, 8]
- segment: [12, 0, 12, 8]
- segment: [0, 3.0, 1.5, 3.0]
- segment: [2.5, 3.0, 5.5, 3.0]
- segment: [6.5, 3.0, 9.5, 3.0]
- segment: [10.5, 3.0, 12, 3.0]
- segment: [0, 5.0, 1.5, 5.0]
- segment: [2.5, 5.0, 5.5, 5.0]
- segment: [6.5, 5.0, 9.5, 5.0]
- segment: [10.5, 5.0, 12, 5.0]
- segment: [4, 0, 4, 3]
- segment: [8, 0, 8, 3]
- segment: [4, 5, 4, 8]
- segment: [8, 5, 8, 8]
obstacles: []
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
markers:
- id: id4
  position: [11.95, 0.8]
  height: 0.3
  size: 0.16
  facing: 3.1415927
- id: id3
  position: [0.05, 7.2]
  height: 0.3
  size: 0.16
  facing: 0.0
- id: id2
  position: [0.05, 0.8]
  height: 0.3
  size: 0.16
  facing: 0.0
- id: id1
  position: [11.95, 7.2]
  height: 0.3
  size: 0.16
  facing: 3.1415927
mission:
  rooms: [south_e, north_w, south_w, north_e]
  wanted_marker: id1
