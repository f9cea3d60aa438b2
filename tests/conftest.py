"""Test session setup: DDS confined to loopback and a ROS_DOMAIN_ID unique to this run.

The domain id is chosen per test run (from the PID, skipping ids whose discovery ports are busy)
and exported, so every node process a test starts inherits it.
"""
from __future__ import annotations

import os
import socket
import tempfile

from rtl_common.dds import confine


def _free_domain() -> int:
    """A domain id in 1..100 whose Fast DDS metatraffic unicast port (7410 + 250 d) is free."""
    start = os.getpid() % 100
    for i in range(100):
        d = 1 + (start + i) % 100
        port = 7400 + 250 * d + 10
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
        return d
    raise RuntimeError("no free ROS_DOMAIN_ID")


if "RTL_TEST_DOMAIN" not in os.environ:
    os.environ["RTL_TEST_DOMAIN"] = str(_free_domain())
os.environ["ROS_DOMAIN_ID"] = os.environ["RTL_TEST_DOMAIN"]
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="rtl_test_roslog_"))
confine()
