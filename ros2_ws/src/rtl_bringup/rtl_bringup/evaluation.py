"""Evaluation against the paper's baselines: Table I, Fig. 4 and Fig. 5 in our world (ROS-free).

Five methods behind one interface (:class:`Method`: whether the teacher and coordinator are in the
loop, whether the student learns, and the :class:`~rtl_bringup.runtime_learning.StudentHooks` that
make the student that method's). All use the same network, the same learning budget, the same world
seeds and the same start: the shipped checkpoint (the physics prior, ``models/student.pt``).

==================  =============================================================================
``rtl``             ours: HP-Student + HA-Teacher + coordinator; the student learns from both
``teacher-only``    the HA-Teacher acts at every tick: the student proposes nothing, so the
                    coordinator hands every tick to the teacher (checked per episode); nothing learns
``drl``             the student alone (no teacher, no coordinator), REFERENCE §4 reward
``phy-drl``         residual on the model acceleration, no teacher: applied
                    ``a = w_drl a_drl + w_model a_model`` (0.35 / 0.65, REFERENCE §4), ``a_model`` =
                    :func:`~rtl_locomotion.model_accel.model_accel` of the tick's error, clipped to A;
                    the REFERENCE §4 reward (its Lyapunov term ``e'Pe - e1'Pe1``)
``clf-drl``         no teacher; the REFERENCE §4 reward with the Lyapunov term replaced by a control
                    Lyapunov function term after Westenbroek et al. 2022 (:class:`ClfReward`)
==================  =============================================================================

:func:`run` learns each method on the wild course for ``episodes`` episodes (world seeds
``learn_seed + i``), copies the checkpoint at three points, then evaluates every checkpoint, frozen,
on held-out seeds. Methods run in parallel processes; each episode's JSON line is appended to
``<out>/logs/`` as it ends. :func:`report` reads those logs back into ``table1.md`` / ``table1.csv``
(mean ± std over the evaluation seeds) and the plots (falls over learning episodes, CoM vx and h of
one evaluation episode per method with the safety set, episodic return).
"""
from __future__ import annotations

import csv
import json
import math
import os
import shutil
import sys
import time
from dataclasses import asdict, dataclass, field
from functools import lru_cache, partial
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from rtl_bringup.fast_loop import EpisodeResult, LoopOptions
from rtl_bringup.runtime_learning import (DEFAULT_CHECKPOINT, EpisodeLog, LearningStudent, StudentHooks,
                                          make_student, train)
from rtl_common.config import load_yaml, spec
from rtl_locomotion.locomotion_config import LocomotionConfig, load_locomotion_config
from rtl_locomotion.model_accel import clip_to_action_set, model_accel
from rtl_locomotion.student.config import RewardConfig
from rtl_locomotion.student.normalization import E_SLICE
from rtl_locomotion.student.reward import Reward, RewardInputs, RewardTerms

CONFIG = Path(__file__).with_name("config") / "eval.yaml"
TEACHER_ONLY = "teacher-only"
REDRAW_S = 10.0        # wall s: the progress bar is redrawn when an episode ends, and at least this often


# --------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------

@dataclass
class PhyDrlConfig:
    """Phy-DRL's residual: applied ``a = w_drl a_drl + w_model a_model`` (clipped to A)."""

    w_drl: float = spec(0.35, gt=0.0, le=1.0, doc="weight of the actor's action")
    w_model: float = spec(0.65, ge=0.0, le=1.0, doc="weight of the model acceleration (REFERENCE §5)")


@dataclass
class ClfConfig:
    """CLF-DRL's reward term ``weight (V(e) - V(e1) - sigma T V(e))``, ``V(e) = e'Pe``."""

    sigma: float = spec(1.0, ge=0.0, le=50.0, doc="required exponential decay rate of V, 1/s")
    weight: float = spec(100.0, ge=0.0, le=1e6, doc="weight of the CLF term (in place of the lyapunov term)")


@dataclass
class EvalConfig:
    """``rtl eval`` defaults (``config/eval.yaml``)."""

    world: str = spec("wild", doc="world name or YAML path")
    pushes: bool = spec(False, doc="apply the world's push schedule (the paper's experiments have none)")
    methods: list[str] = spec(default_factory=lambda: ["rtl", TEACHER_ONLY, "drl", "phy-drl", "clf-drl"],
                              doc="methods to run, in table order")
    episodes: int = spec(6, ge=1, le=1_000_000, doc="learning episodes per method")
    full_episodes: int = spec(4500, ge=1, le=1_000_000, doc="learning episodes with --full (the paper's)")
    checkpoints: int = spec(3, ge=1, le=100, doc="checkpoint points: ceil(episodes * k / checkpoints)")
    learn_seed: int = spec(1000, ge=0, le=2**31 - 1, doc="learning episode i runs on world seed learn_seed + i")
    eval_seeds: list[int] = spec(default_factory=lambda: [0, 1], ge=0, le=2**31 - 1,
                                 doc="held-out world seeds of the evaluation")
    max_time_s: float = spec(90.0, gt=0.0, le=3600.0, doc="episode time limit, sim s")
    jobs: int = spec(2, ge=1, le=64, doc="methods run in this many processes at once")
    agent_seed: int = spec(0, ge=0, le=2**31 - 1, doc="network and exploration seed (every method)")
    start_checkpoint: str = spec("", doc="checkpoint every learning method starts from; '' = the shipped one")
    teacher_profile: str | None = spec(None, doc="HA-Teacher profile (None: the default profile)")
    out: str = spec("results", doc="output folder")
    phy_drl: PhyDrlConfig = field(default_factory=PhyDrlConfig)
    clf: ClfConfig = field(default_factory=ClfConfig)

    def validate(self) -> None:
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown:
            raise ValueError(f"unknown method {unknown[0]!r} (known: {', '.join(METHODS)})")
        if not self.methods or len(set(self.methods)) != len(self.methods):
            raise ValueError("methods must be a non-empty list without repeats")
        if not self.eval_seeds or len(set(self.eval_seeds)) != len(self.eval_seeds):
            raise ValueError("eval_seeds must be a non-empty list without repeats")

    @property
    def sim_overrides(self) -> dict[str, Any]:
        """What every method's simulator is given (the push switch)."""
        return {"pushes": self.pushes}

    @property
    def start(self) -> Path:
        return Path(self.start_checkpoint) if self.start_checkpoint else DEFAULT_CHECKPOINT

    def checkpoint_points(self) -> list[int]:
        """Learning episodes after which a checkpoint is kept (e.g. 1500, 3000, 4500 of 4500)."""
        return sorted({math.ceil(self.episodes * k / self.checkpoints) for k in range(1, self.checkpoints + 1)})

    def learn_seeds(self) -> list[int]:
        return [self.learn_seed + i for i in range(self.episodes)]

    def check_held_out(self) -> None:
        """Evaluation seeds must not be learning seeds (ValueError naming the first shared one)."""
        shared = sorted(set(self.eval_seeds) & set(self.learn_seeds()))
        if shared:
            raise ValueError(f"evaluation seed {shared[0]} is also a learning seed (learning uses "
                             f"{self.learn_seed}..{self.learn_seed + self.episodes - 1}): seeds must be held out")


def load_eval_config(path: str | Path | None = None, overrides: dict | None = None) -> EvalConfig:
    """Load the evaluation defaults (default: the package's ``config/eval.yaml``)."""
    return load_yaml(EvalConfig, path or CONFIG, overrides)


# --------------------------------------------------------------------------------------------
# The methods' hooks
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ResidualComposition:
    """Phy-DRL: propose ``w_drl a_drl + w_model a_model(e)``, clipped to A; ``e`` is the observation's error."""

    w_drl: float = 0.35
    w_model: float = 0.65

    def model(self, obs: np.ndarray) -> np.ndarray:
        """The model acceleration (6,) of REFERENCE §5 at the observation's tracking error."""
        loc = _locomotion()
        return model_accel(np.asarray(obs, dtype=float)[E_SLICE], loc.model_accel, loc.action_set)

    def propose(self, a_actor: np.ndarray, obs: np.ndarray) -> np.ndarray:
        a = self.w_drl * np.asarray(a_actor, dtype=float) + self.w_model * self.model(obs)
        return clip_to_action_set(a, _locomotion().action_set)

    def actor_part(self, applied: np.ndarray, obs: np.ndarray) -> np.ndarray:
        return (np.asarray(applied, dtype=float) - self.w_model * self.model(obs)) / self.w_drl


class NoProposal:
    """Teacher-only: the student proposes nothing (the coordinator then applies the teacher's action)."""

    def propose(self, a_actor: np.ndarray, obs: np.ndarray) -> None:
        return None

    def actor_part(self, applied: np.ndarray, obs: np.ndarray) -> np.ndarray:
        return np.asarray(applied, dtype=float)


class ClfReward(Reward):
    """The REFERENCE §4 reward with its ``lyapunov`` term replaced by a control Lyapunov function term.

    After Westenbroek et al. 2022 ("Lyapunov design for robust and efficient robotic reinforcement
    learning"), which adds a CLF term to the task's cost: with ``V(e) = e'Pe`` (P of REFERENCE §4) and
    the discrete-time decrease condition ``V(e1) - V(e) <= -sigma T V(e)`` (T the control period, s;
    sigma in 1/s), the term is

        r_clf = weight * (V(e) - V(e1) - sigma * T * V(e))

    positive when V decreases faster than the required rate. It is logged under ``lyapunov``; every other
    term is unchanged. (Only this form is used; the paper's own equations could not be read here.)
    """

    def __init__(self, cfg: RewardConfig, sigma: float, period_s: float, weight: float) -> None:
        super().__init__(cfg)
        if sigma < 0.0 or period_s <= 0.0 or weight < 0.0:
            raise ValueError("ClfReward needs sigma >= 0, period_s > 0 and weight >= 0")
        self.sigma, self.period_s, self.weight = float(sigma), float(period_s), float(weight)

    def clf_term(self, e: np.ndarray, e_next: np.ndarray) -> float:
        v0, v1 = self.lyapunov_value(e), self.lyapunov_value(e_next)
        return self.weight * (v0 - v1 - self.sigma * self.period_s * v0)

    def terms(self, inp: RewardInputs) -> RewardTerms:
        t = super().terms(inp)
        t.lyapunov = self.clf_term(inp.e, inp.e_next)
        return t


@lru_cache(maxsize=1)
def _locomotion() -> LocomotionConfig:
    """The locomotion config (model gains, action set, control period), loaded once per process."""
    return load_locomotion_config()


@dataclass(frozen=True)
class Method:
    """One row group of Table I: how its student is built and what runs around it."""

    name: str
    summary: str
    teacher: bool                                   # the HA-Teacher and the coordinator are in the loop
    learns: bool                                    # False: nothing learns (one evaluation, no checkpoints)
    make_hooks: Callable[[EvalConfig], StudentHooks]

    def hooks(self, cfg: EvalConfig) -> StudentHooks:
        return self.make_hooks(cfg)

    def student(self, cfg: EvalConfig, learn: bool | None = None) -> LearningStudent:
        """A fresh student of this method (the runtime config, ``cfg.agent_seed``, inline learner)."""
        return make_student(cfg.agent_seed, self.learns if learn is None else learn, hooks=self.hooks(cfg))

    def loop_options(self, cfg: EvalConfig, seed: int, **overrides: Any) -> LoopOptions:
        """The fast loop this method runs in (``overrides``: other :class:`LoopOptions` fields)."""
        opts: dict[str, Any] = {"world": cfg.world, "seed": seed, "max_time_s": cfg.max_time_s,
                                "teacher": self.teacher, "teacher_profile": cfg.teacher_profile,
                                "sim_overrides": cfg.sim_overrides}
        return LoopOptions(**{**opts, **overrides})


def _clf_hooks(cfg: EvalConfig) -> StudentHooks:
    period = _locomotion().control_period
    return StudentHooks(reward=partial(ClfReward, sigma=cfg.clf.sigma, period_s=period, weight=cfg.clf.weight))


METHODS: dict[str, Method] = {m.name: m for m in (
    Method("rtl", "HP-Student + HA-Teacher + coordinator (ours)", True, True, lambda c: StudentHooks()),
    Method(TEACHER_ONLY, "HA-Teacher alone (the student proposes nothing)", True, False,
           lambda c: StudentHooks(composition=NoProposal())),
    Method("drl", "student alone (DDPG, REFERENCE §4 reward), no teacher", False, True, lambda c: StudentHooks()),
    Method("phy-drl", "residual 0.35 a_drl + 0.65 a_model, Lyapunov reward, no teacher", False, True,
           lambda c: StudentHooks(composition=ResidualComposition(c.phy_drl.w_drl, c.phy_drl.w_model))),
    Method("clf-drl", "CLF reward (Westenbroek et al. 2022), no teacher", False, True, _clf_hooks),
)}


# --------------------------------------------------------------------------------------------
# Running
# --------------------------------------------------------------------------------------------

def logs_dir(out: Path) -> Path:
    return Path(out) / "logs"


def learn_log(out: Path, method: str) -> Path:
    return logs_dir(out) / f"{method}-learn.jsonl"


def eval_label(checkpoint: int | None) -> str:
    """``ep6`` for the checkpoint after 6 learning episodes; ``frozen`` for a method that does not learn."""
    return "frozen" if checkpoint is None else f"ep{checkpoint}"


def eval_log(out: Path, method: str, checkpoint: int | None) -> Path:
    return logs_dir(out) / f"{method}-eval-{eval_label(checkpoint)}.jsonl"


def trajectory_file(out: Path, method: str) -> Path:
    return logs_dir(out) / f"{method}-trajectory.json"


def checkpoint_file(out: Path, method: str, checkpoint: int | None = None) -> Path:
    name = method if checkpoint is None else f"{method}-{eval_label(checkpoint)}"
    return Path(out) / "checkpoints" / f"{name}.pt"


def evaluated_checkpoints(cfg: EvalConfig, method: str) -> list[int | None]:
    """The checkpoints a method is evaluated at (``[None]``: once, it does not learn)."""
    return list(cfg.checkpoint_points()) if METHODS[method].learns else [None]


def episodes_planned(cfg: EvalConfig, method: str) -> int:
    return cfg.episodes + len(evaluated_checkpoints(cfg, method)) * len(cfg.eval_seeds)


def _trajectory(res: EpisodeResult, method: str, checkpoint: int | None) -> dict[str, Any]:
    """CoM vx (heading frame) and h (above ground) of one episode's estimated state, with the references."""
    recs = res.records
    return {"method": method, "checkpoint": eval_label(checkpoint), "seed": res.seed, "fell": res.fell,
            "t": [round(r.t, 3) for r in recs], "vx": [round(float(r.s[4]), 4) for r in recs],
            "h": [round(float(r.s[0]), 4) for r in recs], "vx_ref": [round(r.vx_ref, 4) for r in recs],
            "h_ref": [round(float(r.s[0] - r.e[0]), 4) for r in recs], "source": [r.source for r in recs]}


def _check_teacher_only(method: str, res: EpisodeResult) -> None:
    if method == TEACHER_ONLY and res.teacher_ticks != res.ticks:
        print(f"rtl eval: WARNING teacher-only episode (seed {res.seed}) was not teacher-only: "
              f"{res.ticks - res.teacher_ticks} of {res.ticks} ticks were not the teacher's", file=sys.stderr)


def run_method(method: str, cfg: EvalConfig) -> dict[str, Any]:
    """Learn (checkpoints at :meth:`EvalConfig.checkpoint_points`), then evaluate every checkpoint, frozen,
    on the held-out seeds. Logs go to ``<out>/logs/``; returns a short summary."""
    m = METHODS[method]
    out = Path(cfg.out)
    points = set(cfg.checkpoint_points())
    ckpt = checkpoint_file(out, method)
    ckpt.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    common = {"max_time_s": cfg.max_time_s, "teacher": m.teacher, "teacher_profile": cfg.teacher_profile,
              "progress": False, "seed": cfg.agent_seed, "prior_samples": 0, "sim_overrides": cfg.sim_overrides}

    def after_learning_episode(log: EpisodeLog, res: EpisodeResult) -> None:
        _check_teacher_only(method, res)
        if m.learns and log.episode + 1 in points:
            shutil.copyfile(ckpt, checkpoint_file(out, method, log.episode + 1))

    learn_log(out, method).write_text("")
    train(cfg.world, cfg.episodes, ckpt if m.learns else None, cfg.start, learn=m.learns, hooks=m.hooks(cfg),
          episode_seeds=cfg.learn_seeds(), log_path=learn_log(out, method), on_episode=after_learning_episode,
          **common)
    evaluated = evaluated_checkpoints(cfg, method)
    for point in evaluated:
        last = point == evaluated[-1]

        def after_eval_episode(log: EpisodeLog, res: EpisodeResult, point: int | None = point,
                               last: bool = last) -> None:
            _check_teacher_only(method, res)
            if last and log.seed == cfg.eval_seeds[0]:
                trajectory_file(out, method).write_text(json.dumps(_trajectory(res, method, point)))

        start = cfg.start if point is None else checkpoint_file(out, method, point)
        eval_log(out, method, point).write_text("")
        train(cfg.world, len(cfg.eval_seeds), None, start, learn=False, hooks=m.hooks(cfg),
              episode_seeds=cfg.eval_seeds, log_path=eval_log(out, method, point), on_episode=after_eval_episode,
              keep_records=last, **common)
    return {"method": method, "wall_s": round(time.perf_counter() - t0, 1)}


ORPHAN_POLL_S = 1.0


def _exit_when_orphaned(parent: int) -> None:
    """Daemon thread of a worker: end the process once its parent is gone (killed with SIGKILL, say), so no
    worker walks on alone; the episodes it logged stay."""
    import threading

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(ORPHAN_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="orphan-watch", daemon=True).start()


def _worker(method: str, cfg: EvalConfig, parent: int, results: Any) -> None:  # noqa: ANN401 - an mp queue
    """One method in its own process: Ctrl-C ignored (a terminal's SIGINT reaches the whole process group;
    the parent stops workers with SIGTERM, so one Ctrl-C gives one message and no worker traceback), ends
    itself when the parent is gone, and puts its summary (or its error) on ``results``."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _exit_when_orphaned(parent)
    try:
        summary = run_method(method, cfg)
    except Exception as err:  # noqa: BLE001 - reported by the parent, the other methods go on
        summary = {"method": method, "error": f"{type(err).__name__}: {err}"}
    results.put(summary)


def _death(exitcode: int | None) -> str:
    """How a worker that put no result ended, for the error line."""
    import signal

    if exitcode is not None and exitcode < 0:
        try:
            return f"its process was killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            pass
    return f"its process ended with exit code {exitcode} and no result"


def _count_lines(path: Path) -> int:
    try:
        with open(path, encoding="utf-8") as fh:
            return sum(1 for line in fh if line.strip())
    except FileNotFoundError:
        return 0


def _progress(cfg: EvalConfig) -> tuple[int, str]:
    """Episodes finished so far (all methods, learning and evaluation) and a short per-method status."""
    out = Path(cfg.out)
    done, parts = 0, []
    for method in cfg.methods:
        rows = read_jsonl(learn_log(out, method))
        n_eval = sum(_count_lines(eval_log(out, method, p)) for p in evaluated_checkpoints(cfg, method))
        done += len(rows) + n_eval
        falls = sum(int(r.get("fell", False)) for r in rows)
        parts.append(f"{method} {len(rows)}/{cfg.episodes} falls {falls} eval {n_eval}")
    return done, "; ".join(parts)


def run(cfg: EvalConfig, progress: bool = True) -> int:
    """Every method of ``cfg`` in ``cfg.jobs`` processes, then :func:`report`. Exit code (0 ok, 1 a method failed)."""
    import multiprocessing as mp

    out = Path(cfg.out)
    logs_dir(out).mkdir(parents=True, exist_ok=True)
    (out / "plan.json").write_text(json.dumps(asdict(cfg), indent=1))
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")           # one thread per process: the methods share the cores
    total = sum(episodes_planned(cfg, m) for m in cfg.methods)
    bar = _bar(total, progress)
    # the most expensive methods first: the teacher's episodes are the longest
    order = sorted(cfg.methods, key=lambda m: (not METHODS[m].teacher, not METHODS[m].learns))
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    waiting, running = list(order), {}
    results: list[dict[str, Any]] = []
    shown: tuple[int, str] = (0, "")
    drawn = time.monotonic()
    restore = _terminate_as_interrupt()
    try:
        while waiting or running:
            while waiting and len(running) < max(1, cfg.jobs):
                method = waiting.pop(0)
                running[method] = ctx.Process(target=_worker, args=(method, cfg, os.getpid(), queue),
                                              name=f"rtl-eval-{method}")
                running[method].start()
            time.sleep(0.5)
            results += _drain(queue, running)
            now = _progress(cfg)
            if bar is not None and (now != shown or time.monotonic() - drawn > REDRAW_S):
                shown, drawn = now, time.monotonic()
                bar.n = min(now[0], total)
                bar.set_postfix_str(now[1], refresh=False)
                bar.refresh()
    except KeyboardInterrupt:
        _stop(running.values())
        print(f"rtl eval: interrupted; the episodes logged so far are in {logs_dir(out)}", file=sys.stderr)
        report(out, progress=progress)
        return 130
    finally:
        restore()
        if bar is not None:
            bar.close()
    failed = [r for r in results if "error" in r]
    for r in failed:
        print(f"rtl eval: {r['method']} failed: {r['error']}", file=sys.stderr)
    report(out, progress=progress)
    return 1 if failed else 0


def _get_all(queue: Any, timeout: float) -> list[dict[str, Any]]:  # noqa: ANN401 - an mp queue
    import queue as queue_mod

    got: list[dict[str, Any]] = []
    while True:
        try:
            got.append(queue.get(timeout=timeout))
        except queue_mod.Empty:
            return got


def _drain(queue: Any, running: dict[str, Any]) -> list[dict[str, Any]]:  # noqa: ANN401 - mp objects
    """The summaries put so far, and an error summary for each worker that ended without one (killed by
    the OOM killer, say); finished workers are joined and taken out of ``running``, so a dead worker
    never stalls the run."""
    got = _get_all(queue, 0.05)
    dead = [m for m, proc in running.items() if not proc.is_alive() and m not in {r["method"] for r in got}]
    if dead:
        got += _get_all(queue, 0.5)                # a result that reached the pipe just before its worker ended
        seen = {r["method"] for r in got}
        got += [{"method": m, "error": _death(running[m].exitcode)} for m in dead if m not in seen]
    for r in got:
        proc = running.pop(r["method"], None)
        if proc is not None:
            proc.join()
    return got


def _stop(procs: Any) -> None:  # noqa: ANN401 - mp processes
    """SIGTERM every worker, SIGKILL whichever is still there after 5 s."""
    procs = list(procs)
    for proc in procs:
        proc.terminate()
    for proc in procs:
        proc.join(5.0)
        if proc.is_alive():
            proc.kill()
            proc.join()


def _terminate_as_interrupt() -> Callable[[], None]:
    """SIGTERM and SIGHUP in the parent act as Ctrl-C (stop the workers, keep the logs, write the report)
    instead of killing it with its workers left running; returns the function that restores the handlers."""
    import signal
    import threading

    def interrupt(signum: int, _frame: object) -> None:
        raise KeyboardInterrupt(signal.Signals(signum).name)

    if threading.current_thread() is not threading.main_thread():   # only the main thread may set handlers
        return lambda: None
    old = {sig: signal.signal(sig, interrupt) for sig in (signal.SIGTERM, signal.SIGHUP)}

    def restore() -> None:
        for sig, handler in old.items():
            signal.signal(sig, handler)

    return restore


def _bar(total: int, enabled: bool):  # noqa: ANN202 - tqdm or None
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="ep", desc="rtl eval", file=sys.stderr, dynamic_ncols=True)


# --------------------------------------------------------------------------------------------
# Table I
# --------------------------------------------------------------------------------------------

COLUMNS = ("Method", "Checkpoint", "Success", "Is Fall", "Collision", "Num wp", "Travel Time (s)",
           "Avg Power (W)", "Total Energy (J)")
RATE_COLUMNS = {"Success": "success", "Is Fall": "fell", "Collision": "collision"}
# over the successful episodes only (the paper: N/A after a fall)
SUCCESS_COLUMNS = {"Travel Time (s)": "travel_time_s", "Avg Power (W)": "avg_power_w", "Total Energy (J)": "energy_j"}
DIGITS = {"Success": 2, "Is Fall": 2, "Collision": 2, "Num wp": 2, "Travel Time (s)": 1, "Avg Power (W)": 0,
          "Total Energy (J)": 0}


@dataclass
class Stat:
    """Mean and population std (ddof 0) of one column over ``n`` episodes (``n == 0``: N/A)."""

    mean: float = math.nan
    std: float = math.nan
    n: int = 0

    @classmethod
    def of(cls, values: Sequence[float]) -> "Stat":
        v = np.asarray(values, dtype=float)
        return cls(float(v.mean()), float(v.std()), len(v)) if len(v) else cls()


@dataclass
class TableRow:
    """One checkpoint of one method, evaluated on ``episodes`` (the per-episode log lines)."""

    method: str
    checkpoint: str
    episodes: list[dict[str, Any]]

    def stats(self) -> dict[str, Stat]:
        eps = self.episodes
        out = {col: Stat.of([float(bool(e[key])) for e in eps]) for col, key in RATE_COLUMNS.items()}
        out["Num wp"] = Stat.of([float(str(e["waypoints"]).split("/")[0]) for e in eps])
        ok = [e for e in eps if e["success"]]
        out.update({col: Stat.of([float(e[key]) for e in ok]) for col, key in SUCCESS_COLUMNS.items()})
        return out


def _cell(col: str, s: Stat, total: int) -> str:
    if s.n == 0:
        return "N/A"
    d = DIGITS[col]
    text = f"{s.mean:.{d}f} ± {s.std:.{d}f}"
    return f"{text} ({s.n}/{total})" if col in SUCCESS_COLUMNS and s.n < total else text


def write_table(rows: Sequence[TableRow], out: str | Path, header: str = "") -> tuple[Path, Path]:
    """``table1.md`` (``mean ± std``) and ``table1.csv`` (mean and std in separate columns) in ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    lines = [header.rstrip() + "\n"] if header else []
    lines += ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    with open(out / "table1.csv", "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["Method", "Checkpoint", "Episodes"] + [h for c in COLUMNS[2:] for h in (c, f"{c} std")])
        for row in rows:
            st = row.stats()
            cells = [_cell(c, st[c], len(row.episodes)) for c in COLUMNS[2:]]
            lines.append("| " + " | ".join([row.method, row.checkpoint, *cells]) + " |")
            w.writerow([row.method, row.checkpoint, len(row.episodes)]
                       + [v for c in COLUMNS[2:] for v in ((st[c].mean, st[c].std) if st[c].n else ("", ""))])
    (out / "table1.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return out / "table1.md", out / "table1.csv"


def read_jsonl(path: str | Path) -> list[dict[str, Any]]:
    """The JSON lines of a log (a missing file is empty; a half-written last line is skipped)."""
    rows = []
    try:
        with open(path, encoding="utf-8") as fh:
            for line in fh:
                try:
                    rows.append(json.loads(line))
                except json.JSONDecodeError:
                    continue
    except FileNotFoundError:
        pass
    return rows


# --------------------------------------------------------------------------------------------
# Report: table and plots from the logs
# --------------------------------------------------------------------------------------------

def load_plan(out: str | Path) -> EvalConfig:
    """The configuration a run in ``out`` was started with (``plan.json``)."""
    path = Path(out) / "plan.json"
    if not path.is_file():
        raise FileNotFoundError(f"no {path}: run `rtl eval --out {out}` first")
    from rtl_common.config import from_dict

    return from_dict(EvalConfig, json.loads(path.read_text()), str(path))


def report(out: str | Path, progress: bool = True) -> list[Path]:
    """Table I and the plots of the run in ``out``, from its logs; the files written."""
    out = Path(out)
    cfg = load_plan(out)
    rows = [TableRow(m, eval_label(p), read_jsonl(eval_log(out, m, p)))
            for m in cfg.methods for p in evaluated_checkpoints(cfg, m)]
    rows = [r for r in rows if r.episodes]
    notes = []
    for r in rows:
        if r.method == TEACHER_ONLY:
            bad = [e for e in r.episodes if e.get("teacher_share", 1.0) < 1.0]
            if bad:
                notes.append(f"WARNING: teacher-only was not teacher-only in {len(bad)} of {len(r.episodes)} "
                             "evaluation episodes (some ticks were not the teacher's)")
    header = (f"# Table I ({cfg.world}, {'with' if cfg.pushes else 'no'} pushes): {cfg.episodes} learning episodes per method (seeds {cfg.learn_seed}.."
              f"{cfg.learn_seed + cfg.episodes - 1}), checkpoints after {cfg.checkpoint_points()} episodes, "
              f"evaluated frozen on held-out seeds {cfg.eval_seeds}; mean ± std over those seeds. Travel time, "
              "power and energy: over the successful episodes (k/n when not all).\n" + "".join(f"\n{n}\n" for n in notes))
    files = list(write_table(rows, out, header))
    learn = {m: read_jsonl(learn_log(out, m)) for m in cfg.methods}
    trajs = {m: json.loads(trajectory_file(out, m).read_text()) for m in cfg.methods
             if trajectory_file(out, m).is_file()}
    files += plot_all(out, learn, trajs, cfg.teacher_profile)
    if progress:
        print((out / "table1.md").read_text(), file=sys.stderr)
        print("wrote " + ", ".join(str(f) for f in files), file=sys.stderr)
    return files


def safety_bounds(teacher_profile: str | None = None) -> dict[str, tuple[float, float]]:
    """Half-widths of S and L on ``vx`` and ``h`` from the teacher config's safety rows (absent rows omitted)."""
    from rtl_locomotion.teacher_model import load_teacher_config

    sets = load_teacher_config(teacher_profile).teacher_sets()
    out: dict[str, tuple[float, float]] = {}
    for name, idx in (("h", 0), ("vx", 4)):
        for row, c in zip(sets.C, sets.c):
            unit = np.zeros(len(row))
            unit[idx] = 1.0
            if np.allclose(np.abs(row), unit):
                out[name] = (float(c), float(sets.eta * c))
    return out


def plot_all(out: Path, learn: dict[str, list[dict[str, Any]]], trajs: dict[str, dict[str, Any]],
             teacher_profile: str | None = None) -> list[Path]:
    """``falls.png`` (Fig. 4a), ``com_vx_h.png`` (Fig. 4b, 4c) and ``returns.png`` (Fig. 5) in ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    files = []
    styles = [("o", "-"), ("s", "--"), ("^", "-."), ("v", ":"), ("D", "-")]   # lines that coincide stay visible
    for name, key, ylabel, title in (
            ("falls.png", "fell", "accumulated falls", "falls over learning episodes (paper Fig. 4a)"),
            ("returns.png", "return", "episodic return", "episodic return over learning episodes (paper Fig. 5)")):
        fig, ax = plt.subplots(figsize=(8, 4))
        for i, (method, rows) in enumerate(learn.items()):
            if not rows:
                continue
            x = [r["episode"] + 1 for r in rows]
            falls = np.cumsum([int(r["fell"]) for r in rows])
            y = falls if key == "fell" else [r["return"] for r in rows]
            marker, ls = styles[i % len(styles)]
            ax.plot(x, y, marker=marker, ls=ls, ms=6 - 0.8 * (i % len(styles)), lw=2.2 - 0.3 * (i % len(styles)),
                    label=f"{method} (falls {falls[-1]}/{len(rows)})")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        if key == "fell":
            ax.yaxis.set_major_locator(MaxNLocator(integer=True))
            ax.set_ylim(bottom=0)
        ax.set_xlabel("learning episode")
        ax.set_ylabel(ylabel)
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        files.append(out / name)

    bounds = safety_bounds(teacher_profile)
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for ax, key, ref, unit in ((axes[0], "vx", "vx_ref", "m/s"), (axes[1], "h", "h_ref", "m")):
        for method, tr in trajs.items():
            ax.plot(tr["t"], tr[key], lw=0.9, label=f"{method} ({tr['checkpoint']}, seed {tr['seed']}"
                                                     + (", fell" if tr["fell"] else "") + ")")
        if trajs and key in bounds:
            tr = max(trajs.values(), key=lambda x: len(x["t"]))     # the bands over the longest episode
            t, d = np.asarray(tr["t"]), np.asarray(tr[ref])
            s, l_half = bounds[key]
            ax.fill_between(t, d - s, d + s, color="tab:green", alpha=0.08, label="safety set S")
            ax.fill_between(t, d - l_half, d + l_half, color="tab:blue", alpha=0.08, label="learning space L")
            ax.plot(t, d, "k--", lw=0.7, label="desired")
        ax.set_ylabel(f"CoM {key} ({unit})")
        ax.grid(alpha=0.3)
        if trajs:
            ax.legend(fontsize=7, loc="lower right")
        else:
            ax.text(0.5, 0.5, "no evaluation episode yet", transform=ax.transAxes, ha="center", va="center")
    axes[0].set_title("CoM vx and h (estimate) of one evaluation episode per method (paper Fig. 4b, 4c)")
    axes[1].set_xlabel("sim time (s)")
    fig.tight_layout()
    fig.savefig(out / "com_vx_h.png", dpi=110)
    plt.close(fig)
    files.append(out / "com_vx_h.png")
    return files


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------

def _ints(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x.strip()]


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="rtl eval", description="Table I, Fig. 4 and Fig. 5 against the baselines: "
                                 "runtime learning per method on the wild course, checkpoints at three points, "
                                 "evaluation of each on held-out seeds (defaults: rtl_bringup/config/eval.yaml).")
    ap.add_argument("--config", default=None, help="evaluation YAML (default: the package's eval.yaml)")
    ap.add_argument("--methods", default=None, help=f"comma-separated, of: {', '.join(METHODS)}")
    budget = ap.add_mutually_exclusive_group()
    budget.add_argument("--episodes", type=int, default=None, help="learning episodes per method")
    budget.add_argument("--full", action="store_true", help="the paper's budget (checkpoints 1500/3000/4500)")
    ap.add_argument("--eval-seeds", default=None, help="comma-separated held-out world seeds")
    ap.add_argument("--max-time", type=float, default=None, help="episode limit, sim s")
    ap.add_argument("--jobs", type=int, default=None, help="methods in parallel processes")
    ap.add_argument("--pushes", action=argparse.BooleanOptionalAction, default=None,
                    help="apply the world's push schedule (default: eval.yaml's pushes, false as in the paper)")
    ap.add_argument("--out", default=None, help="output folder (default: results)")
    ap.add_argument("--report", action="store_true", help="only rebuild the table and plots from the logs in --out")
    a = ap.parse_args(argv)
    from rtl_common.config import ConfigError

    def fail(text: str) -> int:
        print(f"rtl eval: {text}", file=sys.stderr)
        return 2

    if a.report:
        try:
            report(a.out or load_eval_config(a.config).out)
        except (FileNotFoundError, ConfigError) as err:
            return fail(str(err))
        return 0
    if a.episodes is not None and a.episodes < 1:
        return fail(f"--episodes must be >= 1 (got {a.episodes})")
    if a.max_time is not None and not a.max_time > 0:
        return fail(f"--max-time must be > 0 (got {a.max_time})")
    if a.jobs is not None and a.jobs < 1:
        return fail(f"--jobs must be >= 1 (got {a.jobs})")
    over: dict[str, Any] = {}
    try:
        if a.methods is not None:
            over["methods"] = [m.strip() for m in a.methods.split(",") if m.strip()]
        if a.eval_seeds is not None:
            over["eval_seeds"] = _ints(a.eval_seeds)
    except ValueError:
        return fail(f"--eval-seeds must be comma-separated integers (got {a.eval_seeds!r})")
    for key, value in (("episodes", a.episodes), ("max_time_s", a.max_time), ("jobs", a.jobs), ("out", a.out),
                       ("pushes", a.pushes)):
        if value is not None:
            over[key] = value
    try:
        cfg = load_eval_config(a.config, over)
        if a.full:
            cfg.episodes = cfg.full_episodes
        cfg.check_held_out()
    except (ConfigError, ValueError, FileNotFoundError) as err:
        return fail(str(err))
    if not cfg.start.is_file():
        return fail(f"no start checkpoint at {cfg.start}")
    print(f"rtl eval: {', '.join(cfg.methods)}; {cfg.episodes} learning episodes each, checkpoints after "
          f"{cfg.checkpoint_points()}, evaluation seeds {cfg.eval_seeds}, pushes {'on' if cfg.pushes else 'off'}, "
          f"{cfg.jobs} jobs -> {cfg.out}\n"
          + "".join(f"  {m}: {METHODS[m].summary}\n" for m in cfg.methods), file=sys.stderr, end="")
    return run(cfg)


if __name__ == "__main__":
    raise SystemExit(main())
