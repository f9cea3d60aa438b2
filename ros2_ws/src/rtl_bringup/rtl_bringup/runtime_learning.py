"""Runtime learning in the fast loop: the HP-Student acts, the HA-Teacher guards, both teach the student.

:class:`LearningStudent` is the student of :class:`rtl_bringup.fast_loop.FastLoop`: it acts with the
acting copy of its actor (``a = scale * u``, exploration on while learning), turns every tick into a
transition ``(o, u, r, o', done, source)`` — the applied action in unit space, so the teacher's ticks go
in as the paper's eq. 21 — with the REFERENCE §4 reward, and learns at ``update_ratio`` updates per
tick (inline: deterministic for a seed).

Training has two stages (``rtl train``):

1. **Physics prior** (``prior_samples`` > 0): the actor is first fitted, by regression, to the model
   acceleration of REFERENCE §5 on tracking errors drawn over S (no simulation; seconds). The student
   starts from the physics model instead of from zero, as the paper's student starts from a
   source-domain policy.
2. **Runtime learning**: episodes on a world (``--world flat`` for source-domain pretraining, the wild
   course for runtime learning), teacher on, with a progress bar and a checkpoint after every episode.

:class:`StudentHooks` are the two small changes the evaluation baselines (``evaluation.py``) make to this
student: an :class:`ActionComposition` (what it proposes from its actor's action, e.g. Phy-DRL's residual
on the model acceleration, or nothing at all) and a reward in place of the REFERENCE §4 one (CLF-DRL).
"""
from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Protocol, Sequence

import numpy as np
import torch

from rtl_bringup.fast_loop import EpisodeResult, FastLoop, LoopOptions, TickRecord
from rtl_common.config import dotted_overrides, to_dict
from rtl_locomotion.locomotion_config import load_locomotion_config
from rtl_locomotion.model_accel import model_accel
from rtl_locomotion.student.agent import Agent
from rtl_locomotion.student.checkpoint import load_checkpoint, save_checkpoint
from rtl_locomotion.student.config import CONFIG, RewardConfig, StudentConfig, load_student_config
from rtl_locomotion.student.learner import BackgroundLearner
from rtl_locomotion.student.normalization import E_SLICE, I_D_WP, Normalization
from rtl_locomotion.student.prior import prior_matrix
from rtl_locomotion.student.replay_buffer import SOURCE_STUDENT, SOURCE_TEACHER, ReplayBuffer
from rtl_locomotion.student.reward import Reward, RewardInputs
from rtl_locomotion.teacher_model import load_teacher_config
from rtl_sim_bridge.world import load_world_config

DEFAULT_CHECKPOINT = Path(__file__).resolve().parent / "models" / "student.pt"
RUNTIME_CONFIG = CONFIG.parent / "student_runtime.yaml"   # student.yaml + critic warm-up, smaller actor step


def step_reward(reward: Reward, rec: TickRecord, obs_next: np.ndarray, e_next: np.ndarray, reached: bool,
                goal: bool, collision: bool, fell: bool) -> tuple[float, Any]:
    """The REFERENCE §4 reward of the step that starts at ``rec``: (total, terms)."""
    d_prev = float(rec.obs[I_D_WP])
    d = float(obs_next[I_D_WP])
    return reward(RewardInputs(e=rec.e, e_next=e_next, d_prev=d_prev, d=d_prev if reached else d,
                               waypoint_reached=reached, goal_reached=goal, collision=collision, fell=fell,
                               power=rec.power_w))


class ActionComposition(Protocol):
    """What the student proposes, given its actor's action (a hook; without one: the actor's action)."""

    def propose(self, a_actor: np.ndarray, obs: np.ndarray) -> np.ndarray | None:
        """The proposal (6,) (m/s^2, rad/s^2, body frame) from the actor's action and the observation, or None."""

    def actor_part(self, applied: np.ndarray, obs: np.ndarray) -> np.ndarray:
        """The actor's action that would have produced ``applied`` (what goes into the replay buffer)."""


@dataclass
class ForwardBias:
    """An :class:`ActionComposition` that adds ``bias`` (m/s^2) to the actor's forward acceleration ``a_vx``:
    a probe of what the reward prefers (``rtl train --eval --action-bias``), e.g. how the per-tick reward
    terms change when the student walks a little faster or slower than its actor would."""

    bias: float

    def propose(self, a_actor: np.ndarray, obs: np.ndarray) -> np.ndarray | None:
        a = np.array(a_actor, dtype=float)
        a[0] += self.bias
        return a

    def actor_part(self, applied: np.ndarray, obs: np.ndarray) -> np.ndarray:
        a = np.array(applied, dtype=float)
        a[0] -= self.bias
        return a


@dataclass
class StudentHooks:
    """Explicit changes to the default HP-Student; ``None`` keeps the default."""

    composition: ActionComposition | None = None              # proposal from the actor's action
    reward: Callable[[RewardConfig], Reward] | None = None    # reward built from the config's weights


class LearningStudent:
    """The HP-Student inside the fast loop (see the module docstring)."""

    def __init__(self, cfg: StudentConfig | None = None, learn: bool = True, explore: bool | None = None,
                 hooks: StudentHooks | None = None) -> None:
        self.cfg = cfg or load_student_config(RUNTIME_CONFIG, overrides={"learner": {"mode": "inline"}})
        self.hooks = hooks or StudentHooks()
        torch.set_num_threads(int(self.cfg.agent.torch_threads))
        self.norm = Normalization.from_config(self.cfg)
        self.agent = Agent(self.cfg.agent)
        if self.agent.needs_prior:
            self.agent.set_prior(prior_matrix(self.norm))
        self.buffer = ReplayBuffer(self.cfg.buffer.capacity)
        self.learner = BackgroundLearner(self.agent, self.buffer, self.cfg.learner)
        self.reward = (self.hooks.reward or Reward)(self.cfg.reward)
        self.learn = learn
        self.explore = learn if explore is None else explore
        self.env_steps = 0
        self.episode_return = 0.0
        self.episode_ticks = 0
        self.term_sums: dict[str, float] = {}
        self._prev: tuple[TickRecord, dict[str, Any]] | None = None
        self._last_u: np.ndarray | None = None
        self._d_prev: float | None = None

    # -- acting ----------------------------------------------------------------------------
    def act(self, tick: int, t: float, obs: np.ndarray) -> np.ndarray | None:
        u = self.learner.act(self.norm.obs.normalize(obs), explore=self.explore)
        self._last_u = np.asarray(u, dtype=float)
        a = self.norm.action.to_physical(self._last_u)
        comp = self.hooks.composition
        return a if comp is None else comp.propose(a, obs)

    # -- learning --------------------------------------------------------------------------
    def begin_episode(self) -> None:
        self._prev = None
        self.episode_return = 0.0
        self.episode_ticks = 0
        self.term_sums = {}

    def on_tick(self, rec: TickRecord, info: dict[str, Any]) -> None:
        """Close the transition that started at the previous tick, then remember this one."""
        if self._prev is not None:
            prev, prev_info = self._prev
            self._close(prev, prev_info, rec.obs, rec.e, reached=info["reached"] > prev_info["reached"], done=False)
        self._prev = (rec, info)
        if info["last"]:
            # the episode ends after this tick: a terminal transition only when the robot fell or finished
            if info["fell"] or info["goal"]:
                self._close(rec, info, rec.obs, rec.e, reached=bool(info["goal"]), done=True)
            self._prev = None

    def _close(self, rec: TickRecord, info: dict[str, Any], obs_next: np.ndarray, e_next: np.ndarray,
               reached: bool, done: bool) -> None:
        r, terms = step_reward(self.reward, rec, obs_next, e_next, reached=reached,
                               goal=bool(done and info["goal"]), collision=bool(info["collision"]),
                               fell=bool(done and info["fell"]))
        self.episode_return += r
        self.episode_ticks += 1
        for k, v in terms.as_dict().items():
            self.term_sums[k] = self.term_sums.get(k, 0.0) + v
        if not (np.all(np.isfinite(rec.obs)) and np.all(np.isfinite(obs_next)) and math.isfinite(r)):
            return
        source = SOURCE_STUDENT if rec.source == "student" else SOURCE_TEACHER
        comp = self.hooks.composition
        u = self.norm.action.to_unit(rec.applied if comp is None else comp.actor_part(rec.applied, rec.obs))
        self.buffer.add(self.norm.obs.normalize(rec.obs), u, r, self.norm.obs.normalize(obs_next), done, source)
        self.env_steps += 1
        if self.learn:
            self.learner.notify_steps(1)

    # -- physics prior ---------------------------------------------------------------------
    def fit_physics_prior(self, samples: int, epochs: int = 30, seed: int = 0, lr: float = 1e-3) -> float:
        """Regress the actor onto the model acceleration over tracking errors drawn in S; final MSE (unit)."""
        loc = load_locomotion_config()
        rng = np.random.default_rng(seed)
        scale = np.asarray(self.cfg.observation.e_scale, dtype=float)
        obs = np.zeros((samples, 12))
        obs[:, 0] = rng.uniform(0.0, 5.0, samples)
        obs[:, 1] = rng.uniform(-math.pi, math.pi, samples)
        obs[:, E_SLICE] = rng.uniform(-1.0, 1.0, (samples, 10)) * scale
        obs[:, 2 + 3] = 0.0                                   # e_yaw is always 0 (REFERENCE §1)
        target = np.stack([self.norm.action.to_unit(model_accel(o[E_SLICE], loc.model_accel, loc.action_set))
                           for o in obs])
        x = torch.as_tensor(self.norm.obs.normalize(obs), dtype=torch.float32)
        y = torch.as_tensor(target, dtype=torch.float32)
        actor = self.agent.actor
        opt = torch.optim.Adam(actor.parameters(), lr=lr)
        gen = torch.Generator().manual_seed(seed)
        loss = torch.tensor(0.0)
        for _ in range(epochs):
            perm = torch.randperm(samples, generator=gen)
            for i in range(0, samples, 256):
                idx = perm[i:i + 256]
                loss = torch.mean((actor(x[idx]) - y[idx]) ** 2)
                opt.zero_grad()
                loss.backward()
                opt.step()
        with torch.no_grad():
            mse = float(torch.mean((actor(x) - y) ** 2))
            self.agent.actor_target.load_state_dict(actor.state_dict())
        self.learner.sync()
        return mse

    # -- checkpoints -----------------------------------------------------------------------
    def save(self, path: str | Path, extra: dict[str, Any] | None = None) -> Path:
        with self.learner.paused() as agent:
            return save_checkpoint(path, agent, self.norm, to_dict(self.cfg),
                                   counts={"env_steps": self.env_steps}, extra=extra)

    def load(self, path: str | Path) -> None:
        info = load_checkpoint(path, self.agent, self.norm)
        self.env_steps = int(info.counts.get("env_steps", 0))
        self.learner.sync()


@dataclass
class EpisodeLog:
    episode: int
    seed: int
    result: dict[str, Any]
    ret: float
    terms: dict[str, float] = field(default_factory=dict)
    updates: int = 0
    ticks: int = 0                  # rewarded transitions (the terms are their sums)

    def json_line(self) -> str:
        return json.dumps({"episode": self.episode, "seed": self.seed, "return": round(self.ret, 1),
                           "updates": self.updates, "ticks": self.ticks, **self.result,
                           "terms": {k: round(v, 1) for k, v in self.terms.items()}})


def make_student(seed: int = 0, learn: bool = True, student_overrides: dict | None = None,
                 hooks: StudentHooks | None = None) -> LearningStudent:
    """A student of the runtime config (``student_runtime.yaml``) with an inline learner and agent ``seed``."""
    over: dict[str, dict] = {"learner": {"mode": "inline"}, "agent": {"seed": seed}}
    for k, v in (student_overrides or {}).items():
        over.setdefault(k, {}).update(v)
    return LearningStudent(load_student_config(RUNTIME_CONFIG, overrides=over), learn=learn, hooks=hooks)


def train(world: str, episodes: int, out: str | Path | None, start_from: str | Path | None = None, seed: int = 0,
          prior_samples: int = 20000, max_time_s: float = 90.0, learn: bool = True, navigation: bool | None = None,
          teacher_profile: str | None = None, student_overrides: dict | None = None,
          progress: bool = True, log_path: str | Path | None = None, teacher: bool = True,
          hooks: StudentHooks | None = None, episode_seeds: Sequence[int] | None = None,
          on_episode: Callable[[EpisodeLog, EpisodeResult], None] | None = None,
          keep_records: bool = False, sim_overrides: dict | None = None) -> list[EpisodeLog]:
    """Train (or, with ``learn=False``, evaluate) the student for ``episodes`` episodes; see the module doc.

    With ``log_path`` each episode's line (JSON) is appended there as soon as the episode ends. ``teacher``
    False runs the student alone (no teacher, no coordinator); ``hooks`` change the student
    (:class:`StudentHooks`); episode ``i`` runs on world seed ``episode_seeds[i]`` (default ``seed + i``);
    ``on_episode(log, result)`` follows every episode, after its checkpoint is written (``keep_records``
    keeps the per-tick records in the result); ``sim_overrides`` change the simulator's config (e.g.
    ``{"pushes": False}``)."""
    seeds = [seed + ep for ep in range(episodes)] if episode_seeds is None else [int(s) for s in episode_seeds]
    if len(seeds) != episodes:
        raise ValueError(f"episode_seeds has {len(seeds)} seeds for {episodes} episodes")
    if learn and out is None:
        raise ValueError("learning needs a checkpoint path (out)")
    student = make_student(seed, learn, student_overrides, hooks)
    if start_from:
        student.load(start_from)
    elif prior_samples > 0:
        mse = student.fit_physics_prior(prior_samples, seed=seed)
        _say(progress, f"physics prior: actor fitted to the model acceleration on {prior_samples} errors, MSE {mse:.2e}")
    nav = (world != "flat") if navigation is None else navigation
    loop = FastLoop(LoopOptions(world=world, seed=seeds[0], navigation=nav, max_time_s=max_time_s,
                                teacher=teacher, teacher_profile=teacher_profile, sim_overrides=sim_overrides), student)
    logs: list[EpisodeLog] = []
    falls = 0
    bar = _bar(episodes, progress)
    try:
        for ep, ep_seed in enumerate(seeds):
            student.begin_episode()
            res: EpisodeResult = loop.run_episode(seed=ep_seed, keep_records=keep_records, on_tick=student.on_tick)
            falls += int(res.fell)
            summary = {**res.summary(), "wall_s": round(res.wall_time, 1)}
            logs.append(EpisodeLog(ep, ep_seed, summary, student.episode_return, dict(student.term_sums),
                                   student.learner.stats().get("updates", 0), student.episode_ticks))
            if log_path is not None:
                with open(log_path, "a", encoding="utf-8") as fh:
                    fh.write(logs[-1].json_line() + "\n")
            if learn:
                assert out is not None
                student.save(out, extra={"world": world, "episodes": ep + 1, "seed": seed, "falls": falls})
            if on_episode is not None:
                on_episode(logs[-1], res)
            if bar is not None:
                bar.set_postfix(falls=falls, teacher=f"{res.teacher_share:.0%}", ret=f"{student.episode_return:.0f}",
                                t=f"{res.sim_time:.1f}s", wp=res.summary()["waypoints"])
                bar.update(1)
    finally:
        loop.close()
        if bar is not None:
            bar.close()
    return logs


def _bar(total: int, enabled: bool):  # noqa: ANN202 - tqdm or None
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="ep", desc="runtime learning", file=sys.stderr, dynamic_ncols=True)


def _say(enabled: bool, text: str) -> None:
    if enabled:
        print(text, file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="rtl train", description="Train the HP-Student in the fast loop "
                                 "(physics prior, then episodes with the teacher on).")
    ap.add_argument("--world", default="flat", help="world name or YAML (default: flat, the source domain)")
    ap.add_argument("--episodes", type=int, default=5)
    ap.add_argument("--out", default=str(DEFAULT_CHECKPOINT), help="checkpoint written after every episode")
    ap.add_argument("--from", dest="start_from", default=None, help="start from this checkpoint")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--prior-samples", type=int, default=20000, help="physics prior samples (0: none)")
    ap.add_argument("--max-time", type=float, default=90.0, help="episode limit, sim s")
    ap.add_argument("--teacher", default=None, help="teacher profile (default: the default profile)")
    ap.add_argument("--prior-weight", type=float, default=None,
                    help="agent.prior_weight (physics-prior term of the actor loss; default: the config's)")
    ap.add_argument("--trust-region", type=float, default=None,
                    help="agent.trust_region (unit actions within this of the physics prior; default: the config's)")
    ap.add_argument("--pushes", action=argparse.BooleanOptionalAction, default=None,
                    help="the world's push schedule (default: the bridge config's, on)")
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="student config override over student_runtime.yaml, e.g. reward.energy=0.01 (repeatable)")
    ap.add_argument("--eval", action="store_true", help="frozen, no exploration, no checkpoint (evaluation)")
    ap.add_argument("--log", default=None, help="the per-episode log (JSON lines), written as episodes end")
    ap.add_argument("--action-bias", type=float, default=0.0, metavar="A",
                    help="m/s^2 added to the student's forward acceleration on every tick: a probe of what the "
                         "reward prefers (with --eval; default 0)")
    a = ap.parse_args(argv)
    if a.episodes < 1:
        print("rtl train: --episodes must be >= 1", file=sys.stderr)
        return 2
    if not math.isfinite(a.action_bias):
        print(f"rtl train: --action-bias must be a finite number of m/s^2 (got {a.action_bias})", file=sys.stderr)
        return 2
    try:
        overrides = dotted_overrides(a.set)
        load_student_config(RUNTIME_CONFIG, overrides=overrides or None)     # a bad value: one line, now
        load_world_config(a.world)                                           # and a bad name, before the prior's fit
        load_teacher_config(a.teacher)
    except ValueError as err:
        print(f"rtl train: {err}", file=sys.stderr)
        return 2
    if a.start_from and not Path(a.start_from).is_file():
        print(f"rtl train: no checkpoint at {a.start_from}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    if a.log:
        Path(a.log).parent.mkdir(parents=True, exist_ok=True)
        Path(a.log).write_text("")
    agent: dict[str, float] = {}
    for flag, key, value in (("--prior-weight", "prior_weight", a.prior_weight),
                             ("--trust-region", "trust_region", a.trust_region)):
        if value is not None and value < 0:
            print(f"rtl train: {flag} must be >= 0", file=sys.stderr)
            return 2
        if value is not None:
            agent[key] = value
    if agent:
        overrides.setdefault("agent", {}).update(agent)
    logs = train(a.world, a.episodes, a.out, a.start_from, a.seed, a.prior_samples, a.max_time, learn=not a.eval,
                 teacher_profile=a.teacher, student_overrides=overrides or None, log_path=a.log,
                 sim_overrides=None if a.pushes is None else {"pushes": a.pushes},
                 hooks=StudentHooks(composition=ForwardBias(a.action_bias)) if a.action_bias else None)
    for g in logs:
        print(g.json_line())
    falls = sum(int(g.result["fell"]) for g in logs)
    print(f"{len(logs)} episodes in {time.perf_counter() - t0:.0f} s: {falls} falls"
          + ("" if a.eval else f"; checkpoint {a.out}"), file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
