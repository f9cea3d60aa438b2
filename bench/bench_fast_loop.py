"""Fast loop speed with learning frozen (issue #6: >= 10x real time on one core).

Measured side by side in one run: bare `mj_step` (the same model, for the ratio) and the fast loop
with the shipped student frozen and the teacher on, (a) on the flat world without navigation and
(b) on the wild course with the camera, the map and the planner. One process, one torch thread.
"""
from __future__ import annotations

import time

from bench_sim import bare_physics_steps_per_s
from rtl_bringup.fast_loop import FastLoop, LoopOptions
from rtl_bringup.runtime_learning import DEFAULT_CHECKPOINT, LearningStudent
from rtl_locomotion.student.config import load_student_config

SIM_SECONDS = 10.0
TARGET = 10.0


def fast_loop_real_time_factor(world: str, navigation: bool, seconds: float = SIM_SECONDS) -> tuple[float, float]:
    """(sim seconds per wall second of one fast-loop episode with learning frozen, physics step s)."""
    student = LearningStudent(load_student_config(overrides={"learner": {"mode": "inline"}}), learn=False)
    student.load(DEFAULT_CHECKPOINT)
    loop = FastLoop(LoopOptions(world=world, seed=0, navigation=navigation, max_time_s=seconds), student)
    try:
        loop.reset(0)
        w0 = time.perf_counter()
        res = loop.run_episode(keep_records=False)
        return res.sim_time / (time.perf_counter() - w0), loop.sim.dt
    finally:
        loop.close()


def run(report) -> None:  # noqa: ANN001 - bench/run.py's report(name, value, note)
    runs = [(label, *fast_loop_real_time_factor(world, nav)) for world, nav, label in
            (("flat", False, "flat, no navigation"), ("wild", True, "wild course, camera + planner"))]
    bare_rtf = bare_physics_steps_per_s() * runs[0][2]
    report("bare mj_step (for the ratio)", f"{bare_rtf:.1f}x real time", "")
    for label, rtf, _dt in runs:
        verdict = "met" if rtf >= TARGET else "MISSED"
        report(f"fast loop, frozen student + teacher, {label}", f"{rtf:.1f}x real time",
               f"{rtf / bare_rtf:.2f}x bare; target >= {TARGET:g}x real time: {verdict}")
