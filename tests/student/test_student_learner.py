"""Background learner: acting keeps working (valid actions) while the worker learns; ratio, sync, freeze,
backlog, inline determinism, failure reporting; the timing bench runs (numbers go to bench_student)."""
from __future__ import annotations

import time

import numpy as np
import pytest

from rtl_locomotion.student.agent import Agent
from rtl_locomotion.student.bench_student import bench_student
from rtl_locomotion.student.config import AgentConfig, LearnerConfig, load_student_config
from rtl_locomotion.student.learner import BackgroundLearner
from rtl_locomotion.student.replay_buffer import ReplayBuffer

SMALL = dict(actor_hidden=[32, 32], critic_hidden=[32, 32], batch_size=32)


def filled(n: int = 300, seed: int = 0) -> ReplayBuffer:
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(1000)
    for i in range(n):
        buf.add(rng.uniform(-1, 1, 12), rng.uniform(-1, 1, 6), float(rng.normal()), rng.uniform(-1, 1, 12),
                False, i % 2)
    return buf


def wait_for(cond, timeout: float = 10.0) -> None:
    t0 = time.monotonic()
    while not cond():
        if time.monotonic() - t0 > timeout:
            raise AssertionError("timed out")
        time.sleep(0.005)


def test_acting_works_while_the_worker_learns():
    """Validity only; the latency numbers (p50/p99 idle vs learning) come from bench_student()."""
    cfg = load_student_config()                                 # default (large) networks
    agent = Agent(cfg.agent)
    lcfg = LearnerConfig(learning_starts=100, sync_every=5, max_backlog=1e6)
    learner = BackgroundLearner(agent, filled(), lcfg)
    obs = np.random.default_rng(1).uniform(-1, 1, (50, 12)).astype(np.float32)
    first = learner.act(obs[0])
    with learner:
        learner.notify_steps(10_000)                            # keep it busy
        wait_for(lambda: learner.stats()["updates"] >= 2)
        seen = set()
        t_end = time.monotonic() + 1.5
        n = 0
        while time.monotonic() < t_end:
            u = learner.act(obs[n % 50], explore=True)
            assert u.shape == (6,) and np.all(np.isfinite(u)) and np.all(np.abs(u) <= 1.0)
            seen.add(learner.stats()["syncs"])
            n += 1
            time.sleep(0.001)                                   # a fast control tick
        assert learner.running
        stats = learner.stats()
    learner.raise_if_failed()
    assert n > 300                                              # acting was never blocked by learning
    assert stats["updates"] >= 10 and stats["syncs"] >= 2 and len(seen) >= 2
    assert not np.array_equal(learner.act(obs[0]), first)       # the acting copy follows the learner
    assert not learner.running


def test_update_ratio_and_learning_starts_inline():
    agent = Agent(AgentConfig(**SMALL))
    buf = filled(50)
    learner = BackgroundLearner(agent, buf, LearnerConfig(mode="inline", update_ratio=0.5, learning_starts=100))
    learner.notify_steps(10)
    assert learner.stats()["updates"] == 0                      # below learning_starts: nothing owed
    for _ in range(60):                                         # grow past 100 rows
        buf.add(np.zeros(12), np.zeros(6), 0.0, np.zeros(12), False)
    for _ in range(20):
        learner.notify_steps(1)
    s = learner.stats()
    assert s["updates"] == 10 and s["env_steps"] == 30
    lr2 = BackgroundLearner(Agent(AgentConfig(**SMALL)), buf, LearnerConfig(mode="inline", update_ratio=3.0,
                                                                              learning_starts=1))
    lr2.notify_steps(4)
    assert lr2.stats()["updates"] == 12


def test_sync_every_and_freeze():
    agent = Agent(AgentConfig(**SMALL))
    learner = BackgroundLearner(agent, filled(), LearnerConfig(mode="inline", learning_starts=1, sync_every=4))
    o = np.ones(12, np.float32)
    u0 = learner.act(o)
    learner.notify_steps(3)
    assert np.array_equal(learner.act(o), u0) and learner.stats()["syncs"] == 0     # not yet synced
    learner.notify_steps(1)
    assert learner.stats()["syncs"] == 1
    u1 = learner.act(o)
    assert not np.array_equal(u1, u0)
    np.testing.assert_allclose(u1, agent.act(o), atol=1e-5)
    learner.notify_steps(2)                                     # two unsynced updates ...
    learner.freeze()                                            # ... freezing syncs them
    np.testing.assert_allclose(learner.act(o), agent.act(o), atol=1e-5)
    n = learner.stats()["updates"]
    learner.notify_steps(50)
    assert learner.stats()["updates"] == n and learner.frozen  # frozen: no learning
    learner.frozen = False
    learner.notify_steps(1)
    assert learner.stats()["updates"] == n + 1


def test_frozen_thread_does_not_learn():
    learner = BackgroundLearner(Agent(AgentConfig(**SMALL)), filled(),
                                LearnerConfig(learning_starts=1, frozen=True))
    with learner:
        learner.notify_steps(100)
        time.sleep(0.2)
        assert learner.stats()["updates"] == 0
        learner.freeze(False)
        learner.notify_steps(20)
        wait_for(lambda: learner.stats()["updates"] == 20)


def test_backlog_is_capped_and_dropped_updates_counted():
    learner = BackgroundLearner(Agent(AgentConfig(**SMALL)), filled(),
                                LearnerConfig(learning_starts=1, max_backlog=5))
    learner.notify_steps(100)                                   # thread not started: nothing runs
    s = learner.stats()
    assert s["owed"] == 5 and s["dropped"] == 95
    assert learner.run_due() == 5 and learner.stats()["updates"] == 5


def test_inline_is_deterministic_for_a_seed():
    def run() -> np.ndarray:
        agent = Agent(AgentConfig(**SMALL, seed=7))
        learner = BackgroundLearner(agent, filled(seed=3), LearnerConfig(mode="inline", learning_starts=1,
                                                                         sync_every=3))
        for _ in range(10):
            learner.notify_steps(1)
        return np.array([learner.act(np.full(12, 0.1 * k, np.float32), explore=True) for k in range(5)])
    np.testing.assert_array_equal(run(), run())


def test_paused_holds_off_updates_and_worker_failure_is_reported():
    agent = Agent(AgentConfig(**SMALL))
    learner = BackgroundLearner(agent, filled(), LearnerConfig(learning_starts=1))
    with learner:
        with learner.paused():
            n = learner.stats()["updates"]
            learner.notify_steps(10)
            time.sleep(0.1)
            assert learner.stats()["updates"] == n
        wait_for(lambda: learner.stats()["updates"] == 10)

    def boom(batch):
        raise RuntimeError("boom")
    agent.update = boom                                         # type: ignore[method-assign]
    with learner:
        learner.notify_steps(1)
        wait_for(lambda: learner.stats()["error"] is not None)
        assert np.all(np.abs(learner.act(np.zeros(12))) <= 1.0)   # acting survives a dead learner
    with pytest.raises(RuntimeError, match="boom"):
        learner.raise_if_failed()


def test_bench_student_reports_the_numbers():
    cfg = load_student_config(overrides={"agent": {"actor_hidden": [64, 64], "critic_hidden": [64, 64]}})
    r = bench_student(cfg, n_act=200, batch_sizes=(64,))
    for key in ("act_us_idle_p50", "act_us_idle_p99", "act_us_learning_p50", "act_us_learning_p99"):
        assert r[key] > 0.0
    assert r["update_ms"]["64"] > 0.0 and r["updates_while_acting"] > 0   # the "busy" numbers saw it learn
