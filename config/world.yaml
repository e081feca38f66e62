# The report's world ("building"): 14 x 14 m, a start room and three rooms to explore.
# Walls are taken wall by wall from the original project's worlds/building.world
# (0.1 m thick, 2 m high). All coordinates are world / map frame, metres and radians.
#
# Schema (progetto_esame.common.world.load_world checks it and names the file and the
# problem when something is wrong):
#   walls:     segment [x1, y1, x2, y2] (the wall's centre line), optional thickness, height
#   obstacles: box: centre [x, y], size [sx, sy, sz], optional yaw, z (height of its base)
#              cylinder: centre [x, y], radius, height, optional z
#   rooms:     name, reference [x, y] (where exploration starts), bounds [xmin, ymin, xmax, ymax],
#              optional doors [[x, y], ...]: the middle of each opening (accepted, not used:
#              the planner finds the openings on the SLAM map, docs/planning.md)
#   markers:   id (the QR text), position [x, y], height (of the centre), size (side of the
#              QR symbol), facing (yaw of the direction the printed side looks at)
name: building
bounds: [-0.5, -0.5, 14.5, 14.5]
start: {x: 5.5, y: 1.5, yaw: 1.5707963}
wall_thickness: 0.1
wall_height: 2.0

walls:
  - {name: outer_west,          segment: [0.0, 0.0, 0.0, 11.0]}
  - {name: outer_east,          segment: [14.0, 0.0, 14.0, 11.0]}
  - {name: outer_south,         segment: [0.0, 0.0, 14.0, 0.0]}
  - {name: north_west,          segment: [0.0, 11.0, 4.0, 11.0]}
  - {name: north_east,          segment: [10.0, 11.0, 14.0, 11.0]}
  - {name: room2_west,          segment: [4.0, 11.0, 4.0, 14.0]}
  - {name: room2_east,          segment: [10.0, 11.0, 10.0, 14.0]}
  - {name: room2_north,         segment: [4.0, 14.0, 10.0, 14.0]}
  - {name: room1_south,         segment: [0.0, 5.0, 4.0, 5.0]}
  - {name: room1_east_upper,    segment: [4.0, 9.0, 4.0, 11.0]}
  - {name: room1_east_lower,    segment: [4.0, 5.0, 4.0, 7.0]}
  - {name: room2_south_left,    segment: [4.0, 11.0, 6.0, 11.0]}
  - {name: room2_south_right,   segment: [8.0, 11.0, 10.0, 11.0]}
  - {name: room3_south,         segment: [10.0, 3.0, 14.0, 3.0]}
  - {name: room3_west_lower,    segment: [10.0, 2.0, 10.0, 4.0]}
  - {name: room3_west_upper,    segment: [10.0, 7.0, 10.0, 11.0]}
  - {name: start_room_north,    segment: [2.0, 3.0, 5.0, 3.0]}
  - {name: start_room_west,     segment: [2.0, 0.0, 2.0, 3.0]}
  - {name: start_room_east,     segment: [7.0, 0.0, 7.0, 3.0]}

obstacles:
  - {name: cardboard_box_1, type: box, centre: [5.5, 4.3], size: [0.5, 0.4, 0.3]}
  - {name: cardboard_box_2, type: box, centre: [7.5, 6.0], size: [0.5, 0.4, 0.3]}
  - {name: cardboard_box_3, type: box, centre: [8.0, 6.2], size: [0.5, 0.4, 0.3]}
  - {name: cardboard_box_4, type: box, centre: [7.5, 6.4], size: [0.5, 0.4, 0.3]}
  - {name: cardboard_box_5, type: box, centre: [7.62, 6.22], size: [0.5, 0.4, 0.3], z: 0.3}
  - {name: standing_person, type: box, centre: [7.0, 9.0], size: [0.5, 0.35, 1.8]}

rooms:
  - {name: start_room, reference: [5.5, 1.5],  bounds: [2.0, 0.0, 7.0, 3.0],   doors: [[6.0, 3.0]]}
  - {name: room1,      reference: [3.0, 8.0],  bounds: [0.0, 5.0, 4.0, 11.0],  doors: [[4.0, 8.0]]}
  - {name: room2,      reference: [7.0, 11.0], bounds: [4.0, 11.0, 10.0, 14.0], doors: [[7.0, 11.0]]}
  - {name: room3,      reference: [11.0, 6.0], bounds: [10.0, 3.0, 14.0, 11.0], doors: [[10.0, 5.5]]}

# id3 is at y = 3.7 as in the original code (the report says 4, which would hang it
# half over room 3's doorway). Each one faces into its room.
markers:
  - {id: id1, position: [0.05, 5.5],   height: 0.3, size: 0.16, facing: 0.0}
  - {id: id2, position: [9.9, 12.3],   height: 0.3, size: 0.16, facing: 3.1415927}
  - {id: id3, position: [10.05, 3.7],  height: 0.3, size: 0.16, facing: 0.0}
