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


def _udp_sockets_of(pid: int) -> list[tuple[str, int]]:
    """(local address, port) of every UDP socket the process holds, from /proc."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = []
    for line in Path(f"/proc/{pid}/net/udp").read_text().splitlines()[1:]:
        parts = line.split()
        if parts[9] in inodes:
            hexaddr, hexport = parts[1].split(":")
            addr = socket.inet_ntoa(struct.pack("<I", int(hexaddr, 16)))
            out.append((addr, int(hexport, 16)))
    return out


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


def _graph_exchange(seconds: float) -> tuple[int, list[tuple[str, int]]]:
    """A child node (joint_hold) and this process talk over DDS; return replies and its sockets."""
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
        sockets = _udp_sockets_of(procs[0].pid)
        return len(p.msgs["/joint_commands"]), sockets


def test_node_sockets_are_loopback_only() -> None:
    replies, sockets = _graph_exchange(1.0)
    assert replies > 5, "the nodes did not talk"
    rtps = [(a, port) for a, port in sockets if PORT_BASE <= port < PORT_BASE + 250]
    assert rtps, f"no RTPS socket found for domain {DOMAIN}: {sockets}"
    assert all(a == "127.0.0.1" for a, _ in rtps), f"RTPS ports bound off loopback: {rtps}"
    assert (PORT_BASE, PORT_BASE) not in [(port, port) for _, port in rtps], "multicast discovery port open"


@pytest.mark.skipif(os.geteuid() != 0, reason="packet capture needs root (CI and dev machines run as root)")
def test_no_dds_packet_leaves_loopback() -> None:
    ports = set(range(PORT_BASE, PORT_BASE + 250))
    with _Sniffer(ports) as sniff:
        replies, sockets = _graph_exchange(3.0)
        sniff.ports.update(port for _, port in sockets)
        time.sleep(0.3)
    assert replies > 20
    assert not sniff.hits(), f"DDS traffic off loopback: {sniff.hits()[:5]}"
