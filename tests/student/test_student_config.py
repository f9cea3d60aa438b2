"""student.yaml loads into its dataclasses; bad values give one-line errors."""
from __future__ import annotations

import pytest

from rtl_common.config import ConfigError
from rtl_locomotion.student.config import load_student_config, reference_p


def test_defaults_are_reference_section_4():
    cfg = load_student_config()
    a = cfg.agent
    assert (a.algorithm, a.actor_hidden, a.critic_hidden, a.activation) == ("ddpg", [512, 256, 128],
                                                                             [512, 256, 128], "elu")
    assert (a.actor_lr, a.critic_lr, a.polyak, a.gamma, a.exploration_std) == (1e-3, 1e-3, 0.995, 0.99, 0.02)
    assert cfg.buffer.capacity == 100_000 and cfg.buffer.teacher_fraction is None
    assert cfg.reward.P == reference_p()
    r = cfg.reward
    assert (r.lyapunov, r.progress, r.waypoint, r.goal, r.collision, r.fall) == (100, 50, 100, 500, 100, 10000)
    assert (r.energy, r.copper_loss, r.track_lin_vel, r.track_ang_vel, r.track_sigma2) == (0.05, 1.3, 5, 5, 0.2)
    assert (r.orientation, r.height) == (80, 50)


@pytest.mark.parametrize("override, text", [
    ({"agent": {"algorithm": "sac"}}, "agent.algorithm: must be one of"),
    ({"agent": {"polyak": 1.5}}, "agent.polyak: must be <= 1.0"),
    ({"buffer": {"teacher_fraction": 2.0}}, "buffer.teacher_fraction"),
    ({"learner": {"update_ratio": -1}}, "learner.update_ratio: must be >= 0.0"),
    ({"reward": {"P": [[1.0] * 10] * 9}}, "reward: P must be 10x10"),
    ({"agent": {"nonsense": 1}}, "agent.nonsense: unknown key"),
])
def test_bad_values_are_rejected_in_one_line(override, text):
    with pytest.raises(ConfigError) as err:
        load_student_config(overrides=override)
    assert text in str(err.value) and "\n" not in str(err.value)


def test_asymmetric_P_is_rejected():
    p = reference_p()
    p[0][6] = 1.0
    with pytest.raises(ConfigError, match="symmetric"):
        load_student_config(overrides={"reward": {"P": p}})
