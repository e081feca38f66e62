#!/usr/bin/env bash
# Builds the catkin workspace .ws/ with this repository linked as its only package.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
export PATH="/usr/bin:/bin:${PATH}"
unset PYTHONPATH PYTHONHOME
mkdir -p "$root/.ws/src"
[ -L "$root/.ws/src/progetto_esame" ] || ln -sfn ../.. "$root/.ws/src/progetto_esame"
cd "$root/.ws"
catkin_make -DPYTHON_EXECUTABLE=/usr/bin/python3 -DCATKIN_ENABLE_TESTING=ON > build.log 2>&1 \
  || { tail -40 build.log; echo "build: catkin_make failed, see .ws/build.log"; exit 1; }
echo "build: workspace ready in .ws (source scripts/env.sh or .ws/devel/setup.bash)"
