"""Plays the robot for `nav ros2` over Eclipse Cyclone DDS, an independent ROS 2 stack.

Steps our simulator (the nav_gym package) and speaks to the node as a robot would, with ROS 2's
type names and topic prefixes: the map (transient local) and the goal, then every control
period /clock, /odom and /scan, and it applies the /cmd_vel (TwistStamped) the node answers
for that scan's stamp: lockstep on /clock. The episode ends as `nav eval` ends it.

  lockstep: --commands FILE (nav eval's commands.csv): every command must equal nav eval's,
            and the episode must end the same way, for each --seed.
  timeout:  the scans stop (the clock goes on) and the node must publish zero velocity within
            its scan timeout.

Run inside a network namespace (scripts/ros2-check.sh does it), so no DDS traffic leaves the
machine.
"""

import argparse
import csv
import sys
import time
from dataclasses import dataclass, field

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, float32, float64, int8, int32, sequence, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import nav_gym._nav as nav


def ros(pkg, name):
    return f"{pkg}::msg::dds_::{name}_"


@dataclass
class Time(IdlStruct, typename=ros("builtin_interfaces", "Time")):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename=ros("std_msgs", "Header")):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Vector3(IdlStruct, typename=ros("geometry_msgs", "Vector3")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Point(IdlStruct, typename=ros("geometry_msgs", "Point")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename=ros("geometry_msgs", "Quaternion")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename=ros("geometry_msgs", "Pose")):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseWithCovariance(IdlStruct, typename=ros("geometry_msgs", "PoseWithCovariance")):
    pose: Pose = field(default_factory=Pose)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class Twist(IdlStruct, typename=ros("geometry_msgs", "Twist")):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class TwistWithCovariance(IdlStruct, typename=ros("geometry_msgs", "TwistWithCovariance")):
    twist: Twist = field(default_factory=Twist)
    covariance: array[float64, 36] = field(default_factory=lambda: [0.0] * 36)


@dataclass
class TwistStamped(IdlStruct, typename=ros("geometry_msgs", "TwistStamped")):
    header: Header = field(default_factory=Header)
    twist: Twist = field(default_factory=Twist)


@dataclass
class PoseStamped(IdlStruct, typename=ros("geometry_msgs", "PoseStamped")):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


@dataclass
class Odometry(IdlStruct, typename=ros("nav_msgs", "Odometry")):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)


@dataclass
class MapMetaData(IdlStruct, typename=ros("nav_msgs", "MapMetaData")):
    map_load_time: Time = field(default_factory=Time)
    resolution: float32 = 0.0
    width: uint32 = 0
    height: uint32 = 0
    origin: Pose = field(default_factory=Pose)


@dataclass
class OccupancyGrid(IdlStruct, typename=ros("nav_msgs", "OccupancyGrid")):
    header: Header = field(default_factory=Header)
    info: MapMetaData = field(default_factory=MapMetaData)
    data: sequence[int8] = field(default_factory=list)


@dataclass
class LaserScan(IdlStruct, typename=ros("sensor_msgs", "LaserScan")):
    header: Header = field(default_factory=Header)
    angle_min: float32 = 0.0
    angle_max: float32 = 0.0
    angle_increment: float32 = 0.0
    time_increment: float32 = 0.0
    scan_time: float32 = 0.0
    range_min: float32 = 0.0
    range_max: float32 = 0.0
    ranges: sequence[float32] = field(default_factory=list)
    intensities: sequence[float32] = field(default_factory=list)


@dataclass
class Clock(IdlStruct, typename=ros("rosgraph_msgs", "Clock")):
    clock: Time = field(default_factory=Time)


def stamp(t):
    ns = int(round(t * 1e9)) if t > 0 else 0
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class Robot:
    """The DDS endpoints of a robot, the simulator behind them."""

    def __init__(self, dp):
        rel = Policy.Reliability.Reliable(duration(seconds=1))
        volatile = Qos(rel, Policy.Durability.Volatile, Policy.History.KeepLast(10))
        latched = Qos(rel, Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
        clock_qos = Qos(rel, Policy.Durability.Volatile, Policy.History.KeepLast(10))
        self.map = DataWriter(dp, Topic(dp, "rt/map", OccupancyGrid, qos=latched), qos=latched)
        self.goal = DataWriter(dp, Topic(dp, "rt/goal_pose", PoseStamped, qos=volatile), qos=volatile)
        self.odom = DataWriter(dp, Topic(dp, "rt/odom", Odometry, qos=volatile), qos=volatile)
        self.scan = DataWriter(dp, Topic(dp, "rt/scan", LaserScan, qos=volatile), qos=volatile)
        self.clock = DataWriter(dp, Topic(dp, "rt/clock", Clock, qos=clock_qos), qos=clock_qos)
        self.cmd = DataReader(dp, Topic(dp, "rt/cmd_vel", TwistStamped, qos=volatile), qos=volatile)

    def wait_for_node(self, timeout):
        """Until the node's readers and its cmd_vel writer are matched."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            writers = [self.map, self.goal, self.odom, self.scan, self.clock]
            if all(w.get_matched_subscriptions() for w in writers) and self.cmd.get_matched_publications():
                return
            time.sleep(0.05)
        raise SystemExit("the node was not discovered within %.0f s" % timeout)

    def publish_map(self, env):
        w, h, res, cells = env.static_map()
        info = MapMetaData(resolution=res, width=w, height=h)
        data = [100 if c else 0 for c in cells]
        self.map.write(OccupancyGrid(header=Header(frame_id="map"), info=info, data=data))

    def publish_goal(self, env):
        gx, gy = env.goal()
        self.goal.write(PoseStamped(header=Header(frame_id="map"), pose=Pose(position=Point(x=gx, y=gy))))

    def publish_state(self, env, scan=True):
        t = env.time()
        s = stamp(t)
        self.clock.write(Clock(clock=s))
        x, y, th, v, w = env.robot()
        import math

        q = Quaternion(z=math.sin(th / 2), w=math.cos(th / 2))
        odom = Odometry(
            header=Header(stamp=s, frame_id="odom"),
            child_frame_id="base_link",
            pose=PoseWithCovariance(pose=Pose(position=Point(x=x, y=y), orientation=q)),
            twist=TwistWithCovariance(twist=Twist(linear=Vector3(x=v), angular=Vector3(z=w))),
        )
        self.odom.write(odom)
        if not scan:
            return s
        ranges, a0, inc, rmax = env.scan()
        # REP 117: no return is +inf.
        ranges = [r if r < rmax else float("inf") for r in ranges]
        msg = LaserScan(
            header=Header(stamp=s, frame_id="base_link"),
            angle_min=a0,
            angle_max=a0 + inc * (len(ranges) - 1),
            angle_increment=inc,
            scan_time=0.1,
            range_min=0.0,
            range_max=rmax,
            ranges=ranges,
        )
        self.scan.write(msg)
        return s

    def command_for(self, s, timeout):
        """The command the node published for stamp `s`."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            for c in self.cmd.take(N=100):
                st = c.header.stamp
                if (st.sec, st.nanosec) == (s.sec, s.nanosec):
                    return c.twist.linear.x, c.twist.angular.z
            time.sleep(0.001)
        return None


def reference(path):
    """nav eval's commands.csv: {seed: [(v, omega), ...]}."""
    out = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            out.setdefault(int(row["seed"]), []).append((float(row["v"]), float(row["omega"])))
    return out


def lockstep(robot, env, seeds, ref, events):
    failures = 0
    waits = []
    for seed in seeds:
        env.reset(seed)
        robot.publish_map(env)
        time.sleep(0.3)  # the node reads the map before the goal
        robot.publish_goal(env)
        time.sleep(0.3)
        got, event = [], None
        while event is None:
            t_pub = time.perf_counter()
            s = robot.publish_state(env)
            c = robot.command_for(s, 10.0)
            waits.append(time.perf_counter() - t_pub)
            if c is None:
                print(f"seed {seed}: no command for t = {env.time():.1f} s", file=sys.stderr)
                failures += 1
                break
            got.append(c)
            _, term, trunc, info = env.step_command(*c)
            if term or trunc:
                event = info["event"]
        want = ref.get(seed, [])
        same = got == want
        ok = same and event == events.get(seed)
        print(
            f"seed {seed}: {len(got)} commands, {event}; nav eval: {len(want)} commands, "
            f"{events.get(seed)}: {'equal' if ok else 'DIFFERENT'}"
        )
        if not ok:
            failures += 1
            for k, (a, b) in enumerate(zip(got, want)):
                if a != b:
                    print(f"  first difference at step {k}: node {a}, nav eval {b}")
                    break
        # Let the node see the episode's end: a new map and goal follow.
        time.sleep(0.2)
    waits.sort()
    if waits:
        med, p99 = waits[len(waits) // 2], waits[min(len(waits) - 1, int(0.99 * len(waits)))]
        print(f"round trip, publishing the state to receiving its command: median {med * 1e3:.2f} ms, "
              f"p99 {p99 * 1e3:.2f} ms over {len(waits)} steps")
    return failures


def stale(robot, env, seed, timeout):
    """The scans stop; the node must command zero within `timeout` (sim time) plus a period."""
    env.reset(seed)
    robot.publish_map(env)
    time.sleep(0.3)
    robot.publish_goal(env)
    time.sleep(0.3)
    moving = None
    for _ in range(20):
        s = robot.publish_state(env)
        c = robot.command_for(s, 10.0)
        if c is None:
            print("no command while scans flow", file=sys.stderr)
            return 1
        moving = c
        _, term, trunc, _ = env.step_command(*c)
        if term or trunc:
            print("the episode ended before the scans stopped", file=sys.stderr)
            return 1
    print(f"scans flowing: last command {moving}")
    # The clock and odometry go on, 0.1 s a tick, with no scan.
    t_stop = env.time()
    t = t_stop
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline:
        t += 0.1
        s = stamp(t)
        robot.clock.write(Clock(clock=s))
        time.sleep(0.02)
        for c in robot.cmd.take(N=100):
            if c.twist.linear.x == 0.0 and c.twist.angular.z == 0.0:
                waited = t - t_stop
                ok = waited <= timeout + 0.1 + 1e-9
                print(f"zero velocity {waited:.1f} s (sim) after the last scan; timeout {timeout} s: {'ok' if ok else 'LATE'}")
                return 0 if ok else 1
    print("no zero velocity after the scans stopped", file=sys.stderr)
    return 1


def bad_scan(robot, env, seed):
    """A scan of 90 beams (4 degrees apart) cannot be mapped onto the policy's 360: the node
    must answer it with zero velocity (and name the field in its log)."""
    env.reset(seed)
    robot.publish_map(env)
    time.sleep(0.3)
    robot.publish_goal(env)
    time.sleep(0.3)
    s = stamp(env.time())
    robot.clock.write(Clock(clock=s))
    x, y, th, v, w = env.robot()
    import math

    robot.publish_state(env, scan=False)
    ranges, a0, inc, rmax = env.scan()
    coarse = [r if r < rmax else float("inf") for r in ranges[::4]]
    robot.scan.write(
        LaserScan(
            header=Header(stamp=s, frame_id="base_link"),
            angle_min=a0,
            angle_max=a0 + 4 * inc * (len(coarse) - 1),
            angle_increment=4 * inc,
            range_min=0.0,
            range_max=rmax,
            ranges=coarse,
        )
    )
    c = robot.command_for(s, 10.0)
    ok = c == (0.0, 0.0)
    print(f"a 90-beam scan: the node answered {c}: {'ok' if ok else 'NOT ZERO'}")
    return 0 if ok else 1


def restart(robot, env, seed, node_cmd):
    """The node is killed (SIGKILL, a crash) 20 steps into an episode and started again:
    without the goal being sent again (the node keeps it in its goal file) and with the map from
    the robot's transient-local writer, it must drive on and reach the goal."""
    import shlex
    import subprocess

    node = subprocess.Popen(shlex.split(node_cmd))
    try:
        robot.wait_for_node(30.0)
        env.reset(seed)
        robot.publish_map(env)
        time.sleep(0.3)
        robot.publish_goal(env)
        time.sleep(0.3)
        for _ in range(20):
            c = robot.command_for(robot.publish_state(env), 10.0)
            if c is None:
                print("no command before the crash", file=sys.stderr)
                return 1
            env.step_command(*c)
        node.kill()
        node.wait()
        print(f"node killed at t = {env.time():.1f} s; starting it again")
        node = subprocess.Popen(shlex.split(node_cmd))
        event, waited = None, 0
        while event is None:
            s = robot.publish_state(env)
            c = robot.command_for(s, 1.0)
            if c is None:
                waited += 1
                if waited > 30:
                    print("the restarted node sends no command", file=sys.stderr)
                    return 1
                continue
            _, term, trunc, info = env.step_command(*c)
            if term or trunc:
                event = info["event"]
        print(f"after the restart: {event} at t = {env.time():.1f} s")
        return 0 if event == "success" else 1
    finally:
        node.send_signal(2)
        node.wait()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("mode", choices=["lockstep", "timeout", "badscan", "restart"])
    ap.add_argument("--node", help="the node's command line (restart)")
    ap.add_argument("--scenarios", default="warehouse")
    ap.add_argument("--seed", type=int, action="append", required=True)
    ap.add_argument("--commands", help="nav eval's commands.csv (lockstep)")
    ap.add_argument("--episodes", help="nav eval's episodes.csv (lockstep)")
    ap.add_argument("--scan-timeout", type=float, default=0.5)
    ap.add_argument("--set", action="append", default=[])
    a = ap.parse_args()
    env = nav.Env(a.scenarios, a.set)
    dp = DomainParticipant(0)
    robot = Robot(dp)
    if a.mode == "restart":
        sys.exit(restart(robot, env, a.seed[0], a.node))
    robot.wait_for_node(30.0)
    if a.mode == "lockstep":
        ref = reference(a.commands)
        with open(a.episodes) as f:
            events = {int(r["seed"]): r["outcome"] for r in csv.DictReader(f)}
        sys.exit(1 if lockstep(robot, env, a.seed, ref, events) else 0)
    if a.mode == "badscan":
        sys.exit(bad_scan(robot, env, a.seed[0]))
    sys.exit(stale(robot, env, a.seed[0], a.scan_timeout))


if __name__ == "__main__":
    main()
