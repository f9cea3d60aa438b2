"""`rtl`: the project's command line. Subcommands grow with the project.

    rtl demo [--world W] [--seed N] [--seconds S]   run the demo (what `make demo` runs)
    rtl launch [PROFILE] [--world W] [--seed N] [--mode M] [--duration S] [--no-record]
                                                    start the node graph of a launch profile
"""
from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = {"demo": "rtl_bringup.demo", "launch": "rtl_bringup.launcher"}
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in commands:
        print(f"rtl: unknown command '{name}' (known: {', '.join(sorted(commands))})", file=sys.stderr)
        return 2
    import importlib

    return int(importlib.import_module(commands[name]).main(rest) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
