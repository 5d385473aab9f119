"""The hardware-shaped boundary of the controller: what a robot measures, what it is told.

``Controller.tick(Measurement) -> Command`` is the whole interface (docs/controller-interface.md).
Joint arrays are in the robot model's joint order (``Robot.joint_names``). SI units.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(slots=True)
class Measurement:
    """One sample of the robot's sensors (what real hardware provides).

    Attributes
    ----------
    t : float
        Time, s.
    q_joints, v_joints : (n,) arrays
        Encoder angles (rad) and velocities (rad/s).
    base_pos : (3,) array
        Base (waist) position estimate, world frame, m.
    base_quat : (4,) array
        Base orientation estimate, quaternion (x, y, z, w), world <- base.
    base_linvel : (3,) array
        Base origin linear velocity estimate, **world** frame, m/s.
    base_angvel : (3,) array
        Base angular velocity (gyro), **base** frame, rad/s.
    ankle_wrench : (2, 6) array
        Rows [left, right]: force (N) then moment (N m) that the foot exerts on the leg
        through the ankle force/torque sensor, i.e. the ground reaction as seen at the
        sensor, expressed in the sensor frame at its origin. Standing still, f_z is about
        +m g / 2 per foot.
    imu_gyro, imu_acc : (3,) arrays, optional
        The trunk IMU: angular velocity (rad/s) and specific force (m/s^2, +g upward when
        at rest) in the IMU frame, the mean over the control period ending at ``t``.

    The base fields are the base state *estimate*: with an estimator in the controller
    (``Controller(..., estimator=...)``) they are not read and may be None; the IMU fields
    are then required.
    """

    t: float
    q_joints: np.ndarray
    v_joints: np.ndarray
    base_pos: np.ndarray
    base_quat: np.ndarray
    base_linvel: np.ndarray
    base_angvel: np.ndarray
    ankle_wrench: np.ndarray
    imu_gyro: np.ndarray | None = None
    imu_acc: np.ndarray | None = None


@dataclass(slots=True)
class Command:
    """Joint command for one control period.

    The joint servo applies  tau = kp (theta_ref - theta) + kd (theta_dot_ref - theta_dot) + tau_ff,
    clipped to the joint torque limits.
    """

    theta_ref: np.ndarray
    theta_dot_ref: np.ndarray
    tau_ff: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    info: dict = field(default_factory=dict)
