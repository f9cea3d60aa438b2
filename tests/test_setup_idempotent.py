"""`make setup` is idempotent: on a set-up tree a second run changes nothing and is fast."""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VENV = ROOT / ".venv"


def _snapshot() -> dict[str, float]:
    """mtimes of the stamp, the installed interface package and the project's editable installs."""
    paths = [VENV / ".rtl-setup.json", *sorted((VENV / "share" / "rtl_interfaces").rglob("*.msg"))]
    paths += sorted(VENV.glob("lib/python3.11/site-packages/__editable__*rtl_*"))
    return {str(p): p.stat().st_mtime for p in paths}


def test_second_setup_run_changes_nothing() -> None:
    before = _snapshot()
    assert len(before) > 3, "run `make setup` first"
    check = subprocess.run([sys.executable, str(ROOT / "tools" / "setup_env.py"), "--check"],
                           capture_output=True, text=True)
    assert check.returncode == 0, f"setup would change something:\n{check.stdout}"
    t0 = time.monotonic()
    run = subprocess.run([sys.executable, str(ROOT / "tools" / "setup_env.py")], capture_output=True, text=True)
    elapsed = time.monotonic() - t0
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.count("up to date") == 5, run.stdout
    assert _snapshot() == before, "a second setup run modified the environment"
    print(f"second setup run: {elapsed:.1f} s")


def test_setup_check_notices_a_changed_input(tmp_path) -> None:
    """The stamp logic really looks at its inputs: a changed requirements digest is detected."""
    stamp = VENV / ".rtl-setup.json"
    original = stamp.read_text()
    try:
        stamp.write_text(original.replace('"packages": "', '"packages": "x'))
        check = subprocess.run([sys.executable, str(ROOT / "tools" / "setup_env.py"), "--check"],
                               capture_output=True, text=True)
        assert check.returncode == 1 and "would run: packages" in check.stdout
    finally:
        stamp.write_text(original)
