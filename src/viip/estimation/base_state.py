"""The controller's side of estimation: a measurement of the sensors in, the same
measurement with the base state estimate out.

``StateEstimator`` sits at the top of ``Controller.tick`` (``Controller(..., estimator=...)``):
it reads the trunk IMU (``Measurement.imu_gyro``, ``imu_acc``), the encoders and the ankle
force/torque, runs the base estimator (``viip.estimation.estimator``) and hands the
controller a ``Measurement`` whose base fields are the estimate. The base fields of the
measurement it is given are never read (a robot has none; the simulator's truth stays with
the log).

While the estimator calibrates at the start (``calibrating``), the robot must stand still:
``Controller.tick`` then holds the posture it was reset in (docs/estimation.md).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from ..interface import Measurement
from ..model.robot import SIDES
from .cop import sensor_in_sole
from .estimator import BaseEstimator
from .params import EstimatorParams


class StateEstimator:
    """Measurement (sensors) -> Measurement (sensors + base estimate).

    Parameters
    ----------
    robot : Robot — its model, sole frames and IMU mount (``robot.imu_placement``)
    params : EstimatorParams, optional — the filter's noise and logic parameters (default:
        ``EstimatorParams.from_sensor_model`` of ``sensor_model`` when given, else the defaults)
    sensor_model : viip.sim.sensors.SensorModel, optional — what the sensors are (their noise)
    compiled : bool or None — the compiled estimator (True), the Python one (False), or the
        compiled one when it is built (None)

    Attributes
    ----------
    estimate : viip.estimation.Estimate — the last tick's estimate (rewritten every tick)
    """

    def __init__(self, robot, params: EstimatorParams | None = None, sensor_model=None, compiled: bool | None = None):
        if params is None:
            params = EstimatorParams.from_sensor_model(sensor_model) if sensor_model is not None else EstimatorParams()
        self.robot = robot
        self.params = params
        self.filter = _make_filter(robot, params, compiled)
        self.estimate = e = self.filter.est
        n = robot.n_joints
        # the measurement handed to the controller: sensor fields are the caller's arrays, base
        # fields the estimate's own (both filters rewrite them in place every tick, never rebind
        # them: no copy; read-only for the controller)
        self.out = Measurement(t=0.0, q_joints=np.zeros(n), v_joints=np.zeros(n), base_pos=e.base_pos,
                               base_quat=e.base_quat, base_linvel=e.base_linvel, base_angvel=e.base_angvel,
                               ankle_wrench=np.zeros((2, 6)))
        self._fz = np.zeros(2)
        self._force = np.zeros((2, 3))   # the ankle forces in the sole frames
        self._moment = np.zeros((2, 3))  # the ankle moments at the sensors' origins (sensor frames)
        self._prod = np.zeros((2, 3))    # the split's products R_fs[:, :, j] w_j
        # each F/T frame's rotation in its sole frame (sole <- sensor): the load along the
        # sole's normal is what contact is read from, whichever way the sensor is mounted
        # (iCub's ankle F/T frames point z down); None where every F/T frame is the sole's
        R_fs, _ = sensor_in_sole(robot.model, [robot.foot_frame_ids[s] for s in SIDES], robot.sensor_frame_ids or None)
        self._R_fs = None if np.array_equal(R_fs, np.tile(np.eye(3), (2, 1, 1))) else R_fs
        # the compiled filter: __call__ and log are one C call each (compiled.CompiledEstimator.
        # bind_wrapper); call_reference and log_reference, their Python, are the reference
        self._c = self._tick = self._log_row = None
        if hasattr(self.filter, "bind_wrapper"):
            self._c, self._tick, self._log_row = self.filter.bind_wrapper(self._R_fs, self._fz, self._force,
                                                                          self._moment, self.out)
        self.started = False

    @property
    def calibrating(self) -> bool:
        """True while the start-up calibration runs (the robot must stand still)."""
        return bool(self.filter.calibrating)

    def reset(self, m: Measurement) -> Measurement:
        """Start: the robot stands still on both soles (the world's origin is below it:
        x = y = 0 at the base, z = 0 at the soles, heading 0: the base's x axis, whichever way
        it is turned on the feet; ``viip.analysis.estimate.truth_in_estimate_frame`` turns the
        simulator's truth into this frame)."""
        _require_imu(m)
        self.filter.reset(m.q_joints, m.imu_acc, m.imu_gyro, m.t)
        self.started = True
        return self._fill(m)

    def __call__(self, m: Measurement) -> Measurement:
        """One tick: update the estimate with ``m``'s sensors."""
        if self._tick is None:
            return self.call_reference(m)
        if not self.started:
            raise ParameterError("StateEstimator: called before reset(measurement)")
        return self._tick(self._c, m)

    def call_reference(self, m: Measurement) -> Measurement:
        """``__call__`` in Python (the reference of the compiled filter's, and the Python filter's
        path): the wrenches split into the forces in the sole frames (``_force``, each the sum of
        the three products ``R_fs[k, i, j] w[k, j]`` in the order j = 0, 1, 2: elementwise, not
        ``np.matmul``, whose BLAS kernel fuses and reorders them by CPU), their loads along the
        soles' normals (``_fz``) and the moments (``_moment``); the filter updated; ``out``."""
        if not self.started:
            raise ParameterError("StateEstimator: called before reset(measurement)")
        if m.imu_gyro is None or m.imu_acc is None:
            gyro = acc = None  # a dropped sample: the estimator holds the last good one
        else:
            gyro, acc = m.imu_gyro, m.imu_acc
        w, F = m.ankle_wrench, self._force
        if self._R_fs is None:
            F[:] = w[:, 0:3]
        else:
            R, p = self._R_fs, self._prod
            np.multiply(R[:, :, 0], w[:, 0:1], out=F)
            np.add(F, np.multiply(R[:, :, 1], w[:, 1:2], out=p), out=F)
            np.add(F, np.multiply(R[:, :, 2], w[:, 2:3], out=p), out=F)
        self._fz[:] = F[:, 2]
        self._moment[:] = w[:, 3:6]
        self.filter.update(m.t, m.q_joints, m.v_joints, gyro, acc, (True, True), self._fz, F, self._moment)
        return self._fill(m)

    def log(self, B: dict, i: int):
        """Write the estimate into row ``i`` of a run log's buffers (``viip.log.ESTIMATE_FIELDS``
        but the truth's ``base_vel``). On the compiled filter one C call: it binds ``B``'s arrays
        and binds them again when any is replaced (a growing log); a row outside them raises
        IndexError."""
        if self._log_row is not None:
            self._log_row(self._c, B, i)
        else:
            self.log_reference(B, i)

    def log_reference(self, B: dict, i: int):
        """``log`` in Python (the reference of the compiled filter's, and the Python filter's path)."""
        e = self.estimate
        B["base_pos_est"][i] = e.base_pos
        B["base_quat_est"][i] = e.base_quat
        B["base_vel_est"][i] = e.base_linvel
        B["com_vel_est"][i] = e.com_vel
        B["est_cov"][i] = e.cov_diag
        self.filter.rv_covariance(B["est_cov_rv"][i])
        B["est_flags"][i] = e.flags

    def _fill(self, m: Measurement) -> Measurement:
        """``out`` with ``m``'s sensor fields (its base fields are the estimate's arrays)."""
        o = self.out
        o.t = m.t
        o.q_joints = m.q_joints
        o.v_joints = m.v_joints
        o.ankle_wrench = m.ankle_wrench
        o.imu_gyro = m.imu_gyro
        o.imu_acc = m.imu_acc
        return o


def _make_filter(robot, params, compiled):
    try:
        from . import compiled as comp
    except ImportError:
        comp = None
    available = comp is not None and getattr(comp, "AVAILABLE", False)
    if compiled and not available:
        raise ParameterError("estimator: the compiled estimator was asked for and is not built "
                             "(pip install -e . builds it; compiled=None falls back to Python)")
    if available and compiled is not False:
        return comp.CompiledEstimator(robot.model, robot.foot_frame_ids, robot.imu_placement, params,
                                      sensor_frame_ids=robot.sensor_frame_ids,
                                      sole_half_extents=robot.sole_half_extents)
    return BaseEstimator(robot.model, robot.foot_frame_ids, robot.imu_placement, params,
                         sensor_frame_ids=robot.sensor_frame_ids, sole_half_extents=robot.sole_half_extents)


def _require_imu(m: Measurement):
    for name in ("imu_gyro", "imu_acc"):
        x = getattr(m, name)
        if x is None or np.shape(x) != (3,) or not math.isfinite(float(np.sum(x))):
            raise ParameterError(f"measurement {name}: got {x!r}; the estimator starts from a finite IMU sample "
                                 "(3 values) of the robot standing still")
