"""The phase machine of an MVIIP step in place (Sugihara & Nakamura, Section 5).

:class:`MviipStepper` knows nothing of the robot: it takes the measured COG state, the
two foot positions and the contact flags, and returns the two leg forces (Eq. (25)-(26)),
the referential COG acceleration (Eq. (34)) and the swing-foot target. The point-mass
model (``viip.sim.pointmass``) integrates it; the whole-body step scheme uses the same
object.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ...errors import ParameterError
from ..checks import finite, positive
from ..constants import G
from .designs import kick_stiffness, stay_standing_impedance, touchdown_stiffness
from .law import LegImpedance, centripetal_force, com_accel, support_force
from .stance import kick_rise_window, stance_frame, stance_linearization, stance_point, static_leg_forces
from .step_design import StepDesign
from .swing import swing_target

#: phases of a step, in order; the phase id is the index
STEP_PHASES = ("stand", "kick", "swing", "landing", "settle")
STAND, KICK, SWING, LANDING, SETTLE = range(5)

#: leg K force (N) at or below which the kick counts as over (lift-off), Eq. (25)
LIFTOFF_FORCE_EPS = 1e-9


class StepCommand(NamedTuple):
    """What :meth:`MviipStepper.step` returns for one tick."""

    phase: int
    phase_name: str
    f_K: float  # N, along d_K
    f_S: float  # N, along d_S
    acc: np.ndarray  # (3,) m/s^2, Eq. (34): the COG block of the resolver (Eq. (20))
    swing_pos: np.ndarray | None  # (3,) m, swing-foot target (phase swing only)
    swing_vel: np.ndarray | None  # (3,) m/s


class MviipStepper:
    """Phase machine of a step in place by MVIIP model control (Section 5).

    Phases (``STEP_PHASES``): ``stand`` (design III about the initial stance; leg K carries
    its static share), ``kick`` (design I from ``increment_time``), ``swing`` (leg K's
    force reached 0: its foot is carried to the landing point), ``landing`` (design II
    from the touchdown), ``settle`` (design III about the landing stance, from the end of
    the landing compression).

    Use::

        st = MviipStepper(StepDesign(), m=6.0)
        st.reset(t0, p_G, p_K, p_S)                # at rest, both feet on the floor
        each tick:
            cmd = st.step(t, p_G, v_G, p_K, p_S, contact_K, contact_S)
            # cmd.acc -> COG block of the resolver; cmd.swing_pos/vel -> swing-foot block
        or, split (an integrator calling the law at every stage):
            st.update(t, p_G, v_G, p_K, p_S, contact_K, contact_S)   # phase switches
            f_K, f_S = st.leg_forces(p_G, v_G, p_K, p_S)             # Eq. (25)-(26)
            st.acc                                   # Eq. (34), ref COG acceleration
            pos, vel = st.swing_target(t)            # swing foot (phase swing)

    ``leg_forces`` does not change the phase, so an integrator may call it at every
    stage of a step. Vectors are world 3-vectors (m, m/s); the feet are assumed on a
    level floor at ``floor_z``. After a call, ``d_K``, ``d_S`` (unit vectors), ``l_K``, ``l_S``,
    ``ld_K``, ``ld_S``, ``f_S_cmd`` (Eq. (26) before the contact clamp) and ``acc`` hold the
    tick's values; ``events`` the times of the phase switches; ``design_values`` the
    impedances chosen (for config.json).
    """

    def __init__(self, design: StepDesign | None = None, m: float = 6.0, g: float = G, floor_z: float = 0.0):
        self.design = design if design is not None else StepDesign()
        self.design.validate()
        self.m = positive("mass m", m, "kg")
        self.g = positive("gravity g", g, "m/s^2")
        self.floor_z = finite("floor height floor_z", floor_z, "m")
        d = self.design
        self._servo = d.support_law in ("pid", "centripetal+pid") or d.increment_leg == "S"
        self._integral = d.support_law in ("pid", "centripetal+pid")
        self._centripetal = d.support_law in ("centripetal", "centripetal+pid")
        self._kp = d.s_omega ** 2
        self._kd = 2.0 * d.s_zeta * d.s_omega
        self.d_K = np.zeros(3)
        self.d_S = np.zeros(3)
        self.acc = np.zeros(3)
        self._swing_pos = np.zeros(3)
        self._swing_vel = np.zeros(3)
        self.phase = STAND
        self._ready = False

    # -- setup -------------------------------------------------------------------------------
    def reset(self, t: float, p_G, p_K, p_S) -> None:
        """Start in ``stand`` at time ``t`` with the COG at rest at ``p_G`` and both feet down."""
        m, g = self.m, self.g
        self.p_G0 = np.asarray(p_G, dtype=float).copy()
        self.p_K0 = np.asarray(p_K, dtype=float).copy()
        self.p_S0 = np.asarray(p_S, dtype=float).copy()
        self.frame = stance_frame(self.p_S0, self.p_K0)
        self.l_K0 = float(np.linalg.norm(self.p_G0 - self.p_K0))
        self.l_S0 = float(np.linalg.norm(self.p_G0 - self.p_S0))
        dK = (self.p_G0 - self.p_K0) / self.l_K0
        dS = (self.p_G0 - self.p_S0) / self.l_S0
        self.f_static = static_leg_forces(m, g, dK, dS)
        self.l_ref_S = self.l_S0
        self.s_int = 0.0
        self._t_last = float(t)
        self.t0 = float(t)
        self.imp_K = self._standing(self.p_G0, self.p_S0, self.p_K0, self.l_K0, self.f_static[0])
        self.phase = STAND
        self.events: dict[str, float | None] = {
            "increment": None, "liftoff": None, "descent": None, "touchdown": None, "settle": None,
        }
        self.design_values: dict[str, float | None] = {
            "l_K0": self.l_K0, "l_S0": self.l_S0, "f_K_static": self.f_static[0], "f_S_static": self.f_static[1],
            "k_stand": self.imp_K.k, "c_stand": self.imp_K.c, "f_min": self.imp_K.f_min,
            "h": None, "h_lo": None, "h_top": None, "k_kick": None, "l_ref_kick": None,
            "k_landing": None, "v_minus": None, "l_td": None, "l_land": None,
            "k_settle": None, "c_settle": None, "l_ref_settle": None,
        }
        self.l_K = self.l_K0
        self.l_S = self.l_S0
        self.ld_K = self.ld_S = 0.0
        self.f_S_cmd = self.f_static[1]
        self._ready = True

    def _standing(self, p_G, p_S, p_K, l_K: float, f_K: float) -> LegImpedance:
        """Design III about the stance (p_G, l_K) carrying f_K: c from zeta_stand on the
        stance mode, checked against Eq. (33)."""
        d, m, g = self.design, self.m, self.g
        k = d.k_stand
        mode = stance_linearization(m, g, k, 0.0, f_K, p_G, p_S, p_K)
        if not mode.stiffness > 0.0:
            raise ParameterError(
                f"stand stiffness k_stand: got {k!r} N/m; too soft to hold the stance against gravity "
                f"(effective stiffness {mode.stiffness!r} N m/rad; need k_stand > "
                f"{(k * mode.lever ** 2 - mode.stiffness) / mode.lever ** 2!r} N/m)"
            )
        c = 2.0 * d.zeta_stand * math.sqrt(mode.stiffness * mode.inertia) / (mode.lever * mode.lever)
        f_min = d.f_min_ratio * m * g
        stay_standing_impedance(m, k, c, f_min)  # Eq. (33)
        return LegImpedance(k=k, c=c, l_ref=l_K + f_K / k, f_min=f_min)

    # -- per tick: phase machine ----------------------------------------------------------
    def update(self, t: float, p_G, v_G, p_K, p_S, contact_K: bool, contact_S: bool = True) -> int:
        """Advance the phase machine with the measured state at time ``t``; returns the phase id.

        Switches: stand -> kick at ``increment_time``; kick -> swing when leg K's force has
        reached 0 (Eq. (25)) or its foot lost contact; swing -> landing when the foot is in
        contact again (after the descent started); landing -> settle when leg K stops
        shortening. Also integrates the S-length error for the PID.
        """
        if not self._ready:
            raise RuntimeError("MviipStepper.update: call reset() first")
        d = self.design
        dt = t - self._t_last
        self._t_last = t
        self.leg_forces(p_G, v_G, p_K, p_S, None, contact_K, contact_S)  # geometry of this tick
        if self._integral and dt > 0.0:
            self.s_int += (self.l_ref_S - self.l_S) * dt
        ph = self.phase
        if ph == STAND and t >= d.increment_time - 1e-12:
            self._start_kick(t, p_G, p_K, p_S)
        elif ph == KICK:
            f = self.imp_K.force(self.l_K, self.ld_K)
            if (not contact_K) or f <= LIFTOFF_FORCE_EPS:
                self._start_swing(t, p_K)
        elif ph == SWING:
            if self.events["descent"] is None and t >= self.events["liftoff"] + d.swing_rise_time:
                vG = np.asarray(v_G, dtype=float)
                if float(vG[:2] @ self.frame.u[:2]) > 0.0:  # the COG heads back towards K
                    if d.landing_stroke is None:
                        self.events["descent"] = float(t)
                    else:  # leg K's length at touchdown if the descent started now
                        r = np.asarray(p_G, dtype=float) + d.swing_descent_time * vG - self._land_pos
                        if math.sqrt(float(r @ r)) <= self._l_land + d.landing_stroke:
                            self.events["descent"] = float(t)
            if contact_K and self.events["descent"] is not None:
                self._start_landing(t, p_G, v_G, p_K, p_S)
        elif ph == LANDING:
            if self.ld_K >= 0.0 and t > self.events["touchdown"]:
                self._start_settle(t, p_G, p_K, p_S)
        self.leg_forces(p_G, v_G, p_K, p_S, None, contact_K, contact_S)
        return self.phase

    def _start_kick(self, t, p_G, p_K, p_S) -> None:
        d, m, g = self.design, self.m, self.g
        self.events["increment"] = float(t)
        p_G = np.asarray(p_G, dtype=float)
        if d.increment_leg == "K":
            l_min = self.l_K
            l_ref = l_min + d.increment  # Eq. (25): the kick spring's neutral length
            try:
                h_lo, h_top = kick_rise_window(p_G, p_S, p_K, d.increment)
            except ValueError:
                if d.h is None and d.k_kick is None:
                    raise
                h_lo = h_top = None
            if d.k_kick is not None:  # given stiffness: h is the rise Eq. (30) implies
                k = d.k_kick
                h = 0.5 * k * d.increment ** 2 / (m * g)
            else:
                h = d.h if d.h is not None else h_lo + d.h_fraction * (h_top - h_lo)
                k = kick_stiffness(m, g, h, l_ref, l_min)  # Eq. (30)
            if d.kick_preload:  # the increment on top of the standing share f_K / k
                l_ref += self.imp_K.force(self.l_K, self.ld_K) / k
            self.design_values.update(h=h, h_lo=h_lo, h_top=h_top)
        else:
            # literal reading: leg S's length set-point is raised; leg K keeps its standing
            # spring-damper and neutral length but loses the contact floor f_min, so it
            # detaches (Eq. (25)) once the rising COG has stretched it past ref l_K
            self.l_ref_S = self.l_S0 + d.increment
            imp = self.imp_K
            k = d.k_kick if d.k_kick is not None else imp.k
            self.imp_K = LegImpedance(k=k, c=imp.c, l_ref=imp.l_ref)
            self.design_values.update(k_kick=k, l_ref_kick=imp.l_ref)
            self.phase = KICK
            return
        self.imp_K = LegImpedance(k=k, c=0.0, l_ref=l_ref)  # design I: c = 0
        self.design_values.update(k_kick=k, l_ref_kick=l_ref)
        self.phase = KICK

    def _start_swing(self, t, p_K) -> None:
        self.events["liftoff"] = float(t)
        self._lo_pos = np.asarray(p_K, dtype=float).copy()
        self._land_pos = self.p_K0 + np.asarray(self.design.landing_offset, dtype=float)
        self._land_pos[2] = self.floor_z
        self._l_land = self._landing_length(self.p_S0, self._land_pos)
        self.design_values["l_land"] = self._l_land
        self.phase = SWING

    def _landing_length(self, p_S, p_land) -> float:
        """``min l_K`` of design II: the given landing_length, else the K length that puts
        the COG back at its starting horizontal place with leg S at ``l_ref_S``."""
        d = self.design
        if d.landing_length is not None:
            return d.landing_length
        fr = stance_frame(p_S, p_land)
        a0 = float((self.p_G0 - fr.origin) @ fr.u)
        z2 = self.l_ref_S ** 2 - a0 * a0
        if not z2 > 0.0:
            raise ParameterError(
                f"support leg length l_ref_S: got {self.l_ref_S!r} m; too short to put the COG back above "
                f"its start ({a0!r} m from the S foot)"
            )
        return math.hypot(a0 - fr.D, math.sqrt(z2))

    def _start_landing(self, t, p_G, v_G, p_K, p_S) -> None:
        d, m, g = self.design, self.m, self.g
        self.events["touchdown"] = float(t)
        p_G = np.asarray(p_G, dtype=float)
        v_G = np.asarray(v_G, dtype=float)
        l_td = self.l_K
        l_land = self._l_land = self._landing_length(p_S, p_K)  # at the actual touchdown point
        self.design_values.update(l_td=l_td, l_land=l_land)
        stroke = l_td - l_land
        if stroke < d.min_landing_stroke:
            self._start_settle(t, p_G, p_K, p_S)
            return
        if d.landing_speed == "vertical":
            v_minus = float(v_G[2])
        else:
            try:
                z_land = float(stance_point(p_S, p_K, self.l_ref_S, l_land)[2])
            except ValueError:
                z_land = float(p_G[2])
            v2 = float(v_G @ v_G) + 2.0 * g * (float(p_G[2]) - z_land)
            v_minus = math.sqrt(v2) if v2 > 0.0 else 0.0
        k = touchdown_stiffness(m, v_minus, l_td, l_land)  # Eq. (32)
        self.imp_K = LegImpedance(k=k, c=0.0, l_ref=l_td)  # design II: c = 0
        self.design_values.update(k_landing=k, v_minus=v_minus)
        self.phase = LANDING

    def _start_settle(self, t, p_G, p_K, p_S) -> None:
        self.events["settle"] = float(t)
        l_land = self._l_land
        try:
            p_land = stance_point(p_S, p_K, self.l_ref_S, l_land)
        except ValueError:  # the lengths cannot meet: hold the stance where it is
            p_land = np.asarray(p_G, dtype=float)
            l_land = self.l_K
        fr = stance_frame(p_S, p_K)
        dK = (p_land - np.asarray(p_K, dtype=float)) / l_land
        dS = (p_land - fr.origin) / float(np.linalg.norm(p_land - fr.origin))
        f_K = static_leg_forces(self.m, self.g, dK, dS)[0]
        self.imp_K = self._standing(p_land, p_S, p_K, l_land, f_K)
        self.design_values.update(k_settle=self.imp_K.k, c_settle=self.imp_K.c, l_ref_settle=self.imp_K.l_ref)
        self.phase = SETTLE

    def step(self, t: float, p_G, v_G, p_K, p_S, contact_K: bool, contact_S: bool = True) -> "StepCommand":
        """One control tick: :meth:`update`, then the law at the measured state.

        Returns a :class:`StepCommand`: the phase, the leg forces (N), the referential COG
        acceleration of Eq. (34) (m/s^2) and, in ``swing``, the swing-foot target (else
        None). The arrays are views of internal buffers, overwritten at the next call.
        """
        ph = self.update(t, p_G, v_G, p_K, p_S, contact_K, contact_S)
        f_K, f_S = self.leg_forces(p_G, v_G, p_K, p_S, None, contact_K and ph != SWING, contact_S)
        pos = vel = None
        if ph == SWING:
            pos, vel = self.swing_target(t)
        return StepCommand(ph, STEP_PHASES[ph], f_K, f_S, self.acc, pos, vel)

    # -- per stage: the law ----------------------------------------------------------------
    def leg_forces(self, p_G, v_G, p_K, p_S, v_K=None, contact_K: bool = True,
                   contact_S: bool = True) -> tuple[float, float]:
        """Leg forces (f_K, f_S) (N) of the current phase, Eq. (25)-(26), and ``acc``, Eq. (34).

        A foot not in contact (or leg K in ``swing``) exerts 0; a leg the law asks to pull
        exerts 0 too (point contact); ``f_S_cmd`` keeps the unclamped Eq. (26) value.
        Plain float arithmetic on the 3-vectors; no allocation.
        """
        m, g = self.m, self.g
        gx, gy, gz = float(p_G[0]), float(p_G[1]), float(p_G[2])
        vx, vy, vz = float(v_G[0]), float(v_G[1]), float(v_G[2])
        # Eq. (27)-(28), leg K
        rx, ry, rz = gx - float(p_K[0]), gy - float(p_K[1]), gz - float(p_K[2])
        lK = math.sqrt(rx * rx + ry * ry + rz * rz)
        kx, ky, kz = rx / lK, ry / lK, rz / lK
        if v_K is None:
            ldK = vx * kx + vy * ky + vz * kz
        else:
            ldK = (vx - float(v_K[0])) * kx + (vy - float(v_K[1])) * ky + (vz - float(v_K[2])) * kz
        # Eq. (29), leg S (its foot on the floor)
        rx, ry, rz = gx - float(p_S[0]), gy - float(p_S[1]), gz - float(p_S[2])
        lS = math.sqrt(rx * rx + ry * ry + rz * rz)
        sx, sy, sz = rx / lS, ry / lS, rz / lS
        ldS = vx * sx + vy * sy + vz * sz
        # Eq. (25)
        if self.phase == SWING or not contact_K:
            fK = 0.0
        else:
            fK = self.imp_K.force(lK, ldK)
        # Eq. (26), minus the centripetal term when the law includes it
        dK, dS = (kx, ky, kz), (sx, sy, sz)
        c = centripetal_force(m, lS, ldS, (vx, vy, vz)) if self._centripetal else 0.0
        fS = support_force(m, g, fK, dK, dS, c)
        if self._servo:
            e = self.l_ref_S - lS
            fS += m * (self._kp * e - self._kd * ldS)
            if self._integral:
                fS += m * self.design.s_ki * self.s_int
        self.f_S_cmd = fS
        if fS < 0.0 or not contact_S:
            fS = 0.0
        com_accel(fK, dK, fS, dS, m, g, out=self.acc)  # Eq. (34)
        dk, ds = self.d_K, self.d_S
        dk[0], dk[1], dk[2] = kx, ky, kz
        ds[0], ds[1], ds[2] = sx, sy, sz
        self.l_K, self.l_S, self.ld_K, self.ld_S = lK, lS, ldK, ldS
        return fK, fS

    def kick_force_raw(self, p_G, v_G, p_K, v_K=None) -> float:
        """Eq. (25)'s spring-damper expression for leg K before the one-sided clamp (N).

        Its zero crossing is the lift-off event of the kick (an integrator bisects on it).
        """
        imp = self.imp_K
        r = np.asarray(p_G, dtype=float) - np.asarray(p_K, dtype=float)
        l = math.sqrt(float(r @ r))
        v = np.asarray(v_G, dtype=float)
        if v_K is not None:
            v = v - np.asarray(v_K, dtype=float)
        ld = float(v @ r) / l
        return imp.k * (imp.l_ref - l) + imp.c * (imp.ld_ref - ld)

    @property
    def l_ref_K(self) -> float:
        """Neutral length of leg K's spring (m); NaN in ``swing``."""
        return float("nan") if self.phase == SWING else self.imp_K.l_ref

    @property
    def holds_support_length(self) -> bool:
        """True when the S law keeps l_S at ``l_ref_S`` (centripetal term or servo)."""
        return self._centripetal or self._servo

    # -- swing foot ----------------------------------------------------------------------------
    def swing_target(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Swing-foot target (position, velocity) at time ``t`` (world, m and m/s):
        :func:`viip.laws.mviip.swing.swing_target` from this step's lift-off; outside
        ``swing`` the foot's start point. Returns views of internal arrays (copy to keep).
        """
        pos, vel = self._swing_pos, self._swing_vel
        t_lo = self.events.get("liftoff") if self._ready else None
        if t_lo is None:
            pos[:] = self.p_K0 if self._ready else 0.0
            vel[:] = 0.0
            return pos, vel
        swing_target(self.design, self.floor_z, t, t_lo, self.events["descent"], self._lo_pos, self._land_pos,
                     pos, vel)
        return pos, vel

    def swing_height(self, t: float) -> float:
        """Height of the swing-foot target above the floor at ``t`` (m)."""
        return float(self.swing_target(t)[0][2]) - self.floor_z
