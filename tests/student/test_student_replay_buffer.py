"""Replay buffer: ring behaviour, source flags and counters, sampling (uniform and teacher share), npz."""
from __future__ import annotations

import threading

import numpy as np
import pytest

from rtl_locomotion.student.normalization import ActionNormalizer
from rtl_locomotion.student.config import ActionConfig
from rtl_locomotion.student.replay_buffer import SOURCE_STUDENT, SOURCE_TEACHER, ReplayBuffer


def fill(buf: ReplayBuffer, n: int, teacher_every: int = 0, start: int = 0) -> None:
    for i in range(start, start + n):
        src = SOURCE_TEACHER if teacher_every and i % teacher_every == 0 else SOURCE_STUDENT
        o = np.full(buf.obs_dim, float(i))
        buf.add(o, np.full(buf.act_dim, 0.5 if src else -0.5), float(i), o + 1, i % 7 == 0, src)


def test_add_sample_and_fields_stay_aligned():
    buf = ReplayBuffer(100)
    fill(buf, 50, teacher_every=5)
    b = buf.sample(256, np.random.default_rng(0))
    assert len(b) == 256 and b.obs.shape == (256, 12) and b.action.shape == (256, 6)
    assert b.obs.dtype == np.float32 and b.source.dtype == np.uint8
    i = b.reward.astype(int)                      # every row is the i-th transition
    np.testing.assert_array_equal(b.obs[:, 0], i)
    np.testing.assert_array_equal(b.next_obs[:, 0], i + 1)
    np.testing.assert_array_equal(b.done, (i % 7 == 0).astype(np.float32))
    np.testing.assert_array_equal(b.source, (i % 5 == 0).astype(np.uint8))
    np.testing.assert_array_equal(b.action[:, 0], np.where(b.source == SOURCE_TEACHER, 0.5, -0.5))


def test_uniform_sampling_covers_the_buffer():
    buf = ReplayBuffer(10)
    fill(buf, 10)
    b = buf.sample(20000, np.random.default_rng(1))
    counts = np.bincount(b.reward.astype(int), minlength=10)
    assert counts.min() > 1700 and counts.max() < 2300


def test_ring_overwrites_oldest_and_counts_by_source():
    buf = ReplayBuffer(10)
    fill(buf, 25, teacher_every=2)                # 0..24, teacher on even i
    assert len(buf) == 10
    held = set(buf.sample(2000, np.random.default_rng(2)).reward.astype(int))
    assert held == set(range(15, 25))
    c = buf.counts()
    assert c == {"size": 10, "student": 5, "teacher": 5, "added_student": 12, "added_teacher": 13}


def test_teacher_tuples_go_in_as_eq21():
    an = ActionNormalizer.from_config(ActionConfig())
    buf = ReplayBuffer(10)
    a_ha = np.array([5.0, -10.0, 0.0, 20.0, 2.0, -4.0])     # physical teacher action
    buf.add_teacher(np.zeros(12), an.to_unit(a_ha), np.ones(12), reward=-3.0)
    b = buf.sample(1, np.random.default_rng(0))
    assert b.source[0] == SOURCE_TEACHER and b.reward[0] == -3.0 and b.done[0] == 0.0
    np.testing.assert_allclose(b.action[0], [0.5, -1.0, 0.0, 1.0, 0.1, -0.2], atol=1e-7)
    with pytest.raises(ValueError, match="unit space"):        # physical units are refused
        buf.add_teacher(np.zeros(12), a_ha, np.ones(12), reward=0.0)


def test_teacher_fraction_knob():
    buf = ReplayBuffer(1000, teacher_fraction=0.5)
    fill(buf, 1000, teacher_every=10)             # 10 % teacher rows
    b = buf.sample(200, np.random.default_rng(3))
    assert int((b.source == SOURCE_TEACHER).sum()) == 100
    only_student = ReplayBuffer(10, teacher_fraction=0.5)
    fill(only_student, 5)
    assert (only_student.sample(10, np.random.default_rng(0)).source == SOURCE_STUDENT).all()
    off = ReplayBuffer(1000)
    fill(off, 1000, teacher_every=10)
    share = (off.sample(20000, np.random.default_rng(4)).source == SOURCE_TEACHER).mean()
    assert 0.08 < share < 0.12


def test_rejects_bad_rows():
    buf = ReplayBuffer(4)
    with pytest.raises(ValueError):
        buf.add(np.zeros(11), np.zeros(6), 0.0, np.zeros(12), False)
    with pytest.raises(ValueError):
        buf.add(np.zeros(12), np.zeros(6), float("nan"), np.zeros(12), False)
    with pytest.raises(ValueError):
        buf.add(np.zeros(12), np.zeros(6), 0.0, np.zeros(12), False, source=2)
    with pytest.raises(ValueError, match="empty"):
        buf.sample(1, np.random.default_rng(0))


def test_save_load_round_trip(tmp_path):
    buf = ReplayBuffer(8)
    fill(buf, 13, teacher_every=3)
    path = buf.save(tmp_path / "buf.npz")
    back = ReplayBuffer.load(path)
    assert back.counts() == buf.counts()
    for key in ("obs", "action", "reward", "next_obs", "done", "source"):
        np.testing.assert_array_equal(back.state()[key], buf.state()[key])
    small = ReplayBuffer.load(path, capacity=3)          # keeps the newest rows
    np.testing.assert_array_equal(small.state()["reward"], [10, 11, 12])
    fill(small, 1, start=13)                             # and keeps working as a ring
    np.testing.assert_array_equal(small.state()["reward"], [11, 12, 13])
    (tmp_path / "bad.npz").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="bad.npz"):
        ReplayBuffer.load(tmp_path / "bad.npz")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.npz", "buf.npz"]   # no temp files left


def test_concurrent_add_and_sample():
    buf = ReplayBuffer(500)
    fill(buf, 10)
    errors: list[BaseException] = []

    def sampler() -> None:
        rng = np.random.default_rng(0)
        try:
            for _ in range(300):
                b = buf.sample(64, rng)
                np.testing.assert_array_equal(b.obs[:, 0], b.reward)   # rows never torn
        except BaseException as err:  # noqa: BLE001
            errors.append(err)
    t = threading.Thread(target=sampler)
    t.start()
    fill(buf, 2000, start=10)
    t.join()
    assert not errors
