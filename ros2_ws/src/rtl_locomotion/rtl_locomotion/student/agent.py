"""DDPG (REFERENCE §4, the reference's learner) with TD3 as an option, torch on CPU, ROS-free.

Networks (defaults of ``config/student.yaml``): actor ``12 -> 512 -> 256 -> 128 -> 6`` with ELU and a tanh
output (unit actions ``u in [-1, 1]^6``); critic ``(12 + 6) -> 512 -> 256 -> 128 -> 1``. Adam 1e-3 / 1e-3,
polyak 0.995, discount 0.99. Exploration: ``u + N(0, std^2)``, symmetric, clipped to [-1, 1] (the
reference clamped to [0, 1]: a bug not copied). TD3 (``algorithm: td3``) adds twin critics with the
minimum in the target, target-policy smoothing noise and a delayed actor/target update.

Everything is in the learning units: normalised observations and unit actions (see :mod:`.normalization`).
Deterministic for a seed: weights, exploration noise and target noise come from seeded generators.

:class:`ActingPolicy` is the fast batch-1 inference path (numpy) on a frozen snapshot of the actor;
:class:`Agent` owns the networks being trained. Do not call :meth:`Agent.act` from one thread while another
runs :meth:`Agent.update`: act on an :meth:`Agent.acting_policy` snapshot instead (see :mod:`.learner`).
``torch_threads`` > 0 calls ``torch.set_num_threads`` (process-wide) when an agent is built.
"""
from __future__ import annotations

import copy
import json
import time
from typing import Any, Callable

import numpy as np
import torch
from torch import nn

from rtl_locomotion.student.config import ACTION_DIM, OBS_DIM, AgentConfig
from rtl_locomotion.student.replay_buffer import Batch

_ACTIVATIONS: dict[str, type[nn.Module]] = {"elu": nn.ELU, "relu": nn.ReLU, "tanh": nn.Tanh}


def mlp(sizes: list[int], activation: str, final_init: float) -> nn.Sequential:
    """Linear layers with ``activation`` between them (none after the last)."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(_ACTIVATIONS[activation]())
    last = layers[-1]
    if final_init > 0.0 and isinstance(last, nn.Linear):
        nn.init.uniform_(last.weight, -final_init, final_init)
        nn.init.uniform_(last.bias, -final_init, final_init)
    return nn.Sequential(*layers)


def trust_bounds(u_prior: np.ndarray | torch.Tensor, radius: float) -> tuple:
    """``[clip(u_prior - r, -1, 1), clip(u_prior + r, -1, 1)]``: the unit actions within ``r`` of the prior's."""
    if isinstance(u_prior, torch.Tensor):
        return (u_prior - radius).clamp(-1.0, 1.0), (u_prior + radius).clamp(-1.0, 1.0)
    return np.clip(u_prior - radius, -1.0, 1.0), np.clip(u_prior + radius, -1.0, 1.0)


def clip_to_trust_region(u: np.ndarray, obs: np.ndarray, prior: np.ndarray, radius: float) -> np.ndarray:
    """Numpy ``u`` ((6,) or (N, 6)) clipped to within ``radius`` of ``clip(prior o_n, -1, 1)`` (``obs`` alike)."""
    u_prior = np.clip(np.asarray(obs, dtype=np.float32).astype(np.float64) @ prior.T, -1.0, 1.0)
    lo, hi = trust_bounds(u_prior, radius)
    return np.minimum(np.maximum(u, lo), hi)


class Actor(nn.Module):
    """``o_n -> u = tanh(mlp(o_n))``; with a trust region (:meth:`set_trust_region`) ``u`` is then clipped,
    per component, to within ``radius`` of the physics prior's ``clip(M o_n, -1, 1)``."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: list[int], activation: str, final_init: float) -> None:
        super().__init__()
        self.net = mlp([obs_dim, *hidden, act_dim], activation, final_init)
        self.prior: torch.Tensor | None = None
        self.radius = 0.0

    def set_trust_region(self, prior: torch.Tensor | None, radius: float) -> None:
        """Clip every output to within ``radius`` (unit actions) of ``clip(prior o_n, -1, 1)``; None: off."""
        self.prior, self.radius = prior, float(radius)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        u = torch.tanh(self.net(obs))
        if self.prior is None:
            return u
        lo, hi = trust_bounds((obs @ self.prior.T).clamp(-1.0, 1.0), self.radius)
        return torch.maximum(torch.minimum(u, hi), lo)


class Critic(nn.Module):
    """``(o_n, u) -> Q`` (shape (B,))."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: list[int], activation: str, final_init: float) -> None:
        super().__init__()
        self.net = mlp([obs_dim + act_dim, *hidden, 1], activation, final_init)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([obs, act], dim=-1)).squeeze(-1)


def _np_activation(name: str) -> Callable[[np.ndarray], np.ndarray]:
    if name == "elu":
        return lambda x: np.where(x > 0.0, x, np.expm1(np.minimum(x, 0.0)))
    if name == "relu":
        return lambda x: np.maximum(x, 0.0)
    return np.tanh


class ActingPolicy:
    """Inference on a frozen snapshot of an actor: ``act(o_n, explore) -> u`` (numpy in, numpy out).

    The snapshot's weights are copied into numpy arrays and the forward pass runs in numpy: about half
    the time of a batch-1 torch call and far fewer hand-overs of the GIL, which is what keeps acting
    latency low while a learner thread runs (see bench_student). Matches the torch actor to float32 rounding.
    """

    def __init__(self, actor: Actor, activation: str, exploration_std: float, rng: np.random.Generator) -> None:
        linears = [m for m in actor.net if isinstance(m, nn.Linear)]
        self._layers = [(np.ascontiguousarray(m.weight.detach().numpy().T, dtype=np.float32),
                         m.bias.detach().numpy().astype(np.float32)) for m in linears]
        self._act = _np_activation(activation)
        self._prior = None if actor.prior is None else actor.prior.numpy().astype(np.float64)
        self._radius = actor.radius
        self.obs_dim = self._layers[0][0].shape[0]
        self.act_dim = self._layers[-1][0].shape[1]
        self.exploration_std = float(exploration_std)
        self.rng = rng

    def mean(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic unit action, (12,) -> (6,) or (N, 12) -> (N, 6), float64."""
        x = np.asarray(obs, dtype=np.float32)
        single = x.ndim == 1
        h = x.reshape(1, -1) if single else x
        if h.shape[-1] != self.obs_dim:
            raise ValueError(f"observation must have {self.obs_dim} entries (got {h.shape[-1]})")
        last = len(self._layers) - 1
        for i, (w, b) in enumerate(self._layers):
            h = h @ w + b
            if i < last:
                h = self._act(h)
        u = np.tanh(h).astype(np.float64)
        if self._prior is not None:
            u = clip_to_trust_region(u, x.reshape(h.shape[0], -1), self._prior, self._radius)
        return u[0] if single else u

    def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray:
        """Unit action; with ``explore``, plus N(0, std^2) noise, clipped to [-1, 1] (and to the trust region)."""
        u = self.mean(obs)
        if explore and self.exploration_std > 0.0:
            u = np.clip(u + self.rng.normal(0.0, self.exploration_std, size=u.shape), -1.0, 1.0)
            if self._prior is not None:
                u = clip_to_trust_region(u, obs, self._prior, self._radius)
        return u


def _polyak(target: nn.Module, online: nn.Module, polyak: float) -> None:
    with torch.no_grad():
        for pt, p in zip(target.parameters(), online.parameters()):
            pt.mul_(polyak).add_(p, alpha=1.0 - polyak)


def _check_opt(name: str, params: list[torch.Tensor], got: Any) -> None:
    """An Adam state dict must hold moments shaped like ``params`` (in order)."""
    if not isinstance(got, dict) or "state" not in got or "param_groups" not in got:
        raise ValueError(f"{name}: not an optimiser state")
    n_got = sum(len(g.get("params", ())) for g in got["param_groups"])
    if n_got != len(params):
        raise ValueError(f"{name}: {n_got} parameters != expected {len(params)}")
    for idx, st in got["state"].items():
        if not isinstance(idx, int) or not 0 <= idx < len(params):
            raise ValueError(f"{name}: state for unknown parameter {idx!r}")
        for key in ("exp_avg", "exp_avg_sq"):
            if key in st and tuple(st[key].shape) != tuple(params[idx].shape):
                raise ValueError(f"{name}.state[{idx}].{key}: shape {tuple(st[key].shape)} "
                                 f"!= expected {tuple(params[idx].shape)}")


def _check_shapes(name: str, expected: dict[str, Any], got: dict[str, Any]) -> None:
    missing = sorted(set(expected) - set(got))
    extra = sorted(set(got) - set(expected))
    if missing or extra:
        raise ValueError(f"{name}: layers differ from this agent's (missing {missing}, unexpected {extra})")
    for key, ref in expected.items():
        if tuple(got[key].shape) != tuple(ref.shape):
            raise ValueError(f"{name}.{key}: stored shape {tuple(got[key].shape)} != this agent's {tuple(ref.shape)}")


class Agent:
    """DDPG / TD3 learner on unit actions; see the module docstring."""

    def __init__(self, cfg: AgentConfig, obs_dim: int = OBS_DIM, act_dim: int = ACTION_DIM) -> None:
        self.cfg = cfg
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.td3 = cfg.algorithm == "td3"
        if cfg.torch_threads > 0:
            torch.set_num_threads(cfg.torch_threads)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(cfg.seed)
            self.actor = Actor(obs_dim, act_dim, cfg.actor_hidden, cfg.activation, cfg.final_init)
            self.critics = nn.ModuleList(
                [Critic(obs_dim, act_dim, cfg.critic_hidden, cfg.activation, cfg.final_init)
                 for _ in range(2 if self.td3 else 1)])
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critic_targets = copy.deepcopy(self.critics).requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr)
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), lr=cfg.critic_lr)
        self.noise_gen = torch.Generator().manual_seed(cfg.seed + 1)
        self.rng = np.random.default_rng(cfg.seed + 2)   # exploration of Agent.act
        self.update_count = 0
        self.prior: torch.Tensor | None = None   # (act, obs) map of the physics prior, see set_prior

    def set_prior(self, matrix: np.ndarray) -> None:
        """The physics prior ``u_prior = clip(M o_n, -1, 1)`` (student/prior.py) for ``prior_weight`` and
        ``trust_region`` (which then applies to the actor, its target and every acting snapshot)."""
        m = np.asarray(matrix, dtype=np.float32)
        if m.shape != (self.act_dim, self.obs_dim):
            raise ValueError(f"prior matrix must be ({self.act_dim}, {self.obs_dim}), got {m.shape}")
        self.prior = torch.from_numpy(m.copy())
        if self.cfg.trust_region > 0.0:
            for actor in (self.actor, self.actor_target):
                actor.set_trust_region(self.prior, self.cfg.trust_region)

    @property
    def needs_prior(self) -> bool:
        """``prior_weight`` or ``trust_region`` is on: :meth:`set_prior` must be called before use."""
        return self.cfg.prior_weight > 0.0 or self.cfg.trust_region > 0.0

    # ------------------------------------------------------------------ acting
    def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray:
        """Unit action from the online (torch) actor, (12,) -> (6,) or (N, 12) -> (N, 6); single-threaded use
        (see the module docstring). With ``explore``: plus N(0, std^2), clipped to [-1, 1]."""
        x = np.asarray(obs, dtype=np.float32)
        single = x.ndim == 1
        with torch.inference_mode():
            u = self.actor(torch.from_numpy(x.reshape(1, -1) if single else x)).numpy().astype(np.float64)
        if explore and self.cfg.exploration_std > 0.0:
            u = np.clip(u + self.rng.normal(0.0, self.cfg.exploration_std, size=u.shape), -1.0, 1.0)
            if self.actor.prior is not None:
                u = clip_to_trust_region(u, x.reshape(u.shape[0], -1), self.actor.prior.numpy(), self.actor.radius)
        return u[0] if single else u

    def acting_policy(self, rng: np.random.Generator | None = None) -> ActingPolicy:
        """A frozen, independent numpy snapshot of the current actor, for acting while this agent learns."""
        return ActingPolicy(self.actor, self.cfg.activation, self.cfg.exploration_std,
                            rng if rng is not None else self.rng)

    # ------------------------------------------------------------------ learning
    def update(self, batch: Batch) -> dict[str, float]:
        """One gradient step. Returns ``critic_loss``, ``q_mean``, ``target_mean`` and, on steps where the
        actor learns (every step for DDPG, every ``policy_delay`` for TD3), ``actor_loss``."""
        cfg = self.cfg
        if self.needs_prior and self.prior is None:
            key = "prior_weight" if cfg.prior_weight > 0.0 else "trust_region"
            raise RuntimeError(f"agent.{key} > 0 needs the physics prior: call Agent.set_prior")
        obs = torch.as_tensor(batch.obs, dtype=torch.float32)
        act = torch.as_tensor(batch.action, dtype=torch.float32)
        rew = torch.as_tensor(batch.reward, dtype=torch.float32)
        nxt = torch.as_tensor(batch.next_obs, dtype=torch.float32)
        done = torch.as_tensor(batch.done, dtype=torch.float32)

        with torch.no_grad():
            u_next = self.actor_target(nxt)
            if self.td3 and cfg.td3.target_noise > 0.0:
                noise = torch.randn(u_next.shape, generator=self.noise_gen) * cfg.td3.target_noise
                u_next = (u_next + noise.clamp(-cfg.td3.target_noise_clip, cfg.td3.target_noise_clip)).clamp(-1, 1)
            q_next = self.critic_targets[0](nxt, u_next)
            for ct in self.critic_targets[1:]:
                q_next = torch.minimum(q_next, ct(nxt, u_next))
            target = rew + cfg.gamma * (1.0 - done) * q_next

        qs = [c(obs, act) for c in self.critics]
        critic_loss = sum(torch.nn.functional.mse_loss(q, target) for q in qs)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()  # type: ignore[union-attr]
        if cfg.grad_clip > 0.0:
            nn.utils.clip_grad_norm_(self.critics.parameters(), cfg.grad_clip)
        self.critic_opt.step()
        self.update_count += 1
        out = {"critic_loss": float(critic_loss.detach()), "q_mean": float(qs[0].detach().mean()),  # type: ignore[union-attr]
               "target_mean": float(target.mean())}

        warming = self.update_count <= cfg.actor_delay_updates
        if warming:
            _polyak(self.critic_targets, self.critics, cfg.polyak)
        elif not self.td3 or self.update_count % cfg.td3.policy_delay == 0:
            self.critics.requires_grad_(False)
            u = self.actor(obs)
            q = self.critics[0](obs, u)
            if cfg.prior_weight > 0.0 and self.prior is not None:
                u_prior = (obs @ self.prior.T).clamp(-1.0, 1.0)
                prior_mse = torch.mean((u - u_prior) ** 2)
                actor_loss = -q.mean() / q.detach().abs().mean().clamp_min(1e-6) + cfg.prior_weight * prior_mse
                out["prior_mse"] = float(prior_mse.detach())
            else:
                actor_loss = -q.mean()
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            if cfg.grad_clip > 0.0:
                nn.utils.clip_grad_norm_(self.actor.parameters(), cfg.grad_clip)
            self.actor_opt.step()
            self.critics.requires_grad_(True)
            _polyak(self.actor_target, self.actor, cfg.polyak)
            _polyak(self.critic_targets, self.critics, cfg.polyak)
            out["actor_loss"] = float(actor_loss.detach())
        return out

    # ------------------------------------------------------------------ persistence
    def state_dict(self) -> dict[str, Any]:
        """Weights, targets, optimiser states, counters and generator states (torch.load weights_only-safe)."""
        return {"algorithm": self.cfg.algorithm, "obs_dim": self.obs_dim, "act_dim": self.act_dim,
                "actor": self.actor.state_dict(), "actor_target": self.actor_target.state_dict(),
                "critics": self.critics.state_dict(), "critic_targets": self.critic_targets.state_dict(),
                "actor_opt": self.actor_opt.state_dict(), "critic_opt": self.critic_opt.state_dict(),
                "update_count": self.update_count, "noise_gen": self.noise_gen.get_state(),
                "rng": json.dumps(self.rng.bit_generator.state)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Load :meth:`state_dict` output; a mismatch (algorithm, sizes, shapes) raises ValueError naming it."""
        for key in ("algorithm", "obs_dim", "act_dim", "actor", "actor_target", "critics", "critic_targets",
                    "actor_opt", "critic_opt", "update_count"):
            if key not in state:
                raise ValueError(f"agent state: missing '{key}'")
        if state["algorithm"] != self.cfg.algorithm:
            raise ValueError(f"agent state: algorithm {state['algorithm']!r} != configured {self.cfg.algorithm!r}")
        if (state["obs_dim"], state["act_dim"]) != (self.obs_dim, self.act_dim):
            raise ValueError(f"agent state: dims {state['obs_dim']}->{state['act_dim']} "
                             f"!= expected {self.obs_dim}->{self.act_dim}")
        for name, module in (("actor", self.actor), ("actor_target", self.actor_target),
                             ("critics", self.critics), ("critic_targets", self.critic_targets)):
            _check_shapes(name, module.state_dict(), state[name])
        _check_opt("actor_opt", list(self.actor.parameters()), state["actor_opt"])
        _check_opt("critic_opt", list(self.critics.parameters()), state["critic_opt"])
        self.actor.load_state_dict(state["actor"])
        self.actor_target.load_state_dict(state["actor_target"])
        self.critics.load_state_dict(state["critics"])
        self.critic_targets.load_state_dict(state["critic_targets"])
        # deep copies: Optimizer.load_state_dict keeps same-device tensors by reference, which would make two
        # agents share their Adam moments after an in-memory transfer
        self.actor_opt.load_state_dict(copy.deepcopy(state["actor_opt"]))
        self.critic_opt.load_state_dict(copy.deepcopy(state["critic_opt"]))
        self.update_count = int(state["update_count"])
        if "noise_gen" in state:
            self.noise_gen.set_state(state["noise_gen"])
        if "rng" in state:
            self.rng.bit_generator.state = json.loads(state["rng"])


def time_update(agent: Agent, batch: Batch, n: int = 20) -> float:
    """Mean wall time of one :meth:`Agent.update` on ``batch``, ms (after one warm-up)."""
    agent.update(batch)
    t0 = time.perf_counter()
    for _ in range(n):
        agent.update(batch)
    return (time.perf_counter() - t0) / n * 1e3
