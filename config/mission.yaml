# The mission (planner node): rooms to explore in order, the marker wanted, where
# the map goes. The report's run: room 3, room 2, room 1, looking for "id1".
rooms: [room3, room2, room1]
wanted_marker: id1
# folder for map.pgm + map.yaml; empty = the package's maps/ folder. If it cannot be
# written the map goes to ROS_HOME (~/.ros), then to the temp folder, and the log says so.
map_folder: ''
map_name: map
goal_clearance: 0.25       # m: /x_f, /y_f closer than this to a known wall are refused
home_attempts: 3           # drives home (each with its escapes) before giving up
# the report: a marker that is not the wanted one is listed and the robot proceeds
# to the next room (false: every room is explored to its end)
next_room_on_marker: true
use_doors: true            # leave and enter rooms through the world file's rooms[].doors
via_tolerance: 0.4         # m: a door counts as passed this close
