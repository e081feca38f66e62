#!/usr/bin/env bash
# Installs what progetto_esame needs on Debian 12, only what is missing: Debian's
# ROS 1 packages by name (no rosdep: it needs the network) and pybullet from PyPI
# into the system Python. Safe to run again: it does nothing when all is there.
set -euo pipefail

DEB_PACKAGES=(
  ros-core-dev catkin ros-message-generation
  python3-rospy python3-rostest python3-rosbag python3-tf2-ros python3-tf2-geometry-msgs
  python3-std-msgs python3-geometry-msgs python3-nav-msgs python3-sensor-msgs
  python3-visualization-msgs python3-cv-bridge ros-robot-state-publisher
  python3-opencv python3-pyzbar python3-qrcode python3-numpy python3-scipy python3-yaml
  python3-matplotlib python3-pytest python3-pytest-xdist python3-pip python3-numba
  libegl1 libgl1-mesa-dri rviz xvfb imagemagick
)

missing=()
for p in "${DEB_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -q
  $SUDO apt-get install -y -q "${missing[@]}"
fi

# PyPI packages for the system Python (not in Debian 12): name, version, import name
PIP_PACKAGES=(
  "pybullet==3.2.7 pybullet"      # the simulator
  "ruff==0.17.7 ruff"             # the linter make test runs first
  "zxing-cpp==3.1.1 zxingcpp"     # the QR detector's first stage (Debian's 1.4 reads fewer)
)
for entry in "${PIP_PACKAGES[@]}"; do
  read -r spec module <<< "$entry"
  if ! /usr/bin/python3 -c "import $module" 2>/dev/null; then
    echo "setup: installing $spec from PyPI into the system Python"
    SUDO=""
    [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    $SUDO /usr/bin/python3 -m pip install -q --break-system-packages "$spec"
  fi
done
echo "setup: all dependencies present"
