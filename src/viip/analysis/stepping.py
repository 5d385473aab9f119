"""Metrics of runs that step (a stand with reactive steps, a walk), from the log.

The steps are found in the simulator's truth: a *swing* is a run of 5 ms or more with a
sole not touching the floor (``contact`` false; a sole that rolls onto an edge still
touches); it ends at the *touchdown*, the first tick it touches again. The
controller's side of each step -- which leg it swung, where it chose to land -- is in its
logged decision (``swing_leg``, ``landing_target``), read at the last tick of the swing.

Per swing (``step_table``): whether it is a step (the controller had decided a step of
that leg within 50 ticks before it left; else a sole that lifted), the leg, lift-off and
touchdown times, the swing time,
the clearance (the sole's highest point above the floor), where the sole landed, the
landing point chosen at the touchdown and their distance. Over the run: the capture
point's peak excursion (its largest distance outside the soles in contact, and from where
the COG started), how far a sole slid while down, the COG's error from its reference over
the final soles (their midpoint at the stand height) a given time after the last touchdown.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..laws.constants import G
from ..laws.support import signed_margin
from . import series as _m
from .estimate import controller_xy_in_truth

#: shortest off-the-floor run counted as a swing (s)
SWING_MIN_S = 0.005
#: the final COG error is read this long after the last touchdown (or the push) (s)
SETTLE_AFTER_S = 2.0


def capture_points(log: Mapping) -> np.ndarray:
    """(N, 2) the true capture point ``p + p'/omega``, omega = sqrt(g / (z_G - z_floor)) (m)."""
    com = np.asarray(log["com"], dtype=float)
    vel = np.asarray(log["com_vel"], dtype=float)
    h = com[:, 2] - np.asarray(log["floor_z"], dtype=float)
    g = float(log["g"]) if "g" in log else G
    with np.errstate(invalid="ignore", divide="ignore"):
        w = np.sqrt(g / np.where(h > 1e-3, h, np.nan))
    return com[:, :2] + vel[:, :2] / w[:, None]


def step_table(log: Mapping, after: float = -np.inf) -> list[dict[str, Any]]:
    """One row per swing (module docstring) that lifts off after ``after`` (s), in time order."""
    t = np.asarray(log["t"], dtype=float)
    n = t.size
    sole = np.asarray(log["sole_pos"], dtype=float)
    floor = np.asarray(log["floor_z"], dtype=float)
    target = np.asarray(log["landing_target"], dtype=float) if "landing_target" in log else None
    if target is not None:  # chosen in the controller's world: the estimator's on a run with one
        target = controller_xy_in_truth(target, getattr(log, "config", None) or {})
    leg = np.asarray(log["swing_leg"], dtype=float) if "swing_leg" in log else None
    rows = []
    pressed = np.asarray(log["contact"], dtype=bool)
    for k, side in enumerate(("left", "right")):
        on = pressed[:, k]
        runs = _m.intervals(~on)
        durs = _m.interval_durations(~on, t)
        for (a, b), d in zip(runs, durs):
            if d < SWING_MIN_S - _m.T_EPS or a == 0 or t[a] <= after:
                continue
            td = int(b) if b < n else None
            z = sole[a:b, k, 2] - floor[a:b]
            # a step when the controller was stepping that leg as it left the floor (else a lift)
            stepped = leg is not None and bool(np.any(leg[max(a - 50, 0):a + 1] == k))
            row = {"leg": side, "step": stepped, "liftoff_s": float(t[a]),
                   "touchdown_s": None if td is None else float(t[td]),
                   "swing_time_s": None if td is None else float(t[td] - t[a]),
                   "clearance_m": _m.nanmax(z), "landed": None, "target": None, "landing_error_m": None}
            if td is not None:
                row["landed"] = sole[td, k, :2].tolist()
                if target is not None:
                    mine = np.isfinite(target[a:td]).all(axis=1)
                    if leg is not None:  # the controller may have started the other leg's step already
                        mine &= leg[a:td] == k
                    tg = target[a:td][mine]
                    if tg.size:
                        row["target"] = tg[-1].tolist()
                        row["landing_error_m"] = float(np.linalg.norm(sole[td, k, :2] - tg[-1]))
            rows.append(row)
    rows.sort(key=lambda r: r["liftoff_s"])
    return rows


def sole_slip(log: Mapping) -> float:
    """The farthest (m) a sole's centre moved horizontally while it stayed down, over every
    stretch of ticks it was down."""
    t = np.asarray(log["t"], dtype=float)
    sole = np.asarray(log["sole_pos"], dtype=float)
    worst = 0.0
    for k in range(2):
        for a, b in _m.intervals(_m.sole_on(log, k)):
            p = sole[a:b, k, :2]
            if p.shape[0] and np.isfinite(p).all():
                worst = max(worst, float(np.max(np.linalg.norm(p - p[0], axis=1))))
    return worst if t.size else 0.0


def capture_excursion(log: Mapping) -> tuple[float | None, float | None]:
    """(the capture point's largest distance from where the COG started, its largest
    distance outside the support polygon of the soles in contact) (m)."""
    xi = capture_points(log)
    com0 = np.asarray(log["com"], dtype=float)[0, :2]
    ok = np.isfinite(xi).all(axis=1)
    if not ok.any():
        return None, None
    from_start = float(np.max(np.linalg.norm(xi[ok] - com0, axis=1)))
    contact = np.asarray(log["contact"], dtype=bool)
    outside = 0.0
    for i in np.flatnonzero(ok & contact.any(axis=1))[::5]:  # every 5 ms is enough for a peak
        poly = _m.support_polygon_at(log, int(i))
        if poly.shape[0] >= 3:
            outside = max(outside, -float(signed_margin(xi[i], poly)))
    return from_start, outside


def final_error(log: Mapping, height: float, t_from: float) -> tuple[float | None, float | None, float | None]:
    """At the first tick ``SETTLE_AFTER_S`` after ``t_from`` (or the last tick): the COG's
    3-D distance from its reference (the midpoint of the soles then, at ``height`` above
    the floor), its horizontal part, and the time it was read at."""
    t = np.asarray(log["t"], dtype=float)
    j = np.flatnonzero(t >= t_from + SETTLE_AFTER_S - _m.T_EPS)
    i = int(j[0]) if j.size else t.size - 1
    com = np.asarray(log["com"], dtype=float)[i]
    mid = np.asarray(log["sole_pos"], dtype=float)[i, :, :2].mean(axis=0)
    dz = com[2] - float(np.asarray(log["floor_z"], dtype=float)[i]) - height
    dxy = float(np.linalg.norm(com[:2] - mid))
    return _m.num(np.hypot(dxy, dz)), _m.num(dxy), float(t[i])


def stepping_metrics(log: Mapping, config: Mapping, after: float = -np.inf) -> dict[str, Any]:
    """The keys every stepping run has: ``steps_taken`` (the swings the controller stepped:
    it had decided a step of that leg when the sole left), ``steps`` (their table),
    ``sole_lifts`` (the other swings: a sole that lifted while standing),
    ``max_swing_time_s``, ``min_clearance_m``, ``landing_error_max_m``,
    ``capture_point_excursion_m``, ``capture_point_outside_max_m``, ``sole_slip_max_m``,
    ``last_touchdown_s``; the swings that lift off after ``after`` (s)."""
    table = step_table(log, after)
    rows = [r for r in table if r["step"]]
    done = [r for r in rows if r["touchdown_s"] is not None]
    err = [r["landing_error_m"] for r in done if r["landing_error_m"] is not None]
    exc, out = capture_excursion(log)
    return {
        "steps_taken": len(rows), "steps": rows, "sole_lifts": len(table) - len(rows),
        "max_swing_time_s": max((r["swing_time_s"] for r in done), default=None),
        "min_clearance_m": min((r["clearance_m"] for r in rows if r["clearance_m"] is not None), default=None),
        "landing_error_max_m": max(err) if err else None,
        "capture_point_excursion_m": exc, "capture_point_outside_max_m": out,
        "sole_slip_max_m": sole_slip(log),
        "last_touchdown_s": max((r["touchdown_s"] for r in done), default=None),
    }
