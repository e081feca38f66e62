#!/usr/bin/env bash
# Builds the catkin workspace .ws/ with this repository linked as its only package.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
export PATH="/usr/bin:/bin:${PATH}"
unset PYTHONPATH PYTHONHOME
# The workspace's package folder mirrors the repository with one link per top-level
# entry, leaving out .ws itself: a link to the whole repository would put the
# workspace inside its own package, and rosrun would find every executable twice.
pkg="$root/.ws/src/progetto_esame"
mkdir -p "$root/.ws/src"
[ -L "$pkg" ] && rm "$pkg"
mkdir -p "$pkg"
for entry in "$root"/*; do
  ln -sfn "$entry" "$pkg/$(basename "$entry")"
done
for link in "$pkg"/*; do
  [ -L "$link" ] && [ ! -e "$link" ] && rm "$link"
done
cd "$root/.ws"
catkin_make -DPYTHON_EXECUTABLE=/usr/bin/python3 -DCATKIN_ENABLE_TESTING=ON > build.log 2>&1 \
  || { tail -40 build.log; echo "build: catkin_make failed, see .ws/build.log"; exit 1; }
echo "build: workspace ready in .ws (source scripts/env.sh or .ws/devel/setup.bash)"
