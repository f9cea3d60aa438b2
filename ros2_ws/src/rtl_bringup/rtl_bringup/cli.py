"""`rtl`: the project's command line. Subcommands grow with the project.

    rtl demo [--world W] [--seed N] [--max-seconds S]  run the demo (what `make demo` runs)
    rtl launch [PROFILE] [--world W] [--seed N] [--mode M] [--duration S] [--no-record]
                                                    start the node graph of a launch profile
    rtl topic list|echo|hz|info ...                  inspect topics (like ros2 topic)
    rtl node list                                    list nodes (like ros2 node)
    rtl bag info|play BAG ...                        inspect and replay MCAP bags (like ros2 bag)
    rtl teacher coverage [PROFILE ...]               certified fraction of S \\ L per teacher profile
    rtl teacher stress [--students K,...] [--seeds S,...] [--profile P] [--max-time S] [--set K=V ...]
                       [--walk-set K=V ...] [--trace DIR] [--worker inline|thread]
                                                    the teacher against bad students in the fast loop
    rtl teacher mismatch TRACE_DIR                   the walking robot against the teacher's model (from stress traces)
    rtl teacher compare A.json B.json                two stress sweeps run by run (falls, ticks outside S, sign tests)
    rtl train [--world W] [--episodes N] [--from CKPT] [--out CKPT] [--set K=V ...] [--eval]
                                                    train / evaluate the HP-Student in the fast loop
    rtl learn --from BAG... --out CKPT [--updates N] offline training on recorded runs' transitions
    rtl eval [--episodes N | --full] [--methods M,...] [--eval-seeds S,...] [--max-time S] [--jobs J]
             [--out DIR] [--report]              Table I and Fig. 4/5 against the baselines (`make eval`)

`rtl COMMAND -h` shows a command's options.
"""
from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = {"demo": "rtl_bringup.demo", "launch": "rtl_bringup.launcher",
                "topic": "rtl_bringup.introspect:topic_main", "node": "rtl_bringup.introspect:node_main",
                "bag": "rtl_bringup.introspect:bag_main", "teacher": "rtl_bringup.cli:teacher_main",
                "train": "rtl_bringup.runtime_learning", "learn": "rtl_bringup.offline",
                "eval": "rtl_bringup.evaluation"}
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in commands:
        print(f"rtl: unknown command '{name}' (known: {', '.join(sorted(commands))})", file=sys.stderr)
        return 2
    import importlib

    module, _, function = commands[name].partition(":")
    return int(getattr(importlib.import_module(module), function or "main")(rest) or 0)


def teacher_main(argv: list[str]) -> int:
    """`rtl teacher coverage [PROFILE ...]`, `rtl teacher stress ...`, `rtl teacher mismatch DIR` and
    `rtl teacher compare A.json B.json`."""
    if not argv or argv[0] not in ("coverage", "stress", "mismatch", "compare"):
        print("usage: rtl teacher coverage [PROFILE ...] | rtl teacher stress [options] | "
              "rtl teacher mismatch TRACE_DIR | rtl teacher compare A.json B.json (-h for their options)",
              file=sys.stderr)
        return 2
    if argv[0] == "compare":
        from rtl_bringup.stress_compare import main as compare_main

        return int(compare_main(argv[1:]) or 0)
    if argv[0] == "stress":
        from rtl_bringup.teacher_stress import main as stress_main

        return int(stress_main(argv[1:]) or 0)
    if argv[0] == "mismatch":
        from rtl_bringup.model_mismatch import main as mismatch_main

        return int(mismatch_main(argv[1:]) or 0)
    from rtl_locomotion.teacher_coverage import main as coverage_main

    return int(coverage_main(argv[1:]) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
