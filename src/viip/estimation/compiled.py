"""The compiled twin of the base estimator (``viip.estimation._estimator``,
``src/viip/estimation/_estimator.cpp``).

``CompiledEstimator`` has ``BaseEstimator``'s interface and semantics -- the same
calibration, debounced contacts, anchoring, touchdown windows, slip logic, IMU and input
fault handling, the same ``Estimate`` object rewritten in place -- at a few microseconds per
``update`` instead of a few hundred. ``BaseEstimator`` (Python) stays the reference;
``tests/test_estimation_compiled.py`` holds the two equal tick by tick.

The extension is built at install time (setup.py) and optional: ``AVAILABLE`` tells whether
it is importable (``VIIP_NO_CORE=1`` turns it off as it does the tick core).
``viip.estimation.make_estimator`` picks one.

Differences from the Python object, all outside the estimate itself:

* the parameters are read once, at construction (the Python object reads some of them,
  e.g. the gate or ``n_on``, live from ``params`` on every tick);
* wrong shapes are refused with a ``ValueError`` naming the argument, before any state
  changes (the Python object broadcasts some, reads a too-short IMU sample as a fault and
  raises on others). ``gyro``/``acc``/``v_joints`` ``None`` keeps its meaning (a missing sample);
* ``d2`` is one array zeroed by ``reset`` (the Python object makes a new one).
"""

from __future__ import annotations

import importlib
import os

import numpy as np
import pinocchio as pin

from ..model.kinematics import joint_spec as spec_of
from .cop import sensor_in_sole
from .params import Estimate, EstimatorParams

try:
    _estimator = importlib.import_module(f"{__package__}._estimator")
    IMPORT_ERROR = ""
except ImportError as exc:  # not built (no compiler, or a source checkout without install)
    _estimator = None
    IMPORT_ERROR = str(exc)

DISABLED = os.environ.get("VIIP_NO_CORE", "") not in ("", "0")
AVAILABLE = _estimator is not None and not DISABLED

#: the pinocchio joint types the twin rebuilds
JOINT_TYPES: tuple[str, ...] = tuple(_estimator.joint_types()) if _estimator is not None else ()
#: the per-tick entry point (a plain C function: no allocation, no pybind11 dispatch)
_update = _estimator.update if _estimator is not None else None
#: StateEstimator's per-tick entries on this filter (``bind_wrapper``), plain C functions too
_tick = _estimator.tick if _estimator is not None else None
_log_row = _estimator.log_row if _estimator is not None else None
SIDES = ("left", "right")


def status() -> str:
    """One line for reports: which estimator ``make_estimator`` gives and why."""
    if AVAILABLE:
        return "compiled estimator (viip.estimation._estimator)"
    if DISABLED:
        return "Python estimator (VIIP_NO_CORE is set)"
    return f"Python estimator (viip.estimation._estimator not built: {IMPORT_ERROR})"


def joint_spec(model) -> list | None:
    """The joints of a pinocchio model as the twin rebuilds them (``viip.model.kinematics.
    joint_spec`` against this extension's joint types), or None if one is not supported."""
    spec = spec_of(model, JOINT_TYPES)
    return spec if spec is not None and model.nq == model.nv + 1 else None


def _param_table(pin_model, p: EstimatorParams) -> dict:
    """EstimatorParams' fields and the constants BaseEstimator.__init__ derives from them and
    the model, computed the same way (numpy), so both sides share every threshold bit for bit."""
    mass = float(sum(pin_model.inertias[j].mass for j in range(pin_model.njoints)))
    g_norm = float(np.linalg.norm(np.array(pin_model.gravity.linear, dtype=float)))
    mg = mass * g_norm
    d = {k: float(getattr(p, k)) for k in (
        "gyro_noise", "gyro_bias_rw", "gyro_bias_spread", "acc_noise", "acc_bias_rw", "acc_bias_bound", "acc_range",
        "encoder_std", "fk_std", "foothold_rw", "foothold_init_std", "touchdown_window",
        "touchdown_window_flight", "foothold_creep",
        "creep_rel_std", "creep_support_time", "ft_force_std", "slip_speed",
        "slip_foot_speed", "slip_filter_tau", "gate", "calib_time", "calib_timeout", "calib_min_time",
        "calib_gyro_motion", "calib_acc_motion", "calib_acc_floor", "calib_gyro_floor", "v0_std", "p0_std",
        "yaw0_std", "imu_hold_acc_var", "imu_hold_gyro_var")}
    d["touchdown_fk_std_h"], d["touchdown_fk_std_v"] = (float(x) for x in p.touchdown_fk_std)
    d["touchdown_foot_speed_h"], d["touchdown_foot_speed_v"] = (float(x) for x in p.touchdown_foot_speed)
    d["n_on"], d["n_off"] = int(p.n_on), int(p.n_off)
    d["fz_on"] = 0.15 * mg if p.fz_on is None else float(p.fz_on)
    d["fz_off"] = 0.05 * mg if p.fz_off is None else float(p.fz_off)
    d["sat_var"] = float((p.acc_range if p.sat_acc_std is None else p.sat_acc_std) ** 2)
    d["mass"], d["g_norm"] = mass, g_norm
    d["level_start"], d["level_tilt_std"] = float(bool(p.level_start)), float(p.level_tilt_std)
    d["foothold_cop"] = float(bool(p.foothold_cop))
    return d


class CompiledEstimator:
    """``BaseEstimator`` in C++ (same constructor, ``reset``, ``update``, ``est``,
    ``calibrating``, ``d2``, ``params``). Raises RuntimeError if the extension is not
    available, ValueError if the model has a joint the twin does not rebuild."""

    def __init__(self, pin_model, foot_frame_ids: dict, imu_placement=None, params: EstimatorParams | None = None,
                 sensor_frame_ids: dict | None = None, sole_half_extents=None):
        if not AVAILABLE:
            raise RuntimeError(f"CompiledEstimator: {status()}")
        spec = joint_spec(pin_model)
        if spec is None:
            kinds = sorted({pin_model.joints[j].shortname() for j in range(1, pin_model.njoints)})
            raise ValueError(f"CompiledEstimator: the model must be a free flyer plus 1-DOF joints of {JOINT_TYPES}; "
                             f"it has {kinds}")
        self.model = pin_model
        self.params = p = params or EstimatorParams()
        self.fids = [int(foot_frame_ids[s]) for s in SIDES]
        feet = []
        for fid in self.fids:
            if not 0 <= fid < pin_model.nframes:
                raise ValueError(f"foot_frame_ids: frame {fid} is not in the model")
        ft_R, ft_r = sensor_in_sole(pin_model, self.fids, sensor_frame_ids)
        half = None if sole_half_extents is None else np.asarray(sole_half_extents, dtype=float).reshape(2)
        for k, fid in enumerate(self.fids):
            f = pin_model.frames[fid]
            M = np.eye(4)
            M[:3, :3], M[:3, 3] = ft_R[k], ft_r[k]
            feet.append((int(f.parentJoint), np.asarray(f.placement.homogeneous, dtype=float), M, half))
        pl = imu_placement if imu_placement is not None else pin.SE3.Identity()
        self.n = pin_model.nv - 6
        table = _param_table(pin_model, p)
        self.mass, self.fz_on, self.fz_off = table["mass"], table["fz_on"], table["fz_off"]
        self.est = e = Estimate()
        self._d2 = np.zeros(2)
        out = dict(base_pos=e.base_pos, base_quat=e.base_quat, base_linvel=e.base_linvel, base_angvel=e.base_angvel,
                   base_rot=e.base_rot, com_pos=e.com_pos, com_vel=e.com_vel, cov_diag=e.cov_diag, contact=e.contact)
        self._c = _estimator.Estimator(spec, np.array(pin_model.gravity.linear, dtype=float), feet,
                                       np.array(pl.rotation, dtype=float), np.array(pl.translation, dtype=float),
                                       table, out, self._d2, e)

    # -- BaseEstimator's interface --------------------------------------------------------
    def reset(self, q_joints, acc, gyro, t, base_pos_guess=None, yaw: float = 0.0):
        """See ``BaseEstimator.reset``."""
        self._c.reset(q_joints, acc, gyro, float(t), base_pos_guess, float(yaw))

    def update(self, t, q_joints, v_joints, gyro, acc, contact, ankle_fz, ankle_force=None,
               ankle_moment=None) -> Estimate:
        """See ``BaseEstimator.update``; returns ``est``, rewritten in place."""
        return _update(self._c, t, q_joints, v_joints, gyro, acc, contact, ankle_fz, ankle_force, ankle_moment)

    @property
    def calibrating(self) -> bool:
        return self._c.calibrating

    @property
    def reset_called(self) -> bool:
        return self._c.reset_called

    @property
    def d2(self) -> np.ndarray:
        """(2,) the last squared Mahalanobis distance of each foot's innovation."""
        return self._d2

    @property
    def t(self) -> float:
        return self._c.t

    def covariance(self) -> np.ndarray:
        """The filter's covariance (21, 21), ``viip.estimation.ekf`` error order (a copy)."""
        return self._c.state()["P"]

    def rv_covariance(self, out: np.ndarray) -> None:
        """The covariance of the rotation and velocity errors (6, 6) written into ``out``."""
        self._c.rv_covariance(out)

    def bind_wrapper(self, R_fs, fz, force, moment, out) -> tuple:
        """Bind ``viip.estimation.base_state.StateEstimator``'s buffers: its split of the ankle
        wrenches (``R_fs``, None or (2, 3, 3) sole <- sensor; the (2,) ``fz``, (2, 3) ``force``
        and ``moment`` it writes) and the Measurement ``out`` it hands the controller. Returns
        ``(handle, tick, log_row)``: ``tick(handle, m)`` is its ``__call__`` and
        ``log_row(handle, B, i)`` its ``log``, one C call each (their Python is the reference)."""
        self._c.bind_wrapper(R_fs, fz, force, moment, out)
        return self._c, _tick, _log_row

    def filter_state(self) -> dict:
        """A copy of the filter's mean and covariance: R, v, p, d (2, 3), bg, ba, P (21, 21),
        active, stance (diagnostics, tests)."""
        return self._c.state()
