"""The demo: what the stack can run today, on the default wild world, in lockstep.

Current content (grows with the project): the sim bridge with the Go2 standing under a joint PD
hold in the wild world for a few seconds of sim time, as two processes talking over DDS
(confined to loopback). It prints what it ran and what it measured.
"""
from __future__ import annotations

import argparse
import os
import random
import sys
import time

from rtl_common.dds import confine

confine()


def _secs(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def run_demo(world: str = "wild", seed: int = 0, seconds: float = 5.0, timeout: float = 120.0) -> int:
    import rclpy
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from std_srvs.srv import SetBool

    from rtl_common.processes import NodeProcess, stop_all
    from rtl_interfaces.msg import SimStatus

    os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(1, 100)))
    print(f"demo: world '{world}' seed {seed}, lockstep, {seconds:g} s of sim time "
          f"(ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}, DDS on loopback)")
    print("demo: nodes: sim_bridge (MuJoCo Go2, 500 Hz physics, sensors) + joint_hold (PD hold at the stand pose)")
    procs = [NodeProcess("sim_bridge", "rtl_sim_bridge.bridge_node",
                         {"mode": "lockstep", "world": world, "seed": seed, "overrides": "{start_paused: true}"},
                         log=sys.stdout),
             NodeProcess("joint_hold", "rtl_locomotion.joint_hold_node", log=sys.stdout)]
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("demo_monitor", context=ctx)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    odom: list[Odometry] = []
    status: list[SimStatus] = []
    counts: dict[str, int] = {}
    node.create_subscription(Odometry, "/sim/ground_truth/odom", odom.append, 100)
    node.create_subscription(SimStatus, "/sim/status", status.append, 100)
    for topic, msg_type in (("/clock", Clock),):
        node.create_subscription(msg_type, topic, lambda m, t=topic: counts.__setitem__(t, counts.get(t, 0) + 1), 100)
    code = 0
    try:
        pause = node.create_client(SetBool, "/sim/pause")
        deadline = time.monotonic() + timeout
        while not (pause.service_is_ready() and node.count_publishers("/joint_commands") >= 1):
            ex.spin_once(timeout_sec=0.05)
            dead = [p for p in procs if not p.alive()]
            if dead or time.monotonic() > deadline:
                print(f"demo: FAILED: {dead[0].name + ' died' if dead else 'nodes did not come up'}")
                return 1
        fut = pause.call_async(SetBool.Request(data=False))
        wall0 = time.monotonic()
        while not (odom and _secs(odom[-1].header.stamp) >= seconds - 1e-6):
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() - wall0 > timeout or not all(p.alive() for p in procs):
                print("demo: FAILED: the run did not finish")
                return 1
        wall = time.monotonic() - wall0
        z = [m.pose.pose.position.z for m in odom]
        last = status[-1] if status else None
        fallen = min(z) < 0.15
        print("demo: summary")
        print(f"  sim time          {_secs(odom[-1].header.stamp):.2f} s in {wall:.2f} s wall "
              f"({_secs(odom[-1].header.stamp) / wall:.1f} x real time)")
        print(f"  base height       min {min(z):.3f} m, mean {sum(z) / len(z):.3f} m, last {z[-1]:.3f} m")
        print(f"  fall              {'YES' if fallen else 'no'}")
        if last is not None:
            print(f"  rejected commands {last.rejected_commands}, damping {'on' if last.damping else 'off'}")
        print("  not yet in the demo: walking, sensing, navigation, teacher, student (later issues)")
        code = 1 if fallen else 0
        del fut
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        stop_all(procs)
    return code


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rtl demo", description=__doc__.splitlines()[0])
    parser.add_argument("--world", default="wild", help="world name or YAML path (default: wild)")
    parser.add_argument("--seed", type=int, default=0, help="world seed (default: 0)")
    parser.add_argument("--seconds", type=float, default=5.0, help="sim seconds to run (default: 5)")
    args = parser.parse_args(argv)
    return run_demo(args.world, args.seed, args.seconds)


if __name__ == "__main__":
    raise SystemExit(main())
