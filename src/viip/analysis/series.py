"""Helpers every motion's metrics share: time series (moving averages, intervals, first
times), the support polygon and the ZMP margin, torques.

They take any mapping of field name -> array with the fields of docs/log-format.md (a
``viip.log.Log``, ``RunLog.to_log()``, or a plain dict).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping

import numpy as np

from ..laws.support import signed_margin, support_polygon

#: time-comparison slack (s): absorbs float error in sums of dt
T_EPS = 1e-9


# ---------------------------------------------------------------------------------------
# generic helpers (shared with the jump / step metrics)
# ---------------------------------------------------------------------------------------


def moving_average(x, window_s: float, dt: float) -> np.ndarray:
    """Centred moving average over ``window_s`` seconds of samples ``dt`` apart.

    Works along axis 0 for (N,) or (N, ...) input. The window is
    ``max(1, round(window_s/dt))`` samples and shrinks at the ends; NaN samples are
    left out of the average (the result is NaN only where the whole window is NaN).
    """
    x = np.asarray(x, dtype=float)
    if dt <= 0 or not np.isfinite(dt):
        raise ValueError(f"moving_average: dt must be positive, got {dt}")
    n = x.shape[0]
    w = max(1, int(round(window_s / dt)))
    valid = np.isfinite(x)
    zero = np.zeros((1,) + x.shape[1:])
    csum = np.concatenate([zero, np.cumsum(np.where(valid, x, 0.0), axis=0)])
    ccnt = np.concatenate([zero, np.cumsum(valid, axis=0)])
    start = np.arange(n) - (w - 1) // 2
    lo = np.clip(start, 0, n)
    hi = np.clip(start + w, 0, n)
    s = csum[hi] - csum[lo]
    c = ccnt[hi] - ccnt[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(c > 0, s / np.where(c > 0, c, 1), np.nan)


def first_time(mask, t) -> float | None:
    """Time of the first True sample of ``mask``, or None."""
    mask = np.asarray(mask, dtype=bool)
    idx = np.flatnonzero(mask)
    return float(np.asarray(t)[idx[0]]) if idx.size else None


def intervals(mask) -> np.ndarray:
    """Runs of True in ``mask`` as a (k, 2) int array of [start, stop) index pairs."""
    m = np.asarray(mask, dtype=bool).ravel()
    if m.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    d = np.diff(np.concatenate([[False], m, [False]]).astype(np.int8))
    return np.stack([np.flatnonzero(d == 1), np.flatnonzero(d == -1)], axis=1).astype(np.int64)


def interval_durations(mask, t) -> np.ndarray:
    """Duration (s) of each run of True in ``mask`` (same order as ``intervals``).

    A run [a, b) lasts ``t[b] - t[a]`` (k ticks of period dt last k*dt); a run reaching
    the end of the log lasts ``t[-1] - t[a] + dt`` with dt the median tick period.
    """
    t = np.asarray(t, dtype=float)
    iv = intervals(mask)
    if iv.size == 0:
        return np.zeros(0)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    t_ext = np.append(t, t[-1] + dt)
    return t_ext[iv[:, 1]] - t_ext[iv[:, 0]]


def off_for_at_least(mask, t, duration: float) -> bool:
    """True if ``mask`` (e.g. a contact flag) is False for at least ``duration`` s in a row."""
    d = interval_durations(~np.asarray(mask, dtype=bool), t)
    return bool(np.any(d >= duration - T_EPS))


def phase_intervals(log: Mapping) -> list[tuple[int, int, int]]:
    """Runs of constant ``phase``: list of (phase_id, start, stop) index triples."""
    if "phase" not in log:
        return []
    ph = np.asarray(log["phase"])
    if ph.size == 0:
        return []
    change = np.flatnonzero(np.diff(ph) != 0) + 1
    starts = np.concatenate([[0], change])
    stops = np.concatenate([change, [ph.size]])
    return [(int(ph[a]), int(a), int(b)) for a, b in zip(starts, stops)]


def nanmax(x) -> float | None:
    x = np.asarray(x, dtype=float)
    if x.size == 0 or not np.isfinite(x).any():
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return float(np.nanmax(x))


def num(x) -> float | None:
    """float, or None for None/NaN/inf."""
    if x is None:
        return None
    x = float(x)
    return x if np.isfinite(x) else None


# ---------------------------------------------------------------------------------------
# support polygon and ZMP margin
# ---------------------------------------------------------------------------------------


def _soles_at(log: Mapping, i: int, contact=None) -> list[tuple[np.ndarray, float]]:
    sole_pos = np.asarray(log["sole_pos"])
    contact = np.asarray(log["contact"]) if contact is None else contact
    yaw = np.asarray(log["sole_yaw"]) if "sole_yaw" in log else None
    soles = []
    for k in range(sole_pos.shape[1]):
        if not contact[i, k]:
            continue
        c = sole_pos[i, k, :2]
        y = float(yaw[i, k]) if yaw is not None else 0.0
        if np.isfinite(c).all() and np.isfinite(y):  # a non-finite sole (diverged run) is left out
            soles.append((c, y))
    return soles


def support_polygon_at(log: Mapping, i: int, contact=None) -> np.ndarray:
    """Support polygon (m, 2) (CCW, world xy) of the soles in contact at tick ``i``.

    Built by ``viip.laws.support.support_polygon`` from sole_pos, sole_yaw (0 if absent),
    contact (or the (N, 2) ``contact`` given) and sole_half_extents; (0, 2) when no sole
    is in contact (soles with a non-finite position or yaw count as not in contact).
    """
    soles = _soles_at(log, i, contact)
    if not soles:
        return np.zeros((0, 2))
    return np.asarray(support_polygon(soles, np.asarray(log["sole_half_extents"], dtype=float)), dtype=float)


def support_extents(log: Mapping) -> np.ndarray:
    """Per-tick extent of the support polygon: (N, 2, 2) = [tick, axis x/y, min/max]; NaN without contact."""
    n = np.asarray(log["t"]).shape[0]
    out = np.full((n, 2, 2), np.nan)
    for i in range(n):
        poly = support_polygon_at(log, i)
        if poly.shape[0]:
            out[i, :, 0] = poly.min(axis=0)
            out[i, :, 1] = poly.max(axis=0)
    return out


#: window of the true-ZMP average used for the margins (s); see zmp_series
ZMP_WINDOW_S = 0.005


def zmp_series(log: Mapping, source: str = "true") -> np.ndarray:
    """The ZMP the margins are measured on, per tick (N, 2).

    ``source="true"`` (default when the log has ``zmp_true``): the centre of pressure of the
    simulator's contact forces, averaged over ``ZMP_WINDOW_S`` (5 ms) as the ZMP of the
    average ground wrench: sum(f_z p) / sum(f_z) over the window. A sole that rocks by a few
    micrometres as it unloads moves MuJoCo's contact set between its corners for single
    steps, which puts the instantaneous COP on an edge for 1 ms without anything tipping;
    tipping that lasts shows in the average. ``"true_raw"``: the instantaneous COP.
    ``"measured"``: the ZMP from the ankle sensors (``zmp``), which also feel the feet's own
    inertia and so run centimetres off for a few ms at an impact.
    """
    if source == "measured" or "zmp_true" not in log:
        return np.asarray(log["zmp"], dtype=float)
    cop = np.asarray(log["zmp_true"], dtype=float)
    if source == "true_raw":
        return cop
    if source != "true":
        raise ValueError(f"source: got {source!r}; must be 'true', 'true_raw' or 'measured'")
    t = np.asarray(log["t"], dtype=float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1e-3
    fz = np.asarray(log["grf"], dtype=float)[:, 2]
    ok = np.isfinite(cop).all(axis=1) & (fz > 0)
    w = np.where(ok, fz, 0.0)
    k = max(1, int(round(ZMP_WINDOW_S / dt)))
    kern = np.ones(k)
    den = np.convolve(w, kern, mode="same")
    out = np.full_like(cop, np.nan)
    for j in range(2):
        num = np.convolve(np.where(ok, w * cop[:, j], 0.0), kern, mode="same")
        with np.errstate(invalid="ignore", divide="ignore"):
            out[:, j] = np.where(ok & (den > 0), num / den, np.nan)
    return out


def window_contact(log: Mapping) -> np.ndarray:
    """(N, 2) bool: the sole is in contact at some tick of the ``ZMP_WINDOW_S`` window the
    averaged true ZMP of that tick uses (``zmp_series``, the same centred window)."""
    contact = np.asarray(log["contact"], dtype=bool)
    t = np.asarray(log["t"], dtype=float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1e-3
    k = max(1, int(round(ZMP_WINDOW_S / dt)))
    kern = np.ones(k)
    return np.stack([np.convolve(contact[:, j].astype(float), kern, mode="same") > 0.5
                     for j in range(contact.shape[1])], axis=1)


def zmp_margins(log: Mapping, mask=None, source: str = "true") -> np.ndarray:
    """Signed margin (m, positive inside) of the ZMP (``zmp_series(log, source)``) in the
    support polygon of the soles in contact, per tick.

    NaN where ``mask`` is False (default mask: any sole in contact), where no sole is in
    contact, or where the ZMP is NaN.
    """
    zmp = zmp_series(log, source)
    n = zmp.shape[0]
    contact = np.asarray(log["contact"], dtype=bool)
    m = contact.any(axis=1) if mask is None else (np.asarray(mask, dtype=bool) & contact.any(axis=1))
    m &= np.isfinite(zmp).all(axis=1)
    # the averaged ZMP mixes the forces of every tick of its window: it lies in the hull of
    # the soles in contact at some tick of that window (a sole that chatters off the floor
    # for one tick as it unloads still carried the window's force on the other ticks)
    polygon_contact = window_contact(log) if (source == "true" and "zmp_true" in log) else contact
    out = np.full(n, np.nan)
    for i in np.flatnonzero(m):
        poly = support_polygon_at(log, int(i), polygon_contact)
        if poly.shape[0]:
            out[i] = float(signed_margin(zmp[i], poly))
    return out


def zmp_margin_min(log: Mapping, mask=None, source: str = "true") -> float:
    """Minimum over the ticks in ``mask`` (default: any contact) of the ZMP margin; NaN if none."""
    m = zmp_margins(log, mask, source)
    return float(np.nanmin(m)) if np.isfinite(m).any() else float("nan")


def support_centre(log: Mapping) -> np.ndarray:
    """(N, 2) centroid of the sole centres (xy), regardless of contact."""
    return np.asarray(log["sole_pos"], dtype=float)[:, :, :2].mean(axis=1)


def peak_torque_ratio(log: Mapping) -> float | None:
    """max over ticks and joints of |tau| / tau_limit (joints with a non-positive or
    non-finite limit are skipped); None without tau / tau_limit."""
    if "tau" not in log or "tau_limit" not in log:
        return None
    tau = np.asarray(log["tau"], dtype=float)
    lim = np.asarray(log["tau_limit"], dtype=float)
    ok = np.isfinite(lim) & (lim > 0)
    if not ok.any() or tau.shape[0] == 0:
        return None
    return nanmax(np.abs(tau[:, ok]) / lim[ok])




def joint_peak(log: Mapping, joint: str, kind: str) -> float | None:
    """max over ticks of |x| / limit of one joint (by name), ``kind`` as ``peak_use``;
    None without the fields or the joint."""
    if "joint_names" not in log:
        return None
    names = [str(n) for n in np.asarray(log["joint_names"])]
    if joint not in names:
        return None
    k = names.index(joint)
    if kind == "torque":
        if "tau" not in log or "tau_limit" not in log:
            return None
        x, lim = np.asarray(log["tau"], dtype=float)[:, k], float(np.asarray(log["tau_limit"])[k])
    else:
        if "q" not in log or "velocity_limit" not in log or np.asarray(log["t"]).size < 2:
            return None
        x = np.gradient(np.asarray(log["q"], dtype=float)[:, 7 + k], np.asarray(log["t"], dtype=float))
        lim = float(np.asarray(log["velocity_limit"])[k])
    return float(np.nanmax(np.abs(x)) / lim) if math.isfinite(lim) and lim > 0 and x.size else None


def peak_use(log: Mapping, kind: str) -> tuple[float | None, str | None]:
    """(max over ticks and joints of |x| / limit, that joint's name) with ``kind`` "torque"
    (``tau`` / ``tau_limit``) or "speed" (the joint rates, differentiated from ``q``, /
    ``velocity_limit``); (None, None) without those fields. Joints without a finite
    positive limit are skipped."""
    if kind == "torque":
        if "tau" not in log or "tau_limit" not in log:
            return None, None
        x, lim = np.asarray(log["tau"], dtype=float), np.asarray(log["tau_limit"], dtype=float)
    else:
        if "q" not in log or "velocity_limit" not in log:
            return None, None
        t = np.asarray(log["t"], dtype=float)
        q = np.asarray(log["q"], dtype=float)[:, 7:]
        if t.size < 2:
            return None, None
        x, lim = np.gradient(q, t, axis=0), np.asarray(log["velocity_limit"], dtype=float)
    ok = np.isfinite(lim) & (lim > 0)
    if not ok.any() or x.shape[0] == 0:
        return None, None
    r = np.where(ok[None, :], np.abs(x) / np.where(ok, lim, 1.0)[None, :], 0.0)
    r = np.where(np.isfinite(r), r, 0.0)
    k = int(np.argmax(r.max(axis=0)))
    names = np.asarray(log["joint_names"]) if "joint_names" in log else None
    return float(r[:, k].max()), (str(names[k]) if names is not None else str(k))


def config_value(config: Mapping, key: str, motion: str):
    if key not in config:
        raise ValueError(f"{motion}_metrics: config has no {key!r} (keys: {', '.join(sorted(config)) or 'none'})")
    return config[key]


#: a sole counts as down while MuJoCo presses it, it carries at least this share of the
#: weight and its bottom is within this height of the floor; as lifted when it is not down
#: for at least ``LIFT_MIN_S`` (docs/log-format.md, the verdict table)
LIFT_FORCE_BW = 0.01
LIFT_HEIGHT_M = 1e-3
LIFT_MIN_S = 0.005


def sole_pressed(log: Mapping, k: int) -> np.ndarray:
    """(N,) bool: MuJoCo presses sole ``k`` (0 left, 1 right) and it carries at least
    ``LIFT_FORCE_BW`` of the weight (a log without the per-sole force: the contact flags)."""
    on = np.asarray(log["contact"], dtype=bool)[:, k].copy()
    if "sole_fz" in log and "mass" in log and "g" in log:
        on &= np.asarray(log["sole_fz"], dtype=float)[:, k] >= LIFT_FORCE_BW * float(log["mass"]) * float(log["g"])
    return on


def sole_on(log: Mapping, k: int) -> np.ndarray:
    """(N,) bool: sole ``k`` (0 left, 1 right) is down (see above): pressed, and its centre
    within ``LIFT_HEIGHT_M`` of the floor (a sole on its edge is not flat down). Logs
    without the per-sole force or heights use what they have (the contact flags at least)."""
    on = sole_pressed(log, k)
    if "sole_pos" in log and "floor_z" in log:
        z = np.asarray(log["sole_pos"], dtype=float)[:, k, 2] - np.asarray(log["floor_z"], dtype=float)
        on &= ~(z > LIFT_HEIGHT_M)
    return on
