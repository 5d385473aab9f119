"""The verdict of a run: per-motion targets, each ``{value, target, ok}``, and ``pass`` /
``fail``; thresholds scaled with the robot. docs/log-format.md has the table.

``status`` says whether the run ran to its end (and why not); the verdict says whether it
did what the motion is meant to do. A run that fell, diverged or was interrupted fails.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

#: shared thresholds (see docs/log-format.md)
APEX_ERROR_M = 0.002           # or 2 % of the jump height, whichever is larger
APEX_ERROR_FRACTION = 0.02
LIFTOFF_SPEED_FRACTION = 0.01  # |v - sqrt(2 g z_H)| / sqrt(2 g z_H)
GRF_FRACTION = 0.15            # filtered peak GRF against the VIIP model (Eq. 12)
SETTLE_S = 1.0
HEIGHT_ERROR_M = 0.001         # the stand's COG height, 2 s after a push (or at the end)
CLEARANCE_FRACTION = 0.025     # of the standing COG height: the step's swing clearance
STEPPED_COG_ERROR_M = 0.002    # a stand that stepped: the COG from its reference over the final soles
SLIP_M = 0.005                 # the farthest a sole may slide while down
LANDING_ERROR_M = 0.010        # where a step landed against the landing point chosen
STEP_TIME_S = 0.6              # a walk's step, touchdown to touchdown
WALK_END_ERROR_M = 0.005       # a walk's COG at the end against its planned end point


def _row(value, target: str, ok) -> dict:
    return {"value": value, "target": target, "ok": bool(ok) if value is not None else False}


def _scale(config: Mapping) -> tuple[float, float]:
    """(scale, standing height) of the run's robot (hoap1's when the config has no profile)."""
    prof = config.get("profile") or {}
    return float(prof.get("scale", 1.0) or 1.0), float(prof.get("standing_height", 0.22) or 0.22)


def jump_targets(m: Mapping, config: Mapping) -> dict:
    rows = _jump_rows(m, config)
    if int(config.get("max_steps") or 0) > 0 and (m.get("steps_taken") or 0) > 0:
        # it stepped after the landing: the soles' lifts are its steps; judged as a stand that stepped
        for k in ("reflight", "foot_lift_after_touchdown", "settle_time_s", "zmp_margin_min_m"):
            rows.pop(k)
        rows.update(stepped_stand_targets(m, config))
    return rows


def _jump_rows(m: Mapping, config: Mapping) -> dict:
    z_H = float(config.get("jump_height") or 0.0)
    tol = max(APEX_ERROR_M, APEX_ERROR_FRACTION * z_H)
    v, v_plan = m.get("liftoff_velocity_mps"), m.get("planned_liftoff_velocity_mps")
    dv = None if v is None or not v_plan else (v - v_plan) / v_plan
    grf, model = m.get("peak_grf_filtered_bw"), m.get("model_peak_grf_bw")
    dg = None if grf is None or not model else grf / model - 1.0
    apex = m.get("apex_error_m")
    settle = m.get("settle_time_s")
    zmp = m.get("zmp_margin_min_m")
    return {
        "apex_error_m": _row(apex, f"|x| <= {tol:.4g}", apex is not None and abs(apex) <= tol),
        "liftoff_velocity_error": _row(dv, f"|x| <= {LIFTOFF_SPEED_FRACTION:g}",
                                       dv is not None and abs(dv) <= LIFTOFF_SPEED_FRACTION),
        "reflight": _row(m.get("reflight"), "false", m.get("reflight") is False),
        "foot_lift_after_touchdown": _row(m.get("foot_lift_after_touchdown"), "false",
                                          m.get("foot_lift_after_touchdown") is False),
        "settle_time_s": _row(settle, f"<= {SETTLE_S:g}", settle is not None and settle <= SETTLE_S),
        "peak_grf_filtered_error": _row(dg, f"|x| <= {GRF_FRACTION:g}", dg is not None and abs(dg) <= GRF_FRACTION),
        "zmp_margin_min_m": _row(zmp, ">= 0 (inside the soles)", zmp is not None and zmp >= 0.0),
    }


def stand_targets(m: Mapping, config: Mapping) -> dict:
    if int(config.get("max_steps") or 0) > 0 and (m.get("steps_taken") or 0) > 0:
        return stepped_stand_targets(m, config)
    pushed = float(config.get("push") or 0.0) > 0.0
    key = "com_height_error_2s_after_push_m" if pushed else "com_height_error_final_m"
    h = m.get(key)
    zmp = m.get("zmp_margin_min_m")
    return {
        key: _row(h, f"<= {HEIGHT_ERROR_M:g}", h is not None and h <= HEIGHT_ERROR_M),
        "foot_lifted": _row(m.get("foot_lifted"), "false", m.get("foot_lifted") is False),
        "zmp_margin_min_m": _row(zmp, ">= 0 (inside the soles)", zmp is not None and zmp >= 0.0),
    }


def step_targets(m: Mapping, config: Mapping) -> dict:
    _, h = _scale(config)
    if config.get("model") == "pointmass":
        h = float(config.get("height") or h)
    clear = CLEARANCE_FRACTION * h
    c = m.get("swing_clearance_m")
    settle = m.get("settle_time_s")
    out = {
        "kick_liftoff": _row(m.get("kick_liftoff"), "true", m.get("kick_liftoff") is True),
        "swing_clearance_m": _row(c, f">= {clear:.4g}", c is not None and c >= clear),
        "reflight": _row(m.get("reflight"), "false", m.get("reflight") is False),
        "support_foot_lifted": _row(m.get("support_foot_lifted"), "false", m.get("support_foot_lifted") is False),
        "settle_time_s": _row(settle, f"<= {SETTLE_S:g}", settle is not None and settle <= SETTLE_S),
    }
    if config.get("model") != "pointmass":
        zmp = m.get("zmp_margin_min_m")
        out["zmp_margin_min_m"] = _row(zmp, ">= 0 (inside the soles)", zmp is not None and zmp >= 0.0)
    return out


def _stepping_rows(m: Mapping, scale: float) -> dict:
    slip, land = m.get("sole_slip_max_m"), m.get("landing_error_max_m")
    return {
        "sole_slip_max_m": _row(slip, f"<= {SLIP_M * scale:.4g}", slip is not None and slip <= SLIP_M * scale),
        "landing_error_max_m": _row(land, f"<= {LANDING_ERROR_M * scale:.4g}",
                                    land is not None and land <= LANDING_ERROR_M * scale),
    }


def stepped_stand_targets(m: Mapping, config: Mapping) -> dict:
    """A stand that took steps: standing again (the COG within 2 mm of its reference over
    the final soles 2 s after the last touchdown), no sole slid more than 5 mm, every step
    landed within 10 mm of the point chosen (lengths scaled with the robot)."""
    s, _ = _scale(config)
    e = m.get("final_com_error_m")
    return {"final_com_error_m": _row(e, f"<= {STEPPED_COG_ERROR_M * s:.4g}",
                                      e is not None and e <= STEPPED_COG_ERROR_M * s), **_stepping_rows(m, s)}


def walk_targets(m: Mapping, config: Mapping) -> dict:
    """A walk: every step taken (N and the closing one), none re-lifted or scuffed, each
    within 0.6 s (times sqrt(s)), the COG at the end within 5 mm (times s) of the planned end
    point, no sole slid, every landing within 10 mm of its chosen point."""
    s, _ = _scale(config)
    n_plan = int(config.get("steps") or 0) + 1
    n, t, e, rel = m.get("steps_taken"), m.get("max_step_time_s"), m.get("end_error_m"), m.get("relift_or_scuff")
    t_max, e_max = STEP_TIME_S * s ** 0.5, WALK_END_ERROR_M * s
    return {
        "steps_taken": _row(n, f">= {n_plan}", n is not None and n >= n_plan),
        "relift_or_scuff": _row(rel, "false", rel is False),
        "max_step_time_s": _row(t, f"<= {t_max:.4g}", t is not None and t <= t_max),
        "end_error_m": _row(e, f"<= {e_max:.4g}", e is not None and e <= e_max),
        **_stepping_rows(m, s),
    }


#: motion -> its targets; a motion another module adds registers its row here
MOTION_TARGETS = {"jump": jump_targets, "stand": stand_targets, "step": step_targets, "walk": walk_targets}


def verdict(motion: str | None, metrics: Mapping, config: Mapping, status: str) -> dict[str, Any]:
    """``{"targets": {...}, "verdict": "pass" | "fail"}`` (empty targets for an unknown motion:
    then the verdict is the status alone)."""
    fn = MOTION_TARGETS.get(motion)
    targets = fn(metrics, config) if fn is not None else {}
    ok = status == "ok" and all(row["ok"] for row in targets.values())
    return {"targets": targets, "verdict": "pass" if ok else "fail"}
