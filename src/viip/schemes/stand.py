"""Standing: VIIP standing impedance (III, Eq. 13-15) and ZMP manipulation, both feet planted;
with ``max_steps > 0``, reactive MVIIP steps when the capture point says standing cannot
stop the COG (:mod:`.reactive`)."""

from __future__ import annotations

import math

from ..errors import ParameterError
from ..laws.vertical import standing_impedance
from ..laws.zmp import HorizontalLaw
from .base import Scheme, TaskGains
from .reactive import LOG_FIELDS, STEP_PHASES, ReactiveStepping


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
    max_steps : int
        Reactive steps the stand may take (0: never steps; the scheme is then exactly the
        one without stepping).
    stepping : ReactiveStepping, optional
        Its decision, step design and reach (default: ``ReactiveStepping(max_steps)``).
    step_horizontal : HorizontalLaw, optional
        The ZMP manipulation while stepping is possible (default q1 = 0.3, q2 = 1: a
        gentler return, so that a small push keeps both soles loaded; docs/step.md).
    """

    phase_names = ("stand",)

    def __init__(self, height=0.22, omega=12.0, zeta=1.2, fz_min_ratio=0.1,
                 tasks: TaskGains | None = None, use_ang_mom=False, max_steps: int = 0,
                 stepping: ReactiveStepping | None = None, step_horizontal: HorizontalLaw | None = None, **kw):
        if max_steps and isinstance(max_steps, int) and not isinstance(max_steps, bool):
            kw.setdefault("srv_tau", 0.05)  # the braking a step needs is realized (docs/step.md)
        super().__init__(tasks, **kw)
        if not (math.isfinite(height) and height > 0):
            raise ParameterError(f"height: got {height} m; must be finite and > 0")
        if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 0:
            raise ParameterError(f"max_steps: got {max_steps!r}; must be an integer >= 0")
        self.height = float(height)
        self.omega, self.zeta, self.fz_min_ratio = float(omega), float(zeta), float(fz_min_ratio)
        self.use_ang_mom = use_ang_mom
        self.max_steps = max_steps
        self.stepping = None
        if max_steps > 0:
            self.stepping = stepping or ReactiveStepping(max_steps)
            self.stepping.max_steps = max_steps
            self.phase_names = ("stand",) + STEP_PHASES
            self.log_fields = dict(LOG_FIELDS)
            self.horizontal = step_horizontal or HorizontalLaw(q1=0.3, q2=1.0)

    def params(self):
        out = {"height": self.height, "omega": self.omega, "zeta": self.zeta,
               "fz_min_ratio": self.fz_min_ratio, "use_ang_mom": self.use_ang_mom}
        if self.stepping is not None:
            out["stepping"] = self.stepping.params()
        return out

    def results(self):
        return {"step_log": list(self.stepping.steps)} if self.stepping is not None else {}

    def reset(self, st, plan, dt):
        self._reset_common(st, plan, dt)
        self.impedance = standing_impedance(st.floor_z + self.height, omega=self.omega, zeta=self.zeta,
                                            fz_min_ratio=self.fz_min_ratio, m=st.robot.mass)
        self.polygon = self.support_polygon(st)
        self.xy_ref = 0.5 * (st.foot_pos["left"][:2] + st.foot_pos["right"][:2])
        self.phase = plan.phase = 0
        self._twin_key = None
        if self.stepping is not None:
            plan.log = {}
            self.stepping.reset(self, st, plan)
        else:  # the contact tick below, compiled (Core.contact), where the core serves
            self.bind_contact_twin(st, self.impedance, "left")
        self._twin_active = self._contact_sets[bool(self.use_ang_mom)]

    def step(self, st):
        # the floor under the robot may move: the referential height follows the soles
        imp = self.impedance
        floor_z = st.floor_z
        imp.z_ref = z_ref = floor_z + self.height
        r = self.stepping
        if r is not None:
            r.observe(st)
            if (r.active or r.decide(st)) and r.plan_step(st):
                return self.plan
            self.polygon, self.xy_ref = r.polygon, r.xy_ref
            self.phase = self.plan.phase = 0
            support = r.standing_support(st)
            # standing between steps: the same contact tick, on the stance and the loaded sole
            twin = self.contact_twin_for(st, imp, support) if st.core is not None else None
        else:
            support = "left"
            twin = self.contact_twin
        if twin is not None:  # the four lines below in one call (NaN: outside its domain)
            fz = twin.contact(floor_z, z_ref, imp.zd_ref, imp.K_Pz)
            if fz == fz:
                plan = self.plan
                plan.active = self._twin_active  # what contact_set does, inlined
                if self.use_ang_mom:
                    plan.set_weight("ang_mom", self.tasks.w_ang_mom)
                plan.fz_ref = fz
                return plan
        m, g = st.robot.mass, st.robot.gravity
        fz = self.impedance.fz_ref(st.com[2], st.com_vel[2], m, g)       # Eq. (8), (15)
        a = self.horizontal.step(st, fz, self.polygon, self.xy_ref)      # Eq. (16)-(19)
        self.plan_contact(st, a, support, use_ang_mom=self.use_ang_mom)
        self.contact_feedforward(a, m, g, fz, self.impedance.z_ref)
        return self.plan
