"""Student checkpoints: agent weights, optimiser states, config, counters and normalisation, atomically.

File layout: the magic line ``RTL-STUDENT-CKPT\\n``, the SHA-256 (32 bytes) of the payload, then the payload,
a ``torch.save`` of::

    {"format": "rtl-student", "version": FORMAT_VERSION, "agent": Agent.state_dict(),
     "config": <plain dict of the StudentConfig>, "counts": {"env_steps": ..., "updates": ..., ...},
     "normalization": Normalization.to_dict(), "extra": {...}}

It is written with :func:`~.atomic.atomic_write` (temp file, fsync, ``os.replace``): a crash leaves the old
checkpoint or none, never a partial one. Loading checks the magic, the checksum, the format version, the
algorithm and every tensor shape against the receiving agent, and (optionally) that the normalisation is
the one the caller runs with; every failure is a :class:`CheckpointError` with one line naming the file.
The payload is read with ``torch.load(weights_only=True)``: no code is unpickled.
"""
from __future__ import annotations

import hashlib
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from rtl_common.config import ConfigError, from_dict
from rtl_locomotion.student.agent import Agent
from rtl_locomotion.student.atomic import atomic_write
from rtl_locomotion.student.config import AgentConfig
from rtl_locomotion.student.normalization import Normalization

FORMAT = "rtl-student"
FORMAT_VERSION = 1
MAGIC = b"RTL-STUDENT-CKPT\n"
_DIGEST = 32


class CheckpointError(ValueError):
    """A checkpoint could not be read or does not fit; ``str(err)`` is one line naming the file."""


@dataclass
class CheckpointInfo:
    """What a checkpoint carries besides the agent state."""

    path: Path
    version: int
    config: dict[str, Any]
    counts: dict[str, int]
    normalization: Normalization
    extra: dict[str, Any] = field(default_factory=dict)


def save_checkpoint(path: str | Path, agent: Agent, normalization: Normalization, config: dict[str, Any],
                    counts: dict[str, int] | None = None, extra: dict[str, Any] | None = None) -> Path:
    """Write a checkpoint atomically. ``config``: plain dict (``rtl_common.config.to_dict(cfg)``);
    ``counts``: e.g. ``{"env_steps": n, "updates": m}`` (``updates`` defaults to the agent's count)."""
    counts = {"updates": agent.update_count, **(counts or {})}
    payload = {"format": FORMAT, "version": FORMAT_VERSION, "agent": agent.state_dict(), "config": config,
               "counts": {k: int(v) for k, v in counts.items()}, "normalization": normalization.to_dict(),
               "extra": extra or {}}
    bio = io.BytesIO()
    torch.save(payload, bio)
    data = bio.getvalue()
    digest = hashlib.sha256(data).digest()

    def write(f: Any) -> None:
        f.write(MAGIC)
        f.write(digest)
        f.write(data)
    return atomic_write(path, write)


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    """The verified payload dict of a checkpoint file (raises :class:`CheckpointError`)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise CheckpointError(f"{path}: cannot read checkpoint: {err.strerror}") from None
    if not raw.startswith(MAGIC):
        raise CheckpointError(f"{path}: not a student checkpoint (bad header)")
    digest, data = raw[len(MAGIC):len(MAGIC) + _DIGEST], raw[len(MAGIC) + _DIGEST:]
    if len(digest) != _DIGEST or hashlib.sha256(data).digest() != digest:
        raise CheckpointError(f"{path}: checkpoint is corrupt or truncated (checksum mismatch)")
    try:
        payload = torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as err:  # noqa: BLE001 - any unpickling failure is a corrupt file
        raise CheckpointError(f"{path}: checkpoint payload unreadable ({type(err).__name__}: {err})"
                              .replace("\n", " ")) from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a student checkpoint (format {payload.get('format')!r})"
                              if isinstance(payload, dict) else f"{path}: not a student checkpoint")
    version = payload.get("version")
    if version != FORMAT_VERSION:
        raise CheckpointError(f"{path}: checkpoint format version {version} is not supported "
                              f"(this code reads version {FORMAT_VERSION})")
    for key in ("agent", "config", "counts", "normalization"):
        if key not in payload:
            raise CheckpointError(f"{path}: checkpoint lacks '{key}'")
    return payload


def load_checkpoint(path: str | Path, agent: Agent, normalization: Normalization | None = None) -> CheckpointInfo:
    """Load a checkpoint into ``agent`` (weights, targets, optimisers, counters). With ``normalization``,
    the checkpoint's must match it (a policy must run in the units it learned in)."""
    path = Path(path)
    payload = read_checkpoint(path)
    try:
        stored_norm = Normalization.from_dict(payload["normalization"])
    except (KeyError, TypeError, ValueError) as err:
        raise CheckpointError(f"{path}: checkpoint normalisation unreadable ({err})") from None
    if normalization is not None:
        diff = normalization.mismatch(stored_norm)
        if diff is not None:
            raise CheckpointError(f"{path}: checkpoint normalisation differs from the configured one ({diff})")
    try:
        agent.load_state_dict(payload["agent"])
    except ValueError as err:
        raise CheckpointError(f"{path}: {err}") from None
    return CheckpointInfo(path=path, version=int(payload["version"]), config=payload["config"],
                          counts=dict(payload["counts"]), normalization=stored_norm, extra=payload.get("extra", {}))


def load_agent(path: str | Path, overrides: dict[str, Any] | None = None) -> tuple[Agent, CheckpointInfo]:
    """Build an :class:`Agent` from the checkpoint's own agent config (``overrides`` merged over it,
    e.g. ``{"torch_threads": 1}``) and load the checkpoint into it."""
    payload = read_checkpoint(path)
    agent_cfg = dict(payload["config"].get("agent", {})) if isinstance(payload["config"], dict) else {}
    agent_cfg.update(overrides or {})
    try:
        cfg = from_dict(AgentConfig, agent_cfg, f"{path}[config.agent]")
    except ConfigError as err:
        raise CheckpointError(str(err)) from None
    obs_dim, act_dim = int(payload["agent"]["obs_dim"]), int(payload["agent"]["act_dim"])
    agent = Agent(cfg, obs_dim, act_dim)
    return agent, load_checkpoint(path, agent)
