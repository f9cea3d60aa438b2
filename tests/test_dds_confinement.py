"""DDS stays on loopback: environment, the sockets a node opens, and a capture off loopback."""
from __future__ import annotations

import os
import socket
import struct
import threading
import time
from pathlib import Path

import pytest

from rtl_common import dds
from ros_graph import nodes, probe

DOMAIN = int(os.environ["ROS_DOMAIN_ID"])
PORT_BASE = 7400 + 250 * DOMAIN  # RTPS well-known ports of this domain: base .. base + 249


def test_confine_sets_loopback_environment() -> None:
    env: dict[str, str] = {"HOME": "/tmp/rtl-home-test", "ROS_LOCALHOST_ONLY": "0"}
    dds.confine(env)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]) == dds.LOOPBACK_PROFILE
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    assert "ROS_LOCALHOST_ONLY" not in env
    assert env["ROS_LOG_DIR"].startswith("/tmp/rtl-home-test")
    profile = dds.LOOPBACK_PROFILE.read_text()
    assert "<useBuiltinTransports>false</useBuiltinTransports>" in profile
    assert "<address>127.0.0.1</address>" in profile


def test_confined_env_rejects_bad_domain() -> None:
    assert dds.confined_env({}, domain_id=7)["ROS_DOMAIN_ID"] == "7"
    with pytest.raises(ValueError, match="ROS_DOMAIN_ID"):
        dds.confined_env({}, domain_id=250)


def test_missing_opt_in_profile_is_an_error() -> None:
    with pytest.raises(RuntimeError, match="no such Fast DDS profile"):
        dds.confine({"RTL_DDS_PROFILE": "/nonexistent/profile.xml"})


def _socket_fds_of(pid: int) -> dict[str, int]:
    """Socket inode -> file descriptor number, for every socket the process holds."""
    fds = {}
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            fds[target[8:-1]] = int(fd.name)
    return fds


def _udp_sockets_of(pid: int) -> list[tuple[str, int, int]]:
    """(local address, port, fd) of every UDP socket the process holds, from /proc."""
    fds = _socket_fds_of(pid)
    out = []
    for line in Path(f"/proc/{pid}/net/udp").read_text().splitlines()[1:]:
        parts = line.split()
        if parts[9] in fds:
            hexaddr, hexport = parts[1].split(":")
            addr = socket.inet_ntoa(struct.pack("<I", int(hexaddr, 16)))
            out.append((addr, int(hexport, 16), fds[parts[9]]))
    return out


def _receive_buffer_of(pid: int, fd: int) -> int:
    """SO_RCVBUF (bytes, as the kernel reports it: twice what was set) of another process's socket,
    through pidfd_getfd (Linux >= 5.6; syscall 438 on every architecture)."""
    import ctypes

    libc = ctypes.CDLL(None, use_errno=True)
    pidfd = os.pidfd_open(pid)
    try:
        mine = libc.syscall(438, pidfd, fd, 0)
        assert mine >= 0, f"pidfd_getfd: {os.strerror(ctypes.get_errno())}"
        with socket.socket(fileno=mine) as sock:
            return sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
    finally:
        os.close(pidfd)


class _Sniffer:
    """Counts UDP/IPv4 packets on every non-loopback interface that touch this domain's RTPS ports
    or the RTPS multicast group (root only: AF_PACKET)."""

    def __init__(self, ports: set[int]) -> None:
        self.ports = ports
        self.packets: list[tuple[str, str, int, str, int]] = []
        self.seen = 0
        self.sock = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.ntohs(0x0003))
        self.sock.settimeout(0.2)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                frame, addr = self.sock.recvfrom(65535)
            except socket.timeout:
                continue
            if addr[0] == "lo" or len(frame) < 42 or frame[12:14] != b"\x08\x00":
                continue
            self.seen += 1
            ip = frame[14:]
            ihl = (ip[0] & 0x0F) * 4
            if ip[9] != 17:  # UDP only
                continue
            src, dst = socket.inet_ntoa(ip[12:16]), socket.inet_ntoa(ip[16:20])
            sport, dport = struct.unpack("!HH", ip[ihl:ihl + 4])
            self.packets.append((addr[0], src, sport, dst, dport))

    def hits(self) -> list[str]:
        return [f"{i} {s}:{sp} -> {d}:{dp}" for i, s, sp, d, dp in self.packets
                if d.startswith("239.255.") or sp in self.ports or dp in self.ports]

    def __enter__(self) -> "_Sniffer":
        self.thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self.thread.join()
        self.sock.close()


def _graph_exchange(seconds: float) -> tuple[int, list[tuple[str, int]], list[int]]:
    """A child node (joint_hold) and this process talk over DDS; return replies, its sockets and the
    receive buffers of its RTPS sockets."""
    from rtl_interfaces.msg import JointCommands
    from sensor_msgs.msg import JointState

    with nodes(("joint_hold", "rtl_locomotion.joint_hold_node", {})) as procs, probe("confinement_probe") as p:
        p.listen("/joint_commands", JointCommands)
        pub = p.create_publisher(JointState, "/joint_states", 10)
        assert p.spin_until(lambda: pub.get_subscription_count() > 0, 20.0, procs), "no discovery"
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            pub.publish(JointState())
            p.spin_for(0.05)
        pid = procs[0].pid
        sockets = _udp_sockets_of(pid)
        buffers = [_receive_buffer_of(pid, fd) for _, port, fd in sockets if PORT_BASE <= port < PORT_BASE + 250]
        return len(p.msgs["/joint_commands"]), [(a, port) for a, port, _ in sockets], buffers


def test_node_sockets_are_loopback_only() -> None:
    replies, sockets, buffers = _graph_exchange(1.0)
    assert replies > 5, "the nodes did not talk"
    # the profile's socket buffers were applied (the kernel clamps them to rmem_max and reports double)
    wanted = min(dds.UDP_BUFFER_BYTES, int(Path("/proc/sys/net/core/rmem_max").read_text()))
    assert buffers and min(buffers) >= 2 * wanted, (buffers, wanted)
    rtps = [(a, port) for a, port in sockets if PORT_BASE <= port < PORT_BASE + 250]
    assert rtps, f"no RTPS socket found for domain {DOMAIN}: {sockets}"
    assert all(a == "127.0.0.1" for a, _ in rtps), f"RTPS ports bound off loopback: {rtps}"
    assert (PORT_BASE, PORT_BASE) not in [(port, port) for _, port in rtps], "multicast discovery port open"


@pytest.mark.skipif(os.geteuid() != 0, reason="packet capture needs root (CI and dev machines run as root)")
def test_no_dds_packet_leaves_loopback() -> None:
    ports = set(range(PORT_BASE, PORT_BASE + 250))
    with _Sniffer(ports) as sniff:
        replies, sockets, _ = _graph_exchange(3.0)
        sniff.ports.update(port for _, port in sockets)
        time.sleep(0.3)
    assert replies > 20
    assert not sniff.hits(), f"DDS traffic off loopback: {sniff.hits()[:5]}"


# ---- multi-host opt-in: RTL_DDS_INTERFACES / RTL_DDS_PEERS ------------------------------------

_NS = {"p": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def _multi_host(extra: dict[str, str] | None = None) -> tuple[dict[str, str], "object"]:
    import xml.etree.ElementTree as ET

    env = {"HOME": "/tmp/rtl-home-test", "RTL_DDS_INTERFACES": "198.18.0.1", "RTL_DDS_PEERS": "198.18.0.2, 198.18.0.6",
           **(extra or {})}
    dds.confine(env)
    return env, ET.parse(env["FASTRTPS_DEFAULT_PROFILES_FILE"]).getroot()


def _addresses_under(root: "object", path: str) -> list[str]:
    return [a.text for a in root.findall(path + "//p:address", _NS)]


def test_multi_host_profile_whitelists_only_the_given_addresses() -> None:
    env, root = _multi_host()
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"   # rmw_fastrtps then leaves discovery to the profile
    assert env["RMW_IMPLEMENTATION"] == "rmw_fastrtps_cpp"
    path = Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"])
    assert path.parent.name == "rtl_dds" and path != dds.LOOPBACK_PROFILE
    udp = [d for d in root.findall(".//p:transport_descriptor", _NS) if d.findtext("p:type", namespaces=_NS) == "UDPv4"]
    assert len(udp) == 1
    assert [a.text for a in udp[0].findall("p:interfaceWhiteList/p:address", _NS)] == ["198.18.0.1"]
    assert int(udp[0].findtext("p:maxInitialPeersRange", namespaces=_NS)) >= 16   # a robot host runs > 4 nodes
    part = root.find("p:participant", _NS)
    assert part.get("is_default_profile") == "true"
    rtps = part.find("p:rtps", _NS)
    assert rtps.findtext("p:useBuiltinTransports", namespaces=_NS) == "false"
    used = [t.text for t in rtps.findall("p:userTransports/p:transport_id", _NS)]
    assert udp[0].findtext("p:transport_id", namespaces=_NS) in used and "rtl_shm" in used
    builtin = rtps.find("p:builtin", _NS)
    # unicast only: a unicast metatraffic locator and no multicast one keeps Fast DDS off 239.255.0.1
    assert builtin.find("p:metatrafficMulticastLocatorList", _NS) is None
    assert _addresses_under(builtin, "p:metatrafficUnicastLocatorList") == ["198.18.0.1"]
    assert _addresses_under(builtin, "p:initialPeersList") == ["198.18.0.2", "198.18.0.6", "198.18.0.1"]
    assert _addresses_under(rtps, "p:defaultUnicastLocatorList") == ["198.18.0.1"]
    text = path.read_text()
    assert "127.0.0.1" not in text and "239.255" not in text


def _delivery_settings(root: "object") -> tuple[int, int, int]:
    """(UDP send buffer, UDP receive buffer, default writer heartbeat ns) of a parsed profile."""
    udp = [d for d in root.findall(".//p:transport_descriptor", _NS) if d.findtext("p:type", namespaces=_NS) == "UDPv4"]
    writer = [w for w in root.findall("p:data_writer", _NS) if w.get("is_default_profile") == "true"]
    assert len(udp) == 1 and len(writer) == 1
    beat = writer[0].find("p:times/p:heartbeatPeriod", _NS)
    return (int(udp[0].findtext("p:sendBufferSize", namespaces=_NS)),
            int(udp[0].findtext("p:receiveBufferSize", namespaces=_NS)),
            int(beat.findtext("p:sec", namespaces=_NS)) * 10**9 + int(beat.findtext("p:nanosec", namespaces=_NS)))


def test_both_profiles_repair_dropped_samples_the_same_way() -> None:
    import xml.etree.ElementTree as ET

    shipped = _delivery_settings(ET.parse(dds.LOOPBACK_PROFILE).getroot())
    _, generated = _multi_host()
    assert shipped == _delivery_settings(generated) == (dds.UDP_BUFFER_BYTES, dds.UDP_BUFFER_BYTES,
                                                         dds.HEARTBEAT_PERIOD_NS)


def test_multi_host_profile_options_and_repeat_calls() -> None:
    env, root = _multi_host({"RTL_DDS_SHM": "0", "RTL_DDS_INTERFACES": "198.18.0.1,198.18.0.5,198.18.0.1"})
    assert [d.findtext("p:type", namespaces=_NS) for d in root.findall(".//p:transport_descriptor", _NS)] == ["UDPv4"]
    assert _addresses_under(root, ".//p:interfaceWhiteList") == ["198.18.0.1", "198.18.0.5"]   # duplicates once
    again, _ = _multi_host({"RTL_DDS_SHM": "0", "RTL_DDS_INTERFACES": "198.18.0.1,198.18.0.5,198.18.0.1"})
    assert again["FASTRTPS_DEFAULT_PROFILES_FILE"] == env["FASTRTPS_DEFAULT_PROFILES_FILE"]   # same options, same file
    other, _ = _multi_host()
    assert other["FASTRTPS_DEFAULT_PROFILES_FILE"] != env["FASTRTPS_DEFAULT_PROFILES_FILE"]
    ranged, _ = _multi_host({"RTL_DDS_RANGE": "LOCALHOST"})
    assert ranged["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    interfaces_only = {"RTL_DDS_INTERFACES": "198.18.0.1"}
    dds.confine(interfaces_only)   # no peers: this host only answers the others' discovery
    assert "198.18.0.1" in Path(interfaces_only["FASTRTPS_DEFAULT_PROFILES_FILE"]).read_text()
    # the child-process helper carries the opt-in too
    opt_in = {"RTL_DDS_INTERFACES": "198.18.0.1", "RTL_DDS_PEERS": "198.18.0.2, 198.18.0.6"}
    child = dds.confined_env(opt_in, domain_id=9)
    assert child["FASTRTPS_DEFAULT_PROFILES_FILE"] == other["FASTRTPS_DEFAULT_PROFILES_FILE"]
    assert child["ROS_DOMAIN_ID"] == "9" and child["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert "FASTRTPS_DEFAULT_PROFILES_FILE" not in opt_in   # the base is copied, not changed


@pytest.mark.parametrize("env,var", [
    ({"RTL_DDS_INTERFACES": "198.18.0.300"}, "RTL_DDS_INTERFACES"),
    ({"RTL_DDS_INTERFACES": "robot.local"}, "RTL_DDS_INTERFACES"),
    ({"RTL_DDS_INTERFACES": "198.18.0.1", "RTL_DDS_PEERS": "198.18.0.2,1.2.3"}, "RTL_DDS_PEERS"),
    ({"RTL_DDS_INTERFACES": "0.0.0.0"}, "RTL_DDS_INTERFACES"),
    ({"RTL_DDS_INTERFACES": "198.18.0.1", "RTL_DDS_PEERS": "239.255.0.1"}, "RTL_DDS_PEERS"),
    ({"RTL_DDS_PEERS": "198.18.0.2"}, "RTL_DDS_INTERFACES"),
    ({"RTL_DDS_INTERFACES": " , "}, "RTL_DDS_INTERFACES"),
    ({"RTL_DDS_INTERFACES": "198.18.0.1", "RTL_DDS_SHM": "yes"}, "RTL_DDS_SHM"),
    ({"RTL_DDS_INTERFACES": "198.18.0.1", "RTL_DDS_PROFILE": str(dds.LOOPBACK_PROFILE)}, "RTL_DDS_PROFILE"),
])
def test_bad_multi_host_setting_is_one_clear_error(env: dict[str, str], var: str) -> None:
    with pytest.raises(dds.DDSConfigError) as info:
        dds.confine(dict(env))
    msg = str(info.value)
    assert var in msg and "\n" not in msg, msg


def test_bad_multi_host_setting_stops_a_process_with_one_line() -> None:
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if not k.startswith("RTL_DDS_")}
    env["RTL_DDS_INTERFACES"] = "198.18.0.999"
    run = subprocess.run([sys.executable, "-c", "from rtl_common.dds import confine; confine(); print('started')"],
                         env=env, capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and "started" not in run.stdout
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "RTL_DDS_INTERFACES" in lines[0] and "198.18.0.999" in lines[0], run.stderr


def test_multi_host_opt_in_after_rclpy_import_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    import rclpy  # noqa: F401  (ros_graph imported it already: the participant would keep the old profile)

    monkeypatch.setenv("RTL_DDS_INTERFACES", "198.18.0.1")
    monkeypatch.setenv("RTL_DDS_PEERS", "198.18.0.2")
    with pytest.raises(RuntimeError, match="before rclpy is imported"):
        dds.confine()
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"   # nothing was changed


def test_default_confinement_ignores_empty_opt_in_variables() -> None:
    env = {"RTL_DDS_INTERFACES": "", "RTL_DDS_PEERS": "  "}
    dds.confine(env)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert Path(env["FASTRTPS_DEFAULT_PROFILES_FILE"]) == dds.LOOPBACK_PROFILE


def test_socket_buffer_note_names_the_low_limits(tmp_path: Path) -> None:
    (tmp_path / "rmem_max").write_text("212992\n")
    (tmp_path / "wmem_max").write_text(f"{dds.UDP_BUFFER_BYTES}\n")
    note = dds.socket_buffer_note(tmp_path)
    assert note is not None and "net.core.rmem_max=212992" in note and "wmem_max" not in note
    assert f"sudo sysctl -w net.core.rmem_max={dds.UDP_BUFFER_BYTES}" in note
    (tmp_path / "rmem_max").write_text(f"{2 * dds.UDP_BUFFER_BYTES}\n")
    assert dds.socket_buffer_note(tmp_path) is None                  # high enough: nothing to say
    assert dds.socket_buffer_note(tmp_path / "missing") is None      # not Linux: nothing to say
