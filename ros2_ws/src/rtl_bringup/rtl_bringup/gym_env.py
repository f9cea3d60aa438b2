"""The fast loop as a Gymnasium environment: ``gymnasium.make("rtl/WildCourse-v0")``.

Importing this module registers the id. One step is one control tick (0.02 s). The agent is the
HP-Student: its action is a unit action ``u`` in [-1, 1]^6 (``a = scale * u``, the student's
``action`` config), its observation the normalised ``[d_wp, psi_wp, e]`` (``observation`` config).
With the teacher on (the default) the HA-Teacher and the coordinator sit between the agent and the
robot exactly as in the ROS graph: the action is a *proposal*; ``info["source"]`` says who acted and
``info["applied_unit"]`` what was applied (the paper's eq. 21: learn from that, not from ``u``, on
teacher ticks). A non-finite or out-of-set proposal never reaches the robot.

Reward: REFERENCE §4 (``rtl_locomotion.student.reward``), each term in ``info["terms"]``.
``terminated``: a fall or the course done; ``truncated``: the episode's sim-time limit.
"""
from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from rtl_bringup.fast_loop import FastLoop, LoopOptions, Sensed
from rtl_bringup.runtime_learning import RUNTIME_CONFIG, step_reward
from rtl_locomotion.student.config import load_student_config
from rtl_locomotion.student.normalization import Normalization
from rtl_locomotion.student.reward import Reward

ENV_ID = "rtl/WildCourse-v0"


class WildCourseEnv(gym.Env):
    """See the module docstring. ``loop_options`` are :class:`LoopOptions` fields (world, teacher ...)."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, world: str = "wild", teacher: bool = True, max_time_s: float = 90.0,
                 navigation: bool | None = None, student_config: str | None = None, **loop_options: Any) -> None:
        cfg = load_student_config(student_config or RUNTIME_CONFIG)
        self.norm = Normalization.from_config(cfg)
        self.reward = Reward(cfg.reward)
        clip = float(self.norm.obs.clip)
        self.observation_space = gym.spaces.Box(-clip, clip, shape=(len(self.norm.obs.scale),), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(len(self.norm.action.scale),), dtype=np.float32)
        nav = (world != "flat") if navigation is None else navigation
        self.loop = FastLoop(LoopOptions(world=world, teacher=teacher, max_time_s=max_time_s, navigation=nav,
                                         **loop_options))
        self._sensed: Sensed | None = None
        self._next_seed = int(self.loop.opts.seed)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        """A new episode; ``seed`` picks the world (default: the next seed after the last episode's)."""
        super().reset(seed=seed)
        world_seed = self._next_seed if seed is None else int(seed)
        self._next_seed = world_seed + 1
        self.loop.reset(world_seed)
        self._sensed = self.loop.sense()
        return self.norm.obs.normalize(self._sensed.obs), {"world_seed": world_seed}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._sensed is None:
            raise RuntimeError("call reset() before step()")
        u = np.asarray(action, dtype=float).reshape(-1)
        proposal = self.norm.action.scale * u        # unscaled as given: the coordinator judges it, not us
        loop = self.loop
        rec = loop.act(self._sensed, proposal)
        reached_before = loop.waypoints_reached
        fell = loop.sim.fallen()
        collision = bool(loop.sim.body_collisions())
        goal = loop.course_done
        terminated = fell or goal
        truncated = not terminated and loop.sim.time >= loop.opts.max_time_s - 1e-9
        if terminated or truncated:
            obs_next, e_next, reached = rec.obs, rec.e, goal
            self._sensed = None
        else:
            self._sensed = loop.sense()
            obs_next, e_next = self._sensed.obs, self._sensed.e
            reached = loop.waypoints_reached > reached_before
        r, terms = step_reward(self.reward, rec, obs_next, e_next, reached=reached, goal=goal,
                               collision=collision, fell=fell)
        info = {"source": rec.source, "reason": rec.reason, "certified": rec.certified,
                "applied_unit": self.norm.action.to_unit(rec.applied).astype(np.float32),
                "terms": terms.as_dict(), "fell": fell, "collision": collision,
                "waypoints": loop.waypoints_reached, "sim_time": loop.sim.time}
        return self.norm.obs.normalize(obs_next), float(r), bool(terminated), bool(truncated), info

    def close(self) -> None:
        self.loop.close()


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="rtl_bringup.gym_env:WildCourseEnv")
