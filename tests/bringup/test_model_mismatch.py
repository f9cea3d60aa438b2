"""`rtl teacher mismatch`: the fit recovers known dynamics from traces in the stress tool's format."""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from rtl_bringup.cli import main as rtl
from rtl_bringup.model_mismatch import fit_channel, lag_scan, load_trace
from rtl_bringup.teacher_stress import TRACE_COLUMNS

T = 0.02


def _write_trace(path: Path, n: int = 3000, seed: int = 0, roll=(0.8, 2.0, -30.0), pitch_lag: int = 2) -> None:
    """A trace whose roll rate follows ``b a + c w + k roll`` (immediate) and whose pitch rate follows
    the pitch action ``pitch_lag`` ticks late; random actions (a 'student') and a state-feedback
    'teacher' take turns every second (the teacher keeps the negatively damped roll bounded)."""
    rng = np.random.default_rng(seed)
    b, c, k = roll
    cols = {name: np.zeros(n) for name in TRACE_COLUMNS if name not in ("source", "reason", "loaded", "contacts")}
    src = []
    w = th = wy = 0.0
    ay_hist = [0.0] * (pitch_lag + 1)
    for i in range(n):
        student = (i // 50) % 2 == 1
        a = rng.uniform(-20, 20) if student else -60.0 * th - 8.0 * w
        ay = rng.uniform(-20, 20)
        cols["t"][i] = i * T
        cols["e_roll"][i], cols["e_wx"][i], cols["a_wx"][i] = th, w, a
        cols["e_wy"][i], cols["a_wy"][i] = wy, ay
        src.append("student" if student else "teacher")
        ay_hist = [ay] + ay_hist[:-1]
        w_next = w + T * (b * a + c * w + k * th) + rng.normal(0, 0.02)
        th += T * w
        w = w_next
        wy = wy + T * ay_hist[pitch_lag] - T * 2.0 * wy + rng.normal(0, 0.02)
    with path.open("w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(TRACE_COLUMNS)
        for i in range(n):
            wr.writerow([src[i] if name == "source" else "" if name in ("reason", "loaded", "contacts")
                         else cols[name][i] for name in TRACE_COLUMNS])


def test_the_fit_recovers_a_known_roll_model_from_exogenous_actions(tmp_path: Path) -> None:
    _write_trace(tmp_path / "a.csv", seed=1)
    _write_trace(tmp_path / "b.csv", seed=2)
    traces = [load_trace(tmp_path / "a.csv"), load_trace(tmp_path / "b.csv")]
    f = fit_channel(traces, "roll rate", "student")
    # the student's seconds are 1, 3, ..., 59; pairs run to tick 2973 (the last 25 ticks and the last tick
    # left out), so 29 whole seconds and 24 ticks of the last one, per trace
    assert f is not None and f.n == 2 * (29 * 50 + 24)
    assert f.b == pytest.approx(0.8, abs=0.02) and f.c == pytest.approx(2.0, abs=0.3)
    assert f.k == pytest.approx(-30.0, abs=3.0) and f.r2 > 0.9
    assert not f.confounded
    # the teacher's ticks: its action is a function of the same state, so b, c, k cannot be told apart
    # there, and the fit says so
    g = fit_channel(traces, "roll rate", "teacher")
    assert g is not None and g.confounded and g.action_r2 > 0.99


def test_a_constant_action_has_no_gain_to_fit(tmp_path: Path) -> None:
    _write_trace(tmp_path / "a.csv")
    tr = load_trace(tmp_path / "a.csv")
    tr["a_vz"][:] = 10.0                        # a student that always asks the same
    f = fit_channel([tr], "vertical speed", "student")
    assert f is not None and np.isnan(f.b) and np.isnan(f.action_r2) and not f.confounded


def test_the_lag_scan_peaks_at_the_legs_delay(tmp_path: Path) -> None:
    _write_trace(tmp_path / "a.csv", pitch_lag=2)
    scan = lag_scan([load_trace(tmp_path / "a.csv")], "pitch rate")
    assert int(np.argmax(scan)) == 2 and scan[2] > 0.9 and abs(scan[0]) < 0.2, scan
    roll = lag_scan([load_trace(tmp_path / "a.csv")], "roll rate")
    assert int(np.argmax(roll)) == 0, roll


def test_the_command_prints_the_table_and_refuses_what_is_not_a_trace(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    _write_trace(tmp_path / "a.csv")
    assert rtl(["teacher", "mismatch", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "1 traces" in out and "teacher model" in out and "roll rate  student" in out
    assert rtl(["teacher", "mismatch", str(tmp_path / "none")]) == 2
    assert "no trace CSVs" in capsys.readouterr().err
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "x.csv").write_text("t,source\n0,student\n")
    assert rtl(["teacher", "mismatch", str(tmp_path / "bad")]) == 2
    assert "not a stress trace" in capsys.readouterr().err
