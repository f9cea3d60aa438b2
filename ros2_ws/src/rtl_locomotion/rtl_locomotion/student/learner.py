"""Background learning worker: the student learns while it acts, and acting never waits for learning.

* Acting uses its own frozen copy of the actor (:class:`~.agent.ActingPolicy`); every ``sync_every``
  updates the worker builds a fresh copy *outside* any lock and swaps it in under a lock held only for
  the reference swap. :meth:`BackgroundLearner.act` takes that lock just to read the reference.
* Updates are owed at ``update_ratio`` per environment/robot step (:meth:`notify_steps`) once the buffer
  holds ``learning_starts`` rows; owed updates beyond ``max_backlog`` are dropped and counted (learning
  slower than the robot: the robot does not wait).
* ``mode: thread`` runs the updates in a daemon thread; ``mode: inline`` runs the owed updates inside
  :meth:`notify_steps` (single-threaded and deterministic for a seed: tests and reproducible runs).
* :attr:`frozen` stops learning (evaluation); acting goes on with the last synced actor (freezing syncs).
* :meth:`paused` holds off updates, e.g. to save a consistent checkpoint of the agent while running.

Latency: acting and learning share one interpreter (GIL). Two measures keep acting fast while the worker
is busy: the acting copy runs its forward pass in numpy (fewer GIL hand-overs than torch), and the worker
thread lowers its own OS priority (``worker_nice``) so the acting thread wins a contended core.
"""
from __future__ import annotations

import atexit
import contextlib
import os
import threading
import weakref
import time
from collections import deque
from typing import Any, Iterator

import numpy as np

from rtl_locomotion.student.agent import ActingPolicy, Agent
from rtl_locomotion.student.config import LearnerConfig
from rtl_locomotion.student.replay_buffer import ReplayBuffer


class BackgroundLearner:
    """Runs ``agent.update`` on batches from ``buffer`` at ``cfg.update_ratio`` updates per robot step."""

    def __init__(self, agent: Agent, buffer: ReplayBuffer, cfg: LearnerConfig, batch_size: int | None = None,
                 seed: int | None = None) -> None:
        self.agent, self.buffer, self.cfg = agent, buffer, cfg
        self.batch_size = int(batch_size or agent.cfg.batch_size)
        seed = agent.cfg.seed if seed is None else seed
        self._sample_rng = np.random.default_rng(seed + 10)
        self._act_rng = np.random.default_rng(seed + 11)     # used by the acting thread only
        self._policy: ActingPolicy = agent.acting_policy(self._act_rng)
        self._swap_lock = threading.Lock()      # guards self._policy (reference swap only)
        self._update_lock = threading.Lock()    # held during one update (see paused())
        self._credit_lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._frozen = bool(cfg.frozen)
        self._credit = 0.0
        self._env_steps = 0
        self._updates = 0
        self._dropped = 0.0
        self._syncs = 0
        self._unsynced = 0
        self._times_ms: deque[float] = deque(maxlen=200)
        self._last_losses: dict[str, float] = {}
        self._error: BaseException | None = None
        self._atexit = False

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> "BackgroundLearner":
        """Start the worker thread (no-op in inline mode or when already running)."""
        if self.cfg.mode == "thread" and (self._thread is None or not self._thread.is_alive()):
            self._stop.clear()
            self._thread = threading.Thread(target=self._worker, name="student-learner", daemon=True)
            self._thread.start()
            if not self._atexit:   # join the worker before interpreter teardown (a daemon in torch would abort)
                ref = weakref.ref(self)
                atexit.register(lambda: (lambda learner: learner is not None and learner.stop())(ref()))
                self._atexit = True
        return self

    def stop(self, timeout: float = 5.0) -> None:
        """Stop the worker (finishes the update in progress) and sync the acting policy."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout)
            self._thread = None
        if self._unsynced:
            self.sync()

    def __enter__(self) -> "BackgroundLearner":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    # ------------------------------------------------------------------ acting
    def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray:
        """Unit action from the acting copy of the actor; never waits for an update."""
        with self._swap_lock:
            policy = self._policy
        return policy.act(obs, explore)

    @property
    def policy(self) -> ActingPolicy:
        with self._swap_lock:
            return self._policy

    def sync(self) -> None:
        """Copy the learner's actor to the acting policy now (the copy is made outside the swap lock)."""
        with self._update_lock:
            policy = self.agent.acting_policy(self._act_rng)
            self._unsynced = 0
        with self._swap_lock:
            self._policy = policy
        self._syncs += 1

    # ------------------------------------------------------------------ learning control
    @property
    def frozen(self) -> bool:
        return self._frozen

    @frozen.setter
    def frozen(self, value: bool) -> None:
        self.freeze(value)

    def freeze(self, value: bool = True) -> None:
        """Stop (True) or resume (False) learning. Freezing drops owed updates and syncs the acting actor
        (waiting for an update in progress, one update time at most)."""
        self._frozen = bool(value)
        if value:
            with self._credit_lock:
                self._credit = 0.0
            if self._unsynced:
                self.sync()

    def notify_steps(self, n: int = 1) -> None:
        """``n`` robot steps happened (their transitions are in the buffer): owe ``update_ratio * n`` updates."""
        with self._credit_lock:
            self._env_steps += n
            if self._frozen or len(self.buffer) < self.cfg.learning_starts:
                return
            self._credit += self.cfg.update_ratio * n
            if self._credit > self.cfg.max_backlog:
                self._dropped += self._credit - self.cfg.max_backlog
                self._credit = self.cfg.max_backlog
        if self.cfg.mode == "inline":
            self.run_due()
        else:
            self._wake.set()

    def run_due(self, max_updates: int | None = None) -> int:
        """Run owed updates in the calling thread (inline mode, or a driver's own loop); returns how many."""
        done = 0
        while (max_updates is None or done < max_updates) and self._take_credit():
            self._one_update()
            done += 1
        return done

    def run_updates(self, n: int) -> None:
        """Run ``n`` updates now regardless of credit (offline pre-training from a filled buffer)."""
        for _ in range(n):
            self._one_update()
        self.sync()

    @contextlib.contextmanager
    def paused(self) -> Iterator[Agent]:
        """Hold off updates inside the block (e.g. ``save_checkpoint``); yields the agent."""
        with self._update_lock:
            yield self.agent

    def raise_if_failed(self) -> None:
        """Re-raise an exception that stopped the worker thread."""
        if self._error is not None:
            raise RuntimeError(f"student learner failed: {self._error!r}") from self._error

    # ------------------------------------------------------------------ internals
    def _take_credit(self) -> bool:
        with self._credit_lock:
            if self._frozen or self._credit < 1.0 or len(self.buffer) < self.cfg.learning_starts:
                return False
            self._credit -= 1.0
            return True

    def _one_update(self) -> None:
        batch = self.buffer.sample(self.batch_size, self._sample_rng)
        with self._update_lock:
            t0 = time.perf_counter()
            losses = self.agent.update(batch)
            self._times_ms.append((time.perf_counter() - t0) * 1e3)
            self._updates += 1
            self._unsynced += 1
        self._last_losses = losses
        if self._unsynced >= self.cfg.sync_every:
            self.sync()

    def _worker(self) -> None:
        if self.cfg.worker_nice > 0:
            try:  # Linux: per-thread nice, allowed unprivileged (raising only)
                os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), self.cfg.worker_nice)
            except (AttributeError, OSError):
                pass
        try:
            while not self._stop.is_set():
                if self._take_credit():
                    self._one_update()
                else:
                    if self._frozen and self._unsynced:
                        self.sync()
                    self._wake.wait(self.cfg.idle_sleep_s)
                    self._wake.clear()
        except BaseException as err:  # noqa: BLE001 - reported through stats() and raise_if_failed()
            self._error = err

    # ------------------------------------------------------------------ reporting
    def stats(self) -> dict[str, Any]:
        """Counters, timing and the last losses (for logs and the status topic)."""
        times = list(self._times_ms)
        return {"updates": self._updates, "env_steps": self._env_steps, "owed": self._credit,
                "dropped": self._dropped, "syncs": self._syncs, "frozen": self._frozen, "running": self.running,
                "mode": self.cfg.mode, "update_ratio": self.cfg.update_ratio,
                "achieved_ratio": self._updates / self._env_steps if self._env_steps else 0.0,
                "update_ms_mean": float(np.mean(times)) if times else 0.0,
                "update_ms_max": float(np.max(times)) if times else 0.0,
                "losses": dict(self._last_losses), "buffer": self.buffer.counts(),
                "error": repr(self._error) if self._error is not None else None}
