"""`rtl teacher coverage`: the sweep over S \\ L, the documented coverage of the shipped profiles."""
from __future__ import annotations

import numpy as np

from rtl_locomotion.teacher_coverage import main, run_profile, sweep_states
from rtl_locomotion.teacher_model import load_teacher_config


def test_sweep_covers_the_band_and_only_it():
    cfg = load_teacher_config("default")
    sets = cfg.teacher_sets()
    states = sweep_states(cfg, grid=4)
    rows = np.array([sets.rows(e) for e, _ in states])          # |C e| / c per safety row
    assert len(states) > 0 and np.all(rows <= 1.0 + 1e-9)        # inside S ...
    assert np.all(rows.max(axis=1) > sets.eta)                   # ... and outside L


def test_default_profile_certifies_the_band_and_the_paper_profile_does_not():
    default, = run_profile("default", grid=3, attitude=0.0, samples=1, seed=0)
    paper, = run_profile("paper", grid=3, attitude=0.0, samples=1, seed=0)
    assert default.certified == 1.0 and not default.failing      # docs/teacher.md: 100 %
    assert paper.certified == 0.0 and len(paper.failing) == paper.n
    assert paper.regions, "failing states are grouped into regions for the report"


def test_unknown_profile_is_one_line_and_exit_2(capsys):  # noqa: ANN001
    assert main(["no_such_profile"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "no_such_profile" in err
