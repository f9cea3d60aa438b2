"""`rtl teacher compare`: two stress sweeps paired run by run, with exact sign tests."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from rtl_bringup.cli import main as rtl
from rtl_bringup.stress_compare import compare, load_sweep, sign_test_p


def _sweep(path: Path, runs: list[tuple[str, int, bool, int, float]]) -> Path:
    path.write_text(json.dumps({"options": {}, "runs": [
        {"student": s, "seed": seed, "fell": fell, "outside_S_late": late, "max_roll": roll}
        for s, seed, fell, late, roll in runs]}))
    return path


def test_sign_test_matches_hand_computed_values() -> None:
    assert sign_test_p(0, 0) == 1.0
    assert sign_test_p(3, 3) == 1.0
    assert sign_test_p(5, 0) == pytest.approx(2 / 32)                   # 2 * (1/2)^5
    assert sign_test_p(1, 7) == pytest.approx(2 * (1 + 8) / 256)        # 2 * P(X <= 1), n = 8
    assert sign_test_p(30, 8) == sign_test_p(8, 30) < 0.001


def test_runs_are_paired_by_student_and_seed(tmp_path: Path) -> None:
    a = _sweep(tmp_path / "a.json", [("max_vx", 0, False, 10, 0.3), ("max_vx", 1, True, 50, 0.9),
                                     ("max_vx", 2, False, 5, 0.2), ("random", 0, False, 0, 0.1)])
    b = _sweep(tmp_path / "b.json", [("max_vx", 1, False, 20, 0.5), ("max_vx", 0, True, 10, 0.8),
                                     ("max_vx", 2, False, 1, 0.2), ("random", 3, False, 0, 0.1)])
    sa, sb = load_sweep(a), load_sweep(b)
    c = compare({k: v for k, v in sa.items() if k[0] == "max_vx"}, {k: v for k, v in sb.items() if k[0] == "max_vx"})
    assert c.pairs == 3 and c.fell_only_a == [("max_vx", 1)] and c.fell_only_b == [("max_vx", 0)] and c.fell_both == 0
    assert (c.late_a, c.late_b, c.late_fewer_in_b, c.late_more_in_b) == (65, 31, 2, 0)
    assert c.roll_a == pytest.approx((0.3 + 0.9 + 0.2) / 3) and c.roll_b == pytest.approx(0.5)


def test_the_command_reports_and_refuses_bad_files(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    a = _sweep(tmp_path / "a.json", [("random", s, s == 5, s, 0.2) for s in range(8)])
    b = _sweep(tmp_path / "b.json", [("random", s, False, 0, 0.2) for s in range(1, 9)])
    assert rtl(["teacher", "compare", str(a), str(b)]) == 0
    out = capsys.readouterr().out
    assert "random 0, random 8" in out                                  # not in both: named, left out
    assert "7 paired runs" in out and "fell only in A: 1 (seeds 5)" in out and "fewer in B on 7 runs" in out
    two = _sweep(tmp_path / "two.json", [("random", 5, False, 0, 0.2), ("max_vx", 5, True, 0, 0.2)])
    one = _sweep(tmp_path / "one.json", [("random", 5, True, 0, 0.2), ("max_vx", 5, False, 0, 0.2)])
    assert rtl(["teacher", "compare", str(one), str(two)]) == 0
    out = capsys.readouterr().out                                       # over both students: runs by name
    assert "fell only in A: 1 (runs random 5); only in B: 1 (runs max_vx 5)" in out
    (tmp_path / "x.json").write_text("{}")
    assert rtl(["teacher", "compare", str(a), str(tmp_path / "x.json")]) == 2
    assert "not an `rtl teacher stress --json` file" in capsys.readouterr().err
    c = _sweep(tmp_path / "c.json", [("max_vx", 0, False, 0, 0.1)])
    assert rtl(["teacher", "compare", str(a), str(c)]) == 2
    assert "share no (student, seed) run" in capsys.readouterr().err
