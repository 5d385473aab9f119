"""How good the base estimate of a run was: estimate against the simulator's truth, per
phase (docs/estimation.md, "Measured errors").

Phases from the truth's contacts: ``flight`` (no sole on the floor), ``landing`` (the
``LANDING_WINDOW`` after each touchdown that ends a flight), ``contact`` (the rest). The
errors:

- base velocity (world, m/s): RMS of the norm per phase, the worst sample;
- COG velocity: RMS over the contact ticks;
- base height: the error's drift from the first to the last tick (the estimator's world has
  z = 0 at the soles when it started, the truth's at the floor: the offset is not an error,
  its change is), horizontal drift, yaw drift, tilt RMS;
- consistency: the normalized estimation error squared (NEES) of the filter's rotation and
  velocity, ``xi^T P^-1 xi`` with ``xi`` the exact right-invariant error
  (``viip.estimation.ekf.error``) and ``P`` the logged 6 x 6 block: the share of ticks inside
  the two-sided 95 % chi-square interval of 6 degrees of freedom (a consistent filter: 95 %).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .series import intervals

#: after a touchdown that ends a flight (s)
LANDING_WINDOW = 0.05
#: the 2.5 % and 97.5 % quantiles of chi-square with 6 degrees of freedom
CHI2_6_95 = (1.2373, 14.4494)


def quat_xyzw_to_matrices(q: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations (world <- body) of (N, 4) unit quaternions x y z w."""
    q = np.asarray(q, float)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    R = np.empty((len(q), 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - w * z)
    R[:, 0, 2] = 2 * (x * z + w * y)
    R[:, 1, 0] = 2 * (x * y + w * z)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - w * x)
    R[:, 2, 0] = 2 * (x * z - w * y)
    R[:, 2, 1] = 2 * (y * z + w * x)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def phase_masks(log: Mapping) -> dict:
    """{"contact", "flight", "landing"}: (N,) bool masks from the truth's sole contacts."""
    contact = np.asarray(log["contact"], bool)
    t = np.asarray(log["t"], float)
    air = ~contact.any(axis=1)
    landing = np.zeros_like(air)
    for a, b in intervals(air):
        if b < len(t):  # the flight ended in a touchdown
            landing |= (t >= t[b] - 1e-9) & (t < t[b] + LANDING_WINDOW - 1e-9)
    landing &= ~air
    return {"contact": ~air & ~landing, "flight": air, "landing": landing}


def invariant_errors(R_est, v_est, R_true, v_true) -> np.ndarray:
    """(N, 6) exact right-invariant errors (xi_R, xi_v) of ``viip.estimation.ekf.error``:
    phi = log(R_est R_true^T), xi_v = J_l(phi)^-1 (v_est - R_est R_true^T v_true)."""
    from ..estimation.lie import left_jacobian_inv, so3_log

    out = np.empty((len(R_est), 6))
    for i, (Re, ve, Rt, vt) in enumerate(zip(R_est, v_est, R_true, v_true)):
        Rr = Re @ Rt.T
        phi = so3_log(Rr)
        out[i, :3] = phi
        out[i, 3:] = left_jacobian_inv(phi) @ (ve - Rr @ vt)
    return out


def _rms(x, mask):
    return float(np.sqrt(np.mean(np.sum(x[mask] ** 2, axis=1)))) if mask.any() else None


def _yaw(R):
    return np.arctan2(R[:, 1, 0], R[:, 0, 0])


def estimator_start(config: Mapping) -> tuple[float, np.ndarray] | None:
    """Where the estimator's world sits in the simulator's: the base's heading (rad) and
    place (x, y) where the estimator started (config ``truth_start_heading``,
    ``truth_start_pos``; its heading 0 and x = y = 0 there, ``StateEstimator.reset``), or
    None on a run without them (the ideal estimator: the controller's world is the truth's)."""
    psi, p0 = config.get("truth_start_heading"), config.get("truth_start_pos")
    if psi is None or p0 is None:
        return None
    return float(psi), np.asarray(p0, dtype=float)


def _turn(psi: float) -> np.ndarray:
    """The rotation about z by ``psi`` (3, 3)."""
    c, s = math.cos(psi), math.sin(psi)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def truth_in_estimate_frame(log: Mapping) -> dict:
    """The simulator's truth in the estimator's world (``estimator_start``; the heading is
    unobservable, so the estimator's is the base's at its start): turned about z by minus
    the start heading and moved by minus the start place; a log without them is aligned at
    its first row. A robot whose base faces +x there (hoap1, Talos) keeps its numbers; iCub's
    base frame faces back from its feet (pi). ``R`` (N, 3, 3) the base's attitude,
    ``base_pos``, ``base_vel``, ``com_vel`` (N, 3)."""
    q = np.asarray(log["q"], float)
    R = quat_xyzw_to_matrices(q[:, 3:7])
    start = estimator_start(getattr(log, "config", None) or {})
    psi, p0 = start if start is not None else (float(_yaw(R[:1])[0]), q[0, 0:2])
    Rt = _turn(psi).T  # about z by -psi
    return {"R": np.einsum("ij,njk->nik", Rt, R), "base_pos": (q[:, 0:3] - np.r_[p0, 0.0]) @ Rt.T,
            "base_vel": np.asarray(log["base_vel"], float) @ Rt.T,
            "com_vel": np.asarray(log["com_vel"], float) @ Rt.T}


def controller_xy_in_truth(xy, config: Mapping) -> np.ndarray:
    """Points (..., 2) of the controller's world -- the estimator's, on a run with one -- in
    the simulator's (``estimator_start``: turned by the start heading, moved to the start
    place); unchanged on a run without. A landing point or a walk's end the controller chose
    is scored against the truth with it."""
    xy = np.asarray(xy, dtype=float)
    start = estimator_start(config)
    if start is None:
        return xy
    psi, p0 = start
    return xy @ _turn(psi)[:2, :2].T + p0


def estimate_metrics(log: Mapping, imu_at_base: bool = True) -> dict:
    """The numbers of the module docstring; {} for a run without the estimator's fields.
    ``imu_at_base``: the IMU sits at the base origin, base-aligned (the scene builder's
    ``imu`` site), so the filter's rotation and velocity are the base's; else no NEES."""
    if "base_vel_est" not in log or len(log["t"]) == 0:
        return {}
    masks = phase_masks(log)
    true = truth_in_estimate_frame(log)
    e_v = np.asarray(log["base_vel_est"], float) - true["base_vel"]
    e_c = np.asarray(log["com_vel_est"], float) - true["com_vel"]
    R_true = true["R"]
    R_est = quat_xyzw_to_matrices(np.asarray(log["base_quat_est"], float))
    e_p = np.asarray(log["base_pos_est"], float) - true["base_pos"]
    zt, ze = R_true[:, :, 2], R_est[:, :, 2]
    tilt = np.arccos(np.clip(np.sum(zt * ze, axis=1), -1.0, 1.0))
    dyaw = _yaw(R_est) - _yaw(R_true)
    dyaw = (dyaw - dyaw[0] + math.pi) % (2 * math.pi) - math.pi
    out = {
        "base_vel_err_rms": {k: _rms(e_v, m) for k, m in masks.items()},
        "base_vel_err_max": float(np.max(np.linalg.norm(e_v, axis=1))),
        "com_vel_err_rms_contact": _rms(e_c, masks["contact"]),
        "height_drift_m": float(e_p[-1, 2] - e_p[0, 2]),
        "height_err_rms_m": float(np.sqrt(np.mean((e_p[:, 2] - e_p[0, 2]) ** 2))),
        "horizontal_drift_m": float(np.linalg.norm(e_p[-1, :2] - e_p[0, :2])),
        "yaw_drift_rad": float(dyaw[-1]),
        "tilt_err_rms_rad": float(np.sqrt(np.mean(tilt ** 2))),
        "finite": bool(np.isfinite(e_v).all() and np.isfinite(e_p).all()),
        "flags_seen": int(np.bitwise_or.reduce(np.asarray(log["est_flags"], np.int64))) if "est_flags" in log else 0,
    }
    if imu_at_base and "est_cov_rv" in log:
        xi = invariant_errors(R_est, np.asarray(log["base_vel_est"], float), R_true, true["base_vel"])
        P = np.asarray(log["est_cov_rv"], float)
        ok = np.isfinite(P).all(axis=(1, 2))
        nees = np.full(len(xi), np.nan)
        nees[ok] = np.einsum("ni,ni->n", xi[ok], np.linalg.solve(P[ok], xi[ok][:, :, None])[:, :, 0])
        lo, hi = CHI2_6_95
        good = nees[ok]
        out["nees_mean"] = float(np.mean(good)) if good.size else None
        out["nees_inside_95"] = float(np.mean((good >= lo) & (good <= hi))) if good.size else None
        out["nees_above_95"] = float(np.mean(good > hi)) if good.size else None
    return out
