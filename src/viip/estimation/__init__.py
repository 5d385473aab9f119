"""Base state estimation from a trunk IMU, joint encoders and ankle F/T sensors.

``BaseEstimator`` (viip.estimation.estimator): a contact-aided invariant EKF (Hartley et al.
2020) with IMU biases, start-up calibration, debounced contacts, slip detection and IMU fault
handling. ``CompiledEstimator`` (viip.estimation.compiled) is its C++ twin, same interface
and results, ~100x faster; ``make_estimator`` picks one. ``viip.estimation.ekf`` holds the
filter's math, ``viip.estimation.synthetic`` a known trajectory with exact measurements,
``viip.estimation.plots`` the estimate-vs-truth figure. Theory and measured errors:
docs/estimation.md.
"""

from . import compiled
from .compiled import CompiledEstimator
from .ekf import InvariantEKF
from .estimator import BaseEstimator
from .params import Estimate, EstimatorParams, Flag, flag_names


def make_estimator(pin_model, foot_frame_ids: dict, imu_placement=None, params: EstimatorParams | None = None,
                   compiled: bool | None = None, sensor_frame_ids: dict | None = None, sole_half_extents=None):
    """A base estimator: ``compiled=None`` the compiled one if it is available and rebuilds
    the model's joints, else the Python one; ``True`` the compiled one or an error saying why;
    ``False`` the Python one (``BaseEstimator``, the reference). ``sensor_frame_ids`` and
    ``sole_half_extents``: the ankle F/T frames and the soles' rectangle, for the foothold at
    the centre of pressure."""
    from . import compiled as _c  # the module (the argument shadows its name)

    if compiled is None:
        compiled = _c.AVAILABLE and _c.joint_spec(pin_model) is not None
    if compiled:
        if not _c.AVAILABLE:
            raise RuntimeError(f"compiled=True: the compiled estimator is not available ({_c.status()})")
        return CompiledEstimator(pin_model, foot_frame_ids, imu_placement, params, sensor_frame_ids, sole_half_extents)
    return BaseEstimator(pin_model, foot_frame_ids, imu_placement, params, sensor_frame_ids, sole_half_extents)


__all__ = ["BaseEstimator", "CompiledEstimator", "Estimate", "EstimatorParams", "Flag", "flag_names", "InvariantEKF",
           "make_estimator"]
