"""DDPG / TD3 agent: network shapes, unit actions, symmetric exploration, determinism, TD3 specifics."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from rtl_locomotion.student.agent import Agent
from rtl_locomotion.student.config import AgentConfig, load_student_config
from rtl_locomotion.student.replay_buffer import ReplayBuffer

SMALL = dict(actor_hidden=[32, 32], critic_hidden=[32, 32], batch_size=32)


def batch(n: int = 32, seed: int = 0, obs_dim: int = 12, act_dim: int = 6):
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(n, obs_dim, act_dim)
    for i in range(n):
        buf.add(rng.uniform(-1, 1, obs_dim), rng.uniform(-1, 1, act_dim), float(rng.normal()),
                rng.uniform(-1, 1, obs_dim), i % 9 == 0, i % 2)
    return buf.sample(n, rng)


def test_default_networks_are_reference_sizes():
    agent = Agent(load_student_config().agent)
    lin = [m for m in agent.actor.net if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in lin] == [(12, 512), (512, 256), (256, 128), (128, 6)]
    assert all(isinstance(m, torch.nn.ELU) for m in agent.actor.net if not isinstance(m, torch.nn.Linear))
    lin = [m for m in agent.critics[0].net if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in lin] == [(18, 512), (512, 256), (256, 128), (128, 1)]
    assert len(agent.critics) == 1
    assert agent.actor_opt.param_groups[0]["lr"] == 1e-3 and agent.critic_opt.param_groups[0]["lr"] == 1e-3
    assert torch.get_num_threads() == 1


def test_actions_are_unit_and_start_near_zero():
    agent = Agent(AgentConfig(**SMALL))
    obs = np.random.default_rng(0).uniform(-5, 5, (100, 12)).astype(np.float32)
    u = agent.act(obs)
    assert u.shape == (100, 6) and np.all(np.abs(u) <= 1.0)
    assert np.abs(u).max() < 0.05                      # final_init: the untrained student asks for ~0
    assert agent.act(obs[0]).shape == (6,)


def test_exploration_is_symmetric_and_clipped():
    agent = Agent(AgentConfig(**SMALL, exploration_std=0.3))
    o = np.zeros(12, np.float32)
    base = agent.act(o)
    noise = np.array([agent.act(o, explore=True) for _ in range(4000)]) - base
    assert abs(noise.mean()) < 0.02                    # symmetric about the deterministic action
    assert (noise < 0).mean() == pytest.approx(0.5, abs=0.03)
    assert noise.std() == pytest.approx(0.3, rel=0.1)  # clipping at +-1 trims only the tails
    assert np.all(np.abs(noise + base) <= 1.0)
    assert np.array_equal(agent.act(o), base)          # explore=False is deterministic


def test_numpy_snapshot_matches_torch_actor():
    for act in ("elu", "relu", "tanh"):
        agent = Agent(AgentConfig(**SMALL, activation=act, final_init=0.0))
        obs = np.random.default_rng(1).uniform(-3, 3, (50, 12)).astype(np.float32)
        np.testing.assert_allclose(agent.acting_policy().mean(obs), agent.act(obs), atol=1e-5)


def test_snapshot_is_frozen_while_agent_learns():
    agent = Agent(AgentConfig(**SMALL))
    snap = agent.acting_policy()
    o = np.ones(12, np.float32)
    before = snap.act(o)
    for _ in range(5):
        agent.update(batch())
    assert np.array_equal(snap.act(o), before)
    assert not np.allclose(agent.act(o), before)


@pytest.mark.parametrize("algorithm", ["ddpg", "td3"])
def test_deterministic_under_a_seed(algorithm):
    def run(seed: int) -> tuple[np.ndarray, list[dict]]:
        agent = Agent(AgentConfig(**SMALL, algorithm=algorithm, seed=seed))
        losses = [agent.update(batch(seed=k)) for k in range(6)]
        return agent.act(np.ones(12, np.float32), explore=True), losses
    a1, l1 = run(3)
    a2, l2 = run(3)
    a3, _ = run(4)
    assert np.array_equal(a1, a2) and l1 == l2
    assert not np.array_equal(a1, a3)


def test_td3_twin_critics_and_delayed_actor():
    agent = Agent(AgentConfig(**SMALL, algorithm="td3"))
    assert len(agent.critics) == 2 and len(agent.critic_targets) == 2
    keys = [set(agent.update(batch(seed=k))) for k in range(4)]
    assert ["actor_loss" in k for k in keys] == [False, True, False, True]
    ddpg = Agent(AgentConfig(**SMALL))
    assert all("actor_loss" in ddpg.update(batch(seed=k)) for k in range(2))


def test_targets_follow_by_polyak():
    agent = Agent(AgentConfig(**SMALL, polyak=0.9))
    w0 = agent.actor.net[0].weight.detach().clone()
    t0 = agent.actor_target.net[0].weight.detach().clone()
    assert torch.equal(w0, t0)
    agent.update(batch())
    w1 = agent.actor.net[0].weight.detach()
    t1 = agent.actor_target.net[0].weight.detach()
    torch.testing.assert_close(t1, 0.9 * t0 + 0.1 * w1)


def test_critic_learns_a_constant_reward():
    agent = Agent(AgentConfig(**SMALL, gamma=0.0, critic_lr=1e-2))   # Q(o, u) -> r
    b = batch(64)
    b.reward[:] = 2.0
    for _ in range(200):
        out = agent.update(b)
    assert out["q_mean"] == pytest.approx(2.0, abs=0.05)
    assert out["critic_loss"] < 1e-2


def test_state_dict_round_trip_and_mismatches():
    a = Agent(AgentConfig(**SMALL, seed=1))
    for k in range(3):
        a.update(batch(seed=k))
    b = Agent(AgentConfig(**SMALL, seed=2))
    b.load_state_dict(a.state_dict())
    o = np.random.default_rng(0).uniform(-1, 1, (8, 12)).astype(np.float32)
    assert np.array_equal(a.act(o), b.act(o)) and b.update_count == 3
    assert a.update(batch(seed=9)) == b.update(batch(seed=9))        # optimiser states came along
    with pytest.raises(ValueError, match="algorithm"):
        Agent(AgentConfig(**SMALL, algorithm="td3")).load_state_dict(a.state_dict())
    with pytest.raises(ValueError, match="shape"):
        Agent(AgentConfig(actor_hidden=[16, 32], critic_hidden=[32, 32])).load_state_dict(a.state_dict())
    with pytest.raises(ValueError, match="dims"):
        Agent(AgentConfig(**SMALL), obs_dim=2, act_dim=1).load_state_dict(a.state_dict())
