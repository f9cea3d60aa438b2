"""The demo: `rtl launch` of the full graph on the default wild world for one episode, then a
Table-I-style summary and plots.

What runs today: sim bridge, sensing (state estimator, cloud to world), navigation (map, cost
map, planner) and the leg controller with the model acceleration, in lockstep, over DDS
confined to loopback, until the course is done (or ``--max-seconds`` of sim time). The demo's
own monitor node records ground truth (for the metrics only), joint torques and velocities
(motor power), the course progress, the last cost map and path. It then prints the summary and
writes PNG plots to ``runs/demo-<time>/``: CoM vx and h with the safety-set and learning-space
bounds, the cost map with the path, and the mode timeline (teacher/student once those run).
"""
from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from rtl_common.dds import confine

confine()

from rtl_common.ros_convert import seconds_of  # noqa: E402

import numpy as np  # noqa: E402


class RunData:
    """The topics the summary and plots need, read back from the run's bag (nothing else runs
    beside the graph, so the demo measures the graph as the launcher runs it)."""

    TOPICS = ("/sim/ground_truth/odom", "/joint_states", "/nav/status", "/locomotion/status", "/nav/costmap",
              "/nav/path")

    def __init__(self, bag_dir: Path) -> None:
        from rclpy.serialization import deserialize_message

        from rtl_bringup.bag import iter_messages, message_class

        lists: dict[str, list[Any]] = {t: [] for t in self.TOPICS}
        classes: dict[str, Any] = {}
        for topic, type_name, data, _t in iter_messages(bag_dir, topics=self.TOPICS):
            cls = classes.setdefault(type_name, message_class(type_name))
            lists[topic].append(deserialize_message(data, cls))
        self.odom, self.joints = lists["/sim/ground_truth/odom"], lists["/joint_states"]
        self.nav, self.status = lists["/nav/status"], lists["/locomotion/status"]
        self.costmap = lists["/nav/costmap"][-1] if lists["/nav/costmap"] else None
        self.path = lists["/nav/path"][-1] if lists["/nav/path"] else None
        self.armed_at: float | None = None


def summarize(rec: RunData, world_name: str, seed: int, out: Path) -> dict[str, Any]:
    from rtl_bringup.metrics import EpisodeLog, episode_metrics, heights_above_ground
    from rtl_common.geometry import quat_to_rpy
    from rtl_common.ros_convert import odom_arrays
    from rtl_sim_bridge.world import generate_world, load_world_config

    world = generate_world(load_world_config(world_name), seed)
    arrays = [odom_arrays(m) for m in rec.odom]
    t = np.array([seconds_of(m.header.stamp) for m in rec.odom])
    pos = np.array([a[0] for a in arrays])
    rpy = np.array([quat_to_rpy(a[1]) for a in arrays])
    v_world = np.array([a[2] for a in arrays])
    height = heights_above_ground(pos, world.ground_height)
    tj = np.array([seconds_of(m.header.stamp) for m in rec.joints])
    tau = np.array([m.effort for m in rec.joints])
    qd = np.array([m.velocity for m in rec.joints])
    reached: list[float] = []
    for m in rec.nav:
        while len(reached) < m.reached:
            reached.append(seconds_of(m.header.stamp))
    t_start = rec.armed_at if rec.armed_at is not None else (t[0] if len(t) else 0.0)
    log = EpisodeLog(t=t, position=pos, height=height, rpy=rpy, t_joint=tj, tau=tau, qd=qd,
                     waypoints=world.waypoints, reached_times=reached, t_start=t_start)
    metrics = episode_metrics(log)
    armed_status = [s for s in rec.status if seconds_of(s.header.stamp) >= t_start]   # after arming
    modes = [s.mode for s in armed_status]
    activations = rec.status[-1].teacher_activations if rec.status else 0
    share = modes.count("teacher") / len(modes) if modes else 0.0
    certified = [s.certified for s in armed_status if s.mode == "teacher"]
    _plots(out, t, v_world, rpy, height, rec, world)
    row = metrics.row()
    row.update(teacher_activations=int(activations), teacher_share=share,
               teacher_certified_share=sum(certified) / len(certified) if certified else None,
               controller="coordinator (student + teacher)" if rec.status else "model acceleration (no student/teacher)")
    return row


def _plots(out: Path, t: np.ndarray, v_world: np.ndarray, rpy: np.ndarray, height: np.ndarray, rec: RunData,
           world: Any) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c, s = np.cos(rpy[:, 2]), np.sin(rpy[:, 2])
    vx = c * v_world[:, 0] + s * v_world[:, 1]
    eta, vx_d, h_d = 0.7, 0.4, 0.30
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    a1.plot(t, vx, lw=0.8, label="CoM vx (heading frame)")
    a2.plot(t, height, lw=0.8, label="CoM h above ground")
    for ax, d, half in ((a1, vx_d, 0.4), (a2, h_d, 0.15)):
        ax.axhline(d, color="k", lw=0.8, ls="--", label="desired")
        ax.axhspan(d - half, d + half, color="tab:green", alpha=0.08, label="safety set S")
        ax.axhspan(d - eta * half, d + eta * half, color="tab:blue", alpha=0.08, label="learning space L")
        ax.legend(loc="lower right", fontsize=7)
    a1.set_ylabel("m/s")
    a2.set_ylabel("m")
    a2.set_xlabel("sim time (s)")
    fig.tight_layout()
    fig.savefig(out / "com_vx_h.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 5))
    if rec.costmap is not None:
        info = rec.costmap.info
        grid = np.array(rec.costmap.data, dtype=float).reshape(info.height, info.width)
        extent = (info.origin.position.x, info.origin.position.x + info.width * info.resolution,
                  info.origin.position.y, info.origin.position.y + info.height * info.resolution)
        ax.imshow(np.where(grid < 0, np.nan, grid), origin="lower", extent=extent, cmap="viridis")
    if len(t):
        pos = np.array([[m.pose.pose.position.x, m.pose.pose.position.y] for m in rec.odom])
        ax.plot(pos[:, 0], pos[:, 1], "w-", lw=1.2, label="robot path (ground truth)")
    if rec.path is not None and rec.path.poses:
        p = np.array([[q.pose.position.x, q.pose.position.y] for q in rec.path.poses])
        ax.plot(p[:, 0], p[:, 1], "r-", lw=1.5, label="last planned path")
    wp = np.asarray(world.waypoints)
    ax.plot(wp[:, 0], wp[:, 1], "m*", ms=12, label="waypoints")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper left", fontsize=7)
    ax.set_title("last cost map (Fast Marching + obstacle proximity; blank: beyond the band the planner reads)")
    fig.tight_layout()
    fig.savefig(out / "costmap_path.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(9, 1.8))
    if rec.status:
        ts = np.array([seconds_of(m.header.stamp) for m in rec.status])
        teacher = np.array([m.mode == "teacher" for m in rec.status], dtype=float)
        ax.fill_between(ts, 0, teacher, step="post", color="tab:red", alpha=0.6, label="teacher")
        ax.fill_between(ts, teacher, 1, step="post", color="tab:blue", alpha=0.4, label="student")
        if rec.armed_at is not None and rec.armed_at > ts[0]:
            # before arming the legs hold the stand pose whatever the coordinator decides
            ax.axvspan(ts[0], rec.armed_at, color="0.85", zorder=3, label="not armed (stand hold)")
        ax.legend(loc="upper right", fontsize=7)
    else:
        ax.text(0.5, 0.5, "no coordinator in this graph yet: model acceleration throughout",
                ha="center", va="center", transform=ax.transAxes)
    ax.set_yticks([])
    ax.set_xlabel("sim time (s)")
    ax.set_title("who is in charge")
    fig.tight_layout()
    fig.savefig(out / "timeline.png", dpi=110)
    plt.close(fig)


def run_demo(profile: str = "runtime", world: str = "wild", seed: int = 0, max_seconds: float = 120.0) -> int:
    import re

    os.environ.setdefault("ROS_DOMAIN_ID", str(random.Random(os.getpid()).randint(1, 100)))
    out = Path("runs") / f"demo-{time.strftime('%Y%m%d-%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    print(f"demo: rtl launch {profile} --world {world} --seed {seed} (lockstep; stops when the course is done "
          f"or after {max_seconds:g} s of sim time); ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}", flush=True)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    cmd = [sys.executable, "-m", "rtl_bringup.launcher", profile, "--world", world, "--seed", str(seed),
           "--duration", str(max_seconds), "--output-dir", str(out)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)
    assert proc.stdout is not None
    bag_dir: Path | None = None
    armed_text = ""
    try:
        for line in proc.stdout:
            if "[WARN]" in line and "[navigation]" not in line or "[recorder]" in line and "INFO" in line:
                continue
            print(line, end="", flush=True)
            found = re.match(r"\[launch\] bag: (.*)", line.strip())
            if found:
                bag_dir = Path(found.group(1))
            armed_text += line if line.startswith("[launch] armed") else ""
        code = proc.wait()
    except KeyboardInterrupt:
        os.killpg(proc.pid, signal.SIGINT)
        code = proc.wait()
    if code != 0 or bag_dir is None:
        print(f"demo: FAILED: the launch exited with code {code}" + ("" if bag_dir else " and wrote no bag"))
        return code or 1
    print(f"demo: reading {bag_dir} ...", flush=True)
    rec = RunData(bag_dir)
    armed = re.search(r"armed at sim time ([0-9.]+)", armed_text)
    rec.armed_at = float(armed.group(1)) if armed else None
    if not rec.odom:
        print("demo: FAILED: the bag holds no ground truth")
        return 1
    row = summarize(rec, world, seed, out)
    print("\ndemo: summary (Table-I columns)")
    print(f"  controller         {row['controller']}")
    print(f"  success            {'yes' if row['success'] else 'no'}")
    print(f"  fall               {'yes at %.1f s' % row['fall_time'] if row['is_fall'] else 'no'}")
    print(f"  collision          {', '.join(row['collided_with']) if row['collision'] else 'no'}")
    print(f"  waypoints          {row['num_wp']} / 4")
    print(f"  travel time        {row['travel_time']:.1f} s")
    print(f"  avg power          {row['avg_power']:.0f} W")
    print(f"  total energy       {row['total_energy'] / 1000:.2f} kJ")
    certified = row["teacher_certified_share"]
    print(f"  teacher            {row['teacher_activations']} activations, {100 * row['teacher_share']:.0f} % of ticks"
          + ("" if certified is None else f", a certified gain on {100 * certified:.0f} % of its ticks"))
    print(f"  plots              {out}/com_vx_h.png, costmap_path.png, timeline.png")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rtl demo", description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="runtime",
                        help="launch profile (default: runtime = teacher, coordinator and the learning student; "
                             "default: the model acceleration alone; bad_student: a scripted student at A's forward "
                             "limit against the wild teacher profile)")
    parser.add_argument("--world", default="wild", help="world name or YAML path (default: wild)")
    parser.add_argument("--seed", type=int, default=0, help="world seed (default: 0)")
    parser.add_argument("--max-seconds", type=float, default=120.0, help="sim seconds at most (default: 120)")
    args = parser.parse_args(argv)
    return run_demo(args.profile, args.world, args.seed, args.max_seconds)


if __name__ == "__main__":
    raise SystemExit(main())
