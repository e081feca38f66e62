# Source me: puts the system Python first (the nodes' `#!/usr/bin/env python3` must
# find rospy) and sources the project's catkin workspace in .ws/.
_pe_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export PATH="/usr/bin:/bin:${PATH}"
unset PYTHONPATH PYTHONHOME
if [ -f "${_pe_root}/.ws/devel/setup.bash" ]; then
  # shellcheck disable=SC1091
  source "${_pe_root}/.ws/devel/setup.bash"
else
  echo "env.sh: no workspace yet, run 'make build'" >&2
fi
export ROS_HOME="${ROS_HOME:-${_pe_root}/.ws/ros_home}"
unset _pe_root
