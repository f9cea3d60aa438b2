"""Worlds from YAML + seed: compile, determinism, validation, course layout, contacts, standing."""
from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from rtl_common.config import ConfigError
from rtl_sim_bridge import go2_model as g
from rtl_sim_bridge import world as w

WAYPOINTS = [(3.0, 1.3), (6.0, -0.65), (9.0, -1.8), (12.0, 0.5)]


@pytest.fixture(scope="module")
def wild_cfg() -> w.WorldConfig:
    return w.load_world_config("wild")


@pytest.fixture(scope="module")
def wild(wild_cfg: w.WorldConfig) -> w.World:
    return w.generate_world(wild_cfg, seed=7)


@pytest.fixture(scope="module")
def wild_model(wild: w.World) -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(wild.mjcf)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + t * (b - a))))


def _gap_to_course(o: w.Obstacle) -> float:
    """Horizontal gap (m) between an obstacle's footprint and the course segments."""
    pts = [np.zeros(2)] + [np.array(p) for p in WAYPOINTS]
    radius = {"box": math.hypot(o.size[0], o.size[1]), "ellipsoid": max(o.size[:2]),
              "cylinder": o.size[0]}[o.shape]
    center = np.array(o.pos[:2])
    return min(_segment_distance(center, a, b) for a, b in zip(pts, pts[1:])) - radius


@pytest.mark.parametrize("name", ["wild", "flat"])
def test_world_compiles_and_steps(name: str) -> None:
    world = w.generate_world(w.load_world_config(name), seed=1)
    model = mujoco.MjModel.from_xml_string(world.mjcf)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("start").id)
    np.testing.assert_allclose(data.qpos, world.start_qpos)
    assert model.nu == 12 and model.body("base").id == 1
    for _ in range(200):
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos))
    assert world.waypoints == WAYPOINTS


def test_same_seed_same_world_different_seed_differs(wild_cfg: w.WorldConfig) -> None:
    a, b, c = (w.generate_world(wild_cfg, s) for s in (3, 3, 4))
    assert a.mjcf == b.mjcf
    np.testing.assert_array_equal(a.hfield.elevation, b.hfield.elevation)
    np.testing.assert_array_equal(a.start_qpos, b.start_qpos)
    assert a.obstacles == b.obstacles and a.icy_patches == b.icy_patches
    assert a.mjcf != c.mjcf
    assert not np.array_equal(a.hfield.elevation, c.hfield.elevation)
    assert [o.pos for o in a.obstacles] != [o.pos for o in c.obstacles]


@pytest.mark.parametrize("edit, key", [
    (lambda d: d["terrain"].update(bumpiness=1.0), "terrain.bumpiness"),
    (lambda d: d.update(colour="red"), "colour"),
    (lambda d: d["terrain"].update(resolution=5.0), "terrain.resolution"),
    (lambda d: d["terrain"]["rough"].update(amplitude=-0.1), "terrain.rough.amplitude"),
    (lambda d: d["obstacles"]["rocks"].update(count=-1), "obstacles.rocks.count"),
    (lambda d: d["stones"].update(count="many"), "stones.count"),
    (lambda d: d["icy_patches"].update(friction=[0.1]), "icy_patches.friction"),
    (lambda d: d["pushes"][0].update(force_n=[1.0, 2.0]), "pushes[0].force_n"),
    (lambda d: d["pushes"][0].update(duration_s=0.0), "pushes[0].duration_s"),
    (lambda d: d.update(waypoints=[[1.0, 2.0], [500.0, 0.0]]), "waypoints[1][0]"),
    (lambda d: d["stones"].update(mass=[2.0, 0.2]), "stones"),
])
def test_bad_world_yaml_names_the_key(tmp_path: Path, edit, key: str) -> None:
    data = yaml.safe_load((w.WORLDS_DIR / "wild.yaml").read_text())
    edit(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError) as err:
        w.load_world_config(path)
    assert err.value.key == key and key in str(err.value)


def test_out_of_range_message_names_the_range(tmp_path: Path) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("waypoints: [[1.0, 0.0]]\nterrain: {resolution: 0.001}\n")
    with pytest.raises(ConfigError, match=r"terrain\.resolution: must be >= 0\.01"):
        w.load_world_config(path)


def test_config_content(wild_cfg: w.WorldConfig, wild: w.World) -> None:
    flat = w.load_world_config("flat")
    assert [tuple(p) for p in flat.waypoints] == WAYPOINTS == [tuple(p) for p in wild_cfg.waypoints]
    assert wild.pushes and all(len(p.force_n) == 3 and p.duration_s > 0 for p in wild.pushes)
    kinds = [o.kind for o in wild.obstacles]
    assert kinds.count("rock") == wild_cfg.obstacles.rocks.count > 0
    assert kinds.count("tree") == wild_cfg.obstacles.trees.count > 0
    assert kinds.count("stone") == wild_cfg.stones.count > 0
    assert len(wild.icy_patches) == wild_cfg.icy_patches.count > 0
    for o in wild.obstacles:
        assert o.static == (o.kind != "stone")
        if not o.static:
            assert 0.2 <= o.mass <= 2.0


def test_hfield_matches_compiled_model(wild: w.World, wild_model: mujoco.MjModel) -> None:
    hf = wild.hfield
    assert hf.shape == (161, 341) and hf.resolution == 0.05 and hf.origin == (-2.0, -4.0)
    geom = wild_model.geom("terrain")
    assert geom.group[0] == w.TERRAIN_GEOM_GROUP
    nrow, ncol = wild_model.hfield_nrow[0], wild_model.hfield_ncol[0]
    heights = geom.pos[2] + wild_model.hfield_data.reshape(nrow, ncol) * wild_model.hfield_size[0, 2]
    np.testing.assert_allclose(heights, hf.elevation, atol=1e-6)
    assert 0.01 < hf.elevation.max() < 0.1 and -0.1 < hf.elevation.min() < -0.01
    # rays straight down hit the terrain where ground_height says (vertices: exact)
    data = mujoco.MjData(wild_model)
    mujoco.mj_forward(wild_model, data)
    rng = np.random.default_rng(0)
    groups = np.array([0, 0, 1, 0, 0, 0], np.uint8)  # terrain only
    geomid = np.zeros(1, np.int32)
    for _ in range(50):
        i, j = rng.integers(1, nrow - 1), rng.integers(1, ncol - 1)
        x, y = hf.origin[0] + j * hf.resolution, hf.origin[1] + i * hf.resolution
        dist = mujoco.mj_ray(wild_model, data, np.array([x, y, 1.0]), np.array([0, 0, -1.0]),
                             groups, 1, -1, geomid)
        assert 1.0 - dist == pytest.approx(hf.elevation[i, j], abs=1e-5)
        assert hf.height(x, y) == pytest.approx(hf.elevation[i, j], abs=1e-12)
    assert wild.ground_height(-50.0, 0.0) == 0.0  # outside the grid


def test_geom_groups(wild_model: mujoco.MjModel) -> None:
    for i in range(wild_model.ngeom):
        name = wild_model.geom(i).name
        robot = wild_model.body_rootid[wild_model.geom_bodyid[i]] == wild_model.body("base").id
        expected = 1 if robot else 2 if name == "terrain" else 0
        assert wild_model.geom_group[i] == expected, name


def test_start_area_flat_and_free(wild_cfg: w.WorldConfig) -> None:
    for seed in range(5):
        world = w.generate_world(wild_cfg, seed)
        hf = world.hfield
        ys, xs = np.meshgrid(hf.origin[1] + hf.resolution * np.arange(hf.shape[0]),
                             hf.origin[0] + hf.resolution * np.arange(hf.shape[1]), indexing="ij")
        assert np.all(hf.elevation[np.hypot(xs, ys) <= 0.8] == 0.0)
        assert np.all(hf.elevation[xs < wild_cfg.terrain.flat_x] == 0.0)
        for o in world.obstacles:
            assert math.hypot(*o.pos[:2]) - o.footprint_radius >= 0.8, o.name
        for p in world.icy_patches:
            assert not p.contains(np.array(0.0), np.array(0.0))
        x, y, z, yaw = world.start_pose
        assert (x, y, yaw) == (0.0, 0.0, 0.0)
        assert z == pytest.approx(g.standing_height(g.load_robot_config(), (0, 0.6088, -1.2176)) + 0.005)


def test_nothing_touches_at_start(wild_cfg: w.WorldConfig) -> None:
    for seed in range(10):
        world = w.generate_world(wild_cfg, seed)
        model = mujoco.MjModel.from_xml_string(world.mjcf)
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, model.key("start").id)
        assert data.ntree_awake == 1  # stones start asleep; the robot never sleeps
        mujoco.mj_forward(model, data)  # (wakes every body)
        assert data.ncon == 0, [(model.geom(c.geom1).name, model.geom(c.geom2).name) for c in data.contact]


def test_obstacles_off_the_course_but_some_near(wild_cfg: w.WorldConfig) -> None:
    clearance = wild_cfg.obstacles.path_clearance
    for seed in range(5):
        statics = w.generate_world(wild_cfg, seed).static_obstacles
        gaps = [_gap_to_course(o) for o in statics]
        assert min(gaps) >= clearance - 1e-9
        assert sum(gap <= 2.0 for gap in gaps) >= 2


def test_icy_patch_contacts_use_ice_friction(wild: w.World, wild_model: mujoco.MjModel) -> None:
    cfg = g.load_robot_config()
    patch = wild.icy_patches[0]
    ice = wild_model.geom(patch.name)
    mu_ice = w.load_world_config("wild").icy_patches.friction
    assert mu_ice < 0.5 and ice.friction[0] == pytest.approx(mu_ice) and ice.priority[0] > g.FOOT_PRIORITY
    # the ice top is flush with the levelled ground around it
    cx, cy = patch.center
    hx, hy = patch.half_size
    assert wild.hfield.height(cx + hx + 0.05, cy) == pytest.approx(patch.z_top, abs=1e-3)
    assert ice.pos[2] + ice.size[2] == pytest.approx(patch.z_top)
    data = mujoco.MjData(wild_model)
    mujoco.mj_resetDataKeyframe(wild_model, data, wild_model.key("start").id)
    data.qpos[:3] = [cx, cy, patch.z_top + g.standing_height(cfg, cfg.poses.stand) + 0.002]
    q_des = np.array(cfg.stand_pose)
    for _ in range(100):
        data.ctrl[:] = 50.0 * (q_des - data.qpos[7:19]) - 3.5 * data.qvel[6:18]
        mujoco.mj_step(wild_model, data)
    feet = {wild_model.geom(n).id for n in g.FOOT_GEOMS}
    on_ice = [c for c in data.contact[:data.ncon] if {c.geom1, c.geom2} & feet and ice.id in (c.geom1, c.geom2)]
    assert len(on_ice) >= 4
    for c in on_ice:
        assert c.friction[0] == pytest.approx(mu_ice)
        np.testing.assert_allclose(c.solref, [0.005, 1.0])


def _pd_stand(model: mujoco.MjModel, data: mujoco.MjData, q_des: np.ndarray, seconds: float) -> float:
    lowest = math.inf
    for _ in range(int(round(seconds / model.opt.timestep))):
        data.ctrl[:] = 50.0 * (q_des - data.qpos[7:19]) - 3.5 * data.qvel[6:18]
        mujoco.mj_step(model, data)
        lowest = min(lowest, data.qpos[2])
    return lowest


@pytest.mark.parametrize("name, seed", [("wild", 7), ("wild", 11), ("flat", 0)])
def test_stands_at_start_pose(name: str, seed: int) -> None:
    world = w.generate_world(w.load_world_config(name), seed)
    model = mujoco.MjModel.from_xml_string(world.mjcf)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("start").id)
    feet = {model.geom(n).id for n in g.FOOT_GEOMS}
    lowest = _pd_stand(model, data, np.array(g.load_robot_config().stand_pose), 10.0)
    assert data.qpos[2] - world.ground_height(0.0, 0.0) > 0.25 and lowest > 0.25
    assert abs(data.qpos[3]) > 0.99
    robot = {i for i in range(model.ngeom) if model.body_rootid[model.geom_bodyid[i]] == model.body("base").id}
    touching = {gid for c in data.contact[:data.ncon] for gid in (c.geom1, c.geom2)} & robot
    assert touching == feet  # on four feet, nothing else touches


@pytest.mark.parametrize("pushes", [True, False])
def test_push_schedule_moves_the_base_unless_switched_off(pushes: bool) -> None:
    """A scheduled push (world YAML) moves the base sideways; the bridge's ``pushes: false`` removes it."""
    from rtl_sim_bridge.sim_config import load_sim_config
    from rtl_sim_bridge.simulator import Simulator

    push = {"time_s": 0.1, "force_n": [0.0, 300.0, 0.0], "duration_s": 0.1}
    world_cfg = w.load_world_config("flat", overrides={"pushes": [push]})
    sim = Simulator(load_sim_config(overrides={"world": "flat", "camera_enabled": False, "pushes": pushes}),
                    world_cfg=world_cfg)
    sim.step(int(round(0.25 / sim.dt)))
    vy = float(sim.ground_truth().lin_vel_world[1])
    if pushes:
        assert vy > 1.0, vy          # 30 N s on the 15 kg robot: about 2 m/s
    else:
        assert abs(vy) < 0.2, vy
