"""Trivial tasks on which the student's learner must learn (tests and sanity checks), ROS-free.

:class:`DoubleIntegrator` is a 1-D double integrator with a quadratic cost: state ``[x, v]``, unit action
``u in [-1, 1]`` scaled to an acceleration, reward ``-(x^2 + c_v v^2 + c_u u^2) dt``. A PD law is near
optimal, an untrained (≈ zero-action) policy lets the initial velocity carry the mass away.
:func:`train_toy` runs the same loop the runtime-learning runner runs (act, step, store, notify the
learner), with the learner inline, and returns the evaluation return before and after.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from rtl_locomotion.student.agent import Agent
from rtl_locomotion.student.config import AgentConfig, LearnerConfig
from rtl_locomotion.student.learner import BackgroundLearner
from rtl_locomotion.student.replay_buffer import SOURCE_STUDENT, ReplayBuffer


class DoubleIntegrator(gym.Env[np.ndarray, np.ndarray]):
    """``x'' = max_accel * u`` between walls at ``+-x_limit`` (inelastic); episodes of ``horizon`` steps
    (truncated, never terminated)."""

    metadata = {"render_modes": []}

    def __init__(self, dt: float = 0.1, horizon: int = 50, max_accel: float = 2.0, c_v: float = 0.1,
                 c_u: float = 0.01, x0: float = 1.0, v0: float = 0.5, x_limit: float = 2.0) -> None:
        self.dt, self.horizon, self.max_accel, self.c_v, self.c_u = dt, horizon, max_accel, c_v, c_u
        self.x_limit = x_limit
        self.x0, self.v0 = x0, v0
        v_max = v0 + max_accel * dt * horizon
        high = np.array([x_limit, v_max], dtype=np.float32)
        self.observation_space = gym.spaces.Box(-high, high, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._s = np.zeros(2)
        self._t = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._s = np.array([self.np_random.uniform(-self.x0, self.x0), self.np_random.uniform(-self.v0, self.v0)])
        self._t = 0
        return self._s.astype(np.float32), {}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        u = float(np.clip(np.asarray(action, dtype=float).reshape(-1)[0], -1.0, 1.0))
        x, v = self._s
        v = v + self.max_accel * u * self.dt
        x = x + v * self.dt
        if abs(x) > self.x_limit:          # a wall: the mass stops there (keeps states and costs bounded)
            x, v = float(np.clip(x, -self.x_limit, self.x_limit)), 0.0
        self._s = np.array([x, v])
        self._t += 1
        reward = -(x * x + self.c_v * v * v + self.c_u * u * u) * self.dt
        return self._s.astype(np.float32), float(reward), False, self._t >= self.horizon, {}


def evaluate(act: Any, env: gym.Env, seeds: list[int]) -> float:
    """Mean undiscounted return of the deterministic policy ``act(o) -> u`` over the episodes of ``seeds``."""
    returns = []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(act(obs))
            total += r
            done = term or trunc
        returns.append(total)
    return float(np.mean(returns))


@dataclass
class ToyResult:
    return_before: float
    return_after: float
    zero_action_return: float
    env_steps: int
    updates: int
    wall_s: float


def train_toy(agent_cfg: AgentConfig, learner_cfg: LearnerConfig, env_steps: int = 3000, seed: int = 0,
              eval_seeds: tuple[int, ...] = tuple(range(1000, 1010))) -> ToyResult:
    """Learn the double integrator from scratch with the student's agent, buffer and (inline) learner."""
    env = DoubleIntegrator()
    agent = Agent(agent_cfg, obs_dim=2, act_dim=1)
    buffer = ReplayBuffer(max(env_steps, 1), obs_dim=2, act_dim=1)
    learner = BackgroundLearner(agent, buffer, learner_cfg, seed=seed)
    seeds = list(eval_seeds)
    before = evaluate(lambda o: agent.act(o), env, seeds)
    zero = evaluate(lambda o: np.zeros(1), env, seeds)
    t0 = time.perf_counter()
    obs, _ = env.reset(seed=seed)
    episode = 0
    for _ in range(env_steps):
        u = agent.act(obs, explore=True)
        nxt, r, term, trunc, _ = env.step(u)
        buffer.add(obs, u, r, nxt, term, SOURCE_STUDENT)
        learner.notify_steps(1)
        obs = nxt
        if term or trunc:
            episode += 1
            obs, _ = env.reset(seed=seed + episode)
    learner.stop()
    after = evaluate(lambda o: agent.act(o), env, seeds)
    return ToyResult(before, after, zero, env_steps, learner.stats()["updates"], time.perf_counter() - t0)
