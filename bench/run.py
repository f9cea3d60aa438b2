"""`make bench`: every benchmark of the project, measured side by side in one run.

Prints one table (name, measured value, ratio or target) and writes it to
`results/bench.md`. Speed targets are checked here, never by timed assertions in tests.
"""
from __future__ import annotations

import argparse
import importlib
import platform
import sys
import time
from pathlib import Path

from rtl_common.dds import confine

confine()

ROOT = Path(__file__).resolve().parents[1]
# section name -> module with run(report); bench_* modules live beside this file.
SECTIONS = {
    "sim": "bench_sim",
    "walking": "bench_walking",
    "navigation": "rtl_navigation.bench_navigation",
    "learning": "bench_learning",
    "fast_loop": "bench_fast_loop",
}


def _table_rows(path: Path) -> list[tuple[str, str, str, str]]:
    """The (section, benchmark, measured, note) rows of an earlier ``results/bench.md`` (none if absent or
    in the old three-column form)."""
    if not path.exists():
        return []
    rows = []
    for line in path.read_text().splitlines()[2:]:
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 4 and cells[0] in SECTIONS:
            rows.append((cells[0], cells[1], cells[2], cells[3]))
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sections", nargs="*", default=list(SECTIONS), help=f"subset of {list(SECTIONS)}")
    args = parser.parse_args()
    sys.path.insert(0, str(Path(__file__).parent))
    rows: list[tuple[str, str, str, str]] = []
    current = [""]

    def report(name: str, value: str, note: str) -> None:
        rows.append((current[0], name, value, note))
        print(f"  {name:<52} {value:>22}   {note}", flush=True)

    print(f"rtl benchmarks on {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    t0 = time.monotonic()
    for section in args.sections:
        if section not in SECTIONS:
            parser.error(f"unknown section '{section}' (known: {', '.join(SECTIONS)})")
        print(f"[{section}]", flush=True)
        current[0] = section
        importlib.import_module(SECTIONS[section]).run(report)
    out = ROOT / "results" / "bench.md"
    out.parent.mkdir(exist_ok=True)
    kept = [r for r in _table_rows(out) if r[0] not in args.sections]   # a subset run keeps the other sections
    rows = sorted(kept + rows, key=lambda r: list(SECTIONS).index(r[0]) if r[0] in SECTIONS else len(SECTIONS))
    lines = ["| section | benchmark | measured | ratio / target |", "|---|---|---|---|"]
    lines += [f"| {' | '.join(r)} |" for r in rows]
    out.write_text(f"# Benchmarks ({time.strftime('%Y-%m-%d %H:%M')}; sections run: {', '.join(args.sections)})\n\n"
                   + "\n".join(lines) + "\n")
    print(f"done in {time.monotonic() - t0:.0f} s; table written to {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
