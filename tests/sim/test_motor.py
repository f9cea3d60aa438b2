"""Motor model: PD law, torque clamp with speed derating, delay, damping timeout, validation."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rtl_sim_bridge.go2_model import JOINT_NAMES, load_robot_config
from rtl_sim_bridge.motor import MotorConfig, MotorLimits, MotorModel, clamp_torque, validate_command

ROBOT = load_robot_config()
LIMITS = MotorLimits(names=tuple(JOINT_NAMES), q_min=np.full(12, -3.0), q_max=np.full(12, 3.0),
                     torque=np.asarray(ROBOT.torque_limits, float), speed=np.asarray(ROBOT.max_joint_speeds, float))


def _cmd(cfg: MotorConfig, **kw):
    values = dict(q=[0.5] * 12, dq=[0.0] * 12, kp=[20.0] * 12, kd=[1.0] * 12, tau_ff=[0.0] * 12)
    values.update(kw)
    cmd, reason = validate_command(list(JOINT_NAMES), stamp=0.0, limits=LIMITS, cfg=cfg, **values)
    assert cmd is not None, reason
    return cmd


def test_pd_law_and_feedforward() -> None:
    cfg = MotorConfig()
    m = MotorModel(LIMITS, cfg)
    m.submit(_cmd(cfg, tau_ff=[0.5] * 12, dq=[1.0] * 12), now=0.0)
    q, dq = np.full(12, 0.4), np.full(12, 0.2)
    tau = m.torques(q, dq, now=0.0)
    np.testing.assert_allclose(tau, 20.0 * 0.1 + 1.0 * 0.8 + 0.5)
    assert not m.damping


def test_torque_limit_and_speed_derating() -> None:
    lim = LIMITS.torque
    at_rest = clamp_torque(np.full(12, 1000.0), np.zeros(12), LIMITS)
    np.testing.assert_allclose(at_rest, lim)
    half_speed = 0.5 * LIMITS.speed
    same_dir = clamp_torque(np.full(12, 1000.0), half_speed, LIMITS)
    np.testing.assert_allclose(same_dir, 0.5 * lim)  # accelerating further: derated linearly
    braking = clamp_torque(np.full(12, -1000.0), half_speed, LIMITS)
    np.testing.assert_allclose(braking, -lim)  # braking keeps the full limit
    at_max = clamp_torque(np.full(12, 5.0), LIMITS.speed * 1.1, LIMITS)
    np.testing.assert_allclose(at_max, 0.0)


def test_delay_applies_command_late() -> None:
    cfg = MotorConfig(delay_s=0.01)
    m = MotorModel(LIMITS, cfg)
    m.submit(_cmd(cfg, q=[0.0] * 12), now=0.0)
    m.torques(np.zeros(12), np.zeros(12), now=0.0)
    m.submit(_cmd(cfg, q=[1.0] * 12), now=0.1)
    early = m.torques(np.zeros(12), np.zeros(12), now=0.105)
    late = m.torques(np.zeros(12), np.zeros(12), now=0.110)
    np.testing.assert_allclose(early, 0.0)
    np.testing.assert_allclose(late, 20.0)


def test_damping_before_first_command_and_after_timeout() -> None:
    cfg = MotorConfig(command_timeout_s=0.1, damping_kd=2.0)
    m = MotorModel(LIMITS, cfg)
    dq = np.full(12, 1.0)
    np.testing.assert_allclose(m.torques(np.zeros(12), dq, 0.0), -2.0)
    assert m.damping
    m.submit(_cmd(cfg), now=0.0)
    m.torques(np.zeros(12), np.zeros(12), 0.05)
    assert not m.damping
    m.torques(np.zeros(12), np.zeros(12), 0.1)
    assert not m.damping
    np.testing.assert_allclose(m.torques(np.zeros(12), dq, 0.1001), -2.0)
    assert m.damping


@pytest.mark.parametrize("field,value,reason", [
    ("q", math.nan, "non-finite 'q'"), ("dq", math.inf, "non-finite 'dq'"),
    ("kd", -0.1, "'kd'"), ("kp", 600.0, "'kp'"), ("q", 3.2, "joint range"),
    ("dq", 40.0, "speed limit"), ("tau_ff", 30.0, "torque limit"),
])
def test_validation_rejects(field: str, value: float, reason: str) -> None:
    values = dict(q=[0.5] * 12, dq=[0.0] * 12, kp=[20.0] * 12, kd=[1.0] * 12, tau_ff=[0.0] * 12)
    values[field] = [value] + values[field][1:]
    cmd, why = validate_command(list(JOINT_NAMES), limits=LIMITS, cfg=MotorConfig(), **values)
    assert cmd is None and reason in why


def test_validation_reorders_by_name() -> None:
    names = list(reversed(JOINT_NAMES))
    q = [float(i) * 0.1 for i in range(12)]
    cmd, why = validate_command(names, q, [0.0] * 12, [1.0] * 12, [0.0] * 12, [0.0] * 12, LIMITS, MotorConfig())
    assert cmd is not None, why
    assert cmd.q[JOINT_NAMES.index(names[0])] == 0.0 and cmd.q[JOINT_NAMES.index(names[11])] == pytest.approx(1.1)
    dup, why = validate_command([JOINT_NAMES[0]] * 12, q, q, q, q, q, LIMITS, MotorConfig())
    assert dup is None and "duplicate" in why


def test_validation_names_and_copies() -> None:
    q = np.full(12, 0.5)
    zeros = np.zeros(12)
    other = ["FR_knee_joint"] + list(JOINT_NAMES)[1:]
    bad, why = validate_command(other, q, zeros, zeros, zeros, zeros, LIMITS, MotorConfig())
    assert bad is None and "unknown joint name 'FR_knee_joint'" in why
    short, why = validate_command(list(JOINT_NAMES)[:11], q, zeros, zeros, zeros, zeros, LIMITS, MotorConfig())
    assert short is None and "expected 12 joint names" in why
    cmd, why = validate_command(list(JOINT_NAMES), q, zeros, zeros, zeros, zeros, LIMITS, MotorConfig())
    assert cmd is not None, why
    q[0] = 2.0                              # the caller's array changes after the command was accepted
    assert cmd.q[0] == 0.5
