"""DDS confinement: keep every rtl process's DDS traffic on loopback.

Call :func:`confine` before ``rclpy`` is imported (every entry point of the project does, through
:func:`rtl_common.ros.init` or explicitly). It sets, unless the user opted out:

* ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``;
* ``FASTRTPS_DEFAULT_PROFILES_FILE`` to the loopback-only profile shipped with this package
  (UDPv4 whitelisted to 127.0.0.1, shared memory, no builtin multicast transports);
  Fast DDS 2.14 ignores the newer ``FASTDDS_DEFAULT_PROFILES_FILE`` spelling;
* ``RMW_IMPLEMENTATION=rmw_fastrtps_cpp``;
* ``ROS_LOG_DIR`` (rclpy needs it, or ``HOME``, to start) to ``~/.ros/log`` or a temp dir.

Multi-host use is an explicit opt-in: ``RTL_DDS_PROFILE=/path/to/profile.xml`` replaces the
profile (e.g. one whitelisting a dedicated interface) and ``RTL_DDS_RANGE`` the discovery range.
"""
from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

LOOPBACK_PROFILE = Path(__file__).with_name("fastdds_loopback.xml")


def confine(environ: "os._Environ[str] | dict[str, str] | None" = None) -> dict[str, str]:
    """Set the confinement variables in ``environ`` (default ``os.environ``); return what was set.

    Safe to call many times. Raises RuntimeError if rclpy was imported already in this process
    with a different, unconfined environment, since the DDS participant would then leak.
    """
    env = os.environ if environ is None else environ
    profile = env.get("RTL_DDS_PROFILE") or str(LOOPBACK_PROFILE)
    if not Path(profile).is_file():
        raise RuntimeError(f"RTL_DDS_PROFILE={profile}: no such Fast DDS profile file")
    wanted = {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": env.get("RTL_DDS_RANGE") or "LOCALHOST",
        "FASTRTPS_DEFAULT_PROFILES_FILE": profile,
        "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp",
    }
    if environ is None and "rclpy" in sys.modules:
        wrong = {k: v for k, v in wanted.items() if env.get(k) != v}
        if wrong:
            raise RuntimeError("rtl_common.dds.confine() must run before rclpy is imported "
                               f"(unconfined: {', '.join(sorted(wrong))})")
    env.update(wanted)
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above replaces it
    if not env.get("ROS_LOG_DIR"):
        home = env.get("HOME")
        base = Path(home) / ".ros" / "log" if home else Path(tempfile.gettempdir()) / "rtl_ros_log"
        env["ROS_LOG_DIR"] = str(base)
    Path(env["ROS_LOG_DIR"]).mkdir(parents=True, exist_ok=True)
    return {k: env[k] for k in (*wanted, "ROS_LOG_DIR")}


def confined_env(base: dict[str, str] | None = None, domain_id: int | None = None) -> dict[str, str]:
    """A copy of ``base`` (default: this process's environment) confined, for child processes."""
    env = dict(os.environ if base is None else base)
    confine(env)
    if domain_id is not None:
        if not 0 <= domain_id <= 101:
            raise ValueError(f"ROS_DOMAIN_ID must be in 0..101 (got {domain_id})")
        env["ROS_DOMAIN_ID"] = str(domain_id)
    return env
