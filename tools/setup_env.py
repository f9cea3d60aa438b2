#!/usr/bin/env python3
"""Create and update the project environment `.venv` (what `make setup` runs).

Steps, each skipped when its inputs are unchanged (so a second run is fast and changes nothing):

1. venv         create `.venv` with this Python (3.11 required)
2. packages     pip install the pinned `requirements.txt`
3. cmake-paths  rewrite the `/opt/python/cp311-cp311` include paths baked into the ROS wheels'
                `*__rosidl_generator_pyExport.cmake` files to this venv's Python and numpy
4. interfaces   build `rtl_interfaces` with cmake and install it into the venv prefix
5. project      pip install the project's Python packages (editable)
6. check        import rclpy, the messages, mujoco, torch

Run with `--check` to only report whether anything would change (exit 1 if so).
Stdlib only: it runs before the venv exists. Every failure names the step and what to do.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
VENV = ROOT / ".venv"
PY = VENV / "bin" / "python"
STAMP = VENV / ".rtl-setup.json"
SRC = ROOT / "ros2_ws" / "src"
BUILD = ROOT / "build"
PY_PACKAGES = ("rtl_common", "rtl_sim_bridge", "rtl_sensing", "rtl_navigation", "rtl_locomotion", "rtl_bringup")
BAKED_PY_INCLUDE = "/opt/python/cp311-cp311/include/python3.11"
BAKED_NUMPY_INCLUDE = "/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"


class StepError(RuntimeError):
    def __init__(self, step: str, what: str, hint: str) -> None:
        super().__init__(f"setup step '{step}' failed: {what}\n  what to do: {hint}")


def digest(paths: list[Path]) -> str:
    h = hashlib.sha256()
    for p in sorted(paths):
        h.update(str(p.relative_to(ROOT)).encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def files_under(folder: Path, patterns: tuple[str, ...]) -> list[Path]:
    return [p for pat in patterns for p in folder.rglob(pat) if p.is_file()]


def run(step: str, cmd: list[str], hint: str, log: Path | None = None, **kw) -> str:
    env = kw.pop("env", None) or os.environ.copy()
    env.setdefault("PIP_DISABLE_PIP_VERSION_CHECK", "1")
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, **kw)
    out = proc.stdout + proc.stderr
    if log is not None:
        log.parent.mkdir(parents=True, exist_ok=True)
        log.write_text(out)
    if proc.returncode != 0:
        tail = "\n".join(out.strip().splitlines()[-15:])
        where = f" (full log: {log})" if log else ""
        raise StepError(step, f"`{' '.join(cmd[:4])} ...` exited {proc.returncode}{where}\n{tail}", hint)
    return out


class Setup:
    def __init__(self, check_only: bool) -> None:
        self.check_only = check_only
        self.stamp: dict[str, str] = json.loads(STAMP.read_text()) if STAMP.is_file() else {}
        self.changed: list[str] = []

    def step(self, name: str, key: str, action) -> None:
        """Run ``action`` unless the stamp says ``key`` is already done."""
        t0 = time.monotonic()
        if self.stamp.get(name) == key:
            print(f"[setup] {name:<11} up to date")
            return
        self.changed.append(name)
        if self.check_only:
            print(f"[setup] {name:<11} would run")
            return
        print(f"[setup] {name:<11} running ...", flush=True)
        action()
        self.stamp[name] = key
        STAMP.write_text(json.dumps(self.stamp, indent=1, sort_keys=True) + "\n")
        print(f"[setup] {name:<11} done in {time.monotonic() - t0:.1f} s", flush=True)

    # -- steps -----------------------------------------------------------------------------
    def venv(self) -> None:
        if sys.version_info[:2] != (3, 11):
            raise StepError("venv", f"Python {sys.version.split()[0]} found, 3.11 needed",
                            "run with python3.11 (e.g. `make setup PYTHON=python3.11`)")
        if VENV.exists() and not PY.exists():
            shutil.rmtree(VENV)
        run("venv", [sys.executable, "-m", "venv", str(VENV)],
            "install python3.11-venv (Debian: apt-get install python3.11-venv)")
        run("venv", [str(PY), "-m", "pip", "install", "-q", "--upgrade", "pip", "setuptools", "wheel"],
            "check that PyPI is reachable")

    def packages(self) -> None:
        run("packages", [str(PY), "-m", "pip", "install", "-q", "-r", str(ROOT / "requirements.txt")],
            "check that PyPI is reachable and the pins in requirements.txt exist for Python 3.11",
            log=BUILD / "logs" / "pip-requirements.log")

    def cmake_paths(self) -> None:
        py_inc = run("cmake-paths", [str(PY), "-c", "import sysconfig; print(sysconfig.get_paths()['include'])"],
                     "the venv Python is broken: delete .venv and rerun").strip()
        np_inc = run("cmake-paths", [str(PY), "-c", "import numpy; print(numpy.get_include())"],
                     "numpy is missing: rerun `make setup`").strip()
        for f in (VENV / "share").rglob("*__rosidl_generator_pyExport.cmake"):
            text = f.read_text()
            new = text.replace(BAKED_NUMPY_INCLUDE, np_inc).replace(BAKED_PY_INCLUDE, py_inc)
            if new != text:
                f.write_text(new)

    def interfaces(self) -> None:
        build = BUILD / "rtl_interfaces"
        if build.exists():
            shutil.rmtree(build)
        build.mkdir(parents=True)
        env = os.environ.copy()
        env.update(AMENT_PREFIX_PATH=str(VENV), CMAKE_PREFIX_PATH=str(VENV),
                   PATH=f"{VENV / 'bin'}:{env.get('PATH', '')}")
        hint = "install cmake and a C compiler (apt-get install cmake g++); see build/logs/"
        if not shutil.which("cmake"):
            raise StepError("interfaces", "cmake not found", hint)
        run("interfaces", ["cmake", str(SRC / "rtl_interfaces"), f"-DCMAKE_INSTALL_PREFIX={VENV}",
                           f"-DPython3_EXECUTABLE={PY}", "-DBUILD_TESTING=OFF"],
            hint, log=BUILD / "logs" / "interfaces-cmake.log", cwd=build, env=env)
        run("interfaces", ["cmake", "--build", ".", "-j", str(os.cpu_count() or 2)],
            hint, log=BUILD / "logs" / "interfaces-build.log", cwd=build, env=env)
        run("interfaces", ["cmake", "--install", "."],
            hint, log=BUILD / "logs" / "interfaces-install.log", cwd=build, env=env)

    def project(self) -> None:
        cmd = [str(PY), "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation"]
        for pkg in PY_PACKAGES:
            cmd += ["-e", str(SRC / pkg)]
        run("project", cmd, "a package's setup.py is broken; see build/logs/pip-project.log",
            log=BUILD / "logs" / "pip-project.log")

    def check(self) -> None:
        code = ("from rtl_common.dds import confine; confine(); import rclpy, mujoco, torch, osqp, cvxpy; "
                "from rtl_interfaces.msg import JointCommands; import rtl_sim_bridge, rtl_locomotion; "
                "print('rclpy', 'mujoco', mujoco.__version__, 'torch', torch.__version__)")
        out = run("check", [str(PY), "-c", code], "rerun `make setup`; if it persists delete .venv and rerun",
                  cwd="/")
        print(f"[setup] check       ok: {out.strip()}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="report what would change, change nothing")
    args = parser.parse_args()
    s = Setup(args.check)
    try:
        py_key = f"{sys.version_info[0]}.{sys.version_info[1]}"
        if not PY.exists():
            s.stamp = {}
        s.step("venv", py_key, s.venv)
        s.step("packages", digest([ROOT / "requirements.txt"]), s.packages)
        s.step("cmake-paths", s.stamp.get("packages", ""), s.cmake_paths)
        s.step("interfaces", digest(files_under(SRC / "rtl_interfaces", ("*.msg", "*.srv", "*.txt", "*.xml")))
               + s.stamp.get("packages", ""), s.interfaces)
        s.step("project", digest([SRC / p / f for p in PY_PACKAGES for f in ("setup.py", "package.xml")]),
               s.project)
        if args.check:
            print("[setup] nothing to do" if not s.changed else f"[setup] would run: {', '.join(s.changed)}")
            return 1 if s.changed else 0
        s.check()
    except StepError as err:
        print(f"[setup] ERROR {err}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
