"""Checkpoints: round trip (identical actions, resumed training identical), clear errors for wrong or
corrupt files, and atomic writes that leave no partial file when interrupted."""
from __future__ import annotations

import io
import os

import numpy as np
import pytest
import torch

from rtl_common.config import to_dict
from rtl_locomotion.student import atomic
from rtl_locomotion.student.agent import Agent
from rtl_locomotion.student.checkpoint import (FORMAT_VERSION, MAGIC, CheckpointError, load_agent, load_checkpoint,
                                               read_checkpoint, save_checkpoint)
from rtl_locomotion.student.config import load_student_config
from rtl_locomotion.student.normalization import Normalization
from rtl_locomotion.student.replay_buffer import ReplayBuffer

OVR = {"agent": {"actor_hidden": [32, 32], "critic_hidden": [32, 32], "batch_size": 16}}


def trained(cfg, steps: int = 4, seed: int = 0) -> tuple[Agent, ReplayBuffer]:
    rng = np.random.default_rng(seed)
    buf = ReplayBuffer(64)
    for i in range(64):
        buf.add(rng.uniform(-1, 1, 12), rng.uniform(-1, 1, 6), float(rng.normal()), rng.uniform(-1, 1, 12),
                i % 10 == 0, i % 2)
    agent = Agent(cfg.agent)
    for _ in range(steps):
        agent.update(buf.sample(16, rng))
    return agent, buf


@pytest.fixture()
def setup(tmp_path):
    cfg = load_student_config(overrides=OVR)
    agent, buf = trained(cfg)
    norm = Normalization.from_config(cfg)
    path = save_checkpoint(tmp_path / "student.ckpt", agent, norm, to_dict(cfg),
                           counts={"env_steps": 1234}, extra={"note": "test"})
    return cfg, agent, buf, norm, path


def test_round_trip_identical_actions_and_resumed_training(setup):
    cfg, agent, buf, norm, path = setup
    fresh = Agent(load_student_config(overrides={**OVR, "agent": {**OVR["agent"], "seed": 99}}).agent)
    info = load_checkpoint(path, fresh, norm)
    obs = np.random.default_rng(5).uniform(-2, 2, (32, 12)).astype(np.float32)
    assert np.array_equal(fresh.act(obs), agent.act(obs))
    assert np.array_equal(fresh.acting_policy().mean(obs), agent.acting_policy().mean(obs))
    assert info.version == FORMAT_VERSION and info.counts == {"updates": 4, "env_steps": 1234}
    assert info.config["agent"]["actor_hidden"] == [32, 32] and info.extra == {"note": "test"}
    assert norm.mismatch(info.normalization) is None
    b = buf.sample(16, np.random.default_rng(8))
    assert fresh.update(b) == agent.update(b)                  # optimiser and generator states came along
    assert np.array_equal(fresh.act(obs, explore=True), agent.act(obs, explore=True))


def test_load_agent_builds_from_the_stored_config(setup):
    _, agent, _, _, path = setup
    loaded, info = load_agent(path)
    assert loaded.cfg.actor_hidden == [32, 32] and info.counts["env_steps"] == 1234
    o = np.ones(12, np.float32)
    assert np.array_equal(loaded.act(o), agent.act(o))


def test_corrupt_truncated_and_foreign_files(setup, tmp_path):
    _, agent, _, _, path = setup
    raw = path.read_bytes()
    bad = tmp_path / "flipped.ckpt"
    flipped = bytearray(raw)
    flipped[len(raw) // 2] ^= 0xFF
    bad.write_bytes(bytes(flipped))
    with pytest.raises(CheckpointError, match=r"flipped\.ckpt: checkpoint is corrupt"):
        load_checkpoint(bad, agent)
    (tmp_path / "short.ckpt").write_bytes(raw[: len(raw) // 3])
    with pytest.raises(CheckpointError, match="corrupt or truncated"):
        load_checkpoint(tmp_path / "short.ckpt", agent)
    (tmp_path / "other.ckpt").write_bytes(b"hello world")
    with pytest.raises(CheckpointError, match="not a student checkpoint"):
        load_checkpoint(tmp_path / "other.ckpt", agent)
    bio = io.BytesIO()
    torch.save({"weights": torch.zeros(3)}, bio)             # a plain torch file
    (tmp_path / "plain.pt").write_bytes(bio.getvalue())
    with pytest.raises(CheckpointError, match="bad header"):
        load_checkpoint(tmp_path / "plain.pt", agent)
    with pytest.raises(CheckpointError, match="cannot read"):
        load_checkpoint(tmp_path / "missing.ckpt", agent)
    for err_path in ("flipped.ckpt", "short.ckpt", "other.ckpt"):
        try:
            read_checkpoint(tmp_path / err_path)
        except CheckpointError as err:
            assert "\n" not in str(err)


def _rewrite(path, mutate) -> None:
    import hashlib
    payload = read_checkpoint(path)
    mutate(payload)
    bio = io.BytesIO()
    torch.save(payload, bio)
    data = bio.getvalue()
    path.write_bytes(MAGIC + hashlib.sha256(data).digest() + data)


def test_wrong_version_shapes_algorithm_and_normalisation(setup, tmp_path):
    cfg, agent, _, norm, path = setup
    v2 = tmp_path / "v2.ckpt"
    v2.write_bytes(path.read_bytes())
    _rewrite(v2, lambda p: p.__setitem__("version", 99))
    with pytest.raises(CheckpointError, match="version 99 is not supported"):
        load_checkpoint(v2, agent)
    deep = Agent(load_student_config().agent)                  # 512-256-128: other layers
    with pytest.raises(CheckpointError, match=r"actor: layers differ from this agent's \(missing \['net.6.bias'"):
        load_checkpoint(path, deep)
    wide = Agent(load_student_config(overrides={"agent": {"actor_hidden": [64, 32], "critic_hidden": [32, 32]}}).agent)
    with pytest.raises(CheckpointError, match=r"actor.net.0.weight: stored shape \(32, 12\) != this agent's \(64, 12\)"):
        load_checkpoint(path, wide)
    td3 = Agent(load_student_config(overrides={**OVR, "agent": {**OVR["agent"], "algorithm": "td3"}}).agent)
    with pytest.raises(CheckpointError, match="algorithm 'ddpg' != configured 'td3'"):
        load_checkpoint(path, td3)
    other = Normalization.from_config(load_student_config(overrides={"observation": {"d_wp_scale": 10.0}}))
    with pytest.raises(CheckpointError, match="normalisation differs.*obs_scale"):
        load_checkpoint(path, agent, other)


def test_interrupted_write_keeps_the_old_file_and_leaves_no_partial(setup, monkeypatch):
    _, agent, _, norm, path = setup
    old = path.read_bytes()
    real_fsync = os.fsync

    def failing_fsync(fd):                                     # dies after the payload was written
        raise OSError("disk gone")
    monkeypatch.setattr(atomic.os, "fsync", failing_fsync)
    with pytest.raises(OSError, match="disk gone"):
        save_checkpoint(path, agent, norm, {})
    monkeypatch.setattr(atomic.os, "fsync", real_fsync)
    assert path.read_bytes() == old
    assert [p.name for p in path.parent.iterdir()] == [path.name]

    def half_then_crash(f):
        f.write(b"partial")
        raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        atomic.atomic_write(path.parent / "new.ckpt", half_then_crash)
    assert sorted(p.name for p in path.parent.iterdir()) == [path.name]   # no new.ckpt, no temp file
    load_checkpoint(path, agent)                               # the old checkpoint still loads
