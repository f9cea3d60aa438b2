"""The learner is known to learn: a tiny-budget run on a 1-D double integrator improves the return
(learned policy vs the untrained one, same fixed evaluation seeds), for DDPG and for TD3."""
from __future__ import annotations

import pytest

from rtl_locomotion.student.config import AgentConfig, LearnerConfig
from rtl_locomotion.student.toy_tasks import DoubleIntegrator, evaluate, train_toy


@pytest.mark.parametrize("algorithm", ["ddpg", "td3"])
def test_tiny_budget_training_improves_the_return(algorithm):
    agent_cfg = AgentConfig(algorithm=algorithm, actor_hidden=[64, 64], critic_hidden=[64, 64], batch_size=64,
                            exploration_std=0.3, seed=0)
    learner_cfg = LearnerConfig(mode="inline", learning_starts=200, update_ratio=1.0)
    res = train_toy(agent_cfg, learner_cfg, env_steps=2000, seed=0)
    print(f"{algorithm}: return {res.return_before:.3f} -> {res.return_after:.3f} "
          f"(zero action {res.zero_action_return:.3f}; {res.updates} updates, {res.wall_s:.1f} s)")
    assert res.updates == 2000 - 200 + 1
    assert res.return_before < -3.0                       # untrained: about the zero-action cost
    assert res.return_after > 0.3 * res.return_before     # cost cut by more than 70 %


def test_toy_env_follows_the_gymnasium_api():
    from gymnasium.utils.env_checker import check_env
    env = DoubleIntegrator()
    check_env(env, skip_render_check=True)
    pd = evaluate(lambda o: [-2.0 * o[0] - 1.5 * o[1]], env, [1, 2, 3])
    zero = evaluate(lambda o: [0.0], env, [1, 2, 3])
    assert pd > 0.3 * zero                                # a PD law does far better than doing nothing
