"""`rtl teacher mismatch DIR`: how far the walking robot is from the teacher's model (ROS-free).

The certificate holds for the model ``A(s(k)), B``: per tick, each velocity error changes by ``T a``
(the action's own component) and by nothing else. This reads the per-tick traces of
``rtl teacher stress --trace DIR`` and fits, per channel, the realised change per tick

    (x(k+1) - x(k)) / T  =  b a(k) + c x(k) + k_p p(k) + const

with x the channel's rate error as the teacher sees it (the estimate; roll rate ``e_wx``, pitch rate ``e_wy``, vertical speed ``e_vz``,
forward and lateral speed ``e_vx``, ``e_vy``) and p its angle or height error (roll, pitch, h; none
for vx, vy). The model says ``b = 1, c = 0, k_p = 0``; R^2 says how much of the change the fitted
line explains at all (the rest is the gait: contact switching, swing legs). Least squares over the
ticks of every trace, by who acted: on the scripted student's ticks the action does not depend on
the state (a random student's is exogenous), so those fits are the clean ones; on the teacher's ticks
the action is state feedback and the fit can confound the two: a row is marked when the action is
explained by the channel's own state to R^2 > 0.9.

A lag scan on the student's ticks: the correlation of the change over tick k with ``a(k - d)`` for
``d = 0 .. max_lag`` ticks. A legs' delay of d ticks would peak at d; an immediate response peaks at 0.

The first ``skip_s`` of each trace (the stand-up transient) and its last ``tail_ticks`` ticks (a
fall's last ticks, where nothing walks any more) are left out. The velocity errors are against the
reference, so a changing reference (the start-up ramp, turns) shows in ``const`` and the residual.
"""
from __future__ import annotations

import argparse
import csv
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

# channel label -> (rate column, angle column or None, action column)
CHANNELS: dict[str, tuple[str, str | None, str]] = {
    "roll rate": ("e_wx", "e_roll", "a_wx"),
    "pitch rate": ("e_wy", "e_pitch", "a_wy"),
    "vertical speed": ("e_vz", "e_h", "a_vz"),
    "forward speed": ("e_vx", None, "a_vx"),
    "lateral speed": ("e_vy", None, "a_vy"),
}
SOURCES = ("student", "teacher")
CONFOUNDED_R2 = 0.9     # an action this well explained by the state leaves the fit's split of b, c, k unreliable


@dataclass
class ChannelFit:
    """One channel's fit over the ticks of one source (see the module docstring)."""

    channel: str
    source: str
    b: float            # per unit of action (model: 1)
    c: float            # 1/s, on the rate itself (model: 0; > 0 is negative damping)
    k: float            # 1/s^2 on the angle (or 1/s^2 on h; model: 0); nan without an angle
    const: float        # units of the rate per s
    r2: float
    n: int
    action_r2: float = 0.0   # R^2 of the action on the state columns: near 1, b, c, k cannot be told apart
                             # (nan with a constant action: then b is nan, and c, k, const are fitted alone)

    @property
    def confounded(self) -> bool:
        return self.action_r2 > CONFOUNDED_R2


def load_trace(path: str | Path) -> dict[str, np.ndarray]:
    """One trace CSV of ``rtl teacher stress --trace`` as columns (numbers as float, ``source`` as str)."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ValueError(f"{path}: no ticks")
    need = {"t", "source"} | {c for spec in CHANNELS.values() for c in spec if c}
    missing = sorted(need - set(rows[0]))
    if missing:
        raise ValueError(f"{path}: not a stress trace (no column {', '.join(missing)})")
    out: dict[str, np.ndarray] = {"source": np.array([r["source"] for r in rows])}
    for name in need - {"source"}:
        out[name] = np.array([float(r[name]) for r in rows])
    return out


def _pairs(trace: dict[str, np.ndarray], skip_s: float, tail_ticks: int) -> np.ndarray:
    """Indices k whose change to k + 1 is used."""
    n = len(trace["t"])
    k = np.arange(max(n - 1 - tail_ticks, 0))
    return k[trace["t"][k] >= skip_s]


def fit_channel(traces: list[dict[str, np.ndarray]], channel: str, source: str, period: float = 0.02,
                skip_s: float = 1.0, tail_ticks: int = 25) -> ChannelFit | None:
    """Least-squares fit of one channel over ``source``'s ticks; None with fewer than 10 ticks."""
    rate, angle, action = CHANNELS[channel]
    rows, ys = [], []
    for tr in traces:
        k = _pairs(tr, skip_s, tail_ticks)
        k = k[tr["source"][k] == source]
        cols = [tr[action][k], tr[rate][k]] + ([tr[angle][k]] if angle else []) + [np.ones(len(k))]
        rows.append(np.column_stack(cols))
        ys.append((tr[rate][k + 1] - tr[rate][k]) / period)
    x = np.vstack(rows) if rows else np.zeros((0, 4))
    y = np.concatenate(ys) if ys else np.zeros(0)
    if len(y) < 10:
        return None
    if np.ptp(x[:, 0]) <= 1e-9 * max(1.0, float(np.abs(x[:, 0]).max())):   # a constant action: no b to fit
        coef, *_ = np.linalg.lstsq(x[:, 1:], y, rcond=None)
        coef = np.r_[np.nan, coef]
        resid, action_r2 = y - x[:, 1:] @ coef[1:], float("nan")
    else:
        coef, *_ = np.linalg.lstsq(x, y, rcond=None)
        resid = y - x @ coef
        state = x[:, 1:]
        action_r2 = _r2(x[:, 0], x[:, 0] - state @ np.linalg.lstsq(state, x[:, 0], rcond=None)[0])
    k_ang = float(coef[2]) if angle else float("nan")
    return ChannelFit(channel, source, float(coef[0]), float(coef[1]), k_ang, float(coef[-1]), _r2(y, resid), len(y),
                      action_r2)


def _r2(y: np.ndarray, resid: np.ndarray) -> float:
    spread = float(np.sum((y - y.mean()) ** 2))
    return 1.0 - float(resid @ resid) / spread if spread > 0 else float("nan")


def lag_scan(traces: list[dict[str, np.ndarray]], channel: str, source: str = "student", max_lag: int = 4,
             period: float = 0.02, skip_s: float = 1.0, tail_ticks: int = 25) -> list[float]:
    """Correlation of the change over tick k with the action at k - d, d = 0 .. max_lag (nan if too few)."""
    rate, _, action = CHANNELS[channel]
    out = []
    for d in range(max_lag + 1):
        xs, ys = [], []
        for tr in traces:
            k = _pairs(tr, skip_s, tail_ticks)
            k = k[(k >= d) & (tr["source"][k] == source)]
            xs.append(tr[action][k - d])
            ys.append((tr[rate][k + 1] - tr[rate][k]) / period)
        x, y = np.concatenate(xs), np.concatenate(ys)
        ok = len(x) >= 10 and np.std(x) > 0 and np.std(y) > 0
        out.append(float(np.corrcoef(x, y)[0, 1]) if ok else float("nan"))
    return out


def report(traces: list[dict[str, np.ndarray]], period: float = 0.02, skip_s: float = 1.0,
           tail_ticks: int = 25, max_lag: int = 4) -> list[str]:
    """The table ``rtl teacher mismatch`` prints."""
    lines = [f"{'channel':>15} {'source':>8}  {'b':>6} {'c (1/s)':>8} {'k (1/s2)':>9} {'const':>7} {'R2':>5} "
             f"{'ticks':>6}   lag scan on the student's ticks, d = 0..{max_lag}",
             f"{'teacher model':>15} {'':>8}  {1.0:6.2f} {0.0:8.2f} {0.0:9.1f} {0.0:7.2f}"]
    for channel in CHANNELS:
        for source in SOURCES:
            f = fit_channel(traces, channel, source, period, skip_s, tail_ticks)
            if f is None:
                lines.append(f"{channel:>15} {source:>8}  (fewer than 10 ticks)")
                continue
            k = "" if np.isnan(f.k) else f"{f.k:9.1f}"
            b = "   nan" if np.isnan(f.b) else f"{f.b:6.2f}"
            row = f"{channel:>15} {source:>8}  {b} {f.c:8.2f} {k:>9} {f.const:7.2f} {f.r2:5.2f} {f.n:6d}"
            if source == "student":
                scan = lag_scan(traces, channel, "student", max_lag, period, skip_s, tail_ticks)
                row += "   " + " ".join("  nan" if np.isnan(r) else f"{r:+.2f}" for r in scan)
            if np.isnan(f.b):
                row += "   * the action is constant here: no b"
            elif f.confounded:
                row += f"   * the action is state feedback here (R2 {f.action_r2:.2f} on x, p): b, c, k confounded"
            lines.append(row)
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="rtl teacher mismatch", description=__doc__.split("\n\n")[0])
    ap.add_argument("trace_dir", help="a directory of `rtl teacher stress --trace` CSVs (or one CSV)")
    ap.add_argument("--skip-s", type=float, default=1.0, help="leave out each trace's first seconds (default 1)")
    ap.add_argument("--tail-ticks", type=int, default=25, help="leave out each trace's last ticks (default 25)")
    ap.add_argument("--max-lag", type=int, default=4, help="lag scan up to this many ticks (default 4)")
    ap.add_argument("--period", type=float, default=0.02, help="the control period, s (default 0.02)")
    a = ap.parse_args(argv)
    path = Path(a.trace_dir)
    files = sorted(path.glob("*.csv")) if path.is_dir() else [path]
    try:
        if not files or not path.exists():
            raise ValueError(f"no trace CSVs at {path} (write them with `rtl teacher stress --trace {path}`)")
        if a.period <= 0 or a.max_lag < 0 or a.tail_ticks < 0:
            raise ValueError("--period must be > 0, --max-lag and --tail-ticks >= 0")
        traces = [load_trace(f) for f in files]
    except (ValueError, OSError) as err:
        print(f"rtl teacher mismatch: {err}", file=sys.stderr)
        return 2
    print(f"rtl teacher mismatch: {len(traces)} traces from {path}, "
          f"{sum(len(t['t']) for t in traces)} ticks; change per tick = b a + c x + k p + const")
    for line in report(traces, a.period, a.skip_s, a.tail_ticks, a.max_lag):
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
