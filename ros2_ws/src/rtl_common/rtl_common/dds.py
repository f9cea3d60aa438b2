"""DDS confinement: keep every rtl process's DDS traffic on loopback.

Call :func:`confine` before ``rclpy`` is imported (every entry point of the project does, through
:func:`rtl_common.ros.init` or explicitly). It sets, unless the user opted out:

* ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``;
* ``FASTRTPS_DEFAULT_PROFILES_FILE`` to the loopback-only profile shipped with this package
  (UDPv4 whitelisted to 127.0.0.1, shared memory, no builtin multicast transports, 4 MiB UDP socket
  buffers, reliable writers' heartbeat every 0.1 s so a dropped sample is repaired in time);
  Fast DDS 2.14 ignores the newer ``FASTDDS_DEFAULT_PROFILES_FILE`` spelling;
* ``RMW_IMPLEMENTATION=rmw_fastrtps_cpp``;
* ``ROS_LOG_DIR`` (rclpy needs it, or ``HOME``, to start) to ``~/.ros/log`` or a temp dir.

Multi-host use is an explicit opt-in, in one of two ways (see docs/distributed.md):

* ``RTL_DDS_INTERFACES=198.18.0.1`` (comma list of this host's addresses DDS may use) and
  ``RTL_DDS_PEERS=198.18.0.2`` (comma list of the other hosts' addresses): :func:`confine` writes a
  Fast DDS profile (:func:`multi_host_profile`) to ``<tmp>/rtl_dds/`` and uses it: UDPv4
  whitelisted to exactly those local addresses, builtin transports off, no multicast locator
  (discovery is unicast: the peers and this host's own addresses are the initial peers), and
  shared memory for the processes of this host unless ``RTL_DDS_SHM=0``. The discovery range
  becomes ``SUBNET``, which Jazzy's rmw_fastrtps leaves to the profile (``LOCALHOST`` would add
  127.0.0.1 as a peer and a catch-all unicast locator to it).
* ``RTL_DDS_PROFILE=/path/to/profile.xml`` replaces the profile with a hand-written one.

``RTL_DDS_RANGE`` overrides the discovery range in both cases.
"""
from __future__ import annotations

import hashlib
import ipaddress
import os
import sys
import tempfile
from pathlib import Path

LOOPBACK_PROFILE = Path(__file__).with_name("fastdds_loopback.xml")
# Participants per host that unicast discovery reaches: Fast DDS pings the ports of participant ids
# 0 .. maxInitialPeersRange-1 on each initial peer (default 4; a robot host runs more nodes than that).
MAX_PARTICIPANTS_PER_HOST = 32


class DDSConfigError(RuntimeError):
    """A bad multi-host opt-in (``RTL_DDS_*``); the message is one line naming the variable."""


def _addresses(var: str, value: str) -> list[str]:
    """The IPv4 unicast addresses of a comma list (``var`` names it in errors), in order, once each."""
    out: list[str] = []
    for item in (part.strip() for part in value.split(",")):
        if not item:
            continue
        try:
            addr = ipaddress.IPv4Address(item)
        except ValueError:
            raise DDSConfigError(f"{var}: '{item}' is not an IPv4 address "
                                 f"(want a comma list such as 198.18.0.1,198.18.0.5)") from None
        if addr.is_multicast or addr.is_unspecified or addr == ipaddress.IPv4Address("255.255.255.255"):
            raise DDSConfigError(f"{var}: '{item}' is not a unicast host address (multicast, 0.0.0.0 and "
                                 f"broadcast would open DDS to every interface)")
        if str(addr) not in out:
            out.append(str(addr))
    return out


def _locators(tag: str, addresses: list[str], indent: str) -> str:
    inner = "".join(f"{indent}  <locator><udpv4><address>{a}</address></udpv4></locator>\n" for a in addresses)
    return f"{indent}<{tag}>\n{inner}{indent}</{tag}>\n"


# Both profiles (the shipped loopback XML holds the same numbers): UDP socket buffers the kernel clamps
# to net.core.[rw]mem_max (the default 208 KiB dropped 20-159 datagrams in a 6 s runtime launch here, some
# never repaired) and a reliable writer's heartbeat period (Fast DDS's 3 s outlasted a 100-deep history in
# lockstep, so a dropped sample was gone; at 0.1 s the reader asks for it again in time).
UDP_BUFFER_BYTES = 4 * 1024 * 1024
HEARTBEAT_PERIOD_NS = 100_000_000


def socket_buffer_note(proc_net_core: str | Path = "/proc/sys/net/core") -> str | None:
    """One line for the user when the kernel caps UDP socket buffers below ``UDP_BUFFER_BYTES``
    (``net.core.rmem_max`` / ``wmem_max``; 208 KiB on most Linux installs), else None. Nothing is
    lost then (the heartbeat repairs drops), but bursts cost resends; the line says how to raise them."""
    low: dict[str, int] = {}
    for name in ("rmem_max", "wmem_max"):
        try:
            value = int((Path(proc_net_core) / name).read_text().split()[0])
        except (OSError, ValueError, IndexError):
            continue  # not Linux, or not readable: nothing to say
        if value < UDP_BUFFER_BYTES:
            low[f"net.core.{name}"] = value
    if not low:
        return None
    now = ", ".join(f"{key}={value}" for key, value in low.items())
    wanted = " ".join(f"{key}={UDP_BUFFER_BYTES}" for key in low)
    return (f"DDS: the kernel caps UDP socket buffers ({now} bytes, the profile asks "
            f"{UDP_BUFFER_BYTES}); dropped samples are resent, but to avoid the drops: sudo sysctl -w {wanted}")


def multi_host_profile(interfaces: list[str], peers: list[str], shm: bool = True) -> str:
    """Fast DDS 2.14 XML: UDPv4 on ``interfaces`` only (plus shared memory if ``shm``), builtin
    transports off, unicast-only discovery with ``peers`` and ``interfaces`` as initial peers."""
    if not interfaces:
        raise DDSConfigError("RTL_DDS_INTERFACES: no address given")
    whitelist = "".join(f"        <address>{a}</address>\n" for a in interfaces)
    shm_descriptor = ("    <transport_descriptor>\n      <transport_id>rtl_shm</transport_id>\n"
                      "      <type>SHM</type>\n    </transport_descriptor>\n") if shm else ""
    shm_use = "        <transport_id>rtl_shm</transport_id>\n" if shm else ""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<!--
  Multi-host Fast DDS profile written by rtl_common.dds from RTL_DDS_INTERFACES={",".join(interfaces)}
  RTL_DDS_PEERS={",".join(peers)} RTL_DDS_SHM={int(shm)}. UDPv4 only on the listed local addresses,
  no builtin transports, no multicast locator: discovery is unicast to the initial peers (the other
  hosts and this host's own addresses, for the processes of this host).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>rtl_udp_multihost</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>{MAX_PARTICIPANTS_PER_HOST}</maxInitialPeersRange>
      <interfaceWhiteList>
{whitelist}      </interfaceWhiteList>
      <sendBufferSize>{UDP_BUFFER_BYTES}</sendBufferSize>
      <receiveBufferSize>{UDP_BUFFER_BYTES}</receiveBufferSize>
    </transport_descriptor>
{shm_descriptor}  </transport_descriptors>
  <participant profile_name="rtl_multihost_participant" is_default_profile="true">
    <rtps>
      <useBuiltinTransports>false</useBuiltinTransports>
      <userTransports>
        <transport_id>rtl_udp_multihost</transport_id>
{shm_use}      </userTransports>
      <builtin>
        <discovery_config>
          <initialAnnouncements>
            <count>20</count>
            <period>
              <sec>0</sec>
              <nanosec>100000000</nanosec>
            </period>
          </initialAnnouncements>
        </discovery_config>
{_locators("metatrafficUnicastLocatorList", interfaces, "        ")}\
{_locators("initialPeersList", peers + [a for a in interfaces if a not in peers], "        ")}\
      </builtin>
{_locators("defaultUnicastLocatorList", interfaces, "      ")}\
    </rtps>
  </participant>
  <data_writer profile_name="rtl_writer" is_default_profile="true">
    <times>
      <heartbeatPeriod>
        <sec>0</sec>
        <nanosec>{HEARTBEAT_PERIOD_NS}</nanosec>
      </heartbeatPeriod>
    </times>
  </data_writer>
</profiles>
"""


def _write_profile(text: str) -> Path:
    """``text`` in ``<tmp>/rtl_dds/``, named by its hash (same options, same file), written atomically."""
    folder = Path(tempfile.gettempdir()) / "rtl_dds"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"fastdds_multihost_{hashlib.sha256(text.encode()).hexdigest()[:16]}.xml"
    if not path.is_file() or path.read_text() != text:
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
    return path


def _profile_and_range(env: "os._Environ[str] | dict[str, str]") -> tuple[str, str]:
    """The profile file and discovery range the opt-in variables in ``env`` ask for."""
    interfaces = env.get("RTL_DDS_INTERFACES", "").strip()
    peers = env.get("RTL_DDS_PEERS", "").strip()
    if interfaces or peers:
        if env.get("RTL_DDS_PROFILE"):
            raise DDSConfigError("RTL_DDS_PROFILE and RTL_DDS_INTERFACES/RTL_DDS_PEERS exclude each other: set one")
        local = _addresses("RTL_DDS_INTERFACES", interfaces)
        if not local:
            raise DDSConfigError("RTL_DDS_PEERS needs RTL_DDS_INTERFACES (this host's addresses DDS may use)")
        shm = env.get("RTL_DDS_SHM", "1").strip()
        if shm not in ("0", "1"):
            raise DDSConfigError(f"RTL_DDS_SHM: '{shm}' must be 0 or 1")
        text = multi_host_profile(local, _addresses("RTL_DDS_PEERS", peers), shm == "1")
        return str(_write_profile(text)), env.get("RTL_DDS_RANGE") or "SUBNET"
    profile = env.get("RTL_DDS_PROFILE") or str(LOOPBACK_PROFILE)
    if not Path(profile).is_file():
        raise RuntimeError(f"RTL_DDS_PROFILE={profile}: no such Fast DDS profile file")
    return profile, env.get("RTL_DDS_RANGE") or "LOCALHOST"


def confine(environ: "os._Environ[str] | dict[str, str] | None" = None) -> dict[str, str]:
    """Set the confinement variables in ``environ`` (default ``os.environ``); return what was set.

    Safe to call many times. Raises RuntimeError if rclpy was imported already in this process
    with a different, unconfined environment, since the DDS participant would then leak. A bad
    multi-host opt-in raises :class:`DDSConfigError`; for this process's own environment (a node
    or tool starting) it prints that one line to stderr and exits with status 2 instead.
    """
    env = os.environ if environ is None else environ
    try:
        profile, discovery_range = _profile_and_range(env)
    except DDSConfigError as err:
        if environ is not None:
            raise
        print(f"rtl: bad DDS setting: {err}", file=sys.stderr, flush=True)
        raise SystemExit(2) from None
    wanted = {
        "ROS_AUTOMATIC_DISCOVERY_RANGE": discovery_range,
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
