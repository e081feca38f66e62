#!/usr/bin/env bash
# The main job. For now: the simulator headless with a short scripted drive that
# prints where the robot went (the full mission replaces it when it lands).
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
export ROS_MASTER_URI="http://localhost:${ROS_PORT:-11411}"
roscore -p "${ROS_PORT:-11411}" > /dev/null 2>&1 &
core=$!
trap 'kill $launch $core 2>/dev/null; wait 2>/dev/null' EXIT
sleep 3
roslaunch progetto_esame sim.launch profile:=fast real_time_factor:=1 "$@" > "$ROS_HOME/run_sim.log" 2>&1 &
launch=$!
/usr/bin/python3 "$root/tools/scripted_drive.py"
