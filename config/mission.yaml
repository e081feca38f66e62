# The mission (planner node): rooms to explore in order, the marker wanted, where
# the map goes. The report's run: room 3, room 2, room 1, looking for "id1".
rooms: [room3, room2, room1]
wanted_marker: id1
# folder for map.pgm + map.yaml; empty = the package's maps/ folder. If it cannot be
# written the map goes to ROS_HOME (~/.ros), then to the temp folder, and the log says so.
map_folder: ''
map_name: map
home_attempts: 3           # drives home (each with its escapes) before giving up
# the report: a marker that is not the wanted one is listed and the robot proceeds
# to the next room (false: every room is explored to its end)
next_room_on_marker: true
# after the report's routine, a room without its marker is explored on the SLAM map
# frontier by frontier (nearest reachable first) until none is reachable in its bounds
frontiers: true
