"""Jumping: the paper's Section 4 experiment as an event-driven phase machine.

Phases (every switch is triggered by measured state, never by a clock):

    stoop     standing impedance (III) tracking a smooth descent from z_lo to z_lo - z_d,
              until the COG is at rest at the bottom
    liftoff   impedance I: K_Dz = 0 (Eq. 10), K_Pz = 2 g z_H / z_d^2 (Eq. 11) about
              ref z_G = z_lo; optionally re-derived online from the measured state by the
              same energy balance over the remaining distance. Detachment is commanded
              when the measured COG reaches z_lo: the COG block is dropped.
    aerial    no COG block (uncontrollable, Section 3); posture blocks hold each sole
              relative to the base at the touchdown configuration; soft leg gains from
              the apex on
    landing   touchdown detected from the ankle force sensors; impedance II: K_Dz = 0,
              K_Pz = (zdot_G- / z_d)^2 (Eq. 12) from the measured falling speed, the spring
              neutral at the COG height measured at touchdown; until the compression stops
    stand     impedance III (over-damped, Eq. 13-14) to the landing height

The horizontal COG is under ZMP manipulation in every contact phase.
"""

from __future__ import annotations

import math


from ..errors import ParameterError
from ..laws.vertical import (LIFTOFF_GAIN_CAP_RATIO, VerticalImpedance, liftoff_gain_online, liftoff_impedance,
                             standing_impedance, touchdown_impedance)
from ..wbc.gains import Gains
from .base import Scheme, TaskGains

STOOP, LIFTOFF, AERIAL, LANDING, STAND = range(5)
#: the stoop ends with the COG at rest at its bottom: within this of z_lo - z_d (m), slower
#: than this (m/s)
STOOP_BOTTOM_TOL, STOOP_REST_SPEED = 2e-3, 0.02
#: the damping ratio of the standing impedance after a landing (III: over-damped, > 1)
LANDING_ZETA = 1.1


class JumpScheme(Scheme):
    """VIIP jump (Section 4). Heights are of the COG above the floor under the robot, m.

    Parameters
    ----------
    liftoff_height : z_lo, the detachment height (the paper's ref z_G for lift-off); the
        robot starts at rest there.
    stoop_depth : z_d, measured down from z_lo.
    jump_height : z_H, measured up from z_lo (planned apex z_lo + z_H).
    landing_depth : depth of the touchdown spring (Eq. 12); default z_d.
    landing_height : the standing height after landing (III).
    stoop_time : duration of the smooth referential descent, s.
    online_gain : re-derive K_Pz during lift-off from the measured state,
        K_Pz = (2 g z_H - zdot^2) / (z_lo - z)^2, so tracking lag does not become apex error.
    touchdown_force_ratio : touchdown when the summed ankle f_z exceeds this times m g
        (0.15: about 9 N for hoap1, well above F/T sensor noise, reached within ~1 ms of impact).
    airborne_force_ratio : touchdown detection is armed only after the summed ankle f_z has
        stayed below this times m g for 3 ticks (the soles are really off the floor).
    touchdown_ticks : consecutive ticks above the touchdown force that make a touchdown
        (default 1, the paper's immediate switch; 2 reads a one-tick force-sensor spike after
        the apex as no landing, at the price of a landing spring started 1 ms late: the
        filtered peak GRF then runs 6-17 % under Eq. (12)'s, docs/estimation.md). Before the
        apex a touchdown is not possible and no force is read as one.
    aerial_gains : joint gains from the apex until the end of the landing compression.
    """

    phase_names = ("stoop", "liftoff", "aerial", "landing", "stand")
    #: an ordinary tick of a contact phase without reactive steps in one compiled call
    #: (``Core.jump``) where a core is bound; False: the Python reference on every tick
    compiled_step = True

    def __init__(self, liftoff_height=0.22, stoop_depth=0.05, jump_height=0.05, landing_depth=None,
                 landing_height=0.22, stoop_time=0.6, online_gain=True, touchdown_force_ratio=0.15,
                 airborne_force_ratio=0.05, touchdown_ticks=1,
                 aerial_gains: Gains | None = None, tasks: TaskGains | None = None,
                 use_ang_mom=True, stand_omega=12.0, stand_zeta=1.2, landing_omega=20.0, landing_zeta=LANDING_ZETA,
                 momentum_priority=("stoop", "liftoff", "landing"), momentum_weights=(1e-4, 1.0),
                 max_steps: int = 0, stepping=None, **kw):
        super().__init__(tasks, **kw)
        if isinstance(max_steps, bool) or not isinstance(max_steps, int) or max_steps < 0:
            raise ParameterError(f"max_steps: got {max_steps!r}; must be an integer >= 0")
        self.max_steps = max_steps
        self.stepping = None
        if max_steps > 0:  # reactive steps after the landing (schemes/reactive.py)
            from .reactive import LOG_FIELDS, STEP_PHASES, ReactiveStepping
            self.stepping = stepping or ReactiveStepping(max_steps)
            self.stepping.max_steps = max_steps
            self.phase_names = type(self).phase_names + STEP_PHASES
            self.log_fields = dict(LOG_FIELDS)
        self.z_lo = _pos("liftoff height z_lo", liftoff_height)
        self.z_d = _pos("stoop depth z_d", stoop_depth)
        self.z_H = float(jump_height)
        liftoff_impedance(self.z_lo, self.z_d, self.z_H)  # validates z_d < z_lo and z_H >= 0 (Eq. 11)
        self.landing_depth = self.z_d if landing_depth is None else _pos("landing depth", landing_depth)
        self.landing_height = _pos("landing height", landing_height)
        self.stoop_time = _pos("stoop time", stoop_time)
        self.online_gain = bool(online_gain)
        self.touchdown_force_ratio = _pos("touchdown force ratio", touchdown_force_ratio)
        self.airborne_force_ratio = _pos("airborne force ratio", airborne_force_ratio)
        if not self.airborne_force_ratio < self.touchdown_force_ratio:
            raise ParameterError(f"airborne force ratio: got {airborne_force_ratio}; must be below the touchdown "
                             f"force ratio {touchdown_force_ratio}")
        if isinstance(touchdown_ticks, bool) or not isinstance(touchdown_ticks, int) or not 1 <= touchdown_ticks <= 20:
            raise ParameterError(f"touchdown ticks: got {touchdown_ticks!r}; must be an integer in [1, 20]")
        self.touchdown_ticks = touchdown_ticks
        # soft legs from the apex to the end of the landing compression: stiff servos pull the
        # soles off the floor again and pass the impact straight into the joints
        self.aerial_gains = aerial_gains if aerial_gains is not None else Gains(
            kp_leg=30.0, kd_leg=0.6, kp_arm=20.0, kd_arm=0.4, kp_ankle=10.0, kd_ankle=0.2)
        self.use_ang_mom = use_ang_mom
        self.stand_omega, self.stand_zeta = float(stand_omega), float(stand_zeta)
        self.landing_omega, self.landing_zeta = float(landing_omega), float(landing_zeta)
        unknown = set(momentum_priority) - set(self.phase_names)
        if unknown:
            raise ParameterError(f"momentum_priority: got {sorted(unknown)}; phases are {self.phase_names}")
        self.momentum_priority = tuple(momentum_priority)
        self.momentum_weights = tuple(float(w) for w in momentum_weights)
        # events (measured), for logs and tests
        self.events: dict[str, float] = {}
        self.liftoff_velocity = math.nan
        self.touchdown_velocity = math.nan
        self.touchdown_height = math.nan
        self.compiled_tick = self._jump_bound = None

    @property
    def height(self) -> float:
        """The standing COG height after the landing (m): a reactive step's reference."""
        return self.landing_height

    def results(self):
        return {"step_log": list(self.stepping.steps)} if self.stepping is not None else {}

    def params(self):
        return {"max_steps": self.max_steps, "liftoff_height": self.z_lo, "stoop_depth": self.z_d, "jump_height": self.z_H,
                "landing_depth": self.landing_depth, "landing_height": self.landing_height,
                "stoop_time": self.stoop_time, "online_gain": self.online_gain,
                "touchdown_force_ratio": self.touchdown_force_ratio,
                "airborne_force_ratio": self.airborne_force_ratio, "touchdown_ticks": self.touchdown_ticks,
                "use_ang_mom": self.use_ang_mom,
                "aerial_gains": self.aerial_gains.as_dict(),
                "stand_omega": self.stand_omega, "stand_zeta": self.stand_zeta,
                "landing_omega": self.landing_omega, "landing_zeta": self.landing_zeta,
                "momentum_priority": list(self.momentum_priority),
                "momentum_weights_attitude_angmom": list(self.momentum_weights)}

    # -- set-up -------------------------------------------------------------------------------
    def reset(self, st, plan, dt):
        self._reset_common(st, plan, dt)
        m = st.robot.mass
        self.m, self.g = m, st.robot.gravity
        self.contact_gains = plan.gains
        self.polygon = self.support_polygon(st)
        self.xy_ref = 0.5 * (st.foot_pos["left"][:2] + st.foot_pos["right"][:2])
        self.t0 = st.t
        self.h0 = st.com[2] - st.floor_z
        self.impedance = standing_impedance(st.floor_z + self.h0, omega=self.stand_omega, zeta=self.stand_zeta,
                                            fz_min_ratio=0.1, m=m)
        self.liftoff = liftoff_impedance(self.z_lo, self.z_d, self.z_H, self.g)
        self.phase = STOOP
        self.events = {}
        self.apex_passed = False
        self.airborne = False
        self._unloaded_ticks = 0
        self._loaded_ticks = 0
        self._support = "left"
        self._set_priorities()
        plan.phase = self.phase
        if self.stepping is not None:
            plan.log = {}
            self.stepping.reset(self, st, plan)
        self._bind_twin(st)

    def _bind_twin(self, st):
        """The contact tick of :meth:`_write`, compiled (``Core.contact``), for the phase's
        impedance, polygon and reference (after a reactive step: its stance and loaded sole,
        bound again by :meth:`contact_twin_for` when they change)."""
        self._twin_key = None
        self.contact_twin_for(st, self.impedance, self._support)
        # the compiled tick of this phase (Core.jump), used from the tick after this one: the
        # reference's tick (this one) leaves the plan's active set and weights as it keeps them
        self.compiled_tick = None
        self._jump_bound = None
        core = self.contact_twin
        # with reactive steps, the phases before the stand: the stepping acts in the stand only
        # (it starts a step there, and a step ends there), so no step is under way before it
        if core is not None and self.compiled_step and (self.stepping is None or self.phase != STAND):
            core.bind_jump(self._jump_params())
            self._jump_bound = core

    def _jump_params(self) -> dict:
        """What ``Core.jump`` is told for this phase: :meth:`step`'s reference, gain and
        transition test (their mode by the phase's name) and the impedance it retunes."""
        return {"mode": self.phase_names[self.phase], "t0": float(self.t0), "stoop_time": self.stoop_time,
                "h0": float(self.h0), "z_lo": self.z_lo, "z_d": self.z_d, "bottom_tol": STOOP_BOTTOM_TOL,
                "rest_speed": STOOP_REST_SPEED, "z_H": self.z_H, "g": float(self.g),
                "cap_ratio": LIFTOFF_GAIN_CAP_RATIO, "online_gain": self.online_gain, "impedance": self.impedance}

    # -- the phase machine ----------------------------------------------------------------------
    def step(self, st):
        twin = self.compiled_tick
        if twin is not None:  # the lines below on an ordinary contact tick, compiled (NaN: run them)
            fz = twin.jump(st.t, st.floor_z)
            if fz == fz:
                self.plan.fz_ref = fz
                return self.plan
        r = self.stepping
        if r is not None and (self.phase == STAND or r.active):  # after the landing: it may step
            # (not in the landing's compression: its spring brakes the COG with f_z of 2-3 m g,
            # the standing pendulum's capture point overstates where it goes)
            r.observe(st)
            if (r.active or r.decide(st)) and r.plan_step(st):
                return self.plan
            self.phase = STAND
            if r.steps_taken:
                self.polygon, self.xy_ref = r.polygon, r.xy_ref
                self._support = r.standing_support(st)
        # floats, not numpy scalars: the laws below do scalar arithmetic (the same IEEE
        # operations; numpy's per-operation cost doubled the lift-off's online gain)
        floor_z = st.floor_z
        h = st.com.item(2) - floor_z
        zd = st.com_vel.item(2)
        t = st.t - self.t0
        if self.phase == STOOP:
            s, sd = _min_jerk(t / self.stoop_time)
            self.impedance.z_ref = st.floor_z + self.h0 - (self.h0 - (self.z_lo - self.z_d)) * s
            self.impedance.zd_ref = -(self.h0 - (self.z_lo - self.z_d)) * sd / self.stoop_time
            bottom = self.z_lo - self.z_d
            if t >= self.stoop_time and abs(h - bottom) < STOOP_BOTTOM_TOL and abs(zd) < STOOP_REST_SPEED:
                self._enter(st, LIFTOFF)
        elif self.phase == LIFTOFF:
            if h >= self.z_lo:
                # Detachment is commanded at z_lo (Section 2.2, I)
                self.liftoff_velocity = zd
                self._enter(st, AERIAL)
        elif self.phase == AERIAL:
            if not self.apex_passed and zd <= 0.0:
                self.apex_passed = True
                self.events["apex"] = st.t
                self.plan.gains = self.aerial_gains
            f_left, f_right = st.fz.tolist()
            fz = f_left + f_right  # st.fz.sum(), without numpy's per-call cost
            mg = self.m * self.g
            # touchdown is armed once the sensors have seen the soles unloaded (they still
            # carry the body at the commanded detachment, and later with any sensing delay)
            if fz < self.airborne_force_ratio * mg:
                self._unloaded_ticks += 1
            elif not self.airborne:
                self._unloaded_ticks = 0
            if not self.airborne and self._unloaded_ticks >= 3:
                self.airborne = True
                self.events["airborne"] = st.t
            self._loaded_ticks = self._loaded_ticks + 1 if fz > self.touchdown_force_ratio * mg else 0
            if self.airborne and self.apex_passed and self._loaded_ticks >= self.touchdown_ticks:
                self._enter(st, LANDING)
        elif self.phase == LANDING:
            if zd >= 0.0:  # the compression stopped
                self._enter(st, STAND)
        self._write(st, h, zd)
        self.plan.phase = self.phase
        self.compiled_tick = self._jump_bound  # None in the air
        return self.plan

    def _set_priorities(self):
        """Where the phase's name is in ``momentum_priority``, the centroidal angular
        momentum outranks the torso attitude (the fast squat and the landing would
        otherwise spin the robot: the paper's n_G ~ 0 does not hold by itself)."""
        if self.phase_names[self.phase] in self.momentum_priority:
            w_att, w_am = self.momentum_weights
        else:
            w_att, w_am = self.tasks.w_attitude, self.tasks.w_ang_mom
        self.plan.set_weight("attitude", w_att)
        self._w_ang_mom = w_am

    def _enter(self, st, phase):
        self.phase = phase
        self.events[self.phase_names[phase]] = st.t
        self._set_priorities()
        if phase == LIFTOFF:
            self.impedance = VerticalImpedance(K_Pz=self.liftoff.K_Pz, K_Dz=0.0, z_ref=st.floor_z + self.z_lo)
        elif phase == AERIAL:
            self.hold_feet_under_com(st)
            self._jump_bound = None
        elif phase == LANDING:
            h = st.com[2] - st.floor_z
            self.touchdown_height = h
            self.touchdown_velocity = st.com_vel[2]
            # Eq. (12): the spring is neutral at the COG height measured at touchdown
            self.impedance = touchdown_impedance(st.com[2], st.com_vel[2], self.landing_depth)
            self.srv.reset(st.com_vel)
            self.hold_feet(st)
            self.polygon = self.support_polygon(st)
            self.xy_ref = 0.5 * (st.foot_pos["left"][:2] + st.foot_pos["right"][:2])
        elif phase == STAND:
            self.impedance = standing_impedance(st.floor_z + self.landing_height, omega=self.landing_omega,
                                                zeta=self.landing_zeta, fz_min_ratio=0.1, m=self.m)
            self.plan.gains = self.contact_gains
            if self.stepping is not None:  # the stance it stands on, as the landing left it
                self.stepping.new_stance(st, "left")
                self.hold_feet(st)
        if phase != AERIAL:  # a new impedance (and, landing, a new polygon and reference)
            self._bind_twin(st)

    def _write(self, st, h, zd):
        """The phase's plan; ``h``, ``zd``: the COG's height above the floor and vertical
        speed (floats) of this tick."""
        m, g = self.m, self.g
        phase = self.phase
        if phase == AERIAL:
            self.plan_aerial()
            return
        imp = self.impedance
        if phase == LIFTOFF and self.online_gain:
            # Eq. (11) re-derived from the measured state over the remaining distance
            imp.K_Pz = liftoff_gain_online(h, zd, self.z_lo, self.z_H, g, z_d=self.z_d)
        twin = self.contact_twin if self.stepping is None else self.contact_twin_for(st, imp, self._support)
        if twin is not None:  # the four lines below in one call (NaN: outside its domain)
            fz = twin.contact(st.floor_z, imp.z_ref, imp.zd_ref, imp.K_Pz)
            if fz == fz:
                self.contact_set(self.use_ang_mom, self._w_ang_mom)
                self.plan.fz_ref = fz
                return
        fz = imp.fz_ref(st.com[2], st.com_vel[2], m, g)          # Eq. (8) with Eq. (7)/(15)
        a = self.horizontal.step(st, fz, self.polygon, self.xy_ref)
        self.plan_contact(st, a, self._support, use_ang_mom=self.use_ang_mom, w_ang_mom=self._w_ang_mom)
        self.contact_feedforward(a, m, g, fz, imp.z_ref)


def _pos(name, x):
    if not (math.isfinite(x) and x > 0):
        raise ParameterError(f"{name}: got {x} m; must be finite and > 0")
    return float(x)


def _min_jerk(u):
    """Minimum-jerk profile s(u), ds/du on u in [0, 1] (clamped)."""
    if u >= 1.0:
        return 1.0, 0.0
    if u <= 0.0:
        return 0.0, 0.0
    return 10 * u**3 - 15 * u**4 + 6 * u**5, 30 * u**2 - 60 * u**3 + 30 * u**4
