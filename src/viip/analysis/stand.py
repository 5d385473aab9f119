"""Metrics of a stand run (optionally pushed)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .series import (T_EPS, sole_on, config_value, nanmax, num, off_for_at_least, peak_torque_ratio, support_centre,
                     zmp_margin_min)



#: metric keys of stand_metrics (the push keys only when config["push"] > 0)
STAND_KEYS = (
    "com_height_error_final_m", "com_xy_error_final_m", "zmp_margin_min_m",
    "max_com_horizontal_excursion_m", "foot_lifted", "max_torso_tilt_rad",
    "tau_clip_ticks", "peak_torque_ratio",
)
STAND_PUSH_KEYS = ("recovered_time_after_push_s", "com_error_2s_after_push_m", "com_height_error_2s_after_push_m")


def stand_errors(log: Mapping, config: Mapping) -> tuple[np.ndarray, np.ndarray]:
    """Per-tick standing errors (m): (horizontal, vertical).

    horizontal = |com_xy - final support centre| (centroid of the two sole centres at the
    last tick); vertical = |com_z - floor_z - config["height"]|.
    """
    height = float(config_value(config, "height", "stand"))
    com = np.asarray(log["com"], dtype=float)
    centre_final = support_centre(log)[-1]
    horiz = np.linalg.norm(com[:, :2] - centre_final, axis=1)
    vert = np.abs(com[:, 2] - np.asarray(log["floor_z"], dtype=float) - height)
    return horiz, vert


def stand_metrics(log: Mapping, config: Mapping | None = None, *, tol: float = 1e-3,
                  lift_min_s: float = 0.005) -> dict[str, Any]:
    """Every metric of a stand (optionally pushed) run.

    ``config`` defaults to ``log.config``; it needs ``height`` (CoM height above the floor
    the controller holds, m) and, for a pushed run, ``push`` (> 0) and ``push_time`` (s).
    ``tol`` is the recovery band (1 mm), ``lift_min_s`` the shortest contact loss counted
    as a lifted foot (5 ms). See docs/log-format.md for each key's definition.
    """
    if config is None:
        config = getattr(log, "config", None) or {}
    t = np.asarray(log["t"], dtype=float)
    n = t.shape[0]
    if n == 0:
        raise ValueError("stand_metrics: the log has no ticks")
    com = np.asarray(log["com"], dtype=float)
    contact = np.asarray(log["contact"], dtype=bool)
    horiz, vert = stand_errors(log, config)

    out: dict[str, Any] = {}
    out["com_height_error_final_m"] = num(vert[-1])
    out["com_xy_error_final_m"] = num(horiz[-1])
    out["zmp_margin_min_m"] = num(zmp_margin_min(log, contact.any(axis=1)))
    out["max_com_horizontal_excursion_m"] = nanmax(np.linalg.norm(com[:, :2] - com[0, :2], axis=1))
    out["foot_lifted"] = any(off_for_at_least(sole_on(log, k), t, lift_min_s) for k in range(contact.shape[1]))
    out["max_torso_tilt_rad"] = nanmax(log["torso_tilt"]) if "torso_tilt" in log else None
    out["tau_clip_ticks"] = int(np.sum(log["tau_clipped"])) if "tau_clipped" in log else None
    out["peak_torque_ratio"] = peak_torque_ratio(log)

    push = float(config.get("push", 0.0) or 0.0)
    if push > 0:
        t_push = float(config_value(config, "push_time", "stand"))
        err = np.maximum(horiz, vert)  # NaN propagates (np.maximum) and counts as not recovered
        after = t >= t_push - T_EPS
        bad = after & ~(err < tol)
        rec = None
        if after.any():
            bad_idx = np.flatnonzero(bad)
            if bad_idx.size == 0:
                rec = max(0.0, float(t[np.flatnonzero(after)[0]] - t_push))
            elif bad_idx[-1] < n - 1:
                rec = float(t[bad_idx[-1] + 1] - t_push)
        out["recovered_time_after_push_s"] = rec
        t2 = t_push + 2.0
        # the last tick of a run of whole seconds sits one period before the end (t = 2.999 of 3 s)
        dt = float(np.median(np.diff(t))) if n > 1 else 0.0
        j = np.flatnonzero(t >= t2 - T_EPS)
        if j.size == 0 and n and t[-1] >= t2 - dt - T_EPS:
            j = np.array([n - 1])
        out["com_error_2s_after_push_m"] = num(err[j[0]]) if j.size else None
        out["com_height_error_2s_after_push_m"] = num(vert[j[0]]) if j.size else None
    if int(config.get("max_steps") or 0) > 0:  # a stand that may step: its steps, and standing again after
        from .stepping import final_error, stepping_metrics
        out.update(stepping_metrics(log, config))
        t_from = out["last_touchdown_s"]
        if t_from is None:
            t_from = float(config.get("push_time") or t[0]) if push > 0 else float(t[0])
        e, exy, t_read = final_error(log, float(config_value(config, "height", "stand")), t_from)
        out["final_com_error_m"], out["final_com_xy_error_m"], out["final_error_time_s"] = e, exy, t_read
    return out
