"""Walking: alternating MVIIP steps along planned footprints, each started on the touchdown
of the previous one, then standing with the feet side by side.

The footprints come from :func:`viip.laws.mviip.walk_plan.plan_walk` (N steps of length L
along a path turning by ``turn``, and the closing step). Each step is the reactive
stepping's MVIIP step (:meth:`viip.schemes.reactive.ReactiveStepping.start_step`: the kick
from leg K's impedance, Eq. (25), (30); S by Eq. (26); the COG by Eq. (34) and, across the
plane of the feet, by the ZMP manipulation) with the COG steered towards the midpoint of
the stance it steps to. The footprint is the landing point while the step from it still
holds the capture point at the touchdown; a push that takes the capture point out of it
moves the landing point towards the capture point (the reactive step's rule,
:func:`viip.laws.mviip.footstep.landing_point`), and the next footprints follow the plan
again. After the closing step the walk stands (VIIP III, ZMP manipulation towards the
midpoint of the soles) and still steps reactively if a push asks for it.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from ..laws.mviip.placed_step import PlacedStepDesign
from ..laws.mviip.walk_plan import path_point, plan_walk
from ..laws.vertical import standing_impedance
from ..laws.zmp import HorizontalLaw
from .base import Scheme, TaskGains
from .reactive import LOG_FIELDS, STEP_PHASES, ReactiveStepping

_OTHER = {"left": "right", "right": "left"}
#: the default step width over how far apart the feet stand: hoap1 walks with its soles
#: 0.11 m apart (1.4 x its 0.078 m); at 0.10 m and less the lateral sway of its short
#: steps outgrows the sole (docs/step.md, "walking")
WIDTH_RATIO = 1.4


class WalkScheme(Scheme):
    """Walk ``steps`` steps of ``step_length`` m (m, >= 0 forward), feet ``step_width`` m
    apart across the path (default: ``WIDTH_RATIO`` times as far as they stand), turning by ``turn`` degrees
    (counter-clockwise positive) over the walk; the COG ``height`` m above the floor.

    ``start_delay`` (s) of standing before the first kick; ``max_steps`` reactive steps
    the final stand may still take; ``stepping`` the step design, reach and decision
    (:class:`ReactiveStepping`)."""

    phase_names = ("stand",) + STEP_PHASES
    log_fields = dict(LOG_FIELDS)

    def __init__(self, steps: int, step_length: float, step_width: float | None = None, turn: float = 0.0,
                 height: float = 0.22, start_delay: float = 0.2, max_steps: int = 4,
                 stepping: ReactiveStepping | None = None, omega=12.0, zeta=1.2, fz_min_ratio=0.1,
                 tasks: TaskGains | None = None, horizontal: HorizontalLaw | None = None, kick_time: float = 0.05,
                 placement_gain=(0.6, 0.7), retry_delay: float = 0.2,
                 **kw):
        kw.setdefault("srv_tau", 0.05)
        super().__init__(tasks, **kw)
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise ParameterError(f"steps: got {steps!r}; must be an integer >= 1")
        for name, v in (("step length", step_length), ("turn", turn), ("height", height),
                        ("start delay", start_delay)):
            if not math.isfinite(v):
                raise ParameterError(f"{name}: got {v!r}; must be finite")
        if step_width is not None and not (math.isfinite(step_width) and step_width > 0):
            raise ParameterError(f"step width: got {step_width!r} m; must be finite and > 0")
        if not height > 0:
            raise ParameterError(f"height: got {height!r} m; must be > 0")
        self.steps, self.step_length, self.step_width = steps, float(step_length), step_width
        self.turn = float(turn)
        self.height, self.start_delay = float(height), float(start_delay)
        self.omega, self.zeta, self.fz_min_ratio = float(omega), float(zeta), float(fz_min_ratio)
        # a walk's kick starts at the touchdown: softened so that the foot just down stays down
        self.stepping = stepping or ReactiveStepping(max_steps, design=PlacedStepDesign(support_share=0.2))
        self.max_steps = int(max_steps)  # reactive steps the final stand may take
        self.kick_time = float(kick_time)
        self.retry_delay = float(retry_delay)
        self.placement_gain = tuple(float(k) for k in placement_gain)
        self.horizontal = horizontal or HorizontalLaw()
        #: the stand after the walk: the gentler ZMP manipulation of a stand that may step
        self.standing = HorizontalLaw(q1=0.3, q2=1.0)

    def params(self):
        return {"steps": self.steps, "step_length": self.step_length, "step_width": self.step_width,
                "turn_deg": self.turn, "height": self.height, "start_delay": self.start_delay,
                "omega": self.omega, "zeta": self.zeta, "fz_min_ratio": self.fz_min_ratio,
                "stepping": self.stepping.params()}

    def results(self):
        return {"step_log": list(self.stepping.steps), "footprints": [fp._asdict() for fp in self.prints],
                "planned_end": list(self.planned_end)}

    def reset(self, st, plan, dt):
        self._reset_common(st, plan, dt)
        self.standing.bind(st.core)
        self.impedance = standing_impedance(st.floor_z + self.height, omega=self.omega, zeta=self.zeta,
                                            fz_min_ratio=self.fz_min_ratio, m=st.robot.mass)
        plan.log = {}
        r = self.stepping
        r.reset(self, st, plan)
        self.polygon, self.xy_ref = r.polygon, r.xy_ref
        pl, pr = st.foot_pos["left"][:2], st.foot_pos["right"][:2]
        Rl, Rr = st.foot_rot["left"], st.foot_rot["right"]
        yaw0 = math.atan2(math.sin(_yaw(Rl)) + math.sin(_yaw(Rr)), math.cos(_yaw(Rl)) + math.cos(_yaw(Rr)))
        width = WIDTH_RATIO * float(np.linalg.norm(pl - pr)) if self.step_width is None else self.step_width
        self.width = width
        self.prints, self.planned_end = plan_walk(pl, pr, yaw0, self.steps, self.step_length, width,
                                                  math.radians(self.turn))
        self.next = 0
        self._walk_steps = 0
        self._resume = -math.inf
        self._end = np.array(self.planned_end[:2], dtype=float)
        self.t0 = st.t
        self.yaw0 = yaw0
        self.c0 = (0.5 * float(pl[0] + pr[0]), 0.5 * float(pl[1] + pr[1]))
        # the COG reference runs along the path with the steps (:meth:`_reference`)
        self.T_step = self.kick_time + r.design.swing_time
        self._t_step = st.t
        self.phase = plan.phase = 0

    def step(self, st):
        m, g = st.robot.mass, st.robot.gravity
        self.impedance.z_ref = st.floor_z + self.height
        r = self.stepping
        r.observe(st)
        walking = self.next < len(self.prints) or r.active
        if walking and st.t - self.t0 >= self.start_delay:
            r.step_xy_ref[:] = self._reference(st)
        if r.active:
            if r.plan_step(st):
                return self.plan
            if r.steps[-1]["abandoned"]:  # the kick did not lift the foot: stand, then try it again
                self.next -= 1
                self._resume = st.t + self.retry_delay
        if self.next < len(self.prints) and st.t - self.t0 >= self.start_delay and st.t >= self._resume:
            self._start_next(st)
            if r.plan_step(st):
                return self.plan
        elif self.next >= len(self.prints) and r.decide(st) and r.plan_step(st):
            return self.plan
        self.polygon, self.xy_ref = r.polygon, r.xy_ref
        if self.next >= len(self.prints) and r.steps_taken == self._walk_steps and \
                r.region.depth(self.planned_end[0], self.planned_end[1]) > 0.0:
            self.xy_ref = self._end  # the walk's own end point, while the final soles hold it
        self.phase = self.plan.phase = 0
        fz = self.impedance.fz_ref(st.com[2], st.com_vel[2], m, g)       # Eq. (8), (15)
        law = self.horizontal if self.next < len(self.prints) else self.standing
        a = law.step(st, fz, self.polygon, self.xy_ref)                  # Eq. (16)-(19)
        self.plan_contact(st, a, r.standing_support(st))
        plan = self.plan
        self.contact_feedforward(a, m, g, fz, self.impedance.z_ref)
        plan.zmp_ref[:] = law.zmp_ref
        return plan

    def _reference(self, st) -> tuple[float, float]:
        """The COG reference of the walking steps, on the path: during step ``i`` it runs
        from the midpoint of the stance before it to the midpoint of the stance after it
        (arc lengths ``(i - 1.5) L`` to ``(i - 0.5) L``; 0 before the first, ``N L`` after the
        closing step) over the step's nominal time, then waits for the touchdown; while it
        runs it is ahead by ``v (q1 + q2) / (omega q1 q2)``, which makes the ZMP manipulation
        track it without lag (``p_Z = ref + k1 (p - ref) + k2 (p' - ref')``)."""
        N, L = self.steps, self.step_length
        i = self.next  # the step in progress (1-based), or the next one
        mids = [0.0] + [(k - 0.5) * L for k in range(1, N + 1)] + [N * L]
        i = min(max(i, 1), N + 1)
        a, b = mids[i - 1], mids[i]
        phi = (st.t - self._t_step) / self.T_step if self.stepping.active else 1.0
        phi = min(max(phi, 0.0), 1.0)
        s = a + phi * (b - a)
        x, y, psi = path_point(self.c0, self.yaw0, N * L, math.radians(self.turn), s)
        if phi < 1.0:
            law = self.horizontal.manipulator
            v = (b - a) / self.T_step
            lead = v * law.qsum / (self.stepping.omega * law.q1 * law.q2)
            x, y = x + lead * math.cos(psi), y + lead * math.sin(psi)
        return x, y

    def _start_next(self, st) -> None:
        fp = self.prints[self.next]
        self.next += 1
        self._walk_steps = self.stepping.steps_taken + 1
        self.stepping.max_steps = self._walk_steps + self.max_steps
        support = _OTHER[fp.side]
        yS = _yaw(st.foot_rot[support])
        heading = math.atan2(math.sin(yS) + math.sin(fp.yaw), math.cos(yS) + math.cos(fp.yaw))
        c, s = math.cos(heading), math.sin(heading)
        self.attitude_target.R[:] = ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))
        self._t_step = st.t
        self.stepping.start_step(st, fp.side, (fp.x, fp.y), fp.yaw, self._reference(st), nominal=True,
                                 placement=self._placement(fp, st))

    def _placement(self, fp, st):
        """The foot placement of a walking step (``placement_gain`` = (along, across)):

        * along the path, the footprint moved by ``along`` times the capture point's error
          at the touchdown from where the plan has it (the midpoint of the stance after the
          step, ahead by the pace over omega): a COG that runs ahead gets a longer step;
        * across it, the foot put ``width / 2 - lat`` beyond the capture point (``across`` =
          1), where ``lat = y_Z tanh(omega T / 2)`` is how far towards the landing foot the
          capture point is at a touchdown of the periodic gait (the lateral pendulum on S's
          inner ZMP ``y_Z``): the step width holds relative to the capture point, not to a
          path the COG may have drifted from (the COG reference pulls it back)."""
        N, L = self.steps, self.step_length
        i = self.next
        s_mid = (i - 0.5) * L if i <= N else N * L
        x, y, psi = path_point(self.c0, self.yaw0, N * L, math.radians(self.turn), s_mid)
        c, s = math.cos(psi), math.sin(psi)
        kx, ky = self.placement_gain
        r = self.stepping
        side = 1.0 if fp.side == "left" else -1.0
        y_Z = max(0.5 * self.width - r.half[1] + r.single_support_margin, 0.0)
        lat = y_Z * math.tanh(0.5 * r.omega * r.design.swing_time) if i <= N else 0.0
        # the planned footprint across the path, from its line
        off = -s * (fp.x - x) + c * (fp.y - y)

        def place(xt):
            w = r.omega
            v = L / self.T_step if i <= N else 0.0
            along = c * (xt[0] - x) + s * (xt[1] - y) - v / w
            across_xt = -s * (xt[0] - x) + c * (xt[1] - y)
            across = off + ky * (across_xt + side * (0.5 * self.width - lat) - off)
            a = (c * (fp.x - x) + s * (fp.y - y)) + kx * along
            return x + c * a - s * across, y + s * a + c * across

        return place

def _yaw(R) -> float:
    return math.atan2(R[1, 0], R[0, 0])
