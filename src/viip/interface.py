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
    """

    t: float
    q_joints: np.ndarray
    v_joints: np.ndarray
    base_pos: np.ndarray
    base_quat: np.ndarray
    base_linvel: np.ndarray
    base_angvel: np.ndarray
    ankle_wrench: np.ndarray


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
