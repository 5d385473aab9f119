"""Metrics of a walk (``viip walk``), from the log (the simulator's truth) and the
controller's logged decisions.

On top of :func:`viip.analysis.stepping.stepping_metrics`:

* ``step_times_s``: the time each step took, touchdown to touchdown (the first from its
  lift-off); ``max_step_time_s`` their largest;
* ``relift_or_scuff``: a sole off the floor (not pressed: ``series.sole_pressed``) for 5 ms
  or more outside the controller's steps of that leg, or twice within one of them (it
  touched and left again). A landing on its heel is on the floor: hoap1's walk sets a sole
  down with its centre up to 1.06 mm above the floor for ~40 ms while it carries 25-44 N,
  its lowest corner 0.35-0.56 mm into it, which the flatness test of ``series.sole_on``
  (the centre within 1 mm) read as a lift;
* ``end_error_m``: the COG's horizontal distance at the last tick from the planned end
  point (``config["planned_end"]``: the midpoint of the last two footprints, N L along
  the turned path); ``final_com_error_m``: its distance from its reference over the final
  soles (their midpoint at the walk's height) 2 s after the last touchdown.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from . import series as _m
from .estimate import controller_xy_in_truth
from .stepping import final_error, stepping_metrics


def relift_or_scuff(log: Mapping, rows: list | None = None) -> bool:
    """A sole off the floor (``series.sole_pressed``: not pressed or under 1 % of the weight,
    for 5 ms or more) outside the controller's steps of that leg, or twice within one of
    them (it touched down and left again)."""
    if "swing_leg" not in log:
        return False
    t = np.asarray(log["t"], dtype=float)
    leg = np.asarray(log["swing_leg"], dtype=float)
    for k, side in enumerate(("left", "right")):
        stepping = leg == k
        runs = _m.intervals(stepping)
        off = ~_m.sole_pressed(log, k)
        lifts = [a for (a, b), d in zip(_m.intervals(off), _m.interval_durations(off, t))
                 if d >= 0.005 - _m.T_EPS and a > 0]
        count = [0] * len(runs)
        for i in lifts:
            inside = [j for j, (a, b) in enumerate(runs) if a <= i < b]
            if not inside:
                return True
            count[inside[0]] += 1
        if any(c > 1 for c in count):
            return True
    return False


def walk_metrics(log: Mapping, config: Mapping | None = None) -> dict[str, Any]:
    if config is None:
        config = getattr(log, "config", None) or {}
    t = np.asarray(log["t"], dtype=float)
    if t.size == 0:
        raise ValueError("walk_metrics: the log has no ticks")
    out = stepping_metrics(log, config)
    rows = [r for r in out["steps"] if r["touchdown_s"] is not None]
    times, prev = [], None
    for r in rows:
        times.append(r["touchdown_s"] - (r["liftoff_s"] if prev is None else prev))
        prev = r["touchdown_s"]
    out["step_times_s"] = times
    out["max_step_time_s"] = max(times) if times else None
    out["relift_or_scuff"] = relift_or_scuff(log, out["steps"])
    com = np.asarray(log["com"], dtype=float)
    end = config.get("planned_end")  # in the controller's world (the estimator's on a run with one)
    end = controller_xy_in_truth(end[:2], config) if end else None
    out["end_error_m"] = _m.num(np.linalg.norm(com[-1, :2] - end)) if end is not None else None
    t_last = out["last_touchdown_s"] if out["last_touchdown_s"] is not None else float(t[0])
    e, exy, t_read = final_error(log, float(config.get("height") or 0.22), t_last)
    out["final_com_error_m"], out["final_com_xy_error_m"], out["final_error_time_s"] = e, exy, t_read
    out["com_travel_m"] = _m.num(np.linalg.norm(com[-1, :2] - com[0, :2]))
    return out
