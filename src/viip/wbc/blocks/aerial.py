"""The blocks of the aerial phase: each sole relative to the base (no support sole)."""

from __future__ import annotations

import numpy as np

from ...model.robot import SIDES
from .base import Block, gain_buffer
from .contact import rotation_error


class SoleToBaseTarget:
    """The sole's wanted orientation ``R`` (3, 3, world) and offset ``d`` (3,) from the COG
    (m, world axes); ``gain`` (1/s)."""

    __slots__ = ("R", "d", "gain")

    def __init__(self):
        self.R = np.eye(3)
        self.d = np.zeros(3)
        self.gain = gain_buffer()


class SoleToBaseBlock(Block):
    """One sole's twist relative to the base (world axes; the joint columns of its Jacobian),
    keeping the sole at its offset ``d`` from the COG with orientation ``R``.

    The rows are the sole's motion relative to the base, so the measured base twist is
    subtracted from the wanted world motion (feed-forward); the base's reaction to the
    legs' own motion (conservation of momentum) is left to the feedback:

        v_lin = p_G' + k (p_G + d - p) - (v_0 + w_0 x (p - p_0)),   v_ang = k log(R R_sole^T) - w_0
    """

    twin = "sole_to_base"

    def __init__(self, side: str, name: str | None = None):
        super().__init__(name or f"foot_{side}_base", 6)
        self.side = side
        self._side_index = np.array([SIDES.index(side)], dtype=np.int64)

    def new_target(self):
        return SoleToBaseTarget()

    def write(self, state, plan, J, v):
        side = self.side
        J[:] = state.Jj_foot[side]
        t = plan.targets[self.name]
        k = t.gain[0]
        # the base's own motion (measured): the sole must move against it relative to the base
        wx, wy, wz = state.R_base.dot(state.v[3:6]).tolist()
        vbx, vby, vbz = state.R_base.dot(state.v[0:3]).tolist()
        bx, by, bz = state.q[0:3].tolist()
        cx, cy, cz = state.com.tolist()
        cvx, cvy, cvz = state.com_vel.tolist()
        px, py, pz = state.foot_pos[side].tolist()
        dx, dy, dz = t.d.tolist()
        rx, ry, rz = px - bx, py - by, pz - bz
        v[:3] = (cvx + k * (cx + dx - px) - vbx - (wy * rz - wz * ry),
                 cvy + k * (cy + dy - py) - vby - (wz * rx - wx * rz),
                 cvz + k * (cz + dz - pz) - vbz - (wx * ry - wy * rx))
        ex, ey, ez = rotation_error(t.R, state.foot_rot[side]).tolist()
        v[3:] = (k * ex - wx, k * ey - wy, k * ez - wz)

    def twin_buffers(self, target, plan):
        return {"R": target.R, "d": target.d, "gain": target.gain, "side": self._side_index}
