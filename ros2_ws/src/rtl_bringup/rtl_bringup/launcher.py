"""`rtl launch [profile]`: start every node of a profile as its own process, check health, arm.

1. Starts the profile's nodes in order (each `python -m module` in its own process group, DDS
   confined to loopback, log lines prefixed with `[name]`), plus the recorder when ``record``.
2. Health check: every expected topic must be live at its expected rate, measured in sim time
   (so it means the same in realtime and lockstep); on timeout it prints what is missing or slow
   and stops with exit code 3.
3. Arms the robot (`/locomotion/arm`), then runs until ``duration_s`` of sim time, the course is
   done (`/nav/status`), or Ctrl-C / SIGTERM.
   With ``start: paused`` (lockstep) the sim bridge starts paused instead: the launcher waits until
   every health topic has a publisher and every node's readers and writers have matched their peers
   (``~/matched``), and resumes the sim with the leg
   controller armed from tick 0; the health check then runs on the walking graph. Nothing then
   depends on when the nodes came up: with no node deciding on the wall clock (the teacher's inline
   worker without budgets, a frozen student) the same seed gives the same run, tick for tick, as
   long as no lockstep wait runs out: each node logs its own, and at the end the launcher names the
   ticks the bridge advanced without their command (`/sim/status` ``lockstep_timeouts``).
4. Stops: the leg controller first (the bridge then damps the motors), the other nodes in
   reverse start order, the recorder last so the bag is finalised; exit 0. A child that dies on
   its own is reported with its exit code and the launch stops the same way with exit code 1.
"""
from __future__ import annotations

import argparse
import importlib
import importlib.util
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from rtl_common.config import ConfigError, overrides_parameter
from rtl_common.dds import confine, socket_buffer_note

confine()

from rtl_bringup.launch_profile import BRIDGE_MODULE, LEG_CONTROLLER_MODULE  # noqa: E402
from rtl_common.ros_convert import seconds_of  # noqa: E402

EXIT_OK, EXIT_CHILD_DIED, EXIT_CONFIG, EXIT_HEALTH = 0, 1, 2, 3
STOP_TIMEOUT_S = 5.0            # wall s a node gets after SIGINT, then again after SIGTERM, before SIGKILL
RECORDER_STOP_TIMEOUT_S = 15.0  # the recorder's, to write its bag's summary and index


class Monitor:
    """The launcher's own node: /clock, rates of the expected topics, /nav/status, services."""

    def __init__(self, topics: dict[str, float]) -> None:
        import rclpy
        from rosgraph_msgs.msg import Clock

        self.rclpy = rclpy
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("rtl_launch", context=self.ctx)
        self.exe = rclpy.executors.SingleThreadedExecutor(context=self.ctx)
        self.exe.add_node(self.node)
        self.sim_time = 0.0
        self.done = False
        self.expected = topics
        self.arrivals: dict[str, list[float]] = {t: [] for t in topics}
        self._subscribed: set[str] = set()
        self.node.create_subscription(Clock, "/clock", self._on_clock, 10)
        self.lockstep_timeouts = 0      # the bridge's count: ticks advanced without their command
        try:
            from rtl_interfaces.msg import NavStatus, SimStatus

            self.node.create_subscription(NavStatus, "/nav/status", self._on_nav, 10)
            self.node.create_subscription(SimStatus, "/sim/status", self._on_sim_status, 10)
        except ImportError:  # pragma: no cover
            pass

    def _on_clock(self, msg: Any) -> None:
        self.sim_time = seconds_of(msg.clock)
        if "/clock" in self.arrivals:
            self.arrivals["/clock"].append(self.sim_time)

    def _on_sim_status(self, msg: Any) -> None:
        self.lockstep_timeouts = max(self.lockstep_timeouts, int(msg.lockstep_timeouts))

    def _on_nav(self, msg: Any) -> None:
        self.done = self.done or bool(msg.done)

    def subscribe_expected(self) -> None:
        """Raw subscriptions to every expected topic once its type is known from the graph."""
        types = dict(self.node.get_topic_names_and_types())
        for topic in self.expected:
            if topic in self._subscribed or topic == "/clock" or topic not in types:
                continue
            pkg, _, name = types[topic][0].split("/")
            msg_type = getattr(importlib.import_module(f"{pkg}.msg"), name)
            self.node.create_subscription(msg_type, topic, lambda _m, t=topic: self.arrivals[t].append(self.sim_time),
                                          100, raw=True)
            self._subscribed.add(topic)

    def rates(self, window: float) -> dict[str, float]:
        """Messages per sim second over the last ``window`` sim seconds, per expected topic."""
        lo = self.sim_time - window
        return {t: sum(1 for s in a if s > lo) / window for t, a in self.arrivals.items()}

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.exe.spin_once(timeout_sec=min(0.05, max(0.0, end - time.monotonic())))

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 10.0) -> Any:
        client = self.node.create_client(srv_type, name)
        end = time.monotonic() + timeout
        while not client.service_is_ready() and time.monotonic() < end:
            self.spin(0.05)
        if not client.service_is_ready():
            return None
        future = client.call_async(request)
        while not future.done() and time.monotonic() < end:
            self.spin(0.02)
        return future.result() if future.done() else None

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.ctx)


class Launch:
    def __init__(self, profile: Any, profile_path: Path, log: Any = sys.stdout, progress_s: float = 10.0) -> None:
        from rtl_common.processes import NodeProcess

        self.NodeProcess = NodeProcess
        self.profile = profile
        self.profile_path = profile_path
        self.log = log
        self.procs: list[Any] = []
        self.recorder: Any = None
        self.stop_requested = ""
        self.bag_dir: Path | None = None
        self.progress_s = max(0.0, float(progress_s))   # wall s between "sim time" lines (0: none)
        self.lost: list[str] = []        # optional nodes (and the recorder) that exited after arming

    def say(self, text: str) -> None:
        print(f"[launch] {text}", file=self.log, flush=True)

    def start(self) -> None:
        p = self.profile
        stamp = time.strftime("%Y%m%d-%H%M%S")
        for spec in p.nodes:
            params = p.node_params(spec, stamp)
            if spec.module == LEG_CONTROLLER_MODULE and p.arm:
                params.setdefault("armed", p.start == "paused")   # paused: armed for tick 0, the sim waits
            if spec.module == BRIDGE_MODULE and p.start == "paused":
                over = overrides_parameter(str(params.get("overrides", "")), source=f"{spec.name}: 'overrides'")
                params["overrides"] = yaml.safe_dump({**over, "start_paused": True}, default_flow_style=True).strip()
            self.procs.append(self.NodeProcess(spec.name, spec.module, params, log=self.log, remaps=spec.remaps))
            self.say(f"started {spec.name} (pid {self.procs[-1].pid}): python -m {spec.module}")
        if p.record:
            if importlib.util.find_spec("rtl_bringup.recorder_node") is None:
                self.say("recorder not available in this installation: not recording")
                return
            self.bag_dir = Path(p.output_dir) / stamp
            self.recorder = self.NodeProcess("recorder", "rtl_bringup.recorder_node",
                                             {"output": str(self.bag_dir)}, log=self.log)
            self.say(f"started recorder (pid {self.recorder.pid}) -> {self.bag_dir}")

    def dead_child(self, armed: bool = False) -> Any:
        """The first required node that has exited (the recorder counts until the robot is armed)."""
        required = {s.name for s in self.profile.nodes if s.required}
        for proc in self.procs + ([self.recorder] if self.recorder and not armed else []):
            if not proc.alive() and proc.name in required | ({"recorder"} if proc is self.recorder else set()):
                return proc
        return None

    def end_code(self) -> int:
        """Exit code of a run that ended as planned: 1 if the recording was cut short (data lost)."""
        return EXIT_CHILD_DIED if "recorder" in self.lost else EXIT_OK

    def report_lost(self, sim_time: float) -> None:
        """Name, once each, an optional node or the recorder that exited while the robot walks on."""
        required = {s.name for s in self.profile.nodes if s.required}
        for proc in self.procs + ([self.recorder] if self.recorder else []):
            if proc.alive() or proc.name in self.lost or (proc.name in required and proc is not self.recorder):
                continue
            self.lost.append(proc.name)
            if proc is self.recorder:
                self.say(f"recorder exited with code {proc.proc.returncode} at sim time {sim_time:.2f} s: "
                         f"recording stopped; the bag up to then is readable ({self.bag_dir}); the robot runs on")
            else:
                self.say(f"{proc.name} (optional) exited with code {proc.proc.returncode} at sim time "
                         f"{sim_time:.2f} s: the graph runs on without it")

    def health(self, mon: Monitor) -> bool:
        h = self.profile.health
        deadline = time.monotonic() + h.timeout_s
        last_report = 0.0
        while time.monotonic() < deadline:
            mon.subscribe_expected()
            mon.spin(0.2)
            if self.dead_child() or self.stop_requested:
                return False
            if mon.sim_time < h.window_s:
                continue
            rates = mon.rates(h.window_s)
            bad = {t: r for t, r in rates.items() if r < (1 - h.tolerance) * h.topics[t]}
            if not bad:
                self.say("health check passed: " + ", ".join(f"{t} {rates[t]:.0f} Hz" for t in h.topics))
                return True
            if time.monotonic() - last_report > 5.0:
                last_report = time.monotonic()
                self.say("waiting for: " + ", ".join(f"{t} ({r:.1f}/{h.topics[t]:g} Hz)" for t, r in bad.items()))
        rates = mon.rates(h.window_s)
        self.say(f"health check FAILED after {h.timeout_s:g} s (sim time {mon.sim_time:.2f} s):")
        for t, want in h.topics.items():
            got = rates.get(t, 0.0)
            state = "ok" if got >= (1 - h.tolerance) * want else ("MISSING" if got == 0 else "SLOW")
            self.say(f"  {t:<28} {got:7.1f} Hz of sim time (expected {want:g})  {state}")
        return False

    def resume_when_ready(self, mon: Monitor) -> bool:
        """``start: paused``: wait (up to the health timeout) until every health topic has a publisher
        and every node's readers and writers have matched their peers (:mod:`rtl_common.graph_match`),
        then resume the sim. Endpoints still unmatched at the timeout are named, and the sim is resumed
        anyway: the coordinator replaces what does not arrive."""
        from std_srvs.srv import SetBool

        from rtl_common.graph_match import MatchWatcher

        h = self.profile.health
        deadline = time.monotonic() + h.timeout_s
        last_report = time.monotonic()
        missing = list(h.topics)
        while time.monotonic() < deadline:
            mon.spin(0.2)
            if self.dead_child() or self.stop_requested:
                return False
            missing = [t for t in h.topics if mon.node.count_publishers(t) == 0]
            if not missing:
                break
            if time.monotonic() - last_report > 5.0:
                last_report = time.monotonic()
                self.say("sim paused, waiting for publishers of: " + ", ".join(missing))
        else:
            self.say(f"graph not up after {h.timeout_s:g} s (sim paused): no publisher of " + ", ".join(missing))
            return False
        self.say("every health topic has a publisher (sim paused)")
        nodes = len(self.procs) + (1 if self.recorder is not None else 0)
        t0 = time.monotonic()
        unmatched = MatchWatcher(mon.node, mon.spin).wait(nodes, max(1.0, deadline - time.monotonic()))
        if unmatched:
            self.say(f"not every endpoint matched after {time.monotonic() - t0:.1f} s: " + "; ".join(unmatched[:8]))
        else:
            self.say(f"every node matched its topics' peers ({time.monotonic() - t0:.1f} s)")
        t_paused = mon.sim_time                  # 0 unless the bridge ran before (it publishes no clock paused)
        res = mon.call(SetBool, "/sim/pause", SetBool.Request(data=False))
        if res is None or not res.success:
            self.say("could not resume the sim (/sim/pause)")
            return False
        self.say(f"sim resumed at sim time {t_paused:.2f} s"
                 + (", the leg controller armed from tick 0" if self.profile.arm else ""))
        return True

    def stop(self) -> dict[str, int | None]:
        """Leg controller first (motors then damp), the rest in reverse order, recorder last."""
        codes: dict[str, int | None] = {}
        order = sorted(self.procs, key=lambda p: 0 if p.name == "leg_controller" else 1)
        first, rest = order[:1], list(reversed(order[1:]))
        for proc in first + rest:
            codes[proc.name] = proc.stop(timeout=STOP_TIMEOUT_S)
            self._say_if_killed(proc, STOP_TIMEOUT_S)
        if self.recorder is not None:
            codes["recorder"] = self.recorder.stop(timeout=RECORDER_STOP_TIMEOUT_S)
            self._say_if_killed(self.recorder, RECORDER_STOP_TIMEOUT_S)
        return codes

    def _say_if_killed(self, proc: Any, timeout: float) -> None:
        if proc.stopped_by == "SIGKILL":
            self.say(f"{proc.name} did not stop within {timeout:g} s of SIGINT nor {timeout:g} s of SIGTERM: "
                     "killed (SIGKILL)")

    def run(self) -> int:
        from std_srvs.srv import SetBool

        p = self.profile
        self.say(f"profile {self.profile_path}: world '{p.world}' seed {p.seed}, {p.mode}, "
                 f"{len(p.nodes)} nodes, ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID', '0')}")
        note = None if os.environ.get("RTL_DDS_PROFILE") else socket_buffer_note()
        if note:
            self.say(note)
        self.start()
        mon = Monitor(p.health.topics)
        code = EXIT_OK
        try:
            paused = p.start == "paused"
            if (paused and not self.resume_when_ready(mon)) or not self.health(mon):
                dead = self.dead_child()
                if dead is not None:
                    self.say(f"{dead.name} exited with code {dead.proc.returncode} during start-up")
                    code = EXIT_CHILD_DIED
                elif self.stop_requested:
                    code = EXIT_OK
                else:
                    code = EXIT_HEALTH
                return code
            ok = True                               # paused: armed from tick 0 (node parameter)
            if p.arm and not paused:
                res = mon.call(SetBool, "/locomotion/arm", SetBool.Request(data=True))
                ok = res is not None and res.success
            t_armed = 0.0 if paused else mon.sim_time
            if p.arm:
                self.say(f"armed at sim time {t_armed:.2f} s" if ok else "could not arm the leg controller")
            next_report = time.monotonic() + self.progress_s
            while True:
                mon.spin(0.1 if not self.progress_s else min(0.1, self.progress_s))
                if self.progress_s and time.monotonic() >= next_report:
                    next_report = time.monotonic() + self.progress_s
                    self.say(f"sim time {mon.sim_time:.2f} s ({mon.sim_time - t_armed:.1f} s since arming)")
                self.report_lost(mon.sim_time)
                dead = self.dead_child(armed=True)
                if dead is not None:
                    self.say(f"{dead.name} exited with code {dead.proc.returncode}: stopping safely")
                    return EXIT_CHILD_DIED
                if self.stop_requested:
                    self.say(f"{self.stop_requested}: stopping")
                    return self.end_code()
                if p.duration_s and mon.sim_time - t_armed >= p.duration_s:
                    self.say(f"ran {p.duration_s:g} s of sim time: stopping")
                    return self.end_code()
                if p.stop_when_done and mon.done:
                    self.say(f"course done at sim time {mon.sim_time:.2f} s: stopping")
                    return self.end_code()
        finally:
            if p.mode == "lockstep" and mon.lockstep_timeouts:
                self.say(f"lockstep: the bridge advanced {mon.lockstep_timeouts} ticks without their command "
                         "(lockstep_timeout_s ran out): on those ticks the wall clock set the pace"
                         + ("; this paused start was not a repeatable run" if p.start == "paused" else ""))
            mon.close()
            codes = self.stop()
            self.say("stopped: " + ", ".join(f"{n} ({c})" for n, c in codes.items()))
            if self.bag_dir is not None:
                self.say(f"bag: {self.bag_dir}")


def main(argv: list[str] | None = None) -> int:
    from rtl_bringup.launch_profile import load_profile, resolve_profile
    from rtl_bringup.preflight import check_profile

    parser = argparse.ArgumentParser(prog="rtl launch", description="Start the node graph of a launch profile.")
    parser.add_argument("profile", nargs="?", help="profile name (config/profiles) or YAML path; default: default")
    parser.add_argument("--world", help="override the profile's world")
    parser.add_argument("--seed", type=int, help="override the profile's seed")
    parser.add_argument("--mode", choices=("realtime", "lockstep"), help="override the profile's mode")
    parser.add_argument("--duration", type=float, help="sim seconds to run after arming (0: until stopped)")
    parser.add_argument("--start", choices=("running", "paused"),
                        help="override the profile's start (paused: lockstep, armed from tick 0, repeatable)")
    parser.add_argument("--no-record", action="store_true", help="do not start the recorder")
    parser.add_argument("--output-dir", help="where bags go (<dir>/<timestamp>/); default: the profile's")
    parser.add_argument("--progress", type=float, default=10.0, metavar="S",
                        help="print the sim time every S wall seconds while running (0: never; default 10)")
    args = parser.parse_args(argv)
    if not (args.progress >= 0.0):
        parser.error("--progress must be >= 0")
    overrides: dict[str, Any] = {k: v for k, v in (("world", args.world), ("seed", args.seed), ("mode", args.mode),
                                                    ("duration_s", args.duration), ("start", args.start),
                                                    ("output_dir", args.output_dir)) if v is not None}
    if args.no_record:
        overrides["record"] = False
    try:
        path = resolve_profile(args.profile)
        profile = load_profile(str(path), overrides)
        check_profile(profile)                  # every node's configuration, before any node starts
    except ConfigError as err:
        print(f"rtl launch: {err}", file=sys.stderr)
        return EXIT_CONFIG
    launch = Launch(profile, path, progress_s=args.progress)

    def on_signal(signum: int, _frame: Any) -> None:
        launch.stop_requested = signal.Signals(signum).name

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return launch.run()


if __name__ == "__main__":
    raise SystemExit(main())
