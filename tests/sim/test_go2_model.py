"""Go2 MJCF built from config/go2.yaml: masses, geometry, joints, contacts, sensors, standing."""
from __future__ import annotations

import itertools
import math
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from rtl_common.config import ConfigError
from rtl_sim_bridge import go2_model as g


@pytest.fixture(scope="module")
def cfg() -> g.Go2Config:
    return g.load_robot_config()


@pytest.fixture(scope="module")
def model(cfg: g.Go2Config) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(g.robot_only_mjcf(cfg))


def test_total_mass(model: mujoco.MjModel) -> None:
    assert abs(mujoco.mj_getTotalmass(model) - 15.2) < 0.3


def test_link_masses_and_inertias_match_yaml(cfg: g.Go2Config, model: mujoco.MjModel) -> None:
    base = model.body("base")
    assert base.mass[0] == pytest.approx(cfg.trunk.mass)
    np.testing.assert_allclose(base.ipos, cfg.trunk.com)
    np.testing.assert_allclose(sorted(base.inertia), sorted(cfg.trunk.principal_inertia))
    # principal axes = trunk axes rotated 90 deg about y: inertia about trunk x is the smallest
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, base.iquat)
    inertia_trunk = rot.reshape(3, 3) @ np.diag(base.inertia) @ rot.reshape(3, 3).T
    np.testing.assert_allclose(np.diag(inertia_trunk), [0.0245, 0.0981, 0.1070], atol=1e-6)
    for leg in g.LEG_NAMES:
        for part, link in (("hip", cfg.hip), ("thigh", cfg.thigh), ("calf", cfg.calf)):
            body = model.body(f"{leg}_{part}")
            assert body.mass[0] == pytest.approx(link.mass), body.name
            np.testing.assert_allclose(sorted(body.inertia), sorted(link.inertia), err_msg=body.name)


def test_leg_geometry_at_zero_pose(cfg: g.Go2Config, model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    data.qpos[:] = 0.0
    data.qpos[3] = 1.0  # identity base orientation at the world origin
    mujoco.mj_forward(model, data)
    base = data.body("base").xpos
    for leg in g.LEG_NAMES:
        sx, sy = (1 if leg[0] == "F" else -1), (1 if leg[1] == "L" else -1)
        hip, thigh = data.body(f"{leg}_hip").xpos, data.body(f"{leg}_thigh").xpos
        calf, foot = data.body(f"{leg}_calf").xpos, data.geom(f"{leg}_foot").xpos
        np.testing.assert_allclose(hip - base, [sx * 0.1934, sy * 0.0465, 0.0], atol=1e-9)
        np.testing.assert_allclose(thigh - hip, [0.0, sy * 0.0955, 0.0], atol=1e-9)
        np.testing.assert_allclose(calf - thigh, [0.0, 0.0, -0.213], atol=1e-9)
        np.testing.assert_allclose(foot - calf, [0.0, 0.0, -0.213], atol=1e-9)
        np.testing.assert_allclose(data.site(f"{leg}_foot_site").xpos, foot, atol=1e-12)


def test_foot_position_matches_model(cfg: g.Go2Config, model: mujoco.MjModel) -> None:
    rng = np.random.default_rng(0)
    data = mujoco.MjData(model)
    data.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
    data.qpos[7:] = np.array(cfg.stand_pose) + rng.uniform(-0.3, 0.3, 12)
    mujoco.mj_forward(model, data)
    for k, leg in enumerate(g.LEG_NAMES):
        q = data.qpos[7 + 3 * k: 10 + 3 * k]
        np.testing.assert_allclose(g.foot_position(cfg, leg, q), data.geom(f"{leg}_foot").xpos, atol=1e-9)


def test_joints_and_actuators(cfg: g.Go2Config, model: mujoco.MjModel) -> None:
    assert model.joint(0).name == "floating_base" and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert model.joint("floating_base").bodyid[0] == model.body("base").id
    hinge = [model.joint(i).name for i in range(1, model.njnt)]
    assert tuple(hinge) == g.JOINT_NAMES and len(hinge) == 12
    assert g.JOINT_NAMES[:3] == ("FR_hip_joint", "FR_thigh_joint", "FR_calf_joint")
    expected_range = {"hip": (-1.0472, 1.0472), "calf": (-2.7227, -0.8378),
                      "thigh_F": (-1.5708, 3.4907), "thigh_R": (-0.5236, 4.5379)}
    expected_axis = {"hip": (1, 0, 0), "thigh": (0, 1, 0), "calf": (0, 1, 0)}
    for name in g.JOINT_NAMES:
        leg, kind = name.split("_")[:2]
        j = model.joint(name)
        key = f"thigh_{leg[0]}" if kind == "thigh" else kind
        assert j.limited[0]
        np.testing.assert_allclose(j.range, expected_range[key], err_msg=name)
        np.testing.assert_allclose(j.axis, expected_axis[kind], err_msg=name)
        assert model.dof_damping[j.dofadr[0]] == pytest.approx(0.1)
        assert model.dof_armature[j.dofadr[0]] == pytest.approx(0.01)
        assert model.dof_frictionloss[j.dofadr[0]] == pytest.approx(0.2)
    assert model.nu == 12
    for i, name in enumerate(g.JOINT_NAMES):
        act = model.actuator(i)
        limit = 35.55 if name.endswith("calf_joint") else 23.7
        assert act.name == name and model.actuator_trnid[i, 0] == model.joint(name).id
        assert act.gear[0] == 1.0 and model.actuator_ctrllimited[i]
        np.testing.assert_allclose(act.ctrlrange, [-limit, limit])
    np.testing.assert_allclose(cfg.max_joint_speeds, [30, 30, 20] * 4)


def test_feet_and_collision_bits(model: mujoco.MjModel) -> None:
    robot_geoms = [i for i in range(model.ngeom) if model.geom_bodyid[i] != 0]
    assert all(model.geom_group[i] == 1 for i in robot_geoms)
    for a, b in itertools.combinations(robot_geoms, 2):  # no self collision
        assert not (model.geom_contype[a] & model.geom_conaffinity[b]
                    or model.geom_contype[b] & model.geom_conaffinity[a])
    floor = model.geom("floor").id
    for i in robot_geoms:  # everything collides with the world
        assert model.geom_contype[i] & model.geom_conaffinity[floor]
    for name in g.FOOT_GEOMS:
        foot = model.geom(name)
        assert foot.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE
        assert foot.size[0] == pytest.approx(0.022)
        assert foot.friction[0] == pytest.approx(0.7)
        assert foot.condim[0] == 3 and foot.priority[0] == g.FOOT_PRIORITY
        np.testing.assert_allclose(foot.solref, [0.005, 1.0])
    types = {model.geom(i).name.split("_")[-1]: model.geom_type[i] for i in robot_geoms}
    assert types["box"] == mujoco.mjtGeom.mjGEOM_BOX
    assert types["cylinder"] == mujoco.mjtGeom.mjGEOM_CYLINDER
    assert types["capsule"] == mujoco.mjtGeom.mjGEOM_CAPSULE


def test_sensors_sites_and_camera(cfg: g.Go2Config, model: mujoco.MjModel) -> None:
    for name, kind in (("imu_acc", mujoco.mjtSensor.mjSENS_ACCELEROMETER),
                       ("imu_gyro", mujoco.mjtSensor.mjSENS_GYRO),
                       ("imu_quat", mujoco.mjtSensor.mjSENS_FRAMEQUAT)):
        assert model.sensor(name).type[0] == kind
    np.testing.assert_allclose(model.site("imu").pos, [-0.0256, 0.0, 0.0423])
    assert model.site("imu").bodyid[0] == model.body("base").id
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    data.qpos[3:7] = [1, 0, 0, 0]
    mujoco.mj_forward(model, data)
    site, cam = data.site("depth_camera"), data.cam("depth_camera")
    np.testing.assert_allclose(site.xpos - data.body("base").xpos, [0.29, 0.0, 0.03], atol=1e-9)
    np.testing.assert_allclose(cam.xpos, site.xpos, atol=1e-12)
    np.testing.assert_allclose(cam.xmat, site.xmat, atol=1e-12)
    axes = site.xmat.reshape(3, 3)  # columns: site x, y, z in the (level) base frame
    pitch = math.radians(20.0)
    np.testing.assert_allclose(-axes[:, 2], [math.cos(pitch), 0, -math.sin(pitch)], atol=1e-5)  # view
    np.testing.assert_allclose(axes[:, 0], [0, -1, 0], atol=1e-9)  # image right = robot right
    assert axes[2, 1] > 0.9  # image up is roughly world up
    # the quaternion sensor reports the base orientation
    np.testing.assert_allclose(data.sensor("imu_quat").data, data.qpos[3:7], atol=1e-9)


def test_poses_and_heights(cfg: g.Go2Config) -> None:
    assert cfg.home_pose == [0.0, 0.9, -1.8] * 4
    assert cfg.stand_pose == [0.0, 0.6088, -1.2176] * 4
    assert g.standing_height(cfg, cfg.poses.home) == pytest.approx(0.287, abs=0.005)
    assert g.standing_height(cfg, cfg.poses.stand) == pytest.approx(0.3715, abs=0.005)
    q = g.stand_qpos(cfg, 1.0, 2.0, None, math.pi / 2)
    assert q.shape == (19,)
    np.testing.assert_allclose(q[3:7], [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])


@pytest.mark.parametrize("edit, key", [
    (lambda d: d["hip"].update(colour=1), "hip.colour"),
    (lambda d: d["calf"].update(mass=-1.0), "calf.mass"),
    (lambda d: d["foot"].update(radius="big"), "foot.radius"),
    (lambda d: d["motor"].update(torque_limit=[1.0, 2.0]), "motor.torque_limit"),
    (lambda d: d["sim"].update(integrator="leapfrog"), "sim.integrator"),
    (lambda d: d.pop("joint"), "joint"),
])
def test_bad_robot_yaml_names_the_key(tmp_path: Path, edit, key: str) -> None:
    data = yaml.safe_load((g.CONFIG_DIR / "go2.yaml").read_text())
    edit(data)
    path = tmp_path / "go2.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as err:
        g.load_robot_config(path)
    assert err.value.key == key and key in str(err.value)


def _pd_stand(model: mujoco.MjModel, data: mujoco.MjData, q_des: np.ndarray, seconds: float) -> float:
    """Joint PD (kp 50, kd 3.5) at q_des for `seconds`; returns the lowest base height seen, m."""
    lowest = math.inf
    for _ in range(int(round(seconds / model.opt.timestep))):
        data.ctrl[:] = 50.0 * (q_des - data.qpos[7:19]) - 3.5 * data.qvel[6:18]
        mujoco.mj_step(model, data)
        lowest = min(lowest, data.qpos[2])
    return lowest


def test_stands_on_plane_with_joint_pd(cfg: g.Go2Config, model: mujoco.MjModel) -> None:
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("stand").id)
    lowest = _pd_stand(model, data, np.array(cfg.stand_pose), 10.0)
    assert np.all(np.isfinite(data.qpos))
    assert data.qpos[2] > 0.25 and lowest > 0.25
    assert abs(data.qpos[3]) > 0.99  # still upright


def test_modules_do_not_import_ros() -> None:
    code = ("import sys, rtl_sim_bridge.go2_model, rtl_sim_bridge.world; "
            "sys.exit(any(m.split('.')[0] in ('rclpy', 'rosidl_runtime_py') for m in sys.modules))")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
