"""The foothold at the sole's centre of pressure (docs/estimation.md, "Foothold at the centre
of pressure").

A sole is not a point: loaded on one edge (the kick's last moments, a landing on the heel, a
sole rocking under a shifting load) it turns about that edge, and its centre rises and moves
while the edge stays where it is. The filter's foothold is therefore the sole's material point
under its centre of pressure (COP), ``c`` in the sole frame (on the sole plane, z = 0), from the
ankle F/T wrench: with the force ``f`` and moment ``n`` at the sensor's origin, in the sole
frame ``f_s = R_fs f``, ``n_o = R_fs n + r x f_s`` about the sole origin (``R_fs``, ``r``: the
sensor's rotation and origin in the sole frame, a rigid placement), the COP is

    c_x = -n_o,y / f_s,z,    c_y = n_o,x / f_s,z                                  (COP)

clamped into the sole's rectangle. When the COP moves on a flat sole the foothold is a
different material point: the filter moves it by ``R R_s (c_new - c_old)`` and measures the new
point through the leg kinematics, the same displacement on both sides of the innovation, which
is unchanged to the last bit (the measurement carries no information about the relabelling, and
the COP's noise and offset do not enter it). When the sole turns about its loaded edge the COP
is at that edge and the foothold stays put.
"""

from __future__ import annotations

import math

import numpy as np


def sole_cop(force, moment, R_fs, r_fs, half_extents, out) -> bool:
    """Write the COP (sole frame, m; z = 0) of the wrench ``force``, ``moment`` (3,) each, the
    sensor frame at its origin) into ``out`` and return True; with a normal force not above 0
    return False and leave ``out``. ``R_fs`` (3, 3) sole <- sensor, ``r_fs`` (3,) the sensor's
    origin in the sole frame; ``half_extents`` (2,) the sole's half length and width (m) about
    its origin, or None (no clamp)."""
    f0, f1, f2 = (float(x) for x in force)
    n0, n1, n2 = (float(x) for x in moment)
    fs = [R_fs[i, 0] * f0 + R_fs[i, 1] * f1 + R_fs[i, 2] * f2 for i in range(3)]
    ns = [R_fs[i, 0] * n0 + R_fs[i, 1] * n1 + R_fs[i, 2] * n2 for i in range(3)]
    if not fs[2] > 0.0:
        return False
    rx, ry, rz = float(r_fs[0]), float(r_fs[1]), float(r_fs[2])
    mx = ns[0] + ry * fs[2] - rz * fs[1]
    my = ns[1] + rz * fs[0] - rx * fs[2]
    cx = -my / fs[2]
    cy = mx / fs[2]
    if half_extents is not None:
        hx, hy = float(half_extents[0]), float(half_extents[1])
        cx = min(max(cx, -hx), hx)
        cy = min(max(cy, -hy), hy)
    out[0], out[1], out[2] = cx, cy, 0.0
    return True


class SolePoints:
    """The footholds' sole points (``cop`` (2, 3), sole frames) and their change since the
    filter last moved its footholds (``step``); ``R_fs`` (2, 3, 3), ``r_fs`` (2, 3) the F/T
    frames in the sole frames, ``half_extents`` (2,) the soles' rectangle or None."""

    def __init__(self, R_fs, r_fs, half_extents=None):
        self.R_fs, self.r_fs = R_fs, r_fs
        self.half = None if half_extents is None else np.asarray(half_extents, dtype=float).copy()
        self.cop = np.zeros((2, 3))
        self.step = np.zeros((2, 3))
        self._c = np.zeros(3)

    def update(self, force, moment, fz_min: float) -> None:
        """Each sole pressing with more than ``fz_min`` (N) takes its COP (``sole_cop``) and adds
        the change to ``step``; a sole at or below it, or non-finite moments, keep their points.
        ``force``, ``moment`` (2, 3): the F/T wrenches (sensor frames, at their origins)."""
        if not math.isfinite(float(np.sum(moment))):
            return
        c = self._c
        for k in range(2):
            if float(force[k][2]) > fz_min and sole_cop(force[k], moment[k], self.R_fs[k], self.r_fs[k], self.half, c):
                self.step[k] += c - self.cop[k]
                self.cop[k] = c


def sensor_in_sole(pin_model, foot_frame_ids, sensor_frame_ids):
    """(R (2, 3, 3), r (2, 3)): each ankle F/T frame in its sole frame (sole <- sensor); the
    identity and zero without ``sensor_frame_ids``. The two frames must be on the same joint."""
    R = np.tile(np.eye(3), (2, 1, 1))
    r = np.zeros((2, 3))
    if sensor_frame_ids is None:
        return R, r
    for k, s in enumerate(("left", "right")):
        fs, ff = pin_model.frames[int(sensor_frame_ids[s])], pin_model.frames[int(foot_frame_ids[k])]
        if fs.parentJoint != ff.parentJoint:
            raise ValueError(f"sensor_frame_ids: the {s} F/T frame {fs.name!r} is not on the sole's joint")
        M = ff.placement.inverse() * fs.placement
        R[k] = M.rotation
        r[k] = M.translation
    return R, r
