"""Fault injection on a topic (ROS-free): what a relay does to each message, by its stamp.

A :class:`FaultSpec` says which fault a relay applies, from which sim time and for how long:

* ``none``: pass everything through (a transparent relay);
* ``drop``: publish nothing (a hung or dead producer, a stalled estimator, a dead camera);
* ``nan``: replace the payload's numbers with NaN (acceleration messages only);
* ``scale``: multiply the payload by ``factor``;
* ``constant``: replace every number of the payload by ``value`` (e.g. 50: an action far outside A);
* ``every_n``: pass one message in ``every_n`` (a producer at the wrong rate).

The window is ``start_s <= stamp < start_s + duration_s`` in sim seconds (``duration_s`` 0: until the
end). Decisions depend only on stamps and the message order, so a lockstep run is reproducible.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rtl_common.config import from_dict, spec

KINDS = ("none", "drop", "nan", "scale", "constant", "every_n")
PAYLOAD_KINDS = ("nan", "scale", "constant")          # kinds that rewrite the message (acceleration messages only)


@dataclass
class FaultSpec:
    """One fault on one relay."""

    kind: str = spec("none", choices=KINDS, doc="none | drop | nan | scale | constant | every_n")
    start_s: float = spec(0.0, ge=0.0, doc="sim s: the fault starts at the first message stamped at or after it")
    duration_s: float = spec(0.0, ge=0.0, doc="sim s the fault lasts; 0 = until the end")
    factor: float = spec(5.0, doc="scale: the payload is multiplied by it")
    value: float = spec(50.0, doc="constant: every number of the payload is set to it")
    every_n: int = spec(5, ge=1, le=1000, doc="every_n: one message in every_n passes")

    def active(self, stamp: float) -> bool:
        """True if the fault applies to a message stamped ``stamp`` (sim s)."""
        if self.kind == "none" or stamp < self.start_s - 1e-9:
            return False
        return self.duration_s <= 0.0 or stamp < self.start_s + self.duration_s - 1e-9


def fault_spec(data: dict | None, source: str = "fault") -> FaultSpec:
    """A validated :class:`FaultSpec` from a mapping (unknown keys and bad values: ConfigError)."""
    return from_dict(FaultSpec, data or {}, source)


class FaultSchedule:
    """Applies a :class:`FaultSpec` to a stream of messages; counts what it did."""

    def __init__(self, fault: FaultSpec) -> None:
        self.fault = fault
        self.seen = 0
        self.passed = 0
        self.dropped = 0
        self.altered = 0
        self._in_window = 0

    def decide(self, stamp: float) -> str:
        """``pass``, ``drop`` or ``alter`` for the next message, stamped ``stamp`` (sim s)."""
        self.seen += 1
        f = self.fault
        if not f.active(stamp):
            self.passed += 1
            return "pass"
        self._in_window += 1
        if f.kind == "drop" or (f.kind == "every_n" and (self._in_window - 1) % f.every_n):
            self.dropped += 1
            return "drop"
        if f.kind in PAYLOAD_KINDS:
            self.altered += 1
            return "alter"
        self.passed += 1
        return "pass"

    def alter(self, values: np.ndarray) -> np.ndarray:
        """The payload the fault publishes instead of ``values``."""
        if self.fault.kind in ("nan", "constant"):
            return np.full_like(np.asarray(values, dtype=float), np.nan if self.fault.kind == "nan" else self.fault.value)
        return np.asarray(values, dtype=float) * self.fault.factor
