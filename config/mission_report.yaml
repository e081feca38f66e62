# The report's mission as a mission file (planning/mission_file.py): what the planner
# is told about the default building (config/world.yaml) and nothing more: the
# mission's bounds, home, the rooms (name, reference point, bounds) and the order.
#   roslaunch progetto_esame mission.launch mission:=$(rospack find progetto_esame)/config/mission_report.yaml
# drives the report's run with the planner reading no world file (the simulator
# still runs config/world.yaml). test_planner_mission_file.py holds it to the world
# file's rooms and to config/mission.yaml's order and wanted marker.
name: building
bounds: [-0.5, -0.5, 14.5, 14.5]          # m: xmin, ymin, xmax, ymax
start: {x: 5.5, y: 1.5, yaw: 1.5707963}   # m, m, rad
rooms:
  - {name: start_room, reference: [5.5, 1.5],  bounds: [2.0, 0.0, 7.0, 3.0]}
  - {name: room1,      reference: [3.0, 8.0],  bounds: [0.0, 5.0, 4.0, 11.0]}
  - {name: room2,      reference: [7.0, 11.0], bounds: [4.0, 11.0, 10.0, 14.0]}
  - {name: room3,      reference: [11.0, 6.0], bounds: [10.0, 3.0, 14.0, 11.0]}
order: [room3, room2, room1]
wanted_marker: id1
