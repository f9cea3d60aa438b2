"""Rate-limited warnings for nodes (ROS-free): a repeating fault is logged, not the log flooded."""
from __future__ import annotations

import time
from typing import Callable

WARN_PERIOD_S = 1.0   # wall s between two warnings of one kind


class WarningThrottle:
    """Passes a message of each kind to ``emit`` at most once per ``period_s`` of wall time.

    Kinds are independent: a flood of one (say, rejected clouds) never hides the first of another
    (a lost IMU). ``clock`` is monotonic wall time in s (injectable for tests).
    """

    def __init__(self, emit: Callable[[str], object], period_s: float = WARN_PERIOD_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        if not period_s >= 0.0:
            raise ValueError(f"period_s must be >= 0, got {period_s}")
        self.emit, self.period_s, self.clock = emit, float(period_s), clock
        self._last: dict[str, float] = {}      # kind -> wall time of its last warning, s
        self.suppressed: dict[str, int] = {}   # kind -> messages held back since its last warning

    def __call__(self, text: str, kind: str = "", now_too: bool = False) -> bool:
        """Emit ``text`` unless a message of ``kind`` went out less than ``period_s`` ago (``now_too``:
        emit it regardless). True if it was emitted."""
        now = self.clock()
        last = self._last.get(kind)
        if not now_too and last is not None and now - last < self.period_s:
            self.suppressed[kind] = self.suppressed.get(kind, 0) + 1
            return False
        self._last[kind] = now
        self.suppressed[kind] = 0
        self.emit(text)
        return True
