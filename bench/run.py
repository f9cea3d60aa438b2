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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sections", nargs="*", default=list(SECTIONS), help=f"subset of {list(SECTIONS)}")
    args = parser.parse_args()
    sys.path.insert(0, str(Path(__file__).parent))
    rows: list[tuple[str, str, str]] = []

    def report(name: str, value: str, note: str) -> None:
        rows.append((name, value, note))
        print(f"  {name:<52} {value:>22}   {note}", flush=True)

    print(f"rtl benchmarks on {platform.processor() or platform.machine()}, Python {platform.python_version()}")
    t0 = time.monotonic()
    for section in args.sections:
        if section not in SECTIONS:
            parser.error(f"unknown section '{section}' (known: {', '.join(SECTIONS)})")
        print(f"[{section}]", flush=True)
        importlib.import_module(SECTIONS[section]).run(report)
    out = ROOT / "results" / "bench.md"
    out.parent.mkdir(exist_ok=True)
    lines = ["| benchmark | measured | ratio / target |", "|---|---|---|"]
    lines += [f"| {n} | {v} | {r} |" for n, v, r in rows]
    out.write_text(f"# Benchmarks ({time.strftime('%Y-%m-%d %H:%M')})\n\n" + "\n".join(lines) + "\n")
    print(f"done in {time.monotonic() - t0:.0f} s; table written to {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
