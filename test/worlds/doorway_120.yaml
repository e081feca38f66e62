# Two rooms 4 x 5 m joined by one doorway 1.2 m wide (between the wall ends) at y = 2.5; the robot starts in the west room's corner, so the straight pull to the east room's reference point meets the wall. The marker, on the east room's north wall, is too far and too oblique to be read from the doorway.
# Written by test/worlds/generate.py (edit that, run it again).
name: doorway_120
bounds: [-0.5, -0.5, 8.5, 5.5]
start: {x: 1.2, y: 4.0, yaw: 0.0}
wall_thickness: 0.1
wall_height: 1.0
walls:
- segment: [0, 0, 8, 0]
- segment: [0, 5, 8, 5]
- segment: [0, 0, 0, 5]
- segment: [8, 0, 8, 5]
- segment: [4.0, 0, 4.0, 1.9]
- segment: [4.0, 3.1, 4.0, 5]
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
