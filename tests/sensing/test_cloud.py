"""Camera points to the world frame (rtl_sensing.cloud): the mounting, a known box seen by the
real ray-cast camera, the region of interest, voxels, and bad clouds."""
from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from rtl_common.config import ConfigError
from rtl_sensing.cloud import CloudConfig, CloudProcessor, camera_mount, load_cloud_config, voxel_downsample
from rtl_sim_bridge.go2_model import load_robot_config
from rtl_sim_bridge.sim_config import load_sim_config
from rtl_sim_bridge.simulator import Simulator


@pytest.fixture(scope="module")
def sim() -> Simulator:
    return Simulator(load_sim_config(overrides={"seed": 0, "camera": {"noise_std": 0.0}}))


def _place(sim: Simulator, x: float, y: float, yaw: float) -> None:
    z = sim.world.start_pose[2] + float(sim.world.ground_height(x, y))
    sim.data.qpos[0:3] = (x, y, z)
    sim.data.qpos[3:7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    mujoco.mj_forward(sim.model, sim.data)


def test_config_defaults_and_validation():
    assert load_cloud_config() == CloudConfig()
    with pytest.raises(ConfigError):
        load_cloud_config(overrides={"range_min": 7.0, "range_max": 6.0})
    with pytest.raises(ConfigError):
        load_cloud_config(overrides={"voxel_size": -0.1})


def test_mount_matches_the_model_site(sim):
    r_bc, t_bc = camera_mount(sim.robot_cfg)
    _place(sim, 0.3, -0.2, 0.7)
    d = sim.data
    r_wb = d.xmat[sim.model.body("base").id].reshape(3, 3)
    p_wb = d.xpos[sim.model.body("base").id]
    sid = sim.model.site("depth_camera").id
    r_ws = d.site_xmat[sid].reshape(3, 3)
    np.testing.assert_allclose(r_wb @ t_bc + p_wb, d.site_xpos[sid], atol=1e-9)
    # optical = MuJoCo camera frame turned 180 deg about x: z forward (= site -z), y down (= site -y)
    np.testing.assert_allclose(r_wb @ r_bc, r_ws @ np.diag([1.0, -1.0, -1.0]), atol=1e-5)   # MJCF: 6 digits
    np.testing.assert_allclose(np.linalg.det(r_bc), 1.0)


def _box_sdf(p: np.ndarray, centre, half, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    d = p - np.asarray(centre)
    local = np.stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
    q = np.abs(local) - np.asarray(half)
    return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)


def test_known_box_lands_on_the_box(sim):
    """Wild world seed 0 has a box rock (rock_00); the robot stands 1.3 m in front of it and the
    real camera's points, moved to the world with the true pose, lie on the box (<= 2 cm)."""
    box = next(o for o in sim.world.static_obstacles if o.name == "rock_00")
    assert box.shape == "box"
    x, y = box.pos[0] - 1.3, box.pos[1]
    _place(sim, x, y, 0.0)
    gt = sim.ground_truth()
    pts = sim.camera_points()
    assert len(pts) > 1000
    proc = CloudProcessor(load_cloud_config(overrides={"voxel_size": 0.0}), robot=sim.robot_cfg)
    res = proc.process(pts, sim.time, sim.time, gt.pos, gt.quat_wxyz)
    assert res.ok and res.status == "ok"
    pw = res.points.astype(float)
    ground = np.asarray(sim.world.ground_height(pw[:, 0], pw[:, 1]))
    sdf = _box_sdf(pw, box.pos, box.size, box.yaw)
    near_box = (sdf < 0.05) & (pw[:, 2] > ground + 0.03)
    assert near_box.sum() >= 50
    assert np.abs(sdf[near_box]).max() <= 0.02
    # And the rest is ground (away from every obstacle and stone), within 2 cm too.
    clear = np.ones(len(pw), bool)
    for o in sim.world.obstacles:
        clear &= np.hypot(pw[:, 0] - o.pos[0], pw[:, 1] - o.pos[1]) > o.footprint_radius + 0.1
    assert clear.sum() > 500
    assert np.abs(pw[clear, 2] - ground[clear]).max() <= 0.02


def test_region_of_interest_and_voxels():
    cfg = CloudConfig(range_min=0.5, range_max=3.0, z_min=-0.5, z_max=0.5, voxel_size=0.1)
    r_bc, t_bc = np.eye(3), np.zeros(3)
    proc = CloudProcessor(cfg, mount=(r_bc, t_bc))
    pts = np.array([[0.2, 0, 0], [1.0, 0, 0], [1.02, 0.01, 0.0], [1.0, 0, 0.9], [4.0, 0, 0], [0, 2.0, -0.4]])
    res = proc.process(pts, 1.0, 1.0, [10.0, 0.0, 0.3], [1, 0, 0, 0])
    assert res.ok and res.n_roi == 3          # too near, too high and too far are cropped
    # the two points 2 cm apart share a voxel: 2 points out, means of their voxels
    assert len(res.points) == 2
    got = sorted(map(tuple, np.round(res.points, 3)))
    assert (11.01, 0.005, 0.3) in got and (10.0, 2.0, -0.1) in got
    # yaw 90 deg: camera-frame x becomes world y
    quat = [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)]
    res = proc.process(np.array([[1.0, 0.0, 0.0]]), 0.0, 0.0, [0, 0, 0], quat)
    np.testing.assert_allclose(res.points[0], [0.0, 1.0, 0.0], atol=1e-6)


def test_voxel_downsample_means():
    rng = np.random.default_rng(3)
    pts = rng.uniform(0, 1, (5000, 3))
    out = voxel_downsample(pts, 0.25)
    assert len(out) == 64
    assert out.mean(axis=0) == pytest.approx(pts.mean(axis=0), abs=0.02)
    assert voxel_downsample(pts, 0.0) is pts


@pytest.mark.parametrize("case, status", [
    ("empty", "empty"), ("all_nan", "all_nan"), ("stale", "stale"), ("future", "future"),
    ("bad_shape", "bad_shape"), ("bad_pose", "bad_pose"), ("outside_roi", "empty_roi"),
])
def test_bad_clouds_are_rejected_with_a_reason(case, status):
    proc = CloudProcessor(CloudConfig(), mount=camera_mount(load_robot_config()))
    pts = np.array([[0.0, 0.3, 1.5], [0.1, 0.3, 1.6]], np.float32)
    pose, quat, stamp, now = [0.0, 0.0, 0.3], [1.0, 0, 0, 0], 10.0, 10.0
    if case == "empty":
        pts = np.zeros((0, 3), np.float32)
    elif case == "all_nan":
        pts[:] = np.nan
    elif case == "stale":
        stamp = now - 2.0
    elif case == "future":
        stamp = now + 1.0
    elif case == "bad_shape":
        pts = pts[:, :2]
    elif case == "bad_pose":
        pose = [math.nan, 0.0, 0.3]
    elif case == "outside_roi":
        pts = np.array([[0.0, 0.0, 9.5]], np.float32)    # 9.5 m ahead: beyond range_max
    res = proc.process(pts, stamp, now, pose, quat)
    assert not res.ok and res.status == status
    assert res.reason and "\n" not in res.reason
    assert len(res.points) == 0
    assert proc.counts[status] == 1


def test_nan_points_are_dropped_and_counted():
    proc = CloudProcessor(CloudConfig(voxel_size=0.0), mount=camera_mount(load_robot_config()))
    pts = np.array([[0.0, 0.3, 1.5], [np.nan, 0.3, 1.6], [0.1, 0.2, np.inf]], np.float32)
    res = proc.process(pts, 0.0, 0.0, [0.0, 0.0, 0.3], [1.0, 0, 0, 0])
    assert res.ok and len(res.points) == 1 and res.n_finite == 1
    assert "2 non-finite dropped" in res.reason
    assert np.isfinite(res.points).all()


@pytest.mark.parametrize("roll, pitch, ok", [(0.3, 0.0, True), (0.0, -0.3, True), (0.4, 0.0, False),
                                             (0.0, 0.5, False), (0.26, 0.26, False)])
def test_clouds_from_a_tilted_base_are_rejected(roll: float, pitch: float, ok: bool) -> None:
    """Beyond max_tilt (0.35 rad from the vertical, the default) a cloud is not fused: at such attitudes a
    small attitude error makes false obstacles that the max-height map would keep."""
    def rpy_to_quat(r: float, p: float, y: float) -> list[float]:          # ZYX Euler angles -> (w, x, y, z)
        cr, sr, cp, sp, cy, sy = (math.cos(r / 2), math.sin(r / 2), math.cos(p / 2), math.sin(p / 2),
                                  math.cos(y / 2), math.sin(y / 2))
        return [cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy]

    from rtl_common.geometry import quat_to_rpy
    np.testing.assert_allclose(quat_to_rpy(rpy_to_quat(0.1, -0.2, 0.3)), [0.1, -0.2, 0.3], atol=1e-9)
    proc = CloudProcessor(load_cloud_config(), mount=(np.eye(3), np.zeros(3)))
    pts = np.array([[1.0, 0.0, 0.0], [2.0, 0.5, 0.1]])
    res = proc.process(pts, 1.0, 1.0, [0.0, 0.0, 0.3], rpy_to_quat(roll, pitch, 0.4))
    assert res.ok is ok and (ok or res.status == "tilted"), res.reason
    assert ok or ("tilted" in res.reason and proc.counts["tilted"] == 1)
    # 0: no limit
    free = CloudProcessor(load_cloud_config(overrides={"max_tilt": 0.0}), mount=(np.eye(3), np.zeros(3)))
    assert free.process(pts, 1.0, 1.0, [0.0, 0.0, 0.3], rpy_to_quat(roll, pitch, 0.4)).ok
