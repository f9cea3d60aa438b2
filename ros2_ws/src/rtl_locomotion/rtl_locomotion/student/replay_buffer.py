"""Replay buffer of the HP-Student: a fixed-capacity numpy ring shared by student and teacher tuples.

Each row is ``(o, u, r, o', done, source)`` in the learning units (normalised observation, unit action
``u in [-1, 1]^6``, see :mod:`.normalization`). ``source`` is :data:`SOURCE_STUDENT` (0) or
:data:`SOURCE_TEACHER` (1): the teacher's steps go in as the paper's eq. 21 ``(o, a_HA, o', r)``, with
``a_HA`` converted to the unit space by the caller (``ActionNormalizer.to_unit``), so both sources are
learned from alike. ``done`` means a terminal state (fall, goal): no bootstrapping from ``o'``; a time
limit is not terminal.

Thread safety: ``add`` and ``sample`` take an internal lock, so one thread may add while a learner samples.
"""
from __future__ import annotations

import io
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rtl_locomotion.student.atomic import atomic_write
from rtl_locomotion.student.config import ACTION_DIM, OBS_DIM

SOURCE_STUDENT = 0
SOURCE_TEACHER = 1
SOURCE_NAMES = {SOURCE_STUDENT: "student", SOURCE_TEACHER: "teacher"}
_FORMAT = "rtl-replay-buffer"
_VERSION = 1


@dataclass
class Batch:
    """A sampled batch (float32 arrays; ``source`` uint8)."""

    obs: np.ndarray        # (B, obs_dim)
    action: np.ndarray     # (B, act_dim) unit actions
    reward: np.ndarray     # (B,)
    next_obs: np.ndarray   # (B, obs_dim)
    done: np.ndarray       # (B,) 1.0 terminal, else 0.0
    source: np.ndarray     # (B,) SOURCE_STUDENT | SOURCE_TEACHER

    def __len__(self) -> int:
        return int(self.reward.shape[0])


class ReplayBuffer:
    """Fixed-capacity ring buffer; the oldest rows are overwritten first."""

    def __init__(self, capacity: int, obs_dim: int = OBS_DIM, act_dim: int = ACTION_DIM,
                 teacher_fraction: float | None = None) -> None:
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        if teacher_fraction is not None and not 0.0 <= teacher_fraction <= 1.0:
            raise ValueError("teacher_fraction must be in [0, 1] or None")
        self.capacity, self.obs_dim, self.act_dim = int(capacity), int(obs_dim), int(act_dim)
        self.teacher_fraction = teacher_fraction
        self._obs = np.zeros((capacity, obs_dim), np.float32)
        self._act = np.zeros((capacity, act_dim), np.float32)
        self._rew = np.zeros(capacity, np.float32)
        self._next = np.zeros((capacity, obs_dim), np.float32)
        self._done = np.zeros(capacity, np.float32)
        self._src = np.zeros(capacity, np.uint8)
        self._ptr = 0
        self._size = 0
        self._added = {SOURCE_STUDENT: 0, SOURCE_TEACHER: 0}   # ever added, by source
        self._lock = threading.Lock()

    # ------------------------------------------------------------------ writing
    def add(self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray, done: bool,
            source: int = SOURCE_STUDENT) -> None:
        """Append one transition (unit action). ``source``: SOURCE_STUDENT or SOURCE_TEACHER."""
        if source not in SOURCE_NAMES:
            raise ValueError(f"source must be one of {sorted(SOURCE_NAMES)} (got {source!r})")
        obs = np.asarray(obs, np.float32).reshape(-1)
        action = np.asarray(action, np.float32).reshape(-1)
        next_obs = np.asarray(next_obs, np.float32).reshape(-1)
        if obs.shape[0] != self.obs_dim or next_obs.shape[0] != self.obs_dim:
            raise ValueError(f"observations must have {self.obs_dim} entries")
        if action.shape[0] != self.act_dim:
            raise ValueError(f"action must have {self.act_dim} entries (got {action.shape[0]})")
        if np.any(np.abs(action) > 1.0 + 1e-6):
            raise ValueError("action must be in the unit space [-1, 1] (convert with ActionNormalizer.to_unit)")
        if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(next_obs)) and np.all(np.isfinite(action))
                and np.isfinite(reward)):
            raise ValueError("transition must be finite")
        with self._lock:
            i = self._ptr
            self._obs[i], self._act[i], self._rew[i] = obs, action, reward
            self._next[i], self._done[i], self._src[i] = next_obs, float(bool(done)), source
            self._ptr = (i + 1) % self.capacity
            self._size = min(self._size + 1, self.capacity)
            self._added[source] += 1

    def add_teacher(self, obs: np.ndarray, a_ha_unit: np.ndarray, next_obs: np.ndarray, reward: float,
                    done: bool = False) -> None:
        """The teacher's tuple of the paper's eq. 21, ``(o, a_HA, o', r)``, with ``a_HA`` in unit space."""
        self.add(obs, a_ha_unit, reward, next_obs, done, SOURCE_TEACHER)

    # ------------------------------------------------------------------ reading
    def __len__(self) -> int:
        return self._size

    def counts(self) -> dict[str, int]:
        """Rows held now and rows ever added, by source."""
        with self._lock:
            src = self._src[: self._size]
            teacher = int(np.count_nonzero(src == SOURCE_TEACHER))
            return {"size": self._size, "student": self._size - teacher, "teacher": teacher,
                    "added_student": self._added[SOURCE_STUDENT], "added_teacher": self._added[SOURCE_TEACHER]}

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        """Uniform sample with replacement; with ``teacher_fraction`` set, that share comes from teacher rows
        (rounded; falls back to the other pool when one source is absent)."""
        with self._lock:
            if self._size == 0:
                raise ValueError("cannot sample from an empty replay buffer")
            if self.teacher_fraction is None:
                idx = rng.integers(0, self._size, size=batch_size)
            else:
                src = self._src[: self._size]
                teacher = np.flatnonzero(src == SOURCE_TEACHER)
                student = np.flatnonzero(src != SOURCE_TEACHER)
                n_t = int(round(self.teacher_fraction * batch_size))
                if teacher.size == 0:
                    n_t = 0
                elif student.size == 0:
                    n_t = batch_size
                parts = []
                if n_t:
                    parts.append(teacher[rng.integers(0, teacher.size, size=n_t)])
                if batch_size - n_t:
                    parts.append(student[rng.integers(0, student.size, size=batch_size - n_t)])
                idx = np.concatenate(parts)
            return Batch(self._obs[idx], self._act[idx], self._rew[idx], self._next[idx], self._done[idx],
                         self._src[idx])

    def _chronological(self) -> np.ndarray:
        """Indices of the held rows, oldest first."""
        if self._size < self.capacity:
            return np.arange(self._size)
        return (np.arange(self.capacity) + self._ptr) % self.capacity

    # ------------------------------------------------------------------ persistence
    def state(self) -> dict[str, Any]:
        """The held rows oldest first, plus counters (what :meth:`save` writes)."""
        with self._lock:
            idx = self._chronological()
            return {"format": np.array(_FORMAT), "version": np.array(_VERSION),
                    "obs": self._obs[idx], "action": self._act[idx], "reward": self._rew[idx],
                    "next_obs": self._next[idx], "done": self._done[idx], "source": self._src[idx],
                    "added": np.array([self._added[SOURCE_STUDENT], self._added[SOURCE_TEACHER]], np.int64)}

    def save(self, path: str | Path) -> Path:
        """Write the buffer to ``path`` (npz, atomic)."""
        state = self.state()

        def write(f: Any) -> None:
            bio = io.BytesIO()
            np.savez(bio, **state)
            f.write(bio.getvalue())
        return atomic_write(path, write)

    @classmethod
    def load(cls, path: str | Path, capacity: int | None = None,
             teacher_fraction: float | None = None) -> "ReplayBuffer":
        """Read a buffer written by :meth:`save`; with a smaller ``capacity`` the newest rows are kept."""
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError, EOFError) as err:
            raise ValueError(f"{path}: not a readable replay-buffer file ({err})") from None
        if str(data.get("format", "")) != _FORMAT or int(data.get("version", -1)) != _VERSION:
            raise ValueError(f"{path}: not a replay-buffer file of format {_FORMAT} v{_VERSION}")
        n, obs_dim = data["obs"].shape
        act_dim = data["action"].shape[1]
        buf = cls(capacity or max(n, 1), obs_dim, act_dim, teacher_fraction)
        keep = slice(max(0, n - buf.capacity), n)
        m = keep.stop - keep.start
        buf._obs[:m], buf._act[:m], buf._rew[:m] = data["obs"][keep], data["action"][keep], data["reward"][keep]
        buf._next[:m], buf._done[:m], buf._src[:m] = data["next_obs"][keep], data["done"][keep], data["source"][keep]
        buf._size, buf._ptr = m, m % buf.capacity
        buf._added = {SOURCE_STUDENT: int(data["added"][0]), SOURCE_TEACHER: int(data["added"][1])}
        return buf
