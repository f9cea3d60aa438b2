"""The physics prior in the student's units, and the prior term of the actor loss."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from rtl_locomotion.locomotion_config import load_locomotion_config
from rtl_locomotion.model_accel import model_accel
from rtl_locomotion.student.agent import Agent
from rtl_locomotion.student.config import AgentConfig, load_student_config
from rtl_locomotion.student.normalization import E_SLICE, Normalization
from rtl_locomotion.student.prior import prior_matrix
from rtl_locomotion.student.replay_buffer import ReplayBuffer

SMALL = dict(actor_hidden=[32, 32], critic_hidden=[32, 32], batch_size=64, actor_lr=3e-3)


def test_prior_matrix_is_the_model_acceleration_in_unit_space():
    cfg = load_student_config()
    norm = Normalization.from_config(cfg)
    loc = load_locomotion_config()
    m = prior_matrix(norm, loc)
    assert m.shape == (6, 12) and np.all(m[:, :2] == 0.0)          # no say of d_wp, psi_wp
    rng = np.random.default_rng(3)
    for _ in range(50):
        obs = np.zeros(12)
        obs[0], obs[1] = rng.uniform(0, 5), rng.uniform(-3, 3)
        obs[E_SLICE] = rng.uniform(-1.5, 1.5, 10) * np.asarray(cfg.observation.e_scale)
        obs[2 + 3] = 0.0
        expected = norm.action.to_unit(model_accel(obs[E_SLICE], loc.model_accel, loc.action_set))
        got = np.clip(m @ norm.obs.normalize(obs), -1.0, 1.0)
        np.testing.assert_allclose(got, expected, atol=1e-5)        # clipping included (|e| up to 1.5 x scale)


def _trained(prior_weight: float = 0.0, trust_region: float = 0.0) -> tuple[Agent, np.ndarray]:
    """An agent after 300 actor updates on rewards that favour u = +1 everywhere, and the prior matrix."""
    cfg = AgentConfig(**SMALL, prior_weight=prior_weight, trust_region=trust_region, seed=1)
    agent = Agent(cfg)
    m = prior_matrix(Normalization.from_config(load_student_config()))
    agent.set_prior(m)
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(2000, 12, 6)
    for _ in range(2000):
        o, u = rng.uniform(-1, 1, 12), rng.uniform(-1, 1, 6)
        buf.add(o, u, float(u.sum()), rng.uniform(-1, 1, 12), True, 0)   # one-step task: r = sum(u)
    for _ in range(300):
        agent.update(buf.sample(cfg.batch_size, rng))
    return agent, m


def _drift(prior_weight: float) -> float:
    """Mean |u - u_prior| after :func:`_trained`."""
    agent, m = _trained(prior_weight)
    obs = np.random.default_rng(5).uniform(-1, 1, (256, 12)).astype(np.float32)
    return float(np.mean(np.abs(agent.act(obs) - np.clip(obs @ m.T, -1, 1))))


def test_prior_weight_keeps_the_actor_near_the_physics_model():
    free, held = _drift(0.0), _drift(5.0)
    assert free > 0.3                       # plain DDPG goes where the critic points
    assert held < 0.5 * free, (free, held)  # the prior term holds it back


def test_trust_region_bounds_every_action_however_the_critic_pulls():
    """The same pull as above: the actor goes to the region's edge and no further, in every acting path."""
    radius = 0.1
    agent, m = _trained(trust_region=radius)
    obs = np.random.default_rng(5).uniform(-1, 1, (256, 12)).astype(np.float32)
    u_prior = np.clip(obs.astype(np.float64) @ m.T, -1, 1)
    snap = agent.acting_policy(np.random.default_rng(1))
    explored = np.array([snap.act(o, explore=True) for o in obs])
    for u in (agent.act(obs), agent.act(obs, explore=True), snap.mean(obs), explored):
        assert np.all(np.abs(u - u_prior) <= radius + 1e-5)
    assert np.mean(agent.act(obs) - u_prior) > 0.8 * radius       # it did move, to the edge the critic points at
    target = agent.actor_target(torch.from_numpy(obs)).detach().numpy()
    assert np.all(np.abs(target - u_prior) <= radius + 1e-5)       # the critic's targets see the same bound


def test_trust_region_or_prior_weight_needs_the_prior():
    assert not Agent(AgentConfig(**SMALL)).needs_prior
    assert Agent(AgentConfig(**SMALL, trust_region=0.1)).needs_prior and Agent(AgentConfig(**SMALL, prior_weight=1.0)).needs_prior
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(100, 12, 6)
    for _ in range(100):
        buf.add(rng.uniform(-1, 1, 12), rng.uniform(-1, 1, 6), 0.0, rng.uniform(-1, 1, 12), False, 0)
    with pytest.raises(RuntimeError, match="trust_region > 0 needs the physics prior"):
        Agent(AgentConfig(**SMALL, trust_region=0.1)).update(buf.sample(64, rng))


def test_prior_weight_without_a_prior_is_an_error():
    agent = Agent(AgentConfig(**SMALL, prior_weight=1.0))
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(100, 12, 6)
    for _ in range(100):
        buf.add(rng.uniform(-1, 1, 12), rng.uniform(-1, 1, 6), 0.0, rng.uniform(-1, 1, 12), False, 0)
    with pytest.raises(RuntimeError, match="set_prior"):
        agent.update(buf.sample(64, rng))
    with pytest.raises(ValueError, match="prior matrix"):
        agent.set_prior(np.zeros((6, 11)))
