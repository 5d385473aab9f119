"""Base state estimation from a trunk IMU, joint encoders and ankle F/T sensors.

``BaseEstimator`` (viip.estimation.estimator): a contact-aided invariant EKF (Hartley et al.
2020) with IMU biases, start-up calibration, debounced contacts, slip detection and IMU fault
handling. ``viip.estimation.ekf`` holds the filter's math, ``viip.estimation.synthetic`` a
known trajectory with exact measurements, ``viip.estimation.plots`` the estimate-vs-truth
figure. Theory and measured errors: docs/estimation.md.
"""

from .ekf import InvariantEKF
from .estimator import BaseEstimator
from .params import Estimate, EstimatorParams, Flag, flag_names

__all__ = ["BaseEstimator", "Estimate", "EstimatorParams", "Flag", "flag_names", "InvariantEKF"]
