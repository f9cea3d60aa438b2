"""Sensing and navigation over real DDS with the walking robot in the loop.

The leg controller runs on the estimate (`/state/odom`, its default), never on ground truth;
ground truth is only read here, by the test, to score the estimate.
"""
from __future__ import annotations

import numpy as np
from nav_msgs.msg import OccupancyGrid, Odometry, Path
from std_srvs.srv import SetBool

from ros_graph import nodes, probe
from rtl_common.ros_convert import odom_arrays, seconds_of
from rtl_interfaces.msg import NavStatus, TrackingError
from rtl_sim_bridge.world import generate_world, load_world_config


def _graph(world: str, navigation: bool, camera: bool) -> list[tuple[str, str, dict]]:
    specs = [("sim_bridge", "rtl_sim_bridge.bridge_node",
              {"mode": "lockstep", "world": world,
               "overrides": "{start_paused: true, camera_enabled: %s}" % ("true" if camera else "false")}),
             ("sensing", "rtl_sensing.sensing_node", {}),
             ("leg_controller", "rtl_locomotion.leg_controller_node", {"wait_for_reference": navigation, "mode": "lockstep"})]
    if navigation:
        specs.append(("navigation", "rtl_navigation.navigation_node", {"world": world}))
    return specs


def _start(p, procs, navigation: bool) -> None:
    pause = p.create_client(SetBool, "/sim/pause")
    needed = ["/joint_commands", "/state/odom"] + (["/nav/reference"] if navigation else [])
    assert p.spin_until(lambda: pause.service_is_ready() and all(p.count_publishers(t) >= 1 for t in needed),
                        30.0, procs), "graph did not come up"
    pause.call_async(SetBool.Request(data=False))


def test_estimator_tracks_ground_truth_while_trotting_30_s() -> None:
    with nodes(*_graph("flat", navigation=False, camera=False)) as procs, probe() as p:
        p.listen("/state/odom", Odometry)
        p.listen("/sim/ground_truth/odom", Odometry)
        p.listen("/state/error", TrackingError)
        _start(p, procs, navigation=False)
        truth = p.msgs["/sim/ground_truth/odom"]
        assert p.spin_until(lambda: truth and seconds_of(truth[-1].header.stamp) >= 30.0, 240.0, procs)
        est = {seconds_of(m.header.stamp): odom_arrays(m) for m in p.msgs["/state/odom"]}
        gt = {seconds_of(m.header.stamp): odom_arrays(m) for m in truth}
        errors = list(p.msgs["/state/error"])
    stamps = sorted(t for t in set(est) & set(gt) if t >= 2.0)
    assert len(stamps) > 0.9 * 28 * 50, "estimate and ground truth at the same control ticks"
    vx_err = np.array([est[t][2][0] - gt[t][2][0] for t in stamps])
    h_err = np.array([est[t][0][2] - gt[t][0][2] for t in stamps])  # flat world: ground at z = 0
    rmse_vx, rmse_h = float(np.sqrt(np.mean(vx_err ** 2))), float(np.sqrt(np.mean(h_err ** 2)))
    print(f"estimator while trotting 28 s: RMSE vx {rmse_vx:.4f} m/s, h {rmse_h:.4f} m")
    assert rmse_vx <= 0.08 and rmse_h <= 0.02
    assert np.mean([gt[t][2][0] for t in stamps]) > 0.2, "the robot must actually trot forward"
    last = errors[-1]
    expected = np.array(last.s) - np.array(last.s_d)
    expected[3] = 0.0  # e_yaw = 0: heading is steered through wz
    np.testing.assert_allclose(np.array(last.e), expected, atol=1e-9)
    assert last.s_d[0] == 0.30 and last.s_d[4] == 0.4


def test_walks_the_wild_course_past_all_waypoints_closed_loop() -> None:
    """Robot, estimator, map and planner all in the loop over DDS, model-acceleration action."""
    world = generate_world(load_world_config("wild"), 0)
    with nodes(*_graph("wild", navigation=True, camera=True)) as procs, probe() as p:
        for topic, msg_type in (("/nav/status", NavStatus), ("/sim/ground_truth/odom", Odometry),
                                ("/nav/occupancy", OccupancyGrid), ("/nav/costmap", OccupancyGrid),
                                ("/nav/path", Path)):
            p.listen(topic, msg_type)
        _start(p, procs, navigation=True)
        status = p.msgs["/nav/status"]
        truth = p.msgs["/sim/ground_truth/odom"]
        done = p.spin_until(lambda: (status and status[-1].done) or (truth and seconds_of(truth[-1].header.stamp) > 90),
                            600.0, procs)
        poses = np.array([odom_arrays(m)[0] for m in truth])
        last = status[-1]
        assert p.msgs["/nav/occupancy"] and p.msgs["/nav/costmap"] and p.msgs["/nav/path"]
    heights = poses[:, 2] - np.array([world.ground_height(x, y) for x, y in poses[:, :2]])
    print(f"course: reached {last.reached}/{last.total} in {seconds_of(truth[-1].header.stamp):.1f} s, "
          f"min height {heights.min():.3f} m, last status {last.status}: {last.reason}")
    assert heights.min() > 0.15, "fall"
    assert done and last.done and last.reached == 4, f"reached {last.reached}/4: {last.status} {last.reason}"
    # Waypoints count as reached on the estimate (within 0.5 m); the true pose may differ by the
    # leg-odometry drift, which this bounds too (0.3 m over the ~14 m course).
    for w in world.waypoints:
        miss = np.min(np.linalg.norm(poses[:, :2] - np.asarray(w), axis=1))
        assert miss < 0.5 + 0.3, f"true path never within {miss:.2f} m of waypoint {w}"
