"""What every motion scheme shares: the task gains, the contact-phase and aerial plans.

A scheme is a phase machine. ``reset(state, plan, dt)`` once, then each tick
``step(state) -> plan``: it reads the ``RobotState``, runs the VIIP vertical law, the ZMP
manipulation (and, stepping, the MVIIP law), and fills the plan -- the active blocks and
their targets, the gains, the desired ground wrench -- which it returns. It never
touches the controller.
"""

from __future__ import annotations

import math

import numpy as np

from ..laws.srv import SrvIntegrator
from ..laws.support import support_polygon
from ..laws.zmp import HorizontalLaw
from ..model.robot import SIDES

CONTACT_BLOCKS = ("foot_rel", "cog", "attitude")
AERIAL_BLOCKS = ("foot_left_base", "foot_right_base")


class TaskGains:
    """Feedback gains (1/s) and row weights of the kinematic blocks a scheme writes.

    ``k_foot``: a sole to its target (relative to the support sole, or to the base in the
    air); ``k_attitude``: the torso attitude; ``k_posture``: the upper body to its nominal
    posture; ``k_ang_mom``: the centroidal angular momentum to zero. ``w_*``: the row
    weights of the attitude, angular-momentum and posture blocks (the diagonal of E where
    the active rows conflict)."""

    def __init__(self, k_foot=20.0, k_attitude=10.0, k_posture=5.0, k_ang_mom=2.0,
                 w_ang_mom=0.05, w_attitude=1.0, w_posture=1.0):
        self.k_foot = float(k_foot)
        self.k_attitude = float(k_attitude)
        self.k_posture = float(k_posture)
        self.k_ang_mom = float(k_ang_mom)
        self.w_ang_mom = float(w_ang_mom)
        self.w_attitude = float(w_attitude)
        self.w_posture = float(w_posture)

    def as_dict(self) -> dict:
        return dict(vars(self))


def yaw_only(R: np.ndarray) -> np.ndarray:
    """The pure-yaw rotation closest in heading to R."""
    yaw = np.arctan2(R[1, 0], R[0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class Scheme:
    """Base class: shared set-up, the contact-phase and the aerial plans.

    Parameters
    ----------
    tasks : TaskGains
    horizontal : HorizontalLaw
        The horizontal COG law (ZMP manipulation, Eq. (16)-(19)); default q1 = 1, q2 = 1.5,
        a 4 mm margin.
    srv_mode, srv_tau : the SRV source (:class:`viip.laws.srv.SrvIntegrator`)
    """

    phase_names: tuple[str, ...] = ()
    #: extra per-tick log fields the scheme fills in ``plan.log``: name -> shape
    log_fields: dict = {}

    def __init__(self, tasks: TaskGains | None = None, horizontal: HorizontalLaw | None = None,
                 srv_mode: str = "blend", srv_tau: float = 0.02):
        self.tasks = tasks or TaskGains()
        self.horizontal = horizontal or HorizontalLaw()
        self.srv_mode, self.srv_tau = srv_mode, float(srv_tau)
        self.phase = 0
        #: the compiled contact tick (``Core.contact``) when bound (bind_contact_twin), else None
        self.contact_twin = None
        #: the core whose ``jump`` is this scheme's next ordinary step (JumpScheme), else None:
        #: the controller may then run the whole tick in one call (``Core.tick``)
        self.compiled_tick = None
        self._twin_key = None
        self.srv = None
        self.polygon = None
        self.xy_ref = np.zeros(2)
        self.plan = None

    def config(self) -> dict:
        """Every parameter in effect (for config.json)."""
        law = self.horizontal
        return {"scheme": type(self).__name__, "tasks": self.tasks.as_dict(),
                "horizontal": {"q1": law.manipulator.q1, "q2": law.manipulator.q2, "zmp_margin": law.margin},
                "srv": {"mode": self.srv_mode, "tau": self.srv_tau}, **self.params()}

    def params(self) -> dict:
        return {}

    def results(self) -> dict:
        """What the scheme found during the run (events, designs), for config.json."""
        return {}

    # -- shared set-up -----------------------------------------------------------------------
    def _reset_common(self, st, plan, dt):
        self.plan = plan
        tk = self.tasks
        self.srv = SrvIntegrator(dt, mode=self.srv_mode, tau=self.srv_tau)
        self.srv.reset(st.com_vel)
        self.horizontal.bind(st.core)
        T = plan.targets
        self._cog, self._sole, self._attitude = T["cog"], T["foot_rel"], T["attitude"]
        self._air = (T["foot_left_base"], T["foot_right_base"])
        self._attitude.R[:] = yaw_only(st.R_base)
        self._attitude.gain[0] = tk.k_attitude
        self._sole.gain[0] = tk.k_foot
        self._sole.v_ff[:] = 0.0
        T["ang_mom"].gain[0] = tk.k_ang_mom
        for t in self._air:
            t.gain[0] = tk.k_foot
        plan.set_weight("attitude", tk.w_attitude)
        self._posture = T.get("upper_posture")
        if self._posture is not None:
            self._posture.nominal[:] = st.q[7:][self._posture.joints]
            self._posture.gain[0] = tk.k_posture
            plan.set_weight("upper_posture", tk.w_posture)
        self._contact_sets = {
            am: CONTACT_BLOCKS + (("upper_posture",) if self._posture is not None else ()) + (("ang_mom",) if am else ())
            for am in (False, True)}
        self._aerial_set = AERIAL_BLOCKS + (("upper_posture",) if self._posture is not None else ())
        self.hold_feet(st)

    def hold_feet(self, st, support: str = "left"):
        """Hold the other sole where it is relative to ``support`` (both soles planted)."""
        other = "right" if support == "left" else "left"
        Rs = st.foot_rot[support]
        self._sole.R[:] = Rs.T @ st.foot_rot[other]
        self._sole.p[:] = Rs.T @ (st.foot_pos[other] - st.foot_pos[support])

    @property
    def sole_target(self):
        """The ``foot_rel`` block's target (the other sole relative to the support sole)."""
        return self._sole

    @property
    def attitude_target(self):
        """The ``attitude`` block's target (the torso's wanted attitude)."""
        return self._attitude

    def support_polygon(self, st, feet=SIDES):
        half = st.robot.sole_half_extents
        soles = []
        for side in feet:
            R = st.foot_rot[side]
            soles.append((st.foot_pos[side][:2], math.atan2(R[1, 0], R[0, 0])))
        return support_polygon(soles, half)

    # -- contact -----------------------------------------------------------------------------
    def plan_contact(self, st, accel_ref, support: str = "left", use_ang_mom: bool = False, w_ang_mom=None):
        """Both soles planted (or the other sole carried by the foot_rel target): support sole
        eliminated (Eq. (42)), COG SRV from ``accel_ref`` (Eq. (20)), torso attitude,
        upper-body posture, optional angular momentum."""
        plan = self.plan
        plan.support[0] = 0 if support == "left" else 1
        self.srv.step(accel_ref, st.com_vel, out=self._cog.velocity)
        self.contact_set(use_ang_mom, w_ang_mom)

    def contact_set(self, use_ang_mom: bool = False, w_ang_mom=None):
        """The contact phase's active blocks (and the angular momentum's weight)."""
        plan = self.plan
        if use_ang_mom:
            plan.set_weight("ang_mom", self.tasks.w_ang_mom if w_ang_mom is None else w_ang_mom)
        plan.active = self._contact_sets[bool(use_ang_mom)]

    def contact_feedforward(self, accel, m, g, fz_ref, z_ref):
        """The ground force ``m (a + g)`` at the referential ZMP, on both soles; logs."""
        plan = self.plan
        ax, ay, az = accel.tolist()
        plan.force_ref[:] = (m * ax, m * ay, m * (az + g))
        plan.zmp_ref[:] = self.horizontal.zmp_ref
        plan.ff_soles[:] = True
        plan.fz_ref = fz_ref
        plan.com_ref[:2] = self.xy_ref
        plan.com_ref[2] = z_ref

    def contact_twin_for(self, st, impedance, support: str):
        """The compiled contact tick for ``impedance``, this scheme's polygon, reference and
        SRV and ``support``, bound again whenever one of them is another object than at the
        last binding (a new phase, a new stance after a step, the loaded sole switched);
        None without a core."""
        key = self._twin_key
        if key is None or key[0] is not impedance or key[1] is not self.polygon or key[2] is not self.xy_ref \
                or key[3] is not self.srv or key[4] != support:
            self.bind_contact_twin(st, impedance, support)
            self._twin_key = (impedance, self.polygon, self.xy_ref, self.srv, support)
        return self.contact_twin

    def bind_contact_twin(self, st, impedance, support: str = "left") -> bool:
        """Bind the compiled contact tick (``Core.contact``, src/viip/core/contact.hpp) on
        the state's core: what :meth:`plan_contact` and :meth:`contact_feedforward` do after
        ``impedance.fz_ref`` and ``horizontal.step`` on ``support``, for this scheme's
        polygon and COG reference, told by the laws themselves (their ``twin_params`` /
        ``twin_buffers``) and the plan's buffers. Bind again when one of them changes (the
        impedance object, the polygon, the SRV or the reference arrays); the impedance's
        ``z_ref``, ``zd_ref`` and ``K_Pz`` are given per call. Returns whether it is bound
        (False: no core, the Python path)."""
        core = st.core
        self.contact_twin = None
        self._twin_key = None
        if core is None:
            return False
        plan, robot = self.plan, st.robot
        core.bind_contact({
            "mass": float(robot.mass), "g": float(robot.gravity), **impedance.twin_params(),
            **self.horizontal.twin_buffers(self.polygon, self.xy_ref), **self.srv.twin_buffers(),
            "support": plan.support, "support_side": SIDES.index(support), "ff_soles": plan.ff_soles,
            "force_ref": plan.force_ref, "zmp_ref": plan.zmp_ref, "com_ref": plan.com_ref,
            "cog_velocity": self._cog.velocity})
        self.contact_twin = core
        return True

    # -- in the air ------------------------------------------------------------------------
    def hold_feet_under_com(self, st):
        """Remember each sole's offset from the COG and its orientation, world axes (the
        aerial posture: feet kept under the COG, soles level as at take-off)."""
        for t, s in zip(self._air, SIDES):
            t.R[:] = st.foot_rot[s]
            t.d[:] = st.foot_pos[s] - st.com

    def plan_aerial(self):
        """In the air the COG is uncontrollable (Section 3): no COG block; each sole held at
        its take-off offset from the COG, relative to the base; no feed-forward wrench."""
        plan = self.plan
        plan.active = self._aerial_set
        plan.ff_soles.fill(False)
        plan.zmp_ref.fill(math.nan)
        plan.fz_ref = math.nan
        plan.com_ref.fill(math.nan)
