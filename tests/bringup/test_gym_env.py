"""rtl/WildCourse-v0: the fast loop behind the Gymnasium API, with the teacher between agent and robot."""
from __future__ import annotations

import gymnasium as gym
import numpy as np

import rtl_bringup.gym_env  # noqa: F401  (registers the id)


def _env(**kw):
    return gym.make("rtl/WildCourse-v0", world="flat", max_time_s=kw.pop("max_time_s", 1.0), **kw)


def test_follows_the_gymnasium_api():
    from gymnasium.utils.env_checker import check_env

    env = _env()
    try:
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()


def test_an_episode_runs_to_its_time_limit_with_the_reward_terms():
    # A zero action asks for no attitude correction: the robot rolls over in 0.46 s, which the default
    # teacher profile (h and vx rows) does not see; the `wild` profile's attitude rows take over at tick 3.
    env = _env(max_time_s=0.5, teacher_profile="wild")
    try:
        obs, info = env.reset(seed=0)
        assert obs.shape == (12,) and info["world_seed"] == 0
        steps, total, done = 0, 0.0, False
        while not done:
            obs, r, terminated, truncated, info = env.step(np.zeros(6, np.float32))
            steps += 1
            total += r
            done = terminated or truncated
            assert np.isfinite(r) and set(info["terms"]) >= {"lyapunov", "fall", "energy"}
        assert truncated and not terminated and steps == 25        # 0.5 s of 0.02 s ticks
        assert info["sim_time"] >= 0.5 - 1e-9
    finally:
        env.close()


def test_a_bad_action_never_reaches_the_robot():
    env = _env(max_time_s=0.3)
    try:
        env.reset(seed=0)
        for bad in (np.full(6, np.nan), np.full(6, 5.0)):          # non-finite; outside A (5 x the bound)
            _, r, _, _, info = env.step(bad.astype(np.float32))
            assert info["source"] != "student" and info["reason"].startswith(("student_", "trigger", "teacher"))
            assert np.all(np.isfinite(info["applied_unit"])) and np.all(np.abs(info["applied_unit"]) <= 1.0 + 1e-6)
            assert np.isfinite(r)
    finally:
        env.close()


def test_same_seed_same_episode():
    def run():
        env = _env(max_time_s=0.4)
        try:
            env.reset(seed=3)
            rng = np.random.default_rng(0)
            return [env.step(rng.uniform(-0.2, 0.2, 6).astype(np.float32))[0] for _ in range(20)]
        finally:
            env.close()
    np.testing.assert_array_equal(np.array(run()), np.array(run()))
