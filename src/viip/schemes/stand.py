"""Standing: VIIP standing impedance (III, Eq. 13-15) and ZMP manipulation, both feet planted."""

from __future__ import annotations

import math

from ..errors import ParameterError
from ..laws.vertical import standing_impedance
from .base import Scheme, TaskGains


class StandScheme(Scheme):
    """Stand at a commanded COG height above the floor with the standing impedance.

    Parameters
    ----------
    height : float
        Referential COG height above the floor, m (> 0).
    omega, zeta : float
        Vertical impedance: K_Pz = omega^2, K_Dz = 2 zeta omega (Eq. 13), over-damped
        (zeta > 1, Eq. 14).
    fz_min_ratio : float
        ref f_z >= fz_min_ratio m g (Eq. 15).
    """

    phase_names = ("stand",)

    def __init__(self, height=0.22, omega=12.0, zeta=1.2, fz_min_ratio=0.1,
                 tasks: TaskGains | None = None, use_ang_mom=False, **kw):
        super().__init__(tasks, **kw)
        if not (math.isfinite(height) and height > 0):
            raise ParameterError(f"height: got {height} m; must be finite and > 0")
        self.height = float(height)
        self.omega, self.zeta, self.fz_min_ratio = float(omega), float(zeta), float(fz_min_ratio)
        self.use_ang_mom = use_ang_mom

    def params(self):
        return {"height": self.height, "omega": self.omega, "zeta": self.zeta,
                "fz_min_ratio": self.fz_min_ratio, "use_ang_mom": self.use_ang_mom}

    def reset(self, st, plan, dt):
        self._reset_common(st, plan, dt)
        self.impedance = standing_impedance(st.floor_z + self.height, omega=self.omega, zeta=self.zeta,
                                            fz_min_ratio=self.fz_min_ratio, m=st.robot.mass)
        self.polygon = self.support_polygon(st)
        self.xy_ref = 0.5 * (st.foot_pos["left"][:2] + st.foot_pos["right"][:2])
        self.phase = plan.phase = 0

    def step(self, st):
        m, g = st.robot.mass, st.robot.gravity
        # the floor under the robot may move: the referential height follows the soles
        self.impedance.z_ref = st.floor_z + self.height
        fz = self.impedance.fz_ref(st.com[2], st.com_vel[2], m, g)       # Eq. (8), (15)
        a = self.horizontal.step(st, fz, self.polygon, self.xy_ref)      # Eq. (16)-(19)
        self.plan_contact(st, a, "left", use_ang_mom=self.use_ang_mom)
        self.contact_feedforward(a, m, g, fz, self.impedance.z_ref)
        return self.plan
