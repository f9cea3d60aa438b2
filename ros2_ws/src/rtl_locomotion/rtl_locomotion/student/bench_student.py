"""Timing of the HP-Student core: batch-1 inference with the learner idle and busy, and update time.

``python -m rtl_locomotion.student.bench_student [--period 0.02]`` prints the numbers; :func:`bench_student`
returns them. Acting runs in the calling thread, learning in the background worker (as in the student node),
both with the default networks of ``config/student.yaml``; the learner is kept saturated (always owed updates).
``act_period_s`` spaces the act calls: 0.02 is the 50 Hz tick; 0 (back to back) is a worst case in which
the acting thread holds the interpreter almost all the time and the (lower-priority) learner barely runs.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import time
from typing import Any

import numpy as np

from rtl_locomotion.student.agent import Agent, time_update
from rtl_locomotion.student.config import StudentConfig, load_student_config
from rtl_locomotion.student.learner import BackgroundLearner
from rtl_locomotion.student.replay_buffer import SOURCE_STUDENT, SOURCE_TEACHER, ReplayBuffer


def _fill(buffer: ReplayBuffer, n: int, rng: np.random.Generator) -> None:
    for i in range(n):
        buffer.add(rng.uniform(-1, 1, buffer.obs_dim), rng.uniform(-1, 1, buffer.act_dim), float(rng.normal()),
                   rng.uniform(-1, 1, buffer.obs_dim), bool(rng.random() < 0.01),
                   SOURCE_TEACHER if i % 5 == 0 else SOURCE_STUDENT)


def _act_latency(act: Any, obs: np.ndarray, n: int, period_s: float) -> np.ndarray:
    """Wall time (µs) of ``n`` calls, one every ``period_s`` (0: back to back)."""
    out = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        u = act(obs[i % len(obs)], True)
        out[i] = (time.perf_counter() - t0) * 1e6
        if not np.all(np.abs(u) <= 1.0):
            raise AssertionError("action outside [-1, 1]")
        if period_s > 0.0:
            time.sleep(period_s)
    return out


def bench_student(cfg: StudentConfig | None = None, n_act: int = 2000, act_period_s: float = 0.0,
                  learn_s_max: float = 30.0, batch_sizes: tuple[int, ...] = (256, 1024),
                  busy_min_s: float = 1.0) -> dict[str, Any]:
    """Inference p50/p99 (µs) idle vs while learning, and update ms per batch size (DDPG/TD3 as configured).

    The busy measurement acts for at least ``n_act`` calls and ``busy_min_s`` wall seconds (on a fast
    machine 2000 calls took 60 ms, less than the learner needed for one update), and until the learner
    has made at least one update (at most ``learn_s_max``): on a loaded machine the niced learner thread
    once made none in the first second, and a "busy" latency without an update measures nothing."""
    cfg = cfg or load_student_config()
    rng = np.random.default_rng(0)
    agent = Agent(cfg.agent)
    buffer = ReplayBuffer(max(cfg.buffer.capacity // 10, 4096))
    _fill(buffer, 4096, rng)
    obs = rng.uniform(-1, 1, (64, buffer.obs_dim)).astype(np.float32)
    update_ms = {bs: time_update(agent, buffer.sample(bs, rng), n=10) for bs in batch_sizes}

    lcfg = dataclasses.replace(cfg.learner, mode="thread", learning_starts=1, max_backlog=1e9, frozen=False)
    learner = BackgroundLearner(agent, buffer, lcfg)
    idle = _act_latency(learner.act, obs, n_act, act_period_s)
    with learner:
        learner.notify_steps(10**9 // max(int(lcfg.update_ratio), 1))   # saturate: always an update owed
        time.sleep(0.05)
        t0 = time.perf_counter()
        u0 = learner.stats()["updates"]
        busy = np.empty(0)
        while time.perf_counter() - t0 < learn_s_max and (busy.size < n_act or time.perf_counter() - t0 < busy_min_s
                                                            or learner.stats()["updates"] == u0):
            busy = np.concatenate([busy, _act_latency(learner.act, obs, 500, act_period_s)])
        elapsed = time.perf_counter() - t0
        stats = learner.stats()
    learner.raise_if_failed()
    pct = lambda x, q: float(np.percentile(x, q))  # noqa: E731
    return {"algorithm": cfg.agent.algorithm, "torch_threads": cfg.agent.torch_threads,
            "act_us_idle_p50": pct(idle, 50), "act_us_idle_p99": pct(idle, 99), "act_us_idle_max": float(idle.max()),
            "act_us_learning_p50": pct(busy, 50), "act_us_learning_p99": pct(busy, 99),
            "act_us_learning_max": float(busy.max()), "n_act": int(busy.size),
            "updates_while_acting": stats["updates"] - u0, "updates_per_s_while_acting": (stats["updates"] - u0) / elapsed,
            "syncs": stats["syncs"], "update_ms": {str(k): v for k, v in update_ms.items()},
            "default_batch": cfg.agent.batch_size}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--algorithm", choices=("ddpg", "td3"), default=None)
    ap.add_argument("--n-act", type=int, default=2000)
    ap.add_argument("--period", type=float, default=0.0, help="s between act calls (0.02: a 50 Hz tick)")
    args = ap.parse_args()
    cfg = load_student_config(overrides={"agent": {"algorithm": args.algorithm}} if args.algorithm else None)
    print(json.dumps(bench_student(cfg, n_act=args.n_act, act_period_s=args.period), indent=2))


if __name__ == "__main__":
    main()
