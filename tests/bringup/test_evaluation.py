"""`rtl eval` (issue 8): each method's composition, the CLF reward, Table I's writer, bad input, and a tiny
end-to-end run that writes the table, the csv and the plots."""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from rtl_bringup.evaluation import (COLUMNS, METHODS, ClfReward, NoProposal, ResidualComposition, TableRow,
                                    load_eval_config, main as eval_main, write_table)
from rtl_bringup.fast_loop import FastLoop
from rtl_bringup.runtime_learning import DEFAULT_CHECKPOINT, LearningStudent
from rtl_locomotion.locomotion_config import load_locomotion_config
from rtl_locomotion.model_accel import model_accel
from rtl_locomotion.student.normalization import E_SLICE
from rtl_locomotion.student.reward import Reward, RewardInputs

CFG = load_eval_config()
LOC = load_locomotion_config()


class Spy:
    """Passes a learning student through and remembers its actor's physical action at every tick."""

    def __init__(self, student: LearningStudent) -> None:
        self.student = student
        self.actor: list[np.ndarray] = []

    def act(self, tick: int, t: float, obs: np.ndarray) -> np.ndarray | None:
        a = self.student.act(tick, t, obs)
        self.actor.append(self.student.norm.action.to_physical(self.student._last_u))  # noqa: SLF001
        return a


def _run(method: str, seconds: float, student: LearningStudent | None = None):  # noqa: ANN202
    m = METHODS[method]
    st = student or m.student(CFG, learn=False)
    spy = Spy(st)
    loop = FastLoop(m.loop_options(CFG, seed=0, world="flat", navigation=False, max_time_s=seconds), spy)
    try:
        st.begin_episode()
        res = loop.run_episode(on_tick=st.on_tick)
    finally:
        loop.close()
    return loop, res, spy


def test_phy_drl_applies_the_residual_and_learns_from_the_actors_part() -> None:
    comp = ResidualComposition(0.35, 0.65)
    obs = np.zeros(12)
    obs[E_SLICE] = [0.02, 0.05, -0.03, 0.0, -0.1, 0.02, 0.01, 0.2, -0.1, 0.05]
    a_actor = np.array([1.0, -2.0, 0.5, 3.0, -1.0, 2.0])
    a_model = model_accel(obs[E_SLICE], LOC.model_accel, LOC.action_set)
    assert np.allclose(comp.propose(a_actor, obs), 0.35 * a_actor + 0.65 * a_model)
    assert np.allclose(comp.actor_part(comp.propose(a_actor, obs), obs), a_actor)

    # in the loop: the shipped student with its actor's output shifted, so a_drl differs from a_model
    st = METHODS["phy-drl"].student(CFG, learn=False)
    st.load(DEFAULT_CHECKPOINT)
    with torch.no_grad():
        st.agent.actor.net[-1].bias += 0.3
    st.learner.sync()
    loop, res, spy = _run("phy-drl", 0.3, st)
    assert loop.teacher is None and res.ticks == 15
    for rec, a_drl in zip(res.records, spy.actor):
        want = 0.35 * a_drl + 0.65 * model_accel(rec.e, LOC.model_accel, LOC.action_set)
        assert rec.source == "student" and np.allclose(rec.applied, want, atol=1e-9)
        assert np.abs(a_drl - model_accel(rec.e, LOC.model_accel, LOC.action_set)).max() > 0.5
    # the replay buffer holds the actor's action (unit), not the composed one
    n = st.buffer.counts()["size"]
    stored = st.buffer._act[:n]                                               # noqa: SLF001
    assert n == res.ticks - 1
    assert np.allclose(stored, st.norm.action.to_unit(np.array(spy.actor[:n])), atol=1e-5)


def test_clf_reward_on_a_hand_computed_case() -> None:
    rcfg = METHODS["clf-drl"].student(CFG, learn=False).cfg.reward
    r = ClfReward(rcfg, sigma=2.0, period_s=0.02, weight=100.0)
    e, e1 = np.zeros(10), np.zeros(10)
    e[0], e1[0] = 0.1, 0.05                          # height error only: V = P_hh e_h^2, P_hh = 140.6434
    inp = RewardInputs(e=e, e_next=e1, power=400.0)
    want = 100.0 * (140.6434 * 0.01 - 140.6434 * 0.0025 - 2.0 * 0.02 * 140.6434 * 0.01)
    terms, plain = r.terms(inp), Reward(rcfg).terms(inp)
    assert terms.lyapunov == pytest.approx(want, rel=1e-12)
    assert plain.lyapunov == pytest.approx(100.0 * (1.406434 - 0.35160850), rel=1e-12)
    assert terms.total - plain.total == pytest.approx(want - plain.lyapunov, rel=1e-9)
    assert terms.energy == plain.energy == pytest.approx(-0.05 * 400.0)
    # the method's student carries this reward with the configured sigma and the control period
    st = METHODS["clf-drl"].student(CFG, learn=False)
    assert isinstance(st.reward, ClfReward)
    assert (st.reward.sigma, st.reward.period_s, st.reward.weight) == (CFG.clf.sigma, LOC.control_period,
                                                                        CFG.clf.weight)


@pytest.mark.parametrize("method", ["drl", "phy-drl", "clf-drl"])
def test_baselines_without_teacher_never_hand_a_tick_to_it(method: str) -> None:
    st = METHODS[method].student(CFG, learn=False)
    st.load(DEFAULT_CHECKPOINT)
    loop, res, _ = _run(method, 0.4, st)
    assert loop.teacher is None and loop.coordinator is None
    assert res.ticks == 20 and res.teacher_ticks == 0
    assert {r.source for r in res.records} == {"student"}


def test_teacher_only_gives_every_tick_to_the_teacher_and_rtl_does_not() -> None:
    assert isinstance(METHODS["teacher-only"].hooks(CFG).composition, NoProposal)
    loop, res, spy = _run("teacher-only", 1.2)
    assert loop.teacher is not None and res.ticks == 60 and not res.fell
    assert {r.source for r in res.records} == {"teacher"} and res.teacher_share == 1.0
    assert all(r.decision is not None and r.decision.student_action is None for r in res.records)
    st = METHODS["rtl"].student(CFG, learn=False)
    st.load(DEFAULT_CHECKPOINT)
    _, res, _ = _run("rtl", 1.2, st)
    assert "student" in {r.source for r in res.records} and res.teacher_share < 1.0


def _episode(success: bool, fell: bool, collision: bool, wp: int, t: float, p: float) -> dict:
    return {"success": success, "fell": fell, "collision": collision, "waypoints": f"{wp}/4",
            "travel_time_s": t, "avg_power_w": p, "energy_j": t * p}


def test_table_writer_mean_std_and_columns(tmp_path: Path) -> None:
    rows = [TableRow("rtl", "ep2", [_episode(True, False, False, 4, 40.0, 500.0),
                                    _episode(True, False, True, 4, 44.0, 500.0),
                                    _episode(False, True, False, 1, 12.0, 600.0)]),
            TableRow("drl", "ep2", [_episode(False, True, False, 0, 3.0, 450.0)])]
    md, path = write_table(rows, tmp_path, header="# test")
    text = md.read_text()
    header = [c.strip() for c in text.splitlines()[2].strip("|").split("|")]
    assert header == list(COLUMNS)
    rtl = [c.strip() for c in text.splitlines()[4].strip("|").split("|")]
    assert rtl == ["rtl", "ep2", "0.67 ± 0.47", "0.33 ± 0.47", "0.33 ± 0.47", "3.00 ± 1.41",
                   "42.0 ± 2.0 (2/3)", "500 ± 0 (2/3)", "21000 ± 1000 (2/3)"]
    drl = [c.strip() for c in text.splitlines()[5].strip("|").split("|")]
    assert drl[2:] == ["0.00 ± 0.00", "1.00 ± 0.00", "0.00 ± 0.00", "0.00 ± 0.00", "N/A", "N/A", "N/A"]
    with open(path, newline="") as fh:
        got = list(csv.DictReader(fh))
    assert [g["Method"] for g in got] == ["rtl", "drl"] and got[0]["Episodes"] == "3"
    assert float(got[0]["Success"]) == pytest.approx(2 / 3) and float(got[0]["Travel Time (s) std"]) == 2.0
    assert float(got[0]["Total Energy (J)"]) == pytest.approx(21000.0)
    assert got[1]["Travel Time (s)"] == "" and float(got[1]["Is Fall"]) == 1.0


def test_checkpoints_and_held_out_seeds() -> None:
    cfg = load_eval_config()
    assert cfg.checkpoint_points() == [2, 4, 6] and cfg.start == DEFAULT_CHECKPOINT
    cfg.episodes = cfg.full_episodes
    assert cfg.checkpoint_points() == [1500, 3000, 4500]
    cfg.episodes = 1
    assert cfg.checkpoint_points() == [1]
    cfg.eval_seeds = [cfg.learn_seed]
    with pytest.raises(ValueError, match="held out"):
        cfg.check_held_out()


@pytest.mark.parametrize("pushes", [False, True])
def test_the_push_schedule_reaches_every_methods_simulator(pushes: bool) -> None:
    """Off by default (the paper's experiments have no pushes); ``pushes: true`` gives the world's schedule."""
    cfg = load_eval_config(overrides={"pushes": True} if pushes else None)
    assert cfg.pushes is pushes
    for name in ("rtl", "drl"):
        loop = FastLoop(METHODS[name].loop_options(cfg, seed=0, navigation=False, max_time_s=1.0))
        try:
            scheduled = loop.sim.world.pushes[0]
            assert loop.sim.cfg.pushes is pushes
            assert bool(np.any(loop.sim._push_force(scheduled.time_s + 0.5 * scheduled.duration_s))) is pushes
        finally:
            loop.close()


@pytest.mark.parametrize("args,message", [
    (["--methods", "rtl,nope"], "unknown method 'nope'"),
    (["--episodes", "0"], "--episodes must be >= 1"),
    (["--episodes", "2", "--eval-seeds", "1001"], "also a learning seed"),
    (["--eval-seeds", "a,b"], "comma-separated integers"),
    (["--max-time", "-1"], "--max-time must be > 0"),
])
def test_bad_input_is_one_line_and_exit_2(args: list[str], message: str, capsys, tmp_path: Path) -> None:  # noqa: ANN001
    assert eval_main([*args, "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert eval_main(["--report", "--out", str(tmp_path / "none")]) == 2


def test_tiny_end_to_end_run_writes_table_csv_and_plots(tmp_path: Path) -> None:
    import matplotlib.image

    out = tmp_path / "results"
    run = subprocess.run([sys.executable, "-m", "rtl_bringup.cli", "eval", "--methods", "phy-drl,teacher-only",
                          "--episodes", "1", "--eval-seeds", "0", "--max-time", "2", "--out", str(out)],
                         text=True, capture_output=True, timeout=240, stdin=subprocess.DEVNULL)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "rtl eval" in run.stderr and "4/4" in run.stderr          # the progress bar reached every episode
    table = (out / "table1.md").read_text()
    assert "| phy-drl | ep1 |" in table and "| teacher-only | frozen |" in table
    assert table.startswith("# Table I (wild, no pushes)")
    with open(out / "table1.csv", newline="") as fh:
        got = list(csv.DictReader(fh))
    assert [(g["Method"], g["Checkpoint"], g["Episodes"]) for g in got] == [("phy-drl", "ep1", "1"),
                                                                            ("teacher-only", "frozen", "1")]
    for name in ("falls.png", "com_vx_h.png", "returns.png"):
        img = matplotlib.image.imread(out / name)
        assert img.shape[0] > 100 and img.shape[1] > 100
    learned = [json.loads(x) for x in (out / "logs" / "phy-drl-learn.jsonl").read_text().splitlines()]
    assert [(e["episode"], e["seed"], e["travel_time_s"]) for e in learned] == [(0, 1000, 2.0)]
    teacher = json.loads((out / "logs" / "teacher-only-eval-frozen.jsonl").read_text())
    assert teacher["seed"] == 0 and teacher["teacher_share"] == 1.0
    assert (out / "checkpoints" / "phy-drl-ep1.pt").is_file()
    # the report alone rebuilds the same table from the logs
    before = table
    assert eval_main(["--report", "--out", str(out)]) == 0
    assert (out / "table1.md").read_text() == before


def _eval_in_progress(out: Path, episodes: int, logged: int) -> subprocess.Popen:
    """``rtl eval`` (drl and teacher-only, 2 s episodes) in a session of its own, returned once the drl
    worker has logged ``logged`` learning episodes."""
    import signal
    import time

    proc = subprocess.Popen([sys.executable, "-m", "rtl_bringup.cli", "eval", "--methods", "drl,teacher-only",
                             "--episodes", str(episodes), "--eval-seeds", "0", "--max-time", "2", "--out", str(out)],
                            text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                            start_new_session=True,
                            # as from a terminal: a test run started in the background (nohup, `cmd &`) hands
                            # its children SIGINT ignored, and Python then installs no Ctrl-C handler
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    learn = out / "logs" / "drl-learn.jsonl"
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and proc.poll() is None:
        if learn.is_file() and len(learn.read_text().splitlines()) >= logged:
            return proc
        time.sleep(0.2)
    err = proc.communicate(timeout=5)[1] if proc.poll() is not None else ""
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    raise AssertionError(f"no {logged} learning episodes logged within 180 s while it ran: {err[-2000:]}")


def _alive(pgid: int) -> bool:
    """Any process left in the process group ``pgid``."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm", "sigkill"])
def test_an_interrupted_run_keeps_its_episodes_and_leaves_no_process(how: str, tmp_path: Path) -> None:
    """Stopped in the middle of learning by Ctrl-C (SIGINT to the whole process group, as a terminal sends
    it) or by SIGTERM to the parent alone (a scheduler, ``timeout``): exit 130, the episodes logged so far
    stay and the report is written from them. SIGKILL to the parent: the workers end by themselves. In every
    case no process of the run is left."""
    import signal
    import time

    out = tmp_path / "results"
    proc = _eval_in_progress(out, episodes=40, logged=2)
    learn = out / "logs" / "drl-learn.jsonl"
    try:
        if how == "ctrl-c":
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGTERM if how == "sigterm" else signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    end = time.monotonic() + 10
    while _alive(proc.pid) and time.monotonic() < end:    # the parent's SIGTERM, or the orphan watch
        time.sleep(0.1)
    assert not _alive(proc.pid), "a worker of the interrupted run is still alive"
    logged = [json.loads(x) for x in learn.read_text().splitlines() if x.endswith("}")]
    assert len(logged) >= 2 and [e["episode"] for e in logged] == list(range(len(logged)))
    assert len(logged) < 40                                # it really was stopped in the learning phase
    if how == "sigkill":
        assert proc.returncode == -signal.SIGKILL
        return
    assert proc.returncode == 130, err[-3000:]
    assert "interrupted" in err and str(out / "logs") in err and "Traceback" not in err, err[-3000:]
    table = (out / "table1.md").read_text()
    assert "40 learning episodes per method" in table
    img = __import__("matplotlib.image", fromlist=["imread"]).imread(out / "falls.png")
    assert img.shape[0] > 100


def test_a_worker_killed_mid_run_is_reported_and_the_run_ends(tmp_path: Path) -> None:
    """A worker that dies (SIGKILL, as from the OOM killer) must not stall the run: its method is reported
    failed with the signal, the other method finishes, the table is written, exit 1."""
    import signal

    out = tmp_path / "results"
    proc = _eval_in_progress(out, episodes=12, logged=1)
    try:
        children = subprocess.run(["ps", "ww", "-o", "pid=,args=", "--ppid", str(proc.pid)], text=True,
                                  capture_output=True).stdout.splitlines()
        workers = [int(line.split()[0]) for line in children if "spawn_main" in line]
        assert len(workers) == 2, children
        # kill one worker, whichever; the error line says which method it ran
        os.kill(workers[0], signal.SIGKILL)
        _, err = proc.communicate(timeout=300)   # the old pool hung here for ever
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 1, err[-3000:]
    failed = [line for line in err.splitlines() if "failed: its process was killed by SIGKILL" in line]
    assert len(failed) == 1, err[-3000:]
    dead = failed[0].split("rtl eval: ")[1].split(" failed")[0]
    other = ({"drl", "teacher-only"} - {dead}).pop()
    done = [json.loads(x) for x in (out / "logs" / f"{other}-learn.jsonl").read_text().splitlines()]
    assert len(done) == 12                                  # the other method ran to its end
    assert f"| {other} |" in (out / "table1.md").read_text()
