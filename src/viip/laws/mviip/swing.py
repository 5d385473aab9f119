"""The swing foot of an MVIIP step (assumption 4 of Section 5.2: a foot in the air is
placed freely): up from the lift-off point, across to above the landing point, down to
the floor at a finite speed."""

from __future__ import annotations

import numpy as np


def hermite(p0: float, v0: float, p1: float, v1: float, T: float, s: float) -> tuple[float, float]:
    """Cubic Hermite from (p0, v0) to (p1, v1) over T, at time s in [0, T]: (p, v)."""
    u = s / T
    u2, u3 = u * u, u * u * u
    h00, h10, h01, h11 = 2 * u3 - 3 * u2 + 1, u3 - 2 * u2 + u, -2 * u3 + 3 * u2, u3 - u2
    p = h00 * p0 + h10 * T * v0 + h01 * p1 + h11 * T * v1
    dh00, dh10, dh01, dh11 = 6 * u2 - 6 * u, 3 * u2 - 4 * u + 1, -6 * u2 + 6 * u, 3 * u2 - 2 * u
    v = (dh00 * p0 + dh01 * p1) / T + dh10 * v0 + dh11 * v1
    return p, v


def swing_target(design, floor_z: float, t: float, t_liftoff: float, t_descent: float | None,
                 p_liftoff, p_land, pos: np.ndarray, vel: np.ndarray) -> None:
    """Swing-foot target (position, velocity) at time ``t`` (world, m and m/s), into ``pos``, ``vel``.

    From the lift-off point ``p_liftoff`` (at ``t_liftoff``) it rises to
    ``design.clearance`` above the floor while moving to above ``p_land`` (cubic Hermite
    over ``design.swing_rise_time``), waits there, and from the descent start
    ``t_descent`` (None: not yet) goes down over ``design.swing_descent_time`` to the
    floor, meeting it at ``design.touchdown_speed`` and continuing below it at that speed
    until contact is detected (the caller switches phase then).
    """
    d = design
    p0, p1 = p_liftoff, p_land
    z_top = floor_z + d.clearance
    s = t - t_liftoff
    T = d.swing_rise_time
    if s <= T:
        for i in range(2):
            pos[i], vel[i] = hermite(p0[i], 0.0, p1[i], 0.0, T, max(s, 0.0))
        pos[2], vel[2] = hermite(p0[2], 0.0, z_top, 0.0, T, max(s, 0.0))
        return
    pos[0], pos[1] = p1[0], p1[1]
    vel[:] = 0.0
    if t_descent is None or t <= t_descent:
        pos[2] = z_top
        return
    s = t - t_descent
    Td = d.swing_descent_time
    if s <= Td:
        pos[2], vel[2] = hermite(z_top, 0.0, floor_z, -d.touchdown_speed, Td, s)
    else:
        pos[2] = floor_z - d.touchdown_speed * (s - Td)
        vel[2] = -d.touchdown_speed
