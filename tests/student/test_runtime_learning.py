"""Runtime learning in the fast loop: physics prior, transitions with their sources, learning, checkpoints."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from rtl_bringup.fast_loop import FastLoop, LoopOptions
from rtl_bringup.runtime_learning import LearningStudent, main as train_main
from rtl_locomotion.locomotion_config import load_locomotion_config
from rtl_locomotion.model_accel import model_accel
from rtl_locomotion.student.config import load_student_config
from rtl_locomotion.student.replay_buffer import SOURCE_STUDENT, SOURCE_TEACHER


def _student(**learner) -> LearningStudent:
    over = {"learner": {"mode": "inline", "learning_starts": 64, **learner}, "agent": {"batch_size": 32}}
    return LearningStudent(load_student_config(overrides=over))


def test_physics_prior_reproduces_the_model_acceleration() -> None:
    st = _student()
    assert st.fit_physics_prior(4000, epochs=20) < 5e-3
    loc = load_locomotion_config()
    e = np.zeros(10)
    e[0], e[4] = -0.05, -0.2                               # low and slow: the model pushes up and forward
    a = st.act(0, 0.0, np.concatenate(([2.0, 0.1], e)))
    want = model_accel(e, loc.model_accel, loc.action_set)
    assert np.allclose(a, want, atol=0.6), (a, want)
    assert a[2] > 0 and a[0] > 0


def test_transitions_carry_sources_rewards_and_learning_happens(tmp_path: Path) -> None:
    st = _student()
    st.fit_physics_prior(2000, epochs=5)
    loop = FastLoop(LoopOptions(world="flat", navigation=False), st)
    try:
        st.begin_episode()
        res = loop.run_episode(max_time_s=2.0, on_tick=st.on_tick)
    finally:
        loop.close()
    assert not res.fell
    counts = st.buffer.counts()
    assert counts["size"] == res.ticks - 1                 # one transition per tick pair; the last is cut off
    src = st.buffer._src[: counts["size"]]                  # noqa: SLF001 - the stored flags themselves
    sources = [r.source for r in res.records][:-1]
    assert np.array_equal(src == SOURCE_TEACHER, np.array([s != "student" for s in sources]))
    assert (src == SOURCE_STUDENT).any() and (src == SOURCE_TEACHER).any()   # start-up patch, then the student
    assert st.learner.stats()["updates"] > 0
    assert np.isfinite(st.episode_return) and st.term_sums["energy"] < 0
    before = [p.detach().clone() for p in st.agent.actor.parameters()]
    path = st.save(tmp_path / "s.pt")
    other = _student()
    other.load(path)
    assert other.env_steps == st.env_steps
    for p, q in zip(before, other.agent.actor.parameters()):
        assert np.allclose(p.numpy(), q.detach().numpy())


def test_train_command_rejects_bad_input(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    assert train_main(["--episodes", "0"]) == 2
    assert train_main(["--from", str(tmp_path / "missing.pt")]) == 2
    assert train_main(["--prior-weight", "-1"]) == 2
    assert train_main(["--trust-region", "-0.1"]) == 2
    assert train_main(["--set", "reward.energy"]) == 2
    assert train_main(["--set", "reward.no_such_term=1"]) == 2
    assert train_main(["--world", "moon"]) == 2             # refused before the physics prior is fitted
    assert train_main(["--teacher", "strict"]) == 2
    err = capsys.readouterr().err
    assert "episodes" in err and "no checkpoint" in err and "--trust-region must be >= 0" in err
    assert "--set wants SECTION.KEY=VALUE" in err and "reward.no_such_term: unknown key" in err
    assert "physics prior" not in err
    assert "moon: <world>: no world of that name (known: flat, wild" in err
    assert "strict: <profile>: no teacher profile of that name (known: default, paper, wild" in err


def test_train_command_overrides_reach_the_reward(tmp_path: Path) -> None:
    import json

    def energy(*extra: str) -> float:
        log = tmp_path / f"log{len(extra)}.jsonl"
        assert train_main(["--world", "flat", "--episodes", "1", "--max-time", "1", "--prior-samples", "200",
                           "--out", str(tmp_path / "s.pt"), "--log", str(log), *extra]) == 0
        return json.loads(log.read_text().splitlines()[0])["terms"]["energy"]

    assert energy() < 0.0
    assert energy("--set", "reward.energy=0.0") == 0.0


def test_action_bias_probe_moves_the_forward_speed(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    """``--action-bias`` adds to the forward acceleration the student proposes: a positive one walks
    ahead of the reference, a negative one behind it; the log counts the rewarded ticks."""
    import json

    from rtl_bringup.runtime_learning import DEFAULT_CHECKPOINT, ForwardBias, StudentHooks

    def mean_e_vx(bias: float) -> float:
        st = LearningStudent(load_student_config(overrides={"learner": {"mode": "inline"}}), learn=False,
                             hooks=StudentHooks(composition=ForwardBias(bias)))
        st.load(DEFAULT_CHECKPOINT)
        loop = FastLoop(LoopOptions(world="flat", navigation=False), st)
        try:
            res = loop.run_episode(max_time_s=3.0, on_tick=st.on_tick)
        finally:
            loop.close()
        assert not res.fell
        return float(np.mean([r.e[4] for r in res.records if r.t >= 1.5 and r.source == "student"]))

    slow, fast = mean_e_vx(-1.0), mean_e_vx(1.0)
    assert fast > slow + 0.05, (slow, fast)
    assert ForwardBias(0.5).actor_part(ForwardBias(0.5).propose(np.ones(6), np.zeros(12)), np.zeros(12)).tolist() == [1.0] * 6
    assert train_main(["--action-bias", "nan"]) == 2
    assert "--action-bias must be a finite number" in capsys.readouterr().err
    log = tmp_path / "probe.jsonl"
    assert train_main(["--world", "flat", "--episodes", "1", "--max-time", "1", "--eval", "--action-bias", "0.5",
                       "--from", str(DEFAULT_CHECKPOINT), "--log", str(log)]) == 0
    line = json.loads(log.read_text().splitlines()[0])
    assert line["ticks"] == 49                               # 50 ticks in 1 s; the last transition is cut off
