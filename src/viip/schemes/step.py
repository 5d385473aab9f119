"""Stepping on the whole robot by MVIIP model control (Section 5, Eq. 25-34).

The leg law is ``MviipStepper`` — the same object the point-mass model uses —
(``viip.laws.mviip.stepper``) fed with the measured COG, the sole centres as the feet and
the ankle force sensors as the contact state. Its referential COG acceleration (Eq. 34) becomes the COG block
(Eq. 20) through the SRV, with the supporting sole eliminated (Eq. 42). Each tick:

    kicking sole in contact   -> 'foot_rel' holds it where it is (relative to S)
    kicking sole in the air   -> 'foot_rel' carries it along the stepper's swing target
    kicking sole landed       -> 'foot_rel' holds its pose relative to S at the touchdown
    always                    -> COG SRV, torso attitude, upper-body posture

The law is planar (frontal plane); the sagittal direction (x) is kept by ZMP manipulation
toward the soles' centre, as in the other schemes. The feed-forward torque realizes the
summed leg forces (Eq. 34's numerator) at the ZMP they imply.

Leg K's contact flag: in contact before the swing (it leaves the floor when its force
reaches zero, Eq. 25), from the ankle sensor during the swing, and latched in contact from
the touchdown on (design II starts at zero force: reading the unloaded sole as 'in the
air' would keep f_K at zero and the robot fell over K). At the touchdown the sagittal
ZMP target moves to the landing stance, and leg K's sole is held from then on at its pose
relative to S's sole at the touchdown (both on the floor, the two soles move as one: held
at a pose fixed in the world instead, S's sole was free to roll under the body, and it did,
onto its inner edge, lifting it 0.5-1.3 s after the touchdown). The commanded leg forces and lengths go into
the run log every tick (``log_fields``). Measured numbers: docs/step.md, "hoap1".
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from ..laws.mviip.step_design import StepDesign
from ..laws.mviip.stance import stance_point
from ..laws.mviip.stepper import LANDING, STEP_PHASES, SWING, MviipStepper
from .base import Scheme, TaskGains


class StepScheme(Scheme):
    """MVIIP step: leg S (supporting) and leg K (kicking); ``support`` names S's side.

    ``step_length`` moves the landing point forward (+x) by that much.
    """

    phase_names = tuple(STEP_PHASES)
    #: per tick, order (K, S): commanded leg forces (N), leg lengths (m; l_K to the foot
    #: also in the air), neutral lengths (m; ref l_K NaN in the swing, ref l_S NaN when the
    #: S law holds no length)
    log_fields = {"leg_force": (2,), "leg_length": (2,), "leg_ref_length": (2,)}

    def __init__(self, design: StepDesign | None = None, support="right", step_length=0.0,
                 touchdown_force_ratio=0.1, tasks: TaskGains | None = None, sole_braking=True, **kw):
        super().__init__(tasks, **kw)
        if support not in ("left", "right"):
            raise ParameterError(f"support: got {support!r}; must be 'left' or 'right'")
        if not math.isfinite(step_length):
            raise ParameterError(f"step length: got {step_length} m; must be finite")
        self.support = support
        self.kick = "left" if support == "right" else "right"
        self.step_length = float(step_length)
        d = design or StepDesign()
        if self.step_length:
            off = tuple(d.landing_offset)
            d = StepDesign(**{**d.as_dict(), "landing_offset": (off[0] + self.step_length, off[1], off[2])})
        self.design = d
        self.touchdown_force_ratio = float(touchdown_force_ratio)
        self.sole_braking = bool(sole_braking)
        self.f_K = self.f_S = math.nan

    def params(self):
        return {"support": self.support, "kick": self.kick, "step_length": self.step_length,
                "design": self.design.as_dict(), "touchdown_force_ratio": self.touchdown_force_ratio,
                "sole_braking": self.sole_braking}

    def results(self):
        sp = self.stepper
        return {"events": dict(sp.events), "design_values": dict(sp.design_values)}

    def reset(self, st, plan, dt):
        self._reset_common(st, plan, dt)
        self.m, self.g = st.robot.mass, st.robot.gravity
        self.stepper = MviipStepper(self.design, m=self.m, g=self.g, floor_z=st.floor_z)
        self.stepper.reset(st.t, st.com, st.foot_pos[self.kick], st.foot_pos[self.support])
        self.R_kick = st.foot_rot[self.kick].copy()
        self.hold_pos = st.foot_pos[self.kick].copy()
        self.xy_ref = 0.5 * (st.foot_pos["left"][:2] + st.foot_pos["right"][:2])
        self.phase = plan.phase = 0
        self._k_idx = 0 if self.kick == "left" else 1
        self._landed = False
        self._rel_p = np.zeros(3)  # leg K's sole in S's sole frame from the touchdown on
        self._rel_R = np.eye(3)
        self._acc = np.zeros(3)
        plan.log = {name: np.full(shape, np.nan) for name, shape in self.log_fields.items()}

    def step(self, st):
        plan = self.plan
        m, g = self.m, self.g
        mg = m * g
        # Leg S supports by definition (whether it really stays down is scored from truth).
        # Leg K leaves the floor when its force reaches zero (Eq. 25): before the swing it
        # counts as in contact; in the swing the ankle sensor says when it lands; from the
        # touchdown on it is in contact again (latched: a leg commanded to carry no load yet,
        # as at the start of design II, must not read as 'in the air' and so never be loaded).
        sp = self.stepper
        in_swing = sp.phase == SWING
        contact_K = (not in_swing) or bool(st.fz[self._k_idx] > self.touchdown_force_ratio * mg)
        pK, pS = st.foot_pos[self.kick], st.foot_pos[self.support]
        cmd = sp.step(st.t, st.com, st.com_vel, pK, pS, contact_K, True)
        if cmd.phase >= LANDING and not self._landed:  # touchdown: the new stance
            self._on_touchdown(st)
        self.phase = plan.phase = cmd.phase
        self.f_K, self.f_S = cmd.f_K, cmd.f_S
        log = plan.log
        log["leg_force"][:] = (cmd.f_K, cmd.f_S)
        log["leg_length"][:] = (sp.l_K, sp.l_S)
        log["leg_ref_length"][:] = (sp.l_ref_K, sp.l_ref_S if sp.holds_support_length else math.nan)
        a = self._acc
        a[:] = cmd.acc  # Eq. (34)
        # sagittal direction: ZMP manipulation toward the soles' centre (the law is planar)
        swing = cmd.phase_name == "swing"
        feet = (self.support,) if swing else ("left", "right")
        poly = self.support_polygon(st, feet)
        fz = max(m * (a[2] + g), 0.05 * mg)
        ax = self.horizontal.step(st, fz, poly, self.xy_ref)
        a[0] = ax[0]
        if swing and self.sole_braking:
            # a real sole is not the model's point foot: in single support the ZMP may sit
            # anywhere on S's sole, and manipulating it toward the stance centre brakes the
            # COG before it passes over S (which the point-mass law leaves to luck)
            a[1] = ax[1]
        # ---- blocks: support sole eliminated (Eq. 42); leg K's sole relative to it
        self.plan_contact(st, a, self.support)
        sole = self._sole
        Rs = st.foot_rot[self.support]
        if self._landed:  # both soles down: K where it landed, relative to S
            sole.v_ff[:] = 0.0
            sole.p[:] = self._rel_p
            sole.R[:] = self._rel_R
        else:
            if swing and cmd.swing_pos is not None:
                target = cmd.swing_pos
                sole.v_ff[:] = cmd.swing_vel
                self.hold_pos = cmd.swing_pos.copy()
            else:  # on the floor before the kick: hold the start point
                target = self.hold_pos
                sole.v_ff[:] = 0.0
            sole.p[:] = Rs.T @ (target - pS)
            sole.R[:] = Rs.T @ self.R_kick
        # ---- feed-forward: the leg forces at the ZMP they imply
        fKv = cmd.f_K * sp.d_K
        fSv = cmd.f_S * sp.d_S
        F = fKv + fSv
        if F[2] > 1e-6:
            zmp = (fKv[2] * pK[:2] + fSv[2] * pS[:2]) / F[2]
        else:
            zmp = pS[:2].copy()
        zmp[0] = self.horizontal.zmp_ref[0]
        plan.set_feedforward(F, zmp, feet)
        plan.fz_ref = F[2]
        plan.com_ref[:] = np.nan
        return plan

    def _on_touchdown(self, st):
        """Leg K is down at its landing point: hold it there, and aim the sagittal ZMP
        manipulation at the landing stance (the stepper's COG target in the plane of the
        new feet), so that with a step length the COG moves onto the new stance."""
        self._landed = True
        sp = self.stepper
        pK, pS = st.foot_pos[self.kick], st.foot_pos[self.support]
        self.hold_pos = pK.copy()
        Rs = st.foot_rot[self.support]
        self._rel_p[:] = Rs.T @ (pK - pS)
        self._rel_R[:] = Rs.T @ self.R_kick
        try:
            p_land = stance_point(pS, pK, sp.l_ref_S, sp.design_values["l_land"])
            self.xy_ref = p_land[:2].copy()
        except (ValueError, TypeError):
            self.xy_ref = 0.5 * (pK[:2] + pS[:2])
