"""`rtl learn --from BAG...`: learning transitions from recorded runs, then offline training.

A run recorded by `rtl launch runtime` (the recorder's bag) holds everything a transition needs, one
tick per `/locomotion/status` message (stamped with the tick):

* ``e`` and the applied action and its source (mode ``student`` or ``teacher``) from `/locomotion/status`;
* ``d_wp``, ``psi_wp`` from the latest `/state/odom` pose and the latest `/nav/status` waypoint;
* the motor power from the tick's `/joint_states` (effort x velocity: the sample at the tick, where the
  fast loop averages over the tick's physics steps);
* waypoint reached / goal from `/nav/status`; a fall when the estimated height ``s_h = e_h + 0.30``
  drops below 0.15 m (the bag has no contact forces, so the collision term is 0 here).

The reward is :class:`rtl_locomotion.student.reward.Reward` (REFERENCE §4), the same as online.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rtl_bringup.bag import BagError, iter_messages, message_class
from rtl_locomotion.student.replay_buffer import SOURCE_TEACHER, ReplayBuffer
from rtl_locomotion.student.reward import Reward
from rtl_locomotion.student.transitions import TransitionBuilder

TOPICS = ("/locomotion/status", "/state/odom", "/nav/status", "/joint_states")


@dataclass
class BagTransitions:
    """Physical-unit transitions of one bag (arrays over transitions)."""

    obs: np.ndarray        # (N, 12)
    action: np.ndarray     # (N, 6) applied, physical units
    reward: np.ndarray     # (N,)
    next_obs: np.ndarray   # (N, 12)
    done: np.ndarray       # (N,) bool
    source: np.ndarray     # (N,) SOURCE_STUDENT / SOURCE_TEACHER

    def __len__(self) -> int:
        return len(self.reward)


def transitions_from_bag(bag: str | Path, reward: Reward) -> BagTransitions:
    """Rebuild the learning transitions of a recorded run (see the module docstring); BagError if unusable."""
    from rclpy.serialization import deserialize_message

    from rtl_common.ros_convert import seconds_of

    classes: dict[str, Any] = {}
    events: list[tuple[float, int, str, Any]] = []
    order = {t: i for i, t in enumerate(("/nav/status", "/state/odom", "/joint_states", "/locomotion/status"))}
    for topic, type_name, data, _t in iter_messages(bag, topics=TOPICS):
        cls = classes.setdefault(type_name, message_class(type_name))
        msg = deserialize_message(data, cls)
        events.append((seconds_of(msg.header.stamp), order[topic], topic, msg))
    if not any(e[2] == "/locomotion/status" for e in events):
        raise BagError(f"{bag}: no /locomotion/status messages (record a run with the coordinator: "
                       "rtl launch runtime)")
    events.sort(key=lambda e: (e[0], e[1]))     # a tick's odom, nav and joints before its decision
    builder = TransitionBuilder(reward)
    rows = []
    for _t, _o, topic, msg in events:
        row = builder.feed(topic, msg)
        if row is not None:
            rows.append(row)
            if row[4]:
                break
    if not rows:
        raise BagError(f"{bag}: fewer than two decisions: no transition to learn from")
    obs, act, rew, nxt, done, src = (np.array(c) for c in zip(*rows))
    return BagTransitions(obs, act, rew.astype(float), nxt, done.astype(bool), src.astype(int))


def fill_buffer(buffer: ReplayBuffer, tr: BagTransitions, norm: Any) -> None:
    for i in range(len(tr)):
        buffer.add(norm.obs.normalize(tr.obs[i]), norm.action.to_unit(tr.action[i]), float(tr.reward[i]),
                   norm.obs.normalize(tr.next_obs[i]), bool(tr.done[i]), int(tr.source[i]))


def critic_loss(agent: Any, buffer: ReplayBuffer, n: int = 2048, seed: int = 0) -> float:
    """Mean TD error^2 of the agent's critic on (up to ``n``) transitions of the buffer, no update."""
    import torch

    batch = buffer.sample(min(n, len(buffer)), np.random.default_rng(seed))
    with torch.no_grad():
        obs = torch.as_tensor(batch.obs)
        act = torch.as_tensor(batch.action)
        nxt = torch.as_tensor(batch.next_obs)
        target = torch.as_tensor(batch.reward) + agent.cfg.gamma * (1 - torch.as_tensor(batch.done)) * \
            agent.critic_targets[0](nxt, agent.actor_target(nxt))
        return float(torch.mean((agent.critics[0](obs, act) - target) ** 2))


def main(argv: list[str] | None = None) -> int:
    import argparse

    from rtl_bringup.runtime_learning import DEFAULT_CHECKPOINT, LearningStudent

    ap = argparse.ArgumentParser(prog="rtl learn", description="Train the HP-Student offline on the transitions "
                                 "of recorded runs (bags of `rtl launch runtime`) and write a checkpoint.")
    ap.add_argument("--from", dest="bags", nargs="+", required=True, metavar="BAG")
    ap.add_argument("--checkpoint", default=str(DEFAULT_CHECKPOINT), help="start from this checkpoint")
    ap.add_argument("--out", required=True, help="checkpoint to write")
    ap.add_argument("--updates", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    if a.updates < 1:
        print("rtl learn: --updates must be >= 1", file=sys.stderr)
        return 2
    st = LearningStudent()
    if a.checkpoint:
        if not Path(a.checkpoint).is_file():
            print(f"rtl learn: no checkpoint at {a.checkpoint}", file=sys.stderr)
            return 2
        st.load(a.checkpoint)
    total = 0
    for bag in a.bags:
        try:
            tr = transitions_from_bag(bag, st.reward)
        except BagError as err:
            print(f"rtl learn: {err}", file=sys.stderr)
            return 2
        fill_buffer(st.buffer, tr, st.norm)
        total += len(tr)
        print(f"{bag}: {len(tr)} transitions ({int(np.sum(tr.source == SOURCE_TEACHER))} teacher)", file=sys.stderr)
    before = critic_loss(st.agent, st.buffer, seed=a.seed)
    rng = np.random.default_rng(a.seed)
    bs = min(int(st.cfg.agent.batch_size), len(st.buffer))
    for i in range(a.updates):
        st.agent.update(st.buffer.sample(bs, rng))
        if (i + 1) % max(1, a.updates // 10) == 0:
            print(f"  {i + 1}/{a.updates} updates", file=sys.stderr, flush=True)
    after = critic_loss(st.agent, st.buffer, seed=a.seed)
    st.save(a.out, extra={"offline_from": [str(b) for b in a.bags], "transitions": total, "updates": a.updates})
    print(f"critic loss on the bags' transitions: {before:.4g} -> {after:.4g}; checkpoint {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
