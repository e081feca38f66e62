#!/usr/bin/env bash
# The main job: the whole mission headless, to the end, then its summary.
#   run_mission.sh [roslaunch args, e.g. wanted_marker:=id2 rviz:=true]
# Uses its own ROS master (port $ROS_PORT, default 11411) so it never disturbs another.
set -uo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
port="${ROS_PORT:-11411}"
export ROS_MASTER_URI="http://localhost:${port}"
log="$ROS_HOME/mission_launch.log"
mkdir -p "$ROS_HOME"
roscore -p "$port" > /dev/null 2>&1 &
core=$!
launch=""
cleanup() {
  [ -n "$launch" ] && kill -INT "$launch" 2>/dev/null && wait "$launch" 2>/dev/null
  kill -INT "$core" 2>/dev/null; wait "$core" 2>/dev/null
}
trap cleanup EXIT
for _ in $(seq 50); do rosparam list > /dev/null 2>&1 && break; sleep 0.2; done
echo "mission: roslaunch progetto_esame mission.launch $* (log: $log)"
roslaunch progetto_esame mission.launch "$@" > "$log" 2>&1 &
launch=$!
/usr/bin/python3 "$root/tools/mission_summary.py"
rc=$?
wait "$launch" 2>/dev/null
launch=""
[ $rc -ne 0 ] && { echo "mission: the planner did not finish; the end of its log:"; grep -E "planner|ERROR|FATAL" "$log" | tail -20; }
exit $rc
