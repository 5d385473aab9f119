"""Jump metrics and the jump GRF plot (Sugihara & Nakamura, Sections 2.2 and 4).

Everything is computed from the log, i.e. from the simulator truth: the events of the
jump (lift-off, flight, touchdown, maximum compression, settling) are found in the
logged ``contact``, ``com``, ``com_vel``, ``floor_z`` and ``phase`` fields, not taken
from the controller. Phases are looked up by name in ``phase_names`` (``stoop``,
``liftoff``, ``aerial``, ``landing``, ``stand``), never by id.

Heights are of the COG above the floor under the robot, ``h = com_z - floor_z``. The
floor may move while the robot is in the air (a ground offset at the apex): flight
heights are taken above the take-off floor, landing heights above the touchdown floor.

``jump_events`` gives the event ticks (shared with the plot and ``viip.analysis.snapshots``),
``jump_metrics`` every number of metrics.json, ``plot_jump_grf`` the vertical-force figure.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import series as _m

#: the phases of a jump log, by name
PHASES = ("stoop", "liftoff", "aerial", "landing", "stand")
#: phases in which the robot is meant to stand on the floor (the ZMP margin is taken there)
CONTACT_PHASES = ("stoop", "liftoff", "landing", "stand")

#: shortest contact loss counted as a flight / re-flight / lifted foot (s)
LIFT_MIN_S = 0.005
#: moving-average window of the filtered GRF (s)
GRF_WINDOW_S = 0.02
#: settling band: |h - landing_height| and |com_vel_z|
SETTLE_TOL_M = 2e-3
SETTLE_TOL_MPS = 0.02

#: the fixed key set of jump_metrics (None where not computable)
JUMP_KEYS = (
    "took_off",
    "planned_apex_m", "apex_m", "apex_error_m",
    "liftoff_velocity_mps", "planned_liftoff_velocity_mps",
    "flight_time_s", "touchdown_velocity_mps", "touchdown_sole_lag_s",
    "min_com_after_touchdown_m", "landing_depth_error_m",
    "peak_grf_bw", "peak_grf_filtered_bw", "model_peak_grf_bw",
    "liftoff_peak_grf_filtered_bw", "model_liftoff_grf_bw",
    "reflight", "foot_lift_after_touchdown", "settle_time_s",
    "zmp_margin_min_m", "zmp_margin_min_raw_m", "zmp_margin_min_measured_m", "com_horizontal_drift_m",
    "peak_torque_ratio", "peak_torque_joint", "peak_speed_ratio", "peak_speed_joint",
    "limits_used", "tau_clip_ticks",
    "final_com_height_m", "ground_offset_m",
)


# ---------------------------------------------------------------------------------------
# events
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class JumpEvents:
    """Tick indices of the jump's events (None when the event did not happen).

    stoop_start   first tick of the ``stoop`` phase (0 if there is none)
    stoop_bottom  lowest h before the first ``aerial`` tick (or before the end)
    aerial        first tick of the ``aerial`` phase: the commanded lift-off
    flight        [start, stop) of the flight: the first run of ticks with no sole in
                  contact that lasts >= 5 ms and ends after the ``aerial`` switch
                  (stop is None if the robot is still in the air at the end of the log)
    apex          highest h (above the take-off floor) in the first run of ``aerial``
    touchdown     first tick with a sole in contact after the flight (= flight stop)
    max_compression  lowest h at or after the touchdown
    settled       first tick from which on |h - landing_height| < 2 mm and
                  |com_vel_z| < 0.02 m/s until the end (needs landing_height)
    """

    stoop_start: int | None
    stoop_bottom: int | None
    aerial: int | None
    flight: tuple[int, int | None] | None
    apex: int | None
    touchdown: int | None
    max_compression: int | None
    settled: int | None

    def as_dict(self) -> dict[str, int | None]:
        """Event name -> tick (the single-tick events only)."""
        return {k: getattr(self, k) for k in ("stoop_start", "stoop_bottom", "aerial", "apex", "touchdown",
                                              "max_compression", "settled")}


def phase_mask(log: Mapping, names) -> np.ndarray:
    """Ticks whose phase name is one of ``names``."""
    ph = np.asarray(log["phase"])
    all_names = [str(s) for s in np.atleast_1d(np.asarray(log["phase_names"]))] if "phase_names" in log else []
    ids = [k for k, s in enumerate(all_names) if s in set(names)]
    return np.isin(ph, ids) if ids else np.zeros(ph.shape, dtype=bool)


def _first(mask) -> int | None:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if idx.size else None


def _argmax(x) -> int | None:
    x = np.asarray(x, dtype=float)
    if x.size == 0 or not np.isfinite(x).any():
        return None
    return int(np.argmax(np.where(np.isfinite(x), x, -np.inf)))


def _argmin(x) -> int | None:
    x = np.asarray(x, dtype=float)
    if x.size == 0 or not np.isfinite(x).any():
        return None
    return int(np.argmin(np.where(np.isfinite(x), x, np.inf)))


def _settle_index(h, vz, start: int, target: float) -> int | None:
    """First tick >= start from which on |h - target| < 2 mm and |vz| < 0.02 until the end."""
    n = h.shape[0]
    if start >= n:
        return None
    ok = (np.abs(h[start:] - target) < SETTLE_TOL_M) & (np.abs(vz[start:]) < SETTLE_TOL_MPS)  # NaN -> not ok
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        return start
    if bad[-1] == n - 1 - start:
        return None
    return start + int(bad[-1]) + 1


def jump_events(log: Mapping, config: Mapping | None = None) -> JumpEvents:
    """The jump's event ticks (see ``JumpEvents``); ``settled`` needs config["landing_height"]."""
    if config is None:
        config = getattr(log, "config", None) or {}
    t = np.asarray(log["t"], dtype=float)
    n = t.size
    com = np.asarray(log["com"], dtype=float)
    floor = np.asarray(log["floor_z"], dtype=float)
    vz = np.asarray(log["com_vel"], dtype=float)[:, 2]
    contact = np.asarray(log["contact"], dtype=bool)
    h = com[:, 2] - floor
    if n == 0:
        return JumpEvents(None, None, None, None, None, None, None, None)

    stoop = phase_mask(log, ("stoop",))
    stoop_start = _first(stoop)
    if stoop_start is None:
        stoop_start = 0
    aerial_mask = phase_mask(log, ("aerial",))
    i_air = _first(aerial_mask)
    end_pre = i_air if i_air is not None else n
    stoop_bottom = _argmin(h[stoop_start:end_pre]) if end_pre > stoop_start else None
    if stoop_bottom is not None:
        stoop_bottom += stoop_start

    flight = apex = i_td = i_min = settled = None
    if i_air is not None:
        # apex: first run of the aerial phase, above the take-off floor
        runs = _m.intervals(aerial_mask)
        a, b = int(runs[0, 0]), int(runs[0, 1])
        k = _argmax(com[a:b, 2] - floor[i_air])
        apex = None if k is None else a + k
        # flight: first >= 5 ms no-contact run ending after the aerial switch
        airborne = ~contact.any(axis=1)
        t_ext = np.append(t, t[-1] + (float(np.median(np.diff(t))) if n > 1 else 0.0))
        for s0, s1 in _m.intervals(airborne):
            s0, s1 = int(s0), int(s1)
            if s1 <= i_air:
                continue
            if t_ext[s1] - t_ext[s0] < LIFT_MIN_S - _m.T_EPS:
                continue
            flight = (s0, s1 if s1 < n else None)
            break
        if flight is not None and flight[1] is not None:
            i_td = flight[1]
            k = _argmin(com[i_td:, 2] - floor[i_td])
            i_min = None if k is None else i_td + k
            if "landing_height" in config and config["landing_height"] is not None:
                settled = _settle_index(h, vz, i_td, float(config["landing_height"]))
    return JumpEvents(stoop_start, stoop_bottom, i_air, flight, apex, i_td, i_min, settled)


# ---------------------------------------------------------------------------------------
# metrics
# ---------------------------------------------------------------------------------------


def weight(log: Mapping) -> tuple[float, float]:
    m = float(log["mass"])
    g = abs(float(log["g"]))
    if not (m > 0 and g > 0 and math.isfinite(m) and math.isfinite(g)):
        raise ValueError(f"jump_metrics: mass {m} kg and g {g} m/s^2 must be finite and > 0")
    return m, g


def _dt(t: np.ndarray) -> float:
    return float(np.median(np.diff(t))) if t.size > 1 else float("nan")


def filtered_fz(log: Mapping) -> np.ndarray:
    t = np.asarray(log["t"], dtype=float)
    fz = np.asarray(log["grf"], dtype=float)[:, 2]
    dt = _dt(t)
    if not (dt > 0):
        return fz.copy()
    return _m.moving_average(fz, GRF_WINDOW_S, dt)


def _sole_lifted_after(contact_k: np.ndarray, t: np.ndarray, start: int) -> bool:
    """The sole, once it touched at or after ``start``, is off for >= 5 ms (a sole that
    never touches after ``start`` counts as lifted if the rest of the log lasts >= 5 ms)."""
    c = contact_k[start:]
    tt = t[start:]
    j = _first(c)
    if j is None:
        return _m.off_for_at_least(c, tt, LIFT_MIN_S) if c.size else False
    return _m.off_for_at_least(c[j:], tt[j:], LIFT_MIN_S)


def jump_metrics(log: Mapping, config: Mapping | None = None) -> dict[str, Any]:
    """Every metric of a jump run, from the simulator truth in the log.

    ``config`` defaults to ``log.config``; it needs ``liftoff_height`` (z_lo),
    ``stoop_depth`` (z_d), ``jump_height`` (z_H), ``landing_depth`` and
    ``landing_height`` (m); ``ground_offset`` (m) is optional (default 0). The log needs
    ``mass`` and ``g``. Returns the keys of ``JUMP_KEYS``; a metric that cannot be
    computed (the robot never took off, never landed, never settled, absent optional
    field) is None. See docs/log-format.md for each key's definition.
    """
    if config is None:
        config = getattr(log, "config", None) or {}
    z_lo = float(_m.config_value(config, "liftoff_height", "jump"))
    z_d = float(_m.config_value(config, "stoop_depth", "jump"))
    z_H = float(_m.config_value(config, "jump_height", "jump"))
    depth = float(_m.config_value(config, "landing_depth", "jump"))
    landing_height = float(_m.config_value(config, "landing_height", "jump"))
    offset = float(config.get("ground_offset", 0.0) or 0.0)
    t = np.asarray(log["t"], dtype=float)
    n = t.size
    if n == 0:
        raise ValueError("jump_metrics: the log has no ticks")
    m, g = weight(log)
    mg = m * g
    com = np.asarray(log["com"], dtype=float)
    vz = np.asarray(log["com_vel"], dtype=float)[:, 2]
    floor = np.asarray(log["floor_z"], dtype=float)
    contact = np.asarray(log["contact"], dtype=bool)
    fz = np.asarray(log["grf"], dtype=float)[:, 2]
    fz_f = filtered_fz(log)
    cfg = dict(config)
    cfg["landing_height"] = landing_height
    ev = jump_events(log, cfg)

    out: dict[str, Any] = dict.fromkeys(JUMP_KEYS)
    out["took_off"] = ev.flight is not None
    out["planned_apex_m"] = z_lo + z_H
    out["planned_liftoff_velocity_mps"] = math.sqrt(2.0 * g * max(z_H, 0.0))
    out["model_liftoff_grf_bw"] = 1.0 + 2.0 * z_H / z_d if z_d > 0 else None
    out["ground_offset_m"] = offset

    if ev.aerial is not None:
        out["liftoff_velocity_mps"] = _m.num(vz[ev.aerial])
        if ev.apex is not None:
            out["apex_m"] = _m.num(com[ev.apex, 2] - floor[ev.aerial])
            if out["apex_m"] is not None:
                out["apex_error_m"] = out["apex_m"] - out["planned_apex_m"]

    liftoff = phase_mask(log, ("liftoff",))
    if liftoff.any():
        out["liftoff_peak_grf_filtered_bw"] = _m.nanmax(fz_f[liftoff] / mg)

    if ev.touchdown is not None:
        i = ev.touchdown
        a = ev.flight[0]
        out["flight_time_s"] = float(t[i] - t[a])
        v_td = _m.num(vz[i])
        out["touchdown_velocity_mps"] = v_td
        first = [_first(contact[i:, k]) for k in range(contact.shape[1])]
        if all(f is not None for f in first):
            out["touchdown_sole_lag_s"] = float(t[i + max(first)] - t[i + min(first)])
        h_td = com[i, 2] - floor[i]
        h_min = None if ev.max_compression is None else _m.num(com[ev.max_compression, 2] - floor[i])
        out["min_com_after_touchdown_m"] = h_min
        if h_min is not None and np.isfinite(h_td):
            out["landing_depth_error_m"] = float((h_td - h_min) - depth)
        out["peak_grf_bw"] = _m.nanmax(fz[i:] / mg)
        out["peak_grf_filtered_bw"] = _m.nanmax(fz_f[i:] / mg)
        if v_td is not None and depth > 0:
            out["model_peak_grf_bw"] = 1.0 + v_td * v_td / (g * depth)
        airborne_after = ~contact[i:].any(axis=1)
        out["reflight"] = _m.off_for_at_least(~airborne_after, t[i:], LIFT_MIN_S)
        out["foot_lift_after_touchdown"] = any(_sole_lifted_after(_m.sole_on(log, k), t, i)
                                               for k in range(contact.shape[1]))
        out["settle_time_s"] = None if ev.settled is None else float(t[ev.settled] - t[i])

    mask = phase_mask(log, CONTACT_PHASES)
    if mask.any() and all(k in log for k in ("zmp", "sole_pos", "sole_half_extents")):
        out["zmp_margin_min_m"] = _m.num(_m.zmp_margin_min(log, mask))
        out["zmp_margin_min_raw_m"] = _m.num(_m.zmp_margin_min(log, mask, "true_raw"))
        out["zmp_margin_min_measured_m"] = _m.num(_m.zmp_margin_min(log, mask, "measured"))
    out["com_horizontal_drift_m"] = _m.num(np.linalg.norm(com[-1, :2] - com[0, :2]))
    out["peak_torque_ratio"] = _m.peak_torque_ratio(log)
    _, out["peak_torque_joint"] = _m.peak_use(log, "torque")
    out["peak_speed_ratio"], out["peak_speed_joint"] = _m.peak_use(log, "speed")
    plan = config.get("plan") or {}
    used = {}
    # viip.feasibility.jump_demands, and the limit a larger jump's trial saturated (viip.sim.trials)
    for key in ("liftoff_torque", "liftoff_speed", "landing_torque", "trial"):
        d = plan.get(key)
        if isinstance(d, Mapping) and "joint" in d:
            kind = "speed" if d.get("kind") == "rad/s" else "torque"
            used[key] = {"joint": d["joint"], "kind": kind, "planned": d.get("ratio"),
                         "run_peak": _m.joint_peak(log, d["joint"], kind)}
    out["limits_used"] = used or None
    out["tau_clip_ticks"] = int(np.sum(log["tau_clipped"])) if "tau_clipped" in log else None
    out["final_com_height_m"] = _m.num(com[-1, 2] - floor[-1])
    if int(config.get("max_steps") or 0) > 0:  # a jump that may step after its landing
        from .stepping import final_error, stepping_metrics
        # the flight is no step: only the swings that start after the touchdown count
        after = float(t[ev.touchdown]) if ev.touchdown is not None else math.inf
        steps = stepping_metrics(log, config, after=after)
        out.update(steps)
        t_from = steps["last_touchdown_s"] if steps["last_touchdown_s"] is not None else float(t[-1]) - 2.0
        e, exy, t_read = final_error(log, float(config_value_or(config, "landing_height", z_lo)), t_from)
        out["final_com_error_m"], out["final_com_xy_error_m"], out["final_error_time_s"] = e, exy, t_read
    return out


def config_value_or(config, key, default):
    v = config.get(key)
    return default if v is None else v


# ---------------------------------------------------------------------------------------
# the model curves (plotted by viip.analysis.jump_plots)
# ---------------------------------------------------------------------------------------


def model_grf_curves(log: Mapping, config: Mapping | None = None) -> dict[str, np.ndarray]:
    """The VIIP model's vertical force (body weights) along the logged COG height.

    ``"liftoff"``: Eq. (8) with the Eq. (11) spring, ``(K (z_lo - h) + g) / g`` with
    ``K = 2 g z_H / z_d^2``, on the ``liftoff`` phase ticks. ``"landing"``: the Eq. (12)
    spring, ``1 + K (h_td - h) / g`` with ``K = (v_td / landing_depth)^2``, on the
    ``landing`` phase ticks (h_td, v_td: COG height and vertical speed at the truth
    touchdown; h above the touchdown floor). (N,) arrays, NaN outside their phase; a curve
    that cannot be evaluated (config key missing, no touchdown) is left out.
    """
    if config is None:
        config = getattr(log, "config", None) or {}
    out: dict[str, np.ndarray] = {}
    com = np.asarray(log["com"], dtype=float)
    floor = np.asarray(log["floor_z"], dtype=float)
    h = com[:, 2] - floor
    try:
        _, g = weight(log)
    except (KeyError, TypeError, ValueError):
        return out
    try:
        z_lo, z_d, z_H = (float(config[k]) for k in ("liftoff_height", "stoop_depth", "jump_height"))
    except (KeyError, TypeError, ValueError):
        z_lo = z_d = z_H = float("nan")
    lo = phase_mask(log, ("liftoff",))
    if lo.any() and z_d > 0 and np.isfinite(z_lo + z_H):
        K = 2.0 * g * z_H / (z_d * z_d)
        out["liftoff"] = np.where(lo, (K * (z_lo - h) + g) / g, np.nan)
    land = phase_mask(log, ("landing",))
    try:
        depth = float(config["landing_depth"])
    except (KeyError, TypeError, ValueError):
        depth = float("nan")
    if land.any() and depth > 0:
        ev = jump_events(log, {})
        if ev.touchdown is not None:
            i = ev.touchdown
            v = float(np.asarray(log["com_vel"], dtype=float)[i, 2])
            K = (v / depth) ** 2
            h_td = com[i, 2] - floor[i]
            out["landing"] = np.where(land, 1.0 + K * (h_td - (com[:, 2] - floor[i])) / g, np.nan)
    return out
