"""`rtl teacher compare A.json B.json`: two `rtl teacher stress --json` sweeps, run by run (ROS-free).

A change below or in the teacher reshuffles which seeds fall, so two totals of "runs up" can differ
by several runs by chance (docs/teacher.md, thirteenth integration). This pairs the runs of the two
sweeps by (student, seed) and reports, per student and over all:

- falls: the runs that fell only in A and only in B (by seed), and the exact two-sided sign test
  (McNemar's) on those discordant pairs: the chance of a split at least this uneven if the change
  made no difference;
- ticks outside S after a patch's first: the sums, and the same sign test on the runs where they
  differ;
- the largest roll: the mean over the paired runs.

Only runs present in both sweeps count; the rest are named.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any


def sign_test_p(wins: int, losses: int) -> float:
    """Exact two-sided sign-test p-value of ``wins`` against ``losses`` under p = 1/2 (1 with no pairs)."""
    n = wins + losses
    if n == 0:
        return 1.0
    k = min(wins, losses)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0 ** n
    return min(1.0, 2.0 * tail)


@dataclass
class Comparison:
    """One student's (or all students') paired runs."""

    label: str
    pairs: int
    fell_only_a: list[tuple[str, int]]       # (student, seed)
    fell_only_b: list[tuple[str, int]]
    fell_both: int
    late_a: int
    late_b: int
    late_fewer_in_b: int          # runs with fewer ticks outside S (after a patch's first) in B than in A
    late_more_in_b: int
    roll_a: float                 # mean largest |roll| over the pairs, rad
    roll_b: float

    @property
    def falls_p(self) -> float:
        return sign_test_p(len(self.fell_only_a), len(self.fell_only_b))

    @property
    def late_p(self) -> float:
        return sign_test_p(self.late_fewer_in_b, self.late_more_in_b)


def load_sweep(path: str | Path) -> dict[tuple[str, int], dict[str, Any]]:
    """The runs of one ``--json`` file by (student, seed)."""
    try:
        data = json.loads(Path(path).read_text())
        runs = data["runs"]
        return {(str(r["student"]), int(r["seed"])): r for r in runs}
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise ValueError(f"{path}: not an `rtl teacher stress --json` file ({type(err).__name__}: {err})") from None


def compare(a: dict[tuple[str, int], dict[str, Any]], b: dict[tuple[str, int], dict[str, Any]],
            label: str = "all") -> Comparison:
    keys = sorted(set(a) & set(b))
    ra, rb = [a[k] for k in keys], [b[k] for k in keys]
    late = [(int(x["outside_S_late"]), int(y["outside_S_late"])) for x, y in zip(ra, rb)]
    n = max(len(keys), 1)
    return Comparison(
        label=label, pairs=len(keys),
        fell_only_a=[k for k, x, y in zip(keys, ra, rb) if x["fell"] and not y["fell"]],
        fell_only_b=[k for k, x, y in zip(keys, ra, rb) if y["fell"] and not x["fell"]],
        fell_both=sum(bool(x["fell"] and y["fell"]) for x, y in zip(ra, rb)),
        late_a=sum(la for la, _ in late), late_b=sum(lb for _, lb in late),
        late_fewer_in_b=sum(lb < la for la, lb in late), late_more_in_b=sum(lb > la for la, lb in late),
        roll_a=sum(float(x["max_roll"]) for x in ra) / n, roll_b=sum(float(y["max_roll"]) for y in rb) / n)


def _runs(keys: list[tuple[str, int]], one_student: bool) -> str:
    if not keys:
        return "-"
    return ", ".join(str(seed) if one_student else f"{student} {seed}" for student, seed in keys)


def report(a: dict[tuple[str, int], dict[str, Any]], b: dict[tuple[str, int], dict[str, Any]]) -> list[str]:
    """The lines ``rtl teacher compare`` prints."""
    lines = []
    only = sorted(set(a) ^ set(b))
    if only:
        lines.append("not in both (left out): " + ", ".join(f"{s} {seed}" for s, seed in only))
    students = list(dict.fromkeys(s for s, _ in sorted(set(a) & set(b))))
    parts = [compare({k: v for k, v in a.items() if k[0] == s}, {k: v for k, v in b.items() if k[0] == s}, s)
             for s in students]
    if len(parts) > 1:
        parts.append(compare(a, b, "all"))
    for c in parts:
        one = c.label != "all"             # one student's runs are named by seed, all students' by both
        lines.append(f"{c.label}: {c.pairs} paired runs; up {c.pairs - c.fell_both - len(c.fell_only_a)} in A, "
                     f"{c.pairs - c.fell_both - len(c.fell_only_b)} in B; fell in both {c.fell_both}")
        what = "seeds" if one else "runs"
        lines.append(f"  fell only in A: {len(c.fell_only_a)} ({what} {_runs(c.fell_only_a, one)}); "
                     f"only in B: {len(c.fell_only_b)} ({what} {_runs(c.fell_only_b, one)}); "
                     f"sign test p = {c.falls_p:.2f}")
        lines.append(f"  ticks outside S after a patch's first: A {c.late_a}, B {c.late_b}; fewer in B on "
                     f"{c.late_fewer_in_b} runs, more on {c.late_more_in_b}: p = {c.late_p:.3f}")
        lines.append(f"  largest roll, mean: A {c.roll_a:.2f} rad, B {c.roll_b:.2f} rad")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="rtl teacher compare", description=__doc__.split("\n\n")[0])
    ap.add_argument("a", help="the first sweep's `rtl teacher stress --json` file (e.g. the shipped setting)")
    ap.add_argument("b", help="the second sweep's (e.g. a change)")
    args = ap.parse_args(argv)
    try:
        a, b = load_sweep(args.a), load_sweep(args.b)
        if not set(a) & set(b):
            raise ValueError("the two sweeps share no (student, seed) run")
    except ValueError as err:
        print(f"rtl teacher compare: {err}", file=sys.stderr)
        return 2
    print(f"rtl teacher compare: A = {args.a}, B = {args.b}")
    for line in report(a, b):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
