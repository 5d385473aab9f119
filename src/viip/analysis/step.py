"""Step (MVIIP) metrics and plots (Sugihara & Nakamura, Section 5, Fig. 10).

Everything comes from the log (the simulator truth), never from the controller's own
event times: lift-off and touchdown are found in ``contact``, the swing clearance in
``sole_pos``, heights in ``com`` and ``floor_z``. Which foot is K and which is S is read
from ``config["kick_side"]`` / ``config["support_side"]`` (default: S right, K left, the
paper's scenario); ``leg_force``, ``leg_length`` and ``leg_ref_length`` are (N, 2) in the
order (K, S).

``step_events`` gives the event ticks (shared by the metrics, the plots and the
snapshots), ``step_metrics`` every number of metrics.json, ``plot_legs`` the leg
forces and lengths, ``plot_pointmass_snapshots`` the paper's Fig. 10 for the point-mass
model.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import series as _m

#: shortest contact loss counted as a lift-off / re-flight / lifted foot (s)
LIFT_MIN_S = 0.005
#: settling band: |h - final h| (m); "settled" = inside it until the end of the log
SETTLE_TOL_M = 0.5e-3
#: window at the end of the log over which the height spread is taken (s)
SPREAD_WINDOW_S = 0.5

#: the fixed key set of step_metrics (None where not computable)
STEP_KEYS = (
    "kick_liftoff", "liftoff_time_s", "swing_clearance_m", "touchdown_time_s", "swing_time_s",
    "reflight", "support_foot_lifted", "final_com_height_m", "com_height_spread_last_0p5s_m",
    "settle_time_s", "peak_leg_force_bw_K", "peak_leg_force_bw_S", "min_leg_force_bw_S",
    "support_length_drift_m", "com_final_offset_m", "zmp_margin_min_m",
)


def leg_indices(config: Mapping | None) -> tuple[int, int]:
    """[left, right] indices (K, S) of the kicking and supporting foot (default K left)."""
    side = (config or {}).get("support_side", "right")
    if side not in ("right", "left"):
        raise ValueError(f"config support_side: got {side!r}; must be 'right' or 'left'")
    return (0, 1) if side == "right" else (1, 0)


@dataclass(frozen=True)
class StepEvents:
    """Tick indices of a step (None when the event did not happen).

    increment  first tick with t >= config["increment_time"]
    liftoff    first tick at/after the increment where foot K is out of contact, starting
               a run of >= 5 ms without contact
    touchdown  first tick with foot K in contact after that run (None: still in the air)
    settled    first tick at/after touchdown from which on |h - h_last| < 0.5 mm
    """

    increment: int | None
    liftoff: int | None
    touchdown: int | None
    settled: int | None


def _heights(log: Mapping) -> np.ndarray:
    return np.asarray(log["com"], dtype=float)[:, 2] - np.asarray(log["floor_z"], dtype=float)


def step_events(log: Mapping, config: Mapping | None = None) -> StepEvents:
    """The :class:`StepEvents` of a step log."""
    if config is None:
        config = getattr(log, "config", None) or {}
    t = np.asarray(log["t"], dtype=float)
    n = t.size
    iK, _ = leg_indices(config)
    t_inc = float(config.get("increment_time", 0.0))
    idx = np.flatnonzero(t >= t_inc - 1e-9)
    inc = int(idx[0]) if idx.size else None
    lo = td = settled = None
    if inc is not None:
        cK = np.asarray(log["contact"], dtype=bool)[:, iK]
        runs = _m.intervals(~cK[inc:])
        dur = _m.interval_durations(~cK[inc:], t[inc:])
        for (a, b), d in zip(runs, dur):
            if d >= LIFT_MIN_S - 1e-9:
                lo = inc + int(a)
                td = inc + int(b) if inc + int(b) < n else None
                break
    if td is not None:
        h = _heights(log)
        bad = np.flatnonzero(~(np.abs(h[td:] - h[-1]) < SETTLE_TOL_M))
        if bad.size == 0:
            settled = td
        elif td + int(bad[-1]) + 1 < n:
            settled = td + int(bad[-1]) + 1
    return StepEvents(inc, lo, td, settled)


def step_metrics(log: Mapping, config: Mapping | None = None) -> dict[str, Any]:
    """Every metric of a step run (keys ``STEP_KEYS``; see docs/step.md).

    Times are measured from the increment (``config["increment_time"]``), except
    ``settle_time_s`` (from touchdown) and ``swing_time_s`` (touchdown - lift-off).
    Forces in body weights ``m g`` of the log. ``zmp_margin_min_m`` only for a model with
    soles (``config["model"] != "pointmass"``), over the ticks with a sole in contact.
    """
    if config is None:
        config = getattr(log, "config", None) or {}
    t = np.asarray(log["t"], dtype=float)
    if t.size == 0:
        raise ValueError("step_metrics: the log has no ticks")
    iK, iS = leg_indices(config)
    ev = step_events(log, config)
    h = _heights(log)
    contact = np.asarray(log["contact"], dtype=bool)
    w = float(log["mass"]) * float(log["g"])
    out: dict[str, Any] = dict.fromkeys(STEP_KEYS)
    t_inc = float(config.get("increment_time", 0.0))

    out["kick_liftoff"] = ev.liftoff is not None
    if ev.liftoff is not None:
        out["liftoff_time_s"] = float(t[ev.liftoff] - t_inc)
        stop = ev.touchdown if ev.touchdown is not None else t.size
        foot_z = np.asarray(log["sole_pos"], dtype=float)[ev.liftoff:stop, iK, 2]
        out["swing_clearance_m"] = _m.nanmax(foot_z - np.asarray(log["floor_z"], dtype=float)[ev.liftoff:stop])
    if ev.touchdown is not None:
        out["touchdown_time_s"] = float(t[ev.touchdown] - t_inc)
        out["swing_time_s"] = float(t[ev.touchdown] - t[ev.liftoff])
        out["reflight"] = _m.off_for_at_least(_m.sole_on(log, iK)[ev.touchdown:], t[ev.touchdown:], LIFT_MIN_S)
        if ev.settled is not None:
            out["settle_time_s"] = float(t[ev.settled] - t[ev.touchdown])
    out["support_foot_lifted"] = _m.off_for_at_least(_m.sole_on(log, iS), t, LIFT_MIN_S)
    out["final_com_height_m"] = _m.num(h[-1])
    tail = t >= t[-1] - SPREAD_WINDOW_S - 1e-9
    if t[-1] - t[0] >= SPREAD_WINDOW_S - 1e-9 and np.isfinite(h[tail]).all():
        out["com_height_spread_last_0p5s_m"] = float(np.max(h[tail]) - np.min(h[tail]))
    if "leg_force" in log:
        f = np.asarray(log["leg_force"], dtype=float)
        out["peak_leg_force_bw_K"] = _m.nanmax(f[:, 0] / w)
        out["peak_leg_force_bw_S"] = _m.nanmax(f[:, 1] / w)
        fs = f[:, 1] / w
        out["min_leg_force_bw_S"] = float(np.nanmin(fs)) if np.isfinite(fs).any() else None
    if "leg_length" in log:
        lS = np.asarray(log["leg_length"], dtype=float)[:, 1]
        ref = np.asarray(log["leg_ref_length"], dtype=float)[:, 1] if "leg_ref_length" in log else None
        base = ref if ref is not None and np.isfinite(ref).all() else np.full_like(lS, lS[0])
        out["support_length_drift_m"] = _m.nanmax(np.abs(lS - base))
    com = np.asarray(log["com"], dtype=float)
    out["com_final_offset_m"] = _m.num(np.linalg.norm(com[-1, :2] - com[0, :2]))
    if config.get("model", "pointmass") != "pointmass":
        out["zmp_margin_min_m"] = _m.num(_m.zmp_margin_min(log, contact.any(axis=1)))
    return out


def step_snapshot_ticks(log: Mapping, config: Mapping | None = None, n: int = 8) -> list[int]:
    """Up to ``n`` tick indices for the Fig. 10 snapshots: start, increment, mid-kick,
    lift-off, swing apex, touchdown, the landing's deepest point, the end (events that
    did not happen are replaced by evenly spaced ticks)."""
    if config is None:
        config = getattr(log, "config", None) or {}
    t = np.asarray(log["t"], dtype=float)
    N = t.size
    iK, _ = leg_indices(config)
    ev = step_events(log, config)
    picks: list[int] = [0]
    if ev.increment is not None:
        picks.append(ev.increment)
    if ev.liftoff is not None:
        if ev.increment is not None:
            picks.append((ev.increment + ev.liftoff) // 2)
        picks.append(ev.liftoff)
        stop = ev.touchdown if ev.touchdown is not None else N
        z = np.asarray(log["sole_pos"], dtype=float)[ev.liftoff:stop, iK, 2]
        if z.size and np.isfinite(z).any():
            picks.append(ev.liftoff + int(np.nanargmax(z)))
    if ev.touchdown is not None:
        picks.append(ev.touchdown)
        lK = np.asarray(log["leg_length"], dtype=float)[ev.touchdown:, 0]
        if lK.size:
            picks.append(ev.touchdown + int(np.nanargmin(lK)))
    picks.append(N - 1)
    picks = sorted(set(int(i) for i in picks))
    extra = [int(i) for i in np.linspace(0, N - 1, n + 2)[1:-1]]
    for i in extra:
        if len(picks) >= n:
            break
        if i not in picks:
            picks.append(i)
    return sorted(set(picks))[:n] if len(picks) > n else sorted(set(picks))
