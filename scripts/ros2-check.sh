#!/usr/bin/env bash
# The ROS 2 node against an independent ROS 2 stack (Eclipse Cyclone DDS from PyPI playing the
# robot, scripts/ros2_robot.py), inside a network namespace this script makes, so discovery and
# data stay on its own loopback. Checks, for the committed CNN-DQN and A*:
#   - lockstep: on warehouse and mall seeds, every command the node publishes equals what
#     `nav eval --commands` chose, and the episode ends the same way;
#   - timeout: when the scans stop, the node publishes zero velocity within its scan timeout;
#   - a scan the policy's lidar cannot be mapped from is answered with zero velocity, the
#     field named in the node's log;
#   - a crash: killed mid-episode and restarted, the node drives on to its goal (its goal file);
#   - bags: `nav render --mcap` and `nav eval --mcap` read back by PyPI's mcap reader and its
#     ROS 2 decoder, every message checked against the episode (scripts/ros2_bag_check.py).
# Usage: scripts/ros2-check.sh [venv, default .venv-ros2]  (made by scripts/ros2-venv.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
venv=${1:-.venv-ros2}
if [ "${NAV_ROS2_IN_NETNS:-}" != 1 ]; then
  if ! unshare -n true 2>/dev/null; then
    echo "ros2-check: cannot create a network namespace (needs root or user namespaces)" >&2
    exit 1
  fi
  exec env NAV_ROS2_IN_NETNS=1 unshare -n "$0" "$@"
fi
# Inside the namespace: only loopback, with multicast routed on it (SPDP discovery).
ip link set lo up
ip link set lo multicast on
ip route add 224.0.0.0/4 dev lo
export CYCLONEDDS_URI='<CycloneDDS><Domain><General><Interfaces><NetworkInterface name="lo" multicast="true"/></Interfaces></General></Domain></CycloneDDS>'
export ROS_DOMAIN_ID=0
export ROS_DISTRO=jazzy
nav=target/release/nav
py="$venv/bin/python"
tmp="$(mktemp -d)"
node_pid=""
cleanup() {
  if [ -n "$node_pid" ]; then kill "$node_pid" 2>/dev/null || true; wait "$node_pid" 2>/dev/null || true; fi
  rm -rf "$tmp"
}
trap cleanup EXIT

# One case: METHOD FAMILY SEEDS... (lockstep against nav eval on the test split's first seeds).
lockstep() {
  local method=$1 family=$2 n=$3
  local policy=()
  [ "$method" = dqn ] && policy=(--policy policies/cnn-dqn.safetensors)
  local out="$tmp/eval-$method-$family"
  "$nav" -q eval --method "$method" "${policy[@]}" --scenarios "$family" -n "$n" --threads 1 --commands --out "$out" >/dev/null
  local seeds=()
  for s in $(tail -n +2 "$out/episodes.csv" | cut -d, -f1); do seeds+=(--seed "$s"); done
  "$nav" -q ros2 --method "$method" "${policy[@]}" --stamped --use-sim-time --max-seconds 600 &
  node_pid=$!
  "$py" scripts/ros2_robot.py lockstep --scenarios "$family" "${seeds[@]}" \
    --commands "$out/commands.csv" --episodes "$out/episodes.csv"
  kill -INT "$node_pid"; wait "$node_pid"; node_pid=""
}

echo "== lockstep: the CNN-DQN, warehouse"
lockstep dqn warehouse 3
echo "== lockstep: the CNN-DQN, mall"
lockstep dqn mall 2
echo "== lockstep: A*, warehouse"
lockstep astar warehouse 2
echo "== lockstep: A*, mall"
lockstep astar mall 1

echo "== timeout: scans stop"
"$nav" -q ros2 --policy policies/cnn-dqn.safetensors --stamped --use-sim-time --scan-timeout 0.5 --max-seconds 120 &
node_pid=$!
"$py" scripts/ros2_robot.py timeout --scenarios warehouse --seed 400 --scan-timeout 0.5
kill -INT "$node_pid"; wait "$node_pid"; node_pid=""
echo "== a scan of another geometry that cannot be mapped"
"$nav" -q ros2 --policy policies/cnn-dqn.safetensors --stamped --use-sim-time --max-seconds 120 2>"$tmp/node.log" &
node_pid=$!
"$py" scripts/ros2_robot.py badscan --scenarios warehouse --seed 400
kill -INT "$node_pid"; wait "$node_pid"; node_pid=""
grep -q "LaserScan.angle_increment" "$tmp/node.log" || { cat "$tmp/node.log"; echo "the node's log does not name LaserScan.angle_increment" >&2; exit 1; }
grep "LaserScan.angle_increment" "$tmp/node.log" | head -1

echo "== a crash: the node is killed mid-episode and restarted; it drives on to its goal"
"$py" scripts/ros2_robot.py restart --scenarios warehouse --seed 401 \
  --node "$nav -q ros2 --policy policies/cnn-dqn.safetensors --stamped --use-sim-time --goal-file $tmp/goal --max-seconds 300"

echo "== bags: nav render --mcap and nav eval --mcap, read back by an outside reader"
"$nav" -q render --policy policies/cnn-dqn.safetensors --seed 400 --out "$tmp/r.svg" --mcap "$tmp/r.mcap" >/dev/null
"$py" scripts/ros2_bag_check.py "$tmp/r.mcap" --scenarios warehouse --seed 400
"$nav" -q eval --method astar --scenarios mall -n 1 --threads 1 --mcap "$tmp/bags" --out "$tmp/eval-bags" >/dev/null
"$py" scripts/ros2_bag_check.py "$tmp/bags/seed-0.mcap" --scenarios mall --seed 0
echo "ros2-check: all cases passed"
