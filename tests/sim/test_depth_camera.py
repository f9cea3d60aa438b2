"""Tests of the ROS-free ray-cast depth camera (rtl_sim_bridge.depth_camera).

Run:  PYTHONPATH=ros2_ws/src/rtl_common:ros2_ws/src/rtl_sim_bridge python -m pytest tests/sim/test_depth_camera.py -q
Benchmark report:  same PYTHONPATH, python tests/sim/test_depth_camera.py
"""
from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from rtl_common.config import ConfigError, from_dict
from rtl_sim_bridge.depth_camera import DepthCamera, DepthCameraConfig, bench_depth_camera

# Site orientation looking along world +x: site x (image right) = -y, site y (image up) = +z.
LOOK_X = 'xyaxes="0 -1 0 0 0 1"'
GROUP2_ONLY = np.array([0, 0, 1, 0, 0, 0], dtype=np.uint8)


def _look_down_x(pitch_deg: float) -> str:
    """xyaxes of a site looking along +x, pitched down by pitch_deg."""
    p = np.radians(pitch_deg)
    return f'xyaxes="0 -1 0 {np.sin(p):.9f} 0 {np.cos(p):.9f}"'


def _world(body: str, asset: str = "") -> tuple[mujoco.MjModel, mujoco.MjData]:
    xml = f"<mujoco><asset>{asset}</asset><worldbody>{body}</worldbody></mujoco>"
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _cfg(**kw) -> DepthCameraConfig:
    kw.setdefault("noise_std", 0.0)
    return DepthCameraConfig(**kw)


def _world_rays(cam: DepthCamera, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    origin = np.array(data.site_xpos[cam.site_id])
    dirs = cam._dirs_site @ data.site_xmat[cam.site_id].reshape(3, 3).T
    return origin, dirs


def _mj_ray_ranges(model, data, origin, dirs, groups=GROUP2_ONLY) -> np.ndarray:
    gid = np.zeros(1, dtype=np.int32)
    out = np.array([mujoco.mj_ray(model, data, origin, v, groups, 1, -1, gid) for v in dirs])
    return np.where(out >= 0.0, out, np.inf)


# --- primitives --------------------------------------------------------------------------------

def _box_wall(distance: float, robot: str = "") -> tuple[mujoco.MjModel, mujoco.MjData]:
    """A wall (box, group 0) whose near face is `distance` ahead of a camera looking along +x."""
    return _world(f"""
      <geom type="box" group="0" pos="{distance + 0.5} 0 0" size="0.5 40 40"/>
      <body name="robot">{robot}<site name="depth_camera" {LOOK_X}/></body>""")


def test_box_at_known_distance():
    model, data = _box_wall(2.0)
    cam = DepthCamera(model, _cfg())
    pts = cam.capture(data)
    assert pts.dtype == np.float32 and pts.shape == (cam.n_rays, 3)
    assert np.abs(pts[:, 2] - 2.0).max() < 0.01            # depth = distance to the face
    world = cam.capture_world(data)
    assert np.abs(world[:, 0] - 2.0).max() < 0.01           # all on the plane x = 2


def test_depth_image_and_intrinsics():
    model, data = _box_wall(3.0)
    cam = DepthCamera(model, _cfg(width=16, height=12, fov_deg=70.0))
    img = cam.depth_image(data)
    assert img.shape == (12, 16) and img.dtype == np.float32
    assert np.allclose(img, 3.0, atol=1e-3)
    fx, fy, cx, cy = cam.intrinsics
    pts = cam.capture(data).astype(np.float64)
    u = fx * pts[:, 0] / pts[:, 2] + cx
    v = fy * pts[:, 1] / pts[:, 2] + cy
    cols, rows = np.meshgrid(np.arange(16), np.arange(12))
    assert np.allclose(u, cols.ravel(), atol=1e-3) and np.allclose(v, rows.ravel(), atol=1e-3)


def test_robot_geoms_are_ignored():
    # A robot "arm" (group 1) right in front of the lens, a robot shell around it: invisible.
    robot = ('<geom type="box" group="1" pos="0.4 0 0" size="0.05 0.5 0.5"/>'
             '<geom type="sphere" group="1" size="0.15"/>')
    model, data = _box_wall(2.0, robot=robot)
    cam = DepthCamera(model, _cfg())
    origin, dirs = _world_rays(cam, data)
    # Sanity: unfiltered rays do hit the robot (shell from inside, or the arm) first.
    assert np.all(_mj_ray_ranges(model, data, origin, dirs[::97], None) <= 0.35 + 1e-9)
    pts = cam.capture(data)
    assert pts.shape[0] == cam.n_rays and np.abs(pts[:, 2] - 2.0).max() < 0.01


def test_points_beyond_max_range_are_dropped():
    cam_cfg = _cfg(max_range=10.0)
    far_model, far_data = _box_wall(12.0)
    assert DepthCamera(far_model, cam_cfg).capture(far_data).shape == (0, 3)
    # Depth (optical z) is gated, not the slant range: a wall at 9.5 m is seen in every pixel.
    model, data = _box_wall(9.5)
    pts = DepthCamera(model, cam_cfg).capture(data)
    assert pts.shape[0] == cam_cfg.width * cam_cfg.height and pts[:, 2].max() <= 10.0
    near_model, near_data = _box_wall(0.05)
    assert DepthCamera(near_model, _cfg(min_range=0.1)).capture(near_data).shape == (0, 3)


@pytest.mark.parametrize("centre, check", [
    ((3.0, 0.0, 0.0), lambda p: abs(p[0]) < 0.02 and abs(p[1]) < 0.02 and p[2] > 2.5),   # ahead
    ((3.0, -1.0, 0.0), lambda p: p[0] > 0.5 and abs(p[1]) < 0.02),                       # right
    ((3.0, 0.0, -1.0), lambda p: p[1] > 0.5 and abs(p[0]) < 0.02),                       # below
    ((3.0, 0.0, 1.0), lambda p: p[1] < -0.5 and abs(p[0]) < 0.02),                       # above
])
def test_optical_frame_convention(centre, check):
    """REP-103 optical frame: x right, y down, z forward."""
    c = " ".join(str(v) for v in centre)
    model, data = _world(f'<geom type="sphere" group="0" pos="{c}" size="0.2"/>'
                         f'<site name="depth_camera" {LOOK_X}/>')
    cam = DepthCamera(model, _cfg())
    pts = cam.capture(data)
    assert pts.shape[0] > 3
    assert check(pts.mean(axis=0))
    assert np.all(pts[:, 2] > 0)
    world = cam.capture_world(data)
    assert np.abs(np.linalg.norm(world - np.array(centre), axis=1) - 0.2).max() < 1e-3


def test_seeded_noise_is_reproducible():
    model, data = _box_wall(2.0)
    cfg = DepthCameraConfig(noise_std=0.01)
    a, b = DepthCamera(model, cfg, seed=7), DepthCamera(model, cfg, seed=7)
    frames_a = [a.capture(data) for _ in range(3)]
    frames_b = [b.capture(data) for _ in range(3)]
    for fa, fb in zip(frames_a, frames_b):
        np.testing.assert_array_equal(fa, fb)
    assert not np.array_equal(frames_a[0], frames_a[1])      # fresh noise every frame
    assert not np.array_equal(frames_a[0], DepthCamera(model, cfg, seed=8).capture(data))
    err = np.concatenate([f[:, 2] for f in frames_a]) - 2.0
    assert abs(err.mean()) < 1e-3 and 0.008 < err.std() < 0.012
    # Noise moves points along their rays: x/z and y/z are unchanged.
    clean = DepthCamera(model, _cfg()).capture(data)
    np.testing.assert_allclose(frames_a[0][:, :2] / frames_a[0][:, 2:], clean[:, :2] / clean[:, 2:], atol=1e-5)


# --- height field ------------------------------------------------------------------------------

HF_ROWS, HF_COLS, HF_SIZE = 25, 35, (1.7, 1.2, 0.4, 0.1)


def _hfield_world(site: str, geom_pose: str = "", extra: str = "", profile: str = "sine"):
    """A small group-2 height field (ramp + sine, or a sharp ridge profile) and a camera site."""
    rx, ry, zt, zb = HF_SIZE
    model, data = _world(
        f'<geom name="terrain" type="hfield" hfield="terrain" group="2" {geom_pose}/>'
        f'{extra}<site name="depth_camera" {site}/>',
        asset=f'<hfield name="terrain" nrow="{HF_ROWS}" ncol="{HF_COLS}" size="{rx} {ry} {zt} {zb}"/>')
    yy, xx = np.meshgrid(np.linspace(-ry, ry, HF_ROWS), np.linspace(-rx, rx, HF_COLS), indexing="ij")
    if profile == "sine":
        elev = 0.15 + 0.35 * (xx + rx) / (2 * rx) + 0.25 * np.sin(3.0 * xx) * np.cos(2.5 * yy) + 0.25
    else:                                       # one-vertex ridges every 4 columns: thin features
        elev = 0.2 + 0.6 * ((np.arange(HF_COLS) % 4) == 2)[None, :] * np.ones_like(xx)
    model.hfield_data[:] = np.clip(elev, 0.0, 1.0).ravel()
    mujoco.mj_forward(model, data)
    return model, data


HF_VIEWS = {
    "oblique": ('pos="-1.2 0.2 0.9" ' + _look_down_x(35.0), ""),
    "grazing": ('pos="-1.6 -0.3 0.45" ' + _look_down_x(8.0), ""),
    "down": ('pos="0.3 0.1 1.2" xyaxes="1 0 0 0 1 0"', ""),
    "walls": ('pos="-2.6 0.1 0.12" ' + LOOK_X, ""),
    "below": ('pos="0.2 -0.1 -0.5" xyaxes="1 0 0 0 -1 0"', ""),
    "rotated": ('pos="-1.9 -1.4 1.0" xyaxes="0.6 -0.8 0 0.3 0.2 0.93"', 'pos="0.3 -0.2 0.1" euler="8 -12 30"'),
}


@pytest.mark.parametrize("view", sorted(HF_VIEWS))
@pytest.mark.parametrize("profile", ["sine", "ridges"])
def test_hfield_matches_mj_ray(view, profile):
    site, pose = HF_VIEWS[view]
    model, data = _hfield_world(site, pose, profile=profile)
    cam = DepthCamera(model, _cfg(width=32, height=24, max_range=20.0))
    assert not cam._use_multiray and len(cam._hfields) == 1
    ours = cam.ranges(data)
    ref = _mj_ray_ranges(model, data, *_world_rays(cam, data))
    np.testing.assert_array_equal(np.isfinite(ours), np.isfinite(ref))
    hit = np.isfinite(ref)
    assert hit.sum() > 50
    assert np.abs(ours[hit] - ref[hit]).max() < 0.01          # measured: ~1e-6 m
    # capture() agrees with the reference points too (depth-gated, noise free).
    depth = ref * cam._cos
    inside = hit & (depth >= cam.cfg.min_range) & (depth <= cam.cfg.max_range)
    np.testing.assert_allclose(cam.capture(data), cam.rays_optical[inside] * depth[inside, None], atol=0.01)


def test_hfield_random_fields_match_mj_ray():
    """Random grids (noise, spikes, waves), sizes, geom poses and camera poses vs mj_ray."""
    rng = np.random.default_rng(3)
    checked = 0
    for trial in range(12):
        nrow, ncol = (int(v) for v in rng.integers(2, 30, 2))
        rx, ry, zt, zb = rng.uniform(0.3, 2.0), rng.uniform(0.3, 2.0), rng.uniform(0.1, 0.8), rng.uniform(0.02, 0.3)
        pos, euler = rng.uniform(-0.3, 0.3, 3), rng.uniform(-25, 25, 3)
        cam_pos = np.array([rng.uniform(-1.5 * rx, 1.5 * rx), rng.uniform(-1.5 * ry, 1.5 * ry), rng.uniform(1.0, 2.0)])
        fwd = np.array([rng.uniform(-rx, rx), rng.uniform(-ry, ry), 0.0]) - cam_pos
        fwd /= np.linalg.norm(fwd)
        right = np.cross(fwd, [0.0, 0.0, 1.0])
        right /= np.linalg.norm(right)
        up = np.cross(right, fwd)
        model, data = _world(
            f'<geom type="hfield" hfield="h" group="2" pos="{pos[0]} {pos[1]} {pos[2]}" '
            f'euler="{euler[0]} {euler[1]} {euler[2]}"/>'
            f'<site name="depth_camera" pos="{cam_pos[0]} {cam_pos[1]} {cam_pos[2]}" '
            f'xyaxes="{right[0]} {right[1]} {right[2]} {up[0]} {up[1]} {up[2]}"/>',
            asset=f'<hfield name="h" nrow="{nrow}" ncol="{ncol}" size="{rx} {ry} {zt} {zb}"/>')
        yy, xx = np.meshgrid(np.linspace(0, 1, nrow), np.linspace(0, 1, ncol), indexing="ij")
        elev = (rng.random((nrow, ncol)), (rng.random((nrow, ncol)) > 0.8) * 1.0,
                0.5 + 0.5 * np.sin(7 * xx + 3 * yy))[trial % 3]
        model.hfield_data[:] = elev.ravel()
        mujoco.mj_forward(model, data)
        cam = DepthCamera(model, _cfg(width=20, height=15, max_range=30.0, fov_deg=float(rng.uniform(40, 110))),
                          hfield_seg_cells=int(rng.integers(1, 7)))
        ours = cam.ranges(data)
        ref = _mj_ray_ranges(model, data, *_world_rays(cam, data))
        ref[ref > cam._range_cut] = np.inf
        np.testing.assert_array_equal(np.isfinite(ours), np.isfinite(ref), err_msg=f"trial {trial}")
        hit = np.isfinite(ref)
        if hit.any():
            assert np.abs(ours[hit] - ref[hit]).max() < 1e-3, f"trial {trial}"
        checked += int(hit.sum())
    assert checked > 1000


def _surface_height(model, x, y, interp):
    """Reference surface height at local (x, y) of height field 0, straight from the grid."""
    rx, ry, zt, _ = model.hfield_size[0]
    nrow, ncol = model.hfield_nrow[0], model.hfield_ncol[0]
    elev = model.hfield_data.reshape(nrow, ncol) * zt
    gx, gy = (x + rx) / (2 * rx) * (ncol - 1), (y + ry) / (2 * ry) * (nrow - 1)
    c, r = np.minimum(np.floor(gx).astype(int), ncol - 2), np.minimum(np.floor(gy).astype(int), nrow - 2)
    fx, fy = gx - c, gy - r
    h00, h01, h10, h11 = elev[r, c], elev[r, c + 1], elev[r + 1, c], elev[r + 1, c + 1]
    if interp == "bilinear":
        return h00 * (1 - fx) * (1 - fy) + h01 * fx * (1 - fy) + h10 * (1 - fx) * fy + h11 * fx * fy
    upper = fx >= fy                            # MuJoCo's split along (r,c)-(r+1,c+1)
    return np.where(upper, h00 + fx * (h01 - h00) + fy * (h11 - h01), h00 + fx * (h11 - h10) + fy * (h10 - h00))


@pytest.mark.parametrize("interp", ["triangles", "bilinear"])
def test_hfield_hits_lie_on_the_surface(interp):
    model, data = _hfield_world('pos="-1.0 0.0 0.8" ' + _look_down_x(40.0))
    cam = DepthCamera(model, _cfg(width=24, height=18, hfield_interp=interp))
    world = cam.capture_world(data)
    on_top = (np.abs(world[:, 0]) < HF_SIZE[0] - 1e-3) & (np.abs(world[:, 1]) < HF_SIZE[1] - 1e-3)
    assert on_top.sum() > 100
    p = world[on_top]
    assert np.abs(p[:, 2] - _surface_height(model, p[:, 0], p[:, 1], interp)).max() < 1e-4   # ~1e-6
    if interp == "bilinear":                    # a different surface, but close on this grid
        ref = _mj_ray_ranges(model, data, *_world_rays(cam, data))
        ours = cam.ranges(data)
        both = np.isfinite(ref) & np.isfinite(ours)
        assert np.abs(ours[both] - ref[both]).max() < 0.03


def test_hfield_refresh_after_data_change():
    model, data = _hfield_world('pos="0 0 1.2" xyaxes="1 0 0 0 1 0"')
    cam = DepthCamera(model, _cfg(width=8, height=6))
    model.hfield_data[:] = 0.5
    cam.refresh_hfield()
    np.testing.assert_allclose(cam.capture_world(data)[:, 2], 0.5 * HF_SIZE[2], atol=1e-4)


def test_nearest_of_obstacles_and_terrain_robot_ignored():
    extra = ('<geom type="box" group="0" pos="-0.2 0.1 0.4" size="0.15 0.15 0.15"/>'
             '<body pos="-1.0 0 0.8"><geom type="box" group="1" pos="0.25 0 -0.1" size="0.1 0.6 0.06"/></body>')
    site = 'pos="-1.0 0 0.8" ' + _look_down_x(30.0)
    model, data = _hfield_world(site, extra=extra)
    cam = DepthCamera(model, _cfg(width=32, height=24))
    assert cam._use_multiray and len(cam._hfields) == 1
    ours = cam.ranges(data)
    ref = _mj_ray_ranges(model, data, *_world_rays(cam, data), groups=np.array([1, 0, 1, 0, 0, 0], np.uint8))
    np.testing.assert_array_equal(np.isfinite(ours), np.isfinite(ref))
    hit = np.isfinite(ref)
    assert np.abs(ours[hit] - ref[hit]).max() < 0.01
    boxed = _mj_ray_ranges(model, data, *_world_rays(cam, data), groups=np.array([1, 0, 0, 0, 0, 0], np.uint8))
    assert np.isfinite(boxed).sum() > 30                      # the obstacle box is in view
    robot = _mj_ray_ranges(model, data, *_world_rays(cam, data), groups=np.array([0, 1, 0, 0, 0, 0], np.uint8))
    assert np.isfinite(robot).sum() > 30                      # so is the robot, but it is not seen


def test_empty_world_returns_no_points():
    model, data = _world(f'<site name="depth_camera" {LOOK_X}/>')
    pts = DepthCamera(model, _cfg()).capture(data)
    assert pts.shape == (0, 3) and pts.dtype == np.float32


# --- config ------------------------------------------------------------------------------------

def test_config_defaults_and_validation():
    cfg = DepthCameraConfig()
    assert (cfg.width, cfg.height, cfg.fov_deg, cfg.min_range, cfg.max_range, cfg.noise_std, cfg.rate_hz) == \
        (64, 48, 90.0, 0.1, 10.0, 0.005, 10.0)
    assert from_dict(DepthCameraConfig, {"width": 32, "max_range": 5}).max_range == 5.0
    for bad in ({"width": 0}, {"fov_deg": 180.0}, {"noise_std": -0.1}, {"rate_hz": 0.0},
                {"min_range": 5.0, "max_range": 4.0}, {"hfield_interp": "cubic"}, {"colour": 1}):
        with pytest.raises(ConfigError):
            from_dict(DepthCameraConfig, bad, "camera.yaml")
    model, _ = _box_wall(2.0)
    with pytest.raises(ConfigError):
        DepthCamera(model, DepthCameraConfig(height=-1))       # constructed directly, still checked
    with pytest.raises(ValueError):
        DepthCamera(model, DepthCameraConfig(), site_name="nope")


# --- benchmark ---------------------------------------------------------------------------------

def bench_world(nrow: int = 160, ncol: int = 340, n_obstacles: int = 40, pitch_deg: float = 30.0,
                cell: float = 0.05, seed: int = 0) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Benchmark world: ncol x nrow terrain (`cell` m grid, hills + ~1 cm roughness, group 2),
    n_obstacles primitives and a floor plane (group 0), a robot (group 1) carrying the camera."""
    rng = np.random.default_rng(seed)
    rx, ry = cell * (ncol - 1) / 2, cell * (nrow - 1) / 2
    kinds = ("box", "sphere", "cylinder", "capsule", "ellipsoid")
    geoms = []
    for i in range(n_obstacles):
        kind = kinds[i % len(kinds)]
        s = rng.uniform(0.05, 0.25, 3)
        size = {"box": s, "sphere": s[:1], "cylinder": s[:2], "capsule": s[:2], "ellipsoid": s}[kind]
        geoms.append(f'<geom type="{kind}" group="0" pos="{rng.uniform(-rx + 2, rx):.3f} '
                     f'{rng.uniform(-ry, ry):.3f} {rng.uniform(0.1, 0.5):.3f}" '
                     f'euler="{rng.uniform(0, 90):.1f} {rng.uniform(0, 90):.1f} 0" '
                     f'size="{" ".join(f"{v:.3f}" for v in size)}"/>')
    model, data = _world(
        f"""<geom type="plane" group="0" size="30 30 0.1" pos="0 0 -0.05"/>
        <geom name="terrain" type="hfield" hfield="terrain" group="2"/>
        {''.join(geoms)}
        <body name="robot" pos="{-rx + 1.5} 0 0.9"><freejoint/>
          <geom type="box" size="0.3 0.15 0.08" group="1"/>
          <geom type="sphere" size="0.08" pos="0.3 0 0.05" group="1"/>
          <site name="depth_camera" pos="0.32 0 0.05" {_look_down_x(pitch_deg)}/>
        </body>""",
        asset=f'<hfield name="terrain" nrow="{nrow}" ncol="{ncol}" size="{rx} {ry} 0.6 0.1"/>')
    yy, xx = np.meshgrid(np.linspace(-ry, ry, nrow), np.linspace(-rx, rx, ncol), indexing="ij")
    elev = 0.5 + 0.25 * np.sin(0.9 * xx) * np.cos(1.3 * yy) + 0.1 * np.sin(3.1 * xx + 1.0)
    elev += 0.02 * rng.standard_normal(elev.shape)
    model.hfield_data[:] = np.clip(elev, 0.0, 1.0).ravel()
    mujoco.mj_forward(model, data)
    return model, data


def test_benchmark_runs_and_agrees_with_mj_multiray():
    model, data = bench_world()
    res = bench_depth_camera(model, data, DepthCameraConfig(), n=5)
    print(json.dumps(res))
    assert res["n_rays"] == 64 * 48 and res["n_points"] > 1000
    assert res["mismatch_rays"] == 0 and res["max_abs_diff_m"] < 0.01
    assert res["mean_ms"] < res["multiray_all_mean_ms"]


if __name__ == "__main__":
    for cell_size in (0.05, 0.025):
        for pitch in (30.0, 10.0, 60.0):
            m, d = bench_world(pitch_deg=pitch, cell=cell_size)
            out = bench_depth_camera(m, d, DepthCameraConfig(), n=50)
            print(f"cell {cell_size} m, pitch {pitch:2.0f} deg:",
                  json.dumps({k: round(v, 3) if isinstance(v, float) else v for k, v in out.items()}))
