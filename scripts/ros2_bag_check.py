"""Reads a bag written by `nav render --mcap` or `nav eval --mcap` with an independent reader
(PyPI `mcap` and its ROS 2 decoder, which parse the bag's own `.msg` schemas) and checks every
message against the episode: the simulator (nav_gym) is reset to the bag's seed and stepped
with the bag's /cmd_vel, and at every step the /clock, /scan, /odom, /tf, /movers and
/local_map messages must equal its state; /map and /goal_pose must equal the layout and goal.

Usage: python scripts/ros2_bag_check.py BAG --scenarios FAMILY --seed SEED [--set k=v ...]
"""

import argparse
import math
import sys
from collections import defaultdict

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

import nav_gym._nav as nav


def fail(msg):
    print(f"ros2_bag_check: {msg}", file=sys.stderr)
    sys.exit(1)


def secs(stamp):
    return stamp.sec + stamp.nanosec * 1e-9


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bag")
    ap.add_argument("--scenarios", default="warehouse")
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--set", action="append", default=[])
    a = ap.parse_args()

    by_topic = defaultdict(list)
    schemas = {}
    with open(a.bag, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        if reader.get_header().profile != "ros2":
            fail("the bag's profile is not ros2")
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            if channel.message_encoding != "cdr" or schema.encoding != "ros2msg":
                fail(f"{channel.topic}: encoding {channel.message_encoding}/{schema.encoding}")
            schemas[channel.topic] = schema.name
            by_topic[channel.topic].append((message.log_time, decoded))
    want_types = {
        "/clock": "rosgraph_msgs/msg/Clock",
        "/scan": "sensor_msgs/msg/LaserScan",
        "/odom": "nav_msgs/msg/Odometry",
        "/tf": "tf2_msgs/msg/TFMessage",
        "/tf_static": "tf2_msgs/msg/TFMessage",
        "/map": "nav_msgs/msg/OccupancyGrid",
        "/goal_pose": "geometry_msgs/msg/PoseStamped",
        "/cmd_vel": "geometry_msgs/msg/TwistStamped",
        "/movers": "visualization_msgs/msg/MarkerArray",
        "/local_map": "sensor_msgs/msg/Image",
    }
    for topic, ty in want_types.items():
        if schemas.get(topic) != ty:
            fail(f"{topic}: schema {schemas.get(topic)}, expected {ty}")

    env = nav.Env(a.scenarios, a.set)
    env.reset(a.seed)
    checked = 0

    # The static part.
    w, h, res, cells = env.static_map()
    (_, m), = by_topic["/map"]
    if (m.info.width, m.info.height) != (w, h) or abs(m.info.resolution - res) > 1e-6:
        fail(f"/map: {m.info.width} x {m.info.height} at {m.info.resolution}, expected {w} x {h} at {res}")
    if [100 if c else 0 for c in cells] != list(m.data):
        fail("/map: cells differ from the layout")
    (_, g), = by_topic["/goal_pose"]
    gx, gy = env.goal()
    if (g.pose.position.x, g.pose.position.y) != (gx, gy) or g.header.frame_id != "map":
        fail("/goal_pose differs from the goal")
    checked += 2

    c, s, _ = env.map_shape
    steps = len(by_topic["/cmd_vel"])
    for topic in ["/clock", "/scan", "/odom", "/tf", "/movers", "/local_map"]:
        if len(by_topic[topic]) != steps + 1:
            fail(f"{topic}: {len(by_topic[topic])} messages for {steps} steps (expected {steps + 1})")
    event = None
    for k in range(steps + 1):
        t = env.time()
        t_ns = round(t * 1e9)
        for topic in ["/clock", "/scan", "/odom", "/tf", "/movers", "/local_map"]:
            if by_topic[topic][k][0] != t_ns:
                fail(f"{topic}[{k}]: log time {by_topic[topic][k][0]} ns, the episode is at {t_ns} ns")
        clock = by_topic["/clock"][k][1]
        if abs(secs(clock.clock) - t) > 1e-9:
            fail(f"/clock[{k}]: {secs(clock.clock)} at t = {t}")
        # The scan: no return is +inf (REP 117).
        scan = by_topic["/scan"][k][1]
        ranges, a0, inc, rmax = env.scan()
        want = [r if r < rmax else math.inf for r in ranges]
        if list(scan.ranges) != want or scan.angle_min != a0 or scan.angle_increment != inc:
            fail(f"/scan[{k}] differs from the simulator's scan")
        if scan.header.frame_id != "base_link" or abs(secs(scan.header.stamp) - t) > 1e-9:
            fail(f"/scan[{k}]: header {scan.header}")
        x, y, th, v, om = env.robot()
        odom = by_topic["/odom"][k][1]
        p, q = odom.pose.pose.position, odom.pose.pose.orientation
        yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
        if (p.x, p.y) != (x, y) or abs(math.remainder(yaw - th, math.tau)) > 1e-9:
            fail(f"/odom[{k}]: pose ({p.x}, {p.y}, {yaw}), the robot is at ({x}, {y}, {th})")
        if (odom.twist.twist.linear.x, odom.twist.twist.angular.z) != (v, om):
            fail(f"/odom[{k}]: twist differs")
        tf = by_topic["/tf"][k][1].transforms[0]
        if (tf.header.frame_id, tf.child_frame_id) != ("odom", "base_link") or (
            tf.transform.translation.x,
            tf.transform.translation.y,
        ) != (x, y):
            fail(f"/tf[{k}]: {tf.header.frame_id} -> {tf.child_frame_id} differs")
        people, vehicles = env.movers()
        markers = by_topic["/movers"][k][1].markers
        if len(markers) != len(people) + len(vehicles):
            fail(f"/movers[{k}]: {len(markers)} markers for {len(people) + len(vehicles)} movers")
        for mk, (px, py, r) in zip(markers, people):
            if mk.ns != "people" or (mk.pose.position.x, mk.pose.position.y) != (px, py) or mk.scale.x != 2 * r:
                fail(f"/movers[{k}]: person {mk.id} differs")
        for mk, (vx, vy, vth, ln, wd) in zip(markers[len(people):], vehicles):
            if mk.ns != "vehicles" or (mk.pose.position.x, mk.pose.position.y) != (vx, vy) or (mk.scale.x, mk.scale.y) != (ln, wd):
                fail(f"/movers[{k}]: vehicle {mk.id} differs")
        img = by_topic["/local_map"][k][1]
        if (img.height, img.width, img.encoding, img.step) != (s, c * s, "mono8", c * s):
            fail(f"/local_map[{k}]: {img.width} x {img.height} {img.encoding}")
        obs = memoryview(env.obs_map()).cast("f")
        data = bytes(img.data)
        for ch in range(c):
            for r in range(0, s, 7):
                for col in range(0, s, 5):
                    v = obs[ch * s * s + r * s + col]
                    want = round(min(max(v, 0.0), 1.0) * 255)
                    got = data[(s - 1 - r) * c * s + ch * s + col]
                    if abs(got - want) > 1:
                        fail(f"/local_map[{k}]: channel {ch} cell ({col}, {r}) is {got}, the observation {want}")
        checked += 6
        if k == steps:
            break
        cmd = by_topic["/cmd_vel"][k]
        if cmd[0] != t_ns:
            fail(f"/cmd_vel[{k}]: log time {cmd[0]}, the state it answers is at {t_ns}")
        _, term, trunc, info = env.step_command(cmd[1].twist.linear.x, cmd[1].twist.angular.z)
        if info["command"] != [cmd[1].twist.linear.x, cmd[1].twist.angular.z]:
            fail(f"/cmd_vel[{k}]: the simulator clamped the command to {info['command']}")
        checked += 1
        if term or trunc:
            event = info["event"]
            if k != steps - 1:
                fail(f"the episode ended ({event}) at step {k}, the bag goes on to {steps}")
    if event is None:
        fail("the bag ends before its episode")
    print(f"{a.bag}: {checked} messages equal the episode (seed {a.seed}, {steps} steps, {event})")


if __name__ == "__main__":
    main()
