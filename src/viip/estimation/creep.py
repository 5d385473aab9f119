"""The creep of a loaded sole: a foothold in contact moves against its tangential load
(docs/estimation.md, "Foothold creep").

A soft contact whose friction has no position term -- MuJoCo's (its friction rows are
velocity constraints with reference acceleration -b v and regularizer R, so a steady
tangential force f holds at R f = -b v: the sole slides at v = -(R / b) f), and a sole that
creeps in its rubber -- lets a loaded foothold slide at a velocity proportional to the
tangential force it carries:

    d_dot = -c_t (I - e_z e_z^T) R R_s (f - f_0)                           (creep)

``R`` world <- IMU, ``R_s`` IMU <- sole (leg kinematics), ``f`` the ankle F/T force (sole
frame, the ground on the foot), ``f_0`` its tangential offset from the start-up calibration
(standing still the tangential loads relax to zero through the same creep, so their mean then
is the sensor's offset), ``c_t`` (m/s/N) the contact's creep compliance. The filter moves the
foothold by ``d_dot dt`` each tick and adds the uncertainty of that motion to the foothold's
random walk: a relative error ``sigma_c`` of ``c_t`` held over a support of ``T_s`` gives a
displacement variance (sigma_c |d_dot| T_s)^2 at its end, the random-walk density
``(sigma_c |d_dot|)^2 T_s`` (m^2/s), plus the F/T white noise through ``c_t``.
"""

from __future__ import annotations

import math


def creep_velocity(R, R_sole, force, offset, coeff: float, out) -> float:
    """Write the foothold creep velocity (world, m/s; horizontal) into ``out`` and return its
    norm. ``R`` (3, 3) world <- IMU, ``R_sole`` (3, 3) IMU <- sole, ``force`` (3,) the ankle
    force in the sole frame (N), ``offset`` (3,) its calibrated offset, ``coeff`` c_t (m/s/N)."""
    fx = float(force[0]) - float(offset[0])
    fy = float(force[1]) - float(offset[1])
    fz = float(force[2]) - float(offset[2])
    for i in range(2):
        a = R[i, 0] * R_sole[0, 0] + R[i, 1] * R_sole[1, 0] + R[i, 2] * R_sole[2, 0]
        b = R[i, 0] * R_sole[0, 1] + R[i, 1] * R_sole[1, 1] + R[i, 2] * R_sole[2, 1]
        c = R[i, 0] * R_sole[0, 2] + R[i, 1] * R_sole[1, 2] + R[i, 2] * R_sole[2, 2]
        out[i] = -coeff * (a * fx + b * fy + c * fz)
    out[2] = 0.0
    return math.sqrt(out[0] * out[0] + out[1] * out[1])


def creep_variance(speed: float, coeff: float, rel_std: float, support_time: float, force_std: float,
                   dt: float) -> float:
    """Random-walk density (m^2/s, per horizontal axis) of the creep's error: the coefficient's
    relative error held over a support, (rel_std speed)^2 support_time, and the F/T white
    noise (force_std, N per sample) through c_t, a white foothold velocity of variance
    (c_t force_std)^2 per tick of dt: (c_t force_std)^2 dt."""
    s = rel_std * speed
    w = coeff * force_std
    return s * s * support_time + w * w * dt


def calibrated_offset(sum_force, n: int, out) -> None:
    """The tangential offset of an ankle F/T: the mean of the still samples' x and y (sole
    frame); z is left at zero (the normal load is not an offset)."""
    if n > 0:
        out[0] = float(sum_force[0]) / n
        out[1] = float(sum_force[1]) / n
    else:
        out[0] = out[1] = 0.0
    out[2] = 0.0


def creep_footholds(R, sole_R, force, offset, active, coeff: float, rel_std: float, support_time: float,
                    force_std: float, dt: float, out, foot_var) -> None:
    """Every active foothold's creep velocity into ``out`` (2, 3) (zero for the others, and for
    all without forces, ``coeff`` <= 0 or dt <= 0) and its variance density times dt added to
    the horizontal axes of ``foot_var`` (2, 3). ``sole_R`` (2, 3, 3) IMU <- sole, ``force``
    (2, 3) or None, ``offset`` (2, 3), ``active`` (2,) bool."""
    out[:] = 0.0
    if force is None or coeff <= 0.0 or not dt > 0:
        return
    for k in range(2):
        if active[k]:
            u = creep_velocity(R, sole_R[k], force[k], offset[k], coeff, out[k])
            q = creep_variance(u, coeff, rel_std, support_time, force_std, dt)
            foot_var[k, 0] += q
            foot_var[k, 1] += q
