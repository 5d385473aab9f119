"""The blocks of a contact phase: the support sole F is at rest (Eq. (39)-(40)).

* :class:`CogBlock`            Eq. (20): the COG moves at the SRV, J_G of Eq. (42)
* :class:`SoleRelativeBlock`   the other sole relative to F (held, or carried in a swing)
* :class:`AttitudeBlock`       the torso (base) attitude, its angular velocity by Eq. (39)
* :class:`AngularMomentumBlock` the centroidal angular momentum (n_G of Eq. (2) kept small)
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ...model.kinematics import cog_coefficients, cog_jacobian_support, skew_diff_into
from ...model.robot import SIDES
from .base import Block, gain_buffer, support_side

_log3 = pin.log3


def rotation_error(R_des: np.ndarray, R: np.ndarray) -> np.ndarray:
    """World-axes rotation vector taking R to R_des (log3(R_des R^T)); ndarrays (3, 3)."""
    return _log3(R_des.dot(R.T))


class CogTarget:
    """``velocity``: the COG's strict referential velocity ``ref p_G'`` (m/s, world), Eq. (20)."""

    __slots__ = ("velocity",)

    def __init__(self):
        self.velocity = np.zeros(3)


class CogBlock(Block):
    """COG SRV, Eq. (20): ``J_G θ̇ = ref p_G'`` with J_G of Eq. (42), the support sole at rest."""

    twin = "cog"

    def __init__(self, name: str = "cog"):
        super().__init__(name, 3)
        self._C = {s: cog_coefficients() for s in SIDES}

    def new_target(self):
        return CogTarget()

    def write(self, state, plan, J, v):
        s = support_side(plan)
        cog_jacobian_support(state.Jj_com, state.Jj_foot[s], state.com, state.foot_pos[s], self._C[s], J)
        v[:] = plan.targets[self.name].velocity

    def twin_buffers(self, target, plan):
        return {"velocity": target.velocity}


class SoleRelativeTarget:
    """The other sole's wanted pose in the support sole's frame (``R`` (3, 3), ``p`` (3,) m),
    a feed-forward of its linear velocity (``v_ff`` (3,) m/s, world) and the feedback
    ``gain`` (1/s, a (1,) array)."""

    __slots__ = ("R", "p", "v_ff", "gain")

    def __init__(self):
        self.R = np.eye(3)
        self.p = np.zeros(3)
        self.v_ff = np.zeros(3)
        self.gain = gain_buffer()


class SoleRelativeBlock(Block):
    """Twist of the other sole relative to the support sole (world axes, at the other
    sole's origin), independent of the base motion; rows linear (3) then angular (3):

        J = [J_o - J_s + [(p_o - p_s) x] J_ws ;  J_wo - J_ws]
        v = [v_ff + k (p_s + R_s p - p_o) ;  k log(R_s R R_o^T)]
    """

    twin = "sole_relative"

    def __init__(self, name: str = "foot_rel"):
        super().__init__(name, 6)
        I3 = np.eye(3)
        self._C, self._S = {}, {}
        for k, side in enumerate(SIDES):
            o = 1 - k
            C = np.zeros((6, 12))  # over both soles' Jacobian rows (left, then right)
            C[:3, 6 * k:6 * k + 3] = -I3
            C[:3, 6 * o:6 * o + 3] = I3
            C[3:, 6 * k + 3:6 * k + 6] = -I3
            C[3:, 6 * o + 3:6 * o + 6] = I3
            self._C[side] = C
            self._S[side] = C[:3, 6 * k + 3:6 * k + 6]

    def new_target(self):
        return SoleRelativeTarget()

    def write(self, state, plan, J, v):
        s = support_side(plan)
        o = "right" if s == "left" else "left"
        skew_diff_into(state.foot_pos[o], state.foot_pos[s], self._S[s])
        np.matmul(self._C[s], state.Jj_feet, out=J)
        t = plan.targets[self.name]
        k = t.gain[0]
        Rs = state.foot_rot[s]
        (a, b, c), (d, e, f), (g, h, i) = Rs.tolist()
        x, y, z = t.p.tolist()
        sx, sy, sz = state.foot_pos[s].tolist()
        ox, oy, oz = state.foot_pos[o].tolist()
        fx, fy, fz = t.v_ff.tolist()
        v[:3] = (fx + k * (sx + (a * x + b * y + c * z) - ox), fy + k * (sy + (d * x + e * y + f * z) - oy),
                 fz + k * (sz + (g * x + h * y + i * z) - oz))
        np.multiply(rotation_error(Rs.dot(t.R), state.foot_rot[o]), k, out=v[3:])

    def twin_buffers(self, target, plan):
        return {"R": target.R, "p": target.p, "v_ff": target.v_ff, "gain": target.gain}


class AttitudeTarget:
    """``R`` (3, 3): the torso (base) attitude wanted (world <- base); ``gain`` (1/s)."""

    __slots__ = ("R", "gain")

    def __init__(self):
        self.R = np.eye(3)
        self.gain = gain_buffer()


class AttitudeBlock(Block):
    """World angular velocity of the base, Eq. (39): ``-J_wF θ̇ = k log(R R_base^T)``."""

    twin = "attitude"

    def __init__(self, name: str = "attitude"):
        super().__init__(name, 3)

    def new_target(self):
        return AttitudeTarget()

    def write(self, state, plan, J, v):
        np.negative(state.Jj_foot_ang[support_side(plan)], out=J)
        t = plan.targets[self.name]
        np.multiply(rotation_error(t.R, state.R_base), t.gain[0], out=v)

    def twin_buffers(self, target, plan):
        return {"R": target.R, "gain": target.gain}


class AngularMomentumTarget:
    """``gain`` (1/s): the angular momentum is driven to zero at this rate."""

    __slots__ = ("gain",)

    def __init__(self):
        self.gain = gain_buffer()


class AngularMomentumBlock(Block):
    """Centroidal angular momentum per θ̇, ``A_g,base v_base(θ̇) + A_g,joints``, driven to
    zero: ``v = -k L``. A_g is the centroidal momentum matrix (6 x nv, world axes at the
    COG; a second kinematics pass, only while this block is active); with the support
    sole at rest v_base = -G J_F θ̇, G = [[R_0^T, R_0^T [(p_F - p_0) x]], [0, R_0^T]]."""

    twin = "angular_momentum"

    def __init__(self, name: str = "ang_mom"):
        super().__init__(name, 3)
        self._G = np.zeros((6, 6))  # base twist (base frame) per support-sole twist (LWA), negated
        self._G_tl, self._G_tr, self._G_br = self._G[:3, :3], self._G[:3, 3:], self._G[3:, 3:]
        self._S = np.zeros((3, 3))
        self._C = np.zeros((3, 6))

    def new_target(self):
        return AngularMomentumTarget()

    def write(self, state, plan, J, v):
        s = support_side(plan)
        Ag = state.centroidal_map()
        A = Ag[3:6]
        RT = state.R_base.T
        self._G_tl[:] = RT
        self._G_br[:] = RT
        np.matmul(RT, skew_diff_into(state.foot_pos[s], state.base_pos, self._S), out=self._G_tr)
        np.matmul(A[:, :6], self._G, out=self._C)
        np.matmul(self._C, state.Jj_foot[s], out=J)
        np.subtract(A[:, 6:], J, out=J)
        np.matmul(A, state.v, out=v)
        v *= -plan.targets[self.name].gain[0]

    def twin_buffers(self, target, plan):
        return {"gain": target.gain}
