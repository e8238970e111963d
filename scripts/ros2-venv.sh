#!/usr/bin/env bash
# Creates the virtual environment the ROS 2 checks run in (gitignored): the nav_gym package
# (our simulator, built from crates/python), Eclipse Cyclone DDS's Python binding (the DDS under
# ROS 2's rmw_cyclonedds) and the MCAP reader with its ROS 2 decoder, all from PyPI.
# Usage: scripts/ros2-venv.sh [folder, default .venv-ros2]
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${1:-.venv-ros2}
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/pip" install -q --disable-pip-version-check "./crates/python[test]" cyclonedds mcap mcap-ros2-support
"$venv/bin/python" -c "import cyclonedds, nav_gym, mcap_ros2; print('cyclonedds, nav_gym and mcap_ros2 import')"
