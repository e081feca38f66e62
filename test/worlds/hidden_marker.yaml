# The marker on the east wall is behind a crate (higher than the marker) as seen from the reference point and from most of the room, and a shelf hides it from the west: it can be read only from the room's south-east part.
# Written by test/worlds/generate.py (edit that, run it again).
name: hidden_marker
bounds: [-0.5, -0.5, 10.5, 6.5]
start: {x: 1.5, y: 3.0, yaw: 0.0}
wall_thickness: 0.1
wall_height: 1.0
walls:
- segment: [0, 0, 10, 0]
- segment: [0, 6, 10, 6]
- segment: [0, 0, 0, 6]
- segment: [10, 0, 10, 6]
- segment: [4.0, 0, 4.0, 2.5]
- segment: [4.0, 3.5, 4.0, 6]
obstacles:
- name: crate
  type: box
  centre: [9.2, 1.7]
  size: [0.4, 1.0, 0.6]
- name: shelf
  type: box
  centre: [7.0, 1.6]
  size: [0.4, 2.4, 1.2]
rooms:
- name: start_room
  reference: [1.5, 3.0]
  bounds: [0, 0, 4, 6]
- name: store
  reference: [6.0, 4.5]
  bounds: [4, 0, 10, 6]
markers:
- id: id1
  position: [9.95, 0.8]
  height: 0.3
  size: 0.16
  facing: 3.1415927
mission:
  rooms: [store]
  wanted_marker: id1
