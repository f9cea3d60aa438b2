"""Fast loop speed with learning frozen (issue #6: >= 10x real time on one core).

Measured side by side in one run: bare `mj_step` (the same model, for the ratio) and the fast loop
with the shipped student frozen and the teacher on, (a) on the flat world without navigation and
(b) on the wild course with the camera, the map and the planner. One process, one torch thread.

Each world runs one episode of up to ``EPISODE_S`` of sim time (the wild course ends when its last
waypoint is reached, at about 44 s) and reports two ratios from that run: over the first
``START_S`` (the start, where the teacher solves its first patches: most of an episode's LMI solves
fall in the first 12 ticks) and over the whole episode.
"""
from __future__ import annotations

import time

from bench_sim import bare_physics_steps_per_s
from rtl_bringup.fast_loop import FastLoop, LoopOptions
from rtl_bringup.runtime_learning import DEFAULT_CHECKPOINT, LearningStudent
from rtl_locomotion.student.config import load_student_config

START_S = 10.0
EPISODE_S = 60.0
TARGET = 10.0


def fast_loop_real_time_factors(world: str, navigation: bool, seconds: float = EPISODE_S,
                                start_s: float = START_S) -> tuple[float, float, float, float]:
    """One fast-loop episode with learning frozen: (sim/wall over the first ``start_s``, sim/wall over
    the episode, the episode's sim seconds, the physics step in s)."""
    student = LearningStudent(load_student_config(overrides={"learner": {"mode": "inline"}}), learn=False)
    student.load(DEFAULT_CHECKPOINT)
    loop = FastLoop(LoopOptions(world=world, seed=0, navigation=navigation, max_time_s=seconds), student)
    start_wall: list[float] = []

    def on_tick(_rec, _info) -> None:  # noqa: ANN001 - TickRecord, dict
        if not start_wall and loop.sim.time >= start_s - 1e-9:
            start_wall.append(time.perf_counter())

    try:
        loop.reset(0)
        w0 = time.perf_counter()
        res = loop.run_episode(keep_records=False, on_tick=on_tick)
        wall = time.perf_counter() - w0
        start = start_s / (start_wall[0] - w0) if start_wall else res.sim_time / wall
        return start, res.sim_time / wall, res.sim_time, loop.sim.dt
    finally:
        loop.close()


def run(report) -> None:  # noqa: ANN001 - bench/run.py's report(name, value, note)
    runs = [(label, *fast_loop_real_time_factors(world, nav)) for world, nav, label in
            (("flat", False, "flat, no navigation"), ("wild", True, "wild course, camera + planner"))]
    bare_rtf = bare_physics_steps_per_s() * runs[0][4]
    report("bare mj_step (for the ratio)", f"{bare_rtf:.1f}x real time", "")
    for label, start, whole, sim_s, _dt in runs:
        for what, rtf in ((f"first {START_S:g} s", start), (f"whole episode ({sim_s:.0f} s)", whole)):
            verdict = "met" if rtf >= TARGET else "MISSED"
            report(f"fast loop, frozen student + teacher, {label}, {what}", f"{rtf:.1f}x real time",
                   f"{rtf / bare_rtf:.2f}x bare; target >= {TARGET:g}x real time: {verdict}")
