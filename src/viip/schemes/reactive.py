"""Reactive MVIIP steps inside a contact scheme, decided each tick from the measured state.

A scheme that stands on two soles (the stand, the jump after its landing, a walk between
its steps) owns a :class:`ReactiveStepping`. Each tick it gives it the state:

* **observe**: the capture point ``xi = p + p'/omega`` of the measured COG
  (:func:`viip.laws.mviip.capture.capture_point`);
* **decide** (standing): while ``xi`` lies inside the support polygon shrunk by
  ``step_margin``, standing (the ZMP manipulation, Eq. (16)-(19)) can stop the COG and
  nothing happens. Once it leaves it -- and steps remain -- a step is chosen
  (:func:`viip.laws.mviip.footstep.choose_step`: the swing leg, the landing point beyond
  the capture point predicted at the touchdown, clipped to the leg's reach, clear of the
  other sole) and started;
* **step**: a :class:`viip.laws.mviip.placed_step.PlacedStep` -- the kick from leg K's
  impedance (design I, Eq. (25), (30)), S by Eq. (26), the COG by Eq. (34) -- with the
  component of the COG acceleration across the plane of the feet from the ZMP
  manipulation on both soles (the law is planar, as in :mod:`.step`); in the swing the
  horizontal COG from the ZMP manipulation on S's sole (a sole brakes, a point foot
  cannot) and the foot carried to the landing point, which follows the capture point
  until shortly before the touchdown. At the touchdown the new stance is the two soles
  where they are, the COG reference their midpoint, and the decision runs again (a
  further step if the capture point is still outside).

The scheme keeps its own vertical law while standing; in a step leg S's length is held
(Eq. (26) with the centripetal term and a PID, docs/step.md).
"""

from __future__ import annotations

import math

import numpy as np

from ..laws.mviip.capture import CaptureRegion, box_zmp_law, pendulum_rate, rollout_capture_point
from ..laws.mviip.footstep import StepReach, choose_step, landing_point
from ..laws.mviip.placed_step import DOWN, KICK, SWING, PlacedStep, PlacedStepDesign
from ..laws.zmp import HorizontalLaw
from ..model.robot import SIDES

#: the phase names a stepping scheme adds to its own
STEP_PHASES = ("kick", "swing")
#: per tick: the capture point (m, world xy), the decision (0 standing, 1 stepping), the
#: swing leg (0 left, 1 right, NaN none) and its landing target (m, world xy, NaN none)
LOG_FIELDS = {"capture_point": (2,), "step_decision": (), "swing_leg": (), "landing_target": (2,)}


def _yaw(R) -> float:
    return math.atan2(R[1, 0], R[0, 0])


def _yaw_matrix(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array(((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))


class ReactiveStepping:
    """Decides and runs reactive MVIIP steps for a host scheme (module docstring).

    Parameters
    ----------
    max_steps : int
        Steps it may take in the run (0: never steps).
    design : PlacedStepDesign
    reach : StepReach
    step_margin : float
        A step is decided when the capture point is less than this (m) inside the support
        polygon (4 mm: the ZMP's own margin, where the ZMP can no longer be put under it).
    touchdown_force_ratio : float
        The swing foot is down when its ankle sensor reads this share of the weight.
    dwell : float
        No new step decided within this time (s) of a touchdown.
    confirm : float
        A step is decided once the capture point has stayed outside the capture region on
        every tick for this long (s; 0: the first tick outside). A push keeps it outside;
        the noise of a measured velocity (0.1 m/s white is 15 mm of capture point on hoap1)
        takes it out for a tick or two: with 0.002 (three ticks at 1 kHz) such noise starts
        no step (docs/step.md, "Measured velocity noise").
    restance : float or None
        This long (s) after a touchdown the stance is taken again where the soles are then
        (its polygon, the COG reference at their midpoint, the sole held): a sole that slid or
        turned in the landing moved the midpoint the COG must end over (None: never).
    k_swing : float or None
        The swing foot's gain (1/s) towards its target while it swings (None: the host's
        ``k_foot``): the landing point is a few mm nearer with the foot held stiffer.
    """

    def __init__(self, max_steps: int = 4, design: PlacedStepDesign | None = None, reach: StepReach | None = None,
                 step_margin: float = 0.004, touchdown_force_ratio: float = 0.1, dwell: float = 0.02,
                 kick_time: float = 0.03, use_ang_mom: bool = True, single_support_margin: float = 0.016,
                 replan: float = 0.01, confirm: float = 0.0, restance: float | None = 0.3,
                 k_swing: float | None = 40.0):
        self.max_steps = int(max_steps)
        self.design = design or PlacedStepDesign()
        self.reach = reach or StepReach()
        self.step_margin = float(step_margin)
        self.touchdown_force_ratio = float(touchdown_force_ratio)
        self.dwell = float(dwell)
        self.kick_time = float(kick_time)
        self.use_ang_mom = bool(use_ang_mom)
        self.single_support_margin = float(single_support_margin)
        self.w_ang_mom = None
        self.replan = float(replan)
        self.confirm = float(confirm)
        self.restance = None if restance is None else float(restance)
        self.k_swing = None if k_swing is None else float(k_swing)
        self.steps: list[dict] = []
        self.xi = (math.nan, math.nan)

    def params(self) -> dict:
        return {"max_steps": self.max_steps, "design": self.design.as_dict(), "reach": self.reach.as_dict(),
                "step_margin": self.step_margin, "touchdown_force_ratio": self.touchdown_force_ratio,
                "dwell": self.dwell, "kick_time": self.kick_time, "use_ang_mom": self.use_ang_mom,
                "single_support_margin": self.single_support_margin, "replan": self.replan,
                "confirm": self.confirm, "restance": self.restance, "k_swing": self.k_swing}

    # -- set-up ----------------------------------------------------------------------------
    def reset(self, host, st, plan) -> None:
        self.host = host
        self.plan = plan
        self.phase_ids = tuple(host.phase_names.index(p) for p in STEP_PHASES)
        self.m, self.g = st.robot.mass, st.robot.gravity
        self.half = tuple(float(x) for x in st.robot.sole_half_extents)
        self.stepper = PlacedStep(self.design, self.m, self.g)
        law = host.horizontal.manipulator
        self.single = HorizontalLaw(law.q1, law.q2, self.single_support_margin)  # one sole: off its edges
        self.single.bind(st.core)
        self.steps = []
        self.active = False
        self.kick = self.support = None
        self.t_touchdown = -math.inf
        self._t_restance = math.inf
        self.t_outside = math.inf
        self._acc = np.zeros(3)
        self._F = np.zeros(3)
        self._twist_S = np.zeros(6)
        self.step_xy_ref = np.zeros(2)
        self._hold = np.zeros(3)
        self._R_land = np.eye(3)
        plan.log.update({name: np.full(shape, np.nan) for name, shape in LOG_FIELDS.items()})
        self._log = plan.log
        self.new_stance(st, "left")

    def new_stance(self, st, support: str) -> None:
        """Stand on the two soles where they are: their polygon, its capture region, the
        COG reference at their midpoint; the other sole held relative to ``support``."""
        self.stance_pos = {s: st.foot_pos[s].copy() for s in SIDES}
        self.stance_R = {s: _yaw_matrix(_yaw(st.foot_rot[s])) for s in SIDES}  # held flat
        for s in SIDES:
            self.stance_pos[s][2] = st.floor_z
        self._hold_other(support)
        self.polygon = self.host.support_polygon(st)
        self.region = CaptureRegion(self.polygon, self.step_margin)
        self.t_outside = math.inf  # the new region's own confirmation
        self.xy_ref = 0.5 * (st.foot_pos["left"][:2] + st.foot_pos["right"][:2])

    def _hold_other(self, support: str) -> None:
        """The other sole held where the stance put it, relative to ``support``."""
        self.stand_support = support
        other = "right" if support == "left" else "left"
        Rs = self.stance_R[support]
        sole = self.host.sole_target
        sole.R[:] = Rs.T @ self.stance_R[other]
        sole.p[:] = Rs.T @ (self.stance_pos[other] - self.stance_pos[support])
        sole.v_ff[:] = 0.0

    def standing_support(self, st) -> str:
        """The sole the contact blocks take as at rest while standing: the one carrying
        the load (switched when the other carries 60 % of it), so that the sole a push
        unloads is the one held relative to it, not the one the solution assumes still."""
        fl, fr = st.fz.tolist()
        tot = fl + fr
        if tot > 0.0:
            share = (fl if self.stand_support == "left" else fr) / tot
            if share < 0.4:
                self._hold_other("right" if self.stand_support == "left" else "left")
        return self.stand_support

    @property
    def steps_taken(self) -> int:
        return len(self.steps)

    # -- per tick ----------------------------------------------------------------------------
    def observe(self, st) -> tuple[float, float]:
        """The capture point of the measured state (logged)."""
        c, v = st.com.tolist(), st.com_vel.tolist()
        w = pendulum_rate(c[2], st.floor_z, self.g)
        self.omega = w
        self.xi = (c[0] + v[0] / w, c[1] + v[1] / w)
        log = self._log
        log["capture_point"][:] = self.xi
        return self.xi

    def decide(self, st) -> bool:
        """Standing: start a step when the capture point has left the capture region (and
        stayed out for ``confirm`` s)."""
        log = self._log
        if st.t >= self._t_restance:  # the soles have settled after the touchdown: stand where they are now
            self._t_restance = math.inf
            self.new_stance(st, self.stand_support)
        if self.region.depth(self.xi[0], self.xi[1]) >= 0.0:
            self.t_outside = math.inf
        elif self.t_outside == math.inf:
            self.t_outside = st.t
        if st.t - self.t_outside < self.confirm - 1e-9 or len(self.steps) >= self.max_steps or st.t - self.t_touchdown < self.dwell:
            log["step_decision"][...] = 0.0
            log["swing_leg"][...] = math.nan
            log["landing_target"][:] = math.nan
            return False
        self.t_outside = math.inf
        self._start(st)
        return True

    def _start(self, st) -> None:
        """The reactive step: the leg and landing point that stop the COG best."""
        feet = {s: st.foot_pos[s][:2].tolist() for s in SIDES}
        yaws = {s: _yaw(st.foot_rot[s]) for s in SIDES}
        mg = self.m * self.g
        loaded = {s: st.fz[k] > 0.2 * mg for k, s in enumerate(SIDES)}

        def predict(kick, support):
            T = self.design.swing_time + (self.kick_time if loaded[kick] else 0.0)
            return self.predict(st, feet[support], yaws[support], self.xy_ref, T)

        ch = choose_step(predict, feet, yaws, self.half, self.reach)
        self.start_step(st, ch.kick, ch.landing, ch.yaw, self.xy_ref)
        self._near = ch.near
        self.steps[-1].update(xi_touchdown=[float(x) for x in ch.xi_touchdown], depth=float(ch.depth),
                              clipped=bool(ch.clipped), near=bool(ch.near))

    def predict(self, st, support_xy, support_yaw: float, xy_ref, T: float):
        """The capture point at a touchdown ``T`` s from now, the COG braked meanwhile by the
        swing's law on the sole at ``support_xy`` (:func:`rollout_capture_point`), and the
        ZMP that law puts down now."""
        law = self.single.manipulator
        zmp_law = box_zmp_law(law.k1, law.qsum / self.omega, xy_ref, support_xy, support_yaw, self.half,
                              self.single_support_margin)
        c, v = st.com.tolist(), st.com_vel.tolist()
        xt = rollout_capture_point(c, v, self.omega, T, zmp_law)
        return xt, zmp_law(c[0], c[1], v[0], v[1])

    def start_step(self, st, kick: str, landing, yaw: float, xy_ref, nominal: bool = False, placement=None) -> None:
        """Start an MVIIP step of leg ``kick`` to the sole centre ``landing`` (x, y) at
        ``yaw``, the COG steered towards ``xy_ref`` meanwhile. ``nominal``: the landing point
        is a plan (a walk's footprint), kept while it still holds the capture point;
        ``placement(xt) -> (x, y)`` moves that plan with the capture point ``xt`` predicted at
        the touchdown (a walk's foot placement)."""
        self.kick, self.support = kick, ("right" if kick == "left" else "left")
        self._k_idx = SIDES.index(kick)
        self._side = 1.0 if kick == "left" else -1.0
        self._yaw_land = float(yaw)
        self._R_land[:] = _yaw_matrix(self._yaw_land)
        self._nominal = (float(landing[0]), float(landing[1])) if nominal else None
        self._placement = placement
        self._near = False
        self.step_xy_ref[:] = (float(xy_ref[0]), float(xy_ref[1]))
        self._hold[:] = st.foot_pos[kick]
        self._R_hold = st.foot_rot[kick].copy()
        pK, pS = st.foot_pos[kick], st.foot_pos[self.support]
        self.stepper.start(st.t, st.com, st.com_vel, pK, pS, landing, st.floor_z, getattr(self.host, "height", None))
        self._next_replan = st.t + self.replan - 1e-9
        self._poly_S = None
        self.active = True
        self.steps.append({"kick": kick, "support": self.support, "decided": float(st.t),
                           "xi": [float(self.xi[0]), float(self.xi[1])], "planned": [float(x) for x in landing],
                           "nominal": bool(nominal), "liftoff": None, "touchdown": None, "target": None,
                           "abandoned": False, "design_values": dict(self.stepper.values)})

    def plan_step(self, st) -> bool:
        """One tick of the step in progress, written into the host's plan; False when the
        step ended this tick (the new stance is set: the host plans standing)."""
        ps, host, plan = self.stepper, self.host, self.plan
        K, S = self.kick, self.support
        pK, pS = st.foot_pos[K], st.foot_pos[S]
        mg = self.m * self.g
        if ps.phase == SWING:
            contact_K = bool(st.fz[self._k_idx] > self.touchdown_force_ratio * mg)
        else:
            contact_K = bool(st.in_contact[self._k_idx])
        ph = ps.update(st.t, st.com, st.com_vel, pK, pS, contact_K)
        rec = self.steps[-1]
        if ph == SWING and rec["liftoff"] is None:
            rec["liftoff"] = float(st.t)
        if ph == DOWN or ps.kick_expired(st.t):
            self._end_step(st, abandoned=ph != DOWN)
            return False
        self._retarget(st, pS)
        log = self._log
        log["step_decision"][...] = 1.0
        log["swing_leg"][...] = float(self._k_idx)
        log["landing_target"][:] = ps.landing
        a = self._acc
        a[:] = ps.acc                                     # Eq. (34)
        fz = max(self.m * (a[2] + self.g), 0.05 * mg)
        if ph == KICK:
            # across the plane of the feet: ZMP manipulation on both soles (the law is planar)
            ux, uy = float(pK[0] - pS[0]), float(pK[1] - pS[1])
            n = math.hypot(ux, uy)
            nx, ny = -uy / n, ux / n
            az = host.horizontal.step(st, fz, self.polygon, self.step_xy_ref)
            d = (az[0] - a[0]) * nx + (az[1] - a[1]) * ny
            a[0] += d * nx
            a[1] += d * ny
            feet = SIDES
        else:  # single support: the sole of S brakes the COG towards the stance it left
            if self._poly_S is None:  # S's sole stays where it is for the step
                self._poly_S = host.support_polygon(st, (S,))
            az = self.single.step(st, fz, self._poly_S, self.step_xy_ref)
            a[0], a[1] = az[0], az[1]
            feet = (S,)
        host.plan_contact(st, a, S, use_ang_mom=self.use_ang_mom, w_ang_mom=self.w_ang_mom)
        sole = host.sole_target
        Rs = st.foot_rot[S]
        if ph == SWING:
            pos, vel = ps.swing_target(st.t)
            if self._nominal is None:  # a reactive step (a walk's steps keep their own tuning)
                if self.k_swing is not None:
                    sole.gain[0] = self.k_swing
                # the target is fixed in the world, the block's velocity relative to S's sole: S
                # turning on a corner of its sole (its ZMP there, no friction torque) would carry the
                # foot with it, so its measured twist is fed forward, v_ff = v - v_S - w_S x (p - p_S)
                tw = self._twist_S
                np.matmul(st.J_foot[S], st.v, out=tw)
                vx, vy, vz, wx, wy, wz = tw.tolist()
                rx, ry, rz = pos[0] - pS[0], pos[1] - pS[1], pos[2] - pS[2]
                sole.v_ff[:] = (vel[0] - vx - (wy * rz - wz * ry), vel[1] - vy - (wz * rx - wx * rz),
                                vel[2] - vz - (wx * ry - wy * rx))
            else:
                sole.v_ff[:] = vel
            target = pos
        else:
            sole.v_ff[:] = 0.0
            target = self._hold
        # the sole's target in S's frame: Rs^T (target - p_S), Rs^T R (plain floats, no allocation)
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = Rs.tolist()
        dx, dy, dz = (target[0] - pS[0]), (target[1] - pS[1]), (target[2] - pS[2])
        sole.p[:] = (r00 * dx + r10 * dy + r20 * dz, r01 * dx + r11 * dy + r21 * dz, r02 * dx + r12 * dy + r22 * dz)
        np.matmul(Rs.T, self._R_land if ph == SWING else self._R_hold, out=sole.R)
        # feed-forward: the commanded ground force at the ZMP the step's forces imply
        F = self._F
        np.multiply(a, self.m, out=F)
        F[2] += mg
        zmp = host.horizontal.zmp_ref if ph == KICK else self.single.zmp_ref
        if ph == KICK:
            fKz, fSz = ps.f_K * ps.d_K[2], ps.f_S * ps.d_S[2]
            den = fKz + fSz
            if den > 1e-6:
                zx = (fKz * float(pK[0]) + fSz * float(pS[0])) / den
                zy = (fKz * float(pK[1]) + fSz * float(pS[1])) / den
                # keep the ZMP manipulation's component across the feet
                e = (float(zmp[0]) - zx) * nx + (float(zmp[1]) - zy) * ny
                zmp = (zx + e * nx, zy + e * ny)
        plan.set_feedforward(F, zmp, feet)
        plan.fz_ref = F[2]
        plan.com_ref[:] = math.nan
        plan.phase = host.phase = self.phase_ids[0 if ph == KICK else 1]
        return True

    def _retarget(self, st, pS) -> None:
        """The landing point follows the capture point predicted at the touchdown (every
        ``replan`` s)."""
        if st.t < self._next_replan:
            return
        self._next_replan = st.t + self.replan - 1e-9
        ps = self.stepper
        if ps.phase == KICK:
            T = ps.design.swing_time + max(self.kick_time - (st.t - ps.t0), 0.0)
        else:
            T = ps.t_land - st.t
            if T < ps.design.freeze:
                return
        sxy, syaw = pS[:2].tolist(), _yaw(st.foot_rot[self.support])
        xt, zmp = self.predict(st, sxy, syaw, self.step_xy_ref, T)
        nominal = self._nominal if self._placement is None else self._placement(xt)
        lx, ly, _ = landing_point(xt, zmp, sxy, syaw, self._side, self.half, self.reach, nominal=nominal,
                                  yaw_K=self._yaw_land, near=self._near)
        ps.retarget(st.t, (lx, ly))

    def _end_step(self, st, abandoned: bool) -> None:
        self.host.sole_target.gain[0] = self.host.tasks.k_foot
        rec = self.steps[-1]
        self.active = False
        if abandoned:  # the kick did not lift the foot: stand again where the feet are
            rec["abandoned"] = True
        else:
            self.t_touchdown = st.t
            if self.restance is not None:
                self._t_restance = st.t + self.restance - 1e-9
            rec["touchdown"] = float(st.t)
            rec["target"] = [float(x) for x in self.stepper.landing]
            rec["touched"] = st.foot_pos[self.kick][:2].tolist()
        self.new_stance(st, self.support)
        self.kick = None
