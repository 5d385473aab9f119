"""One MVIIP step that puts leg K's foot at a chosen point: kick, swing, touchdown.

The law is the step in place's (:mod:`.stepper`, Section 5.2), started from any two-foot
stance and any COG motion, with the landing point given from outside (a capture point,
:mod:`.footstep`, or a walk's footstep) and movable while the foot is in the air:

* **kick** (design I): leg K's neutral length is raised by ``increment`` over its length
  at the start, Eq. (25), with ``c = 0`` and ``k = 2 m g h / increment^2``, Eq. (30); ``h``
  is ``h_fraction`` of the way through the rise window of :func:`kick_rise_window` (a
  short, stiff kick: hoap1 lifts its foot 20-40 ms after it starts). Leg S carries the
  rest, Eq. (26) with the centripetal term and a PID on its length (docs/step.md), and
  the two forces make the COG acceleration, Eq. (34). The foot lifts when Eq. (25)'s force
  reaches zero or its sole loses contact -- nothing moves it before.
* **swing**: ``f_K = 0``; leg S alone, Eq. (26). The foot (assumption 4: placed freely)
  rises to ``clearance`` and comes down on the landing point in ``swing_time``, meeting
  the floor at ``touchdown_speed`` (and going on down until contact is read). Horizontally
  it moves on a cubic from where it is to where it must land; a new landing point
  (:meth:`retarget`) restarts that cubic from the target's current position and velocity,
  until ``freeze`` s before the planned touchdown.
* **touchdown**: leg K's sole loaded again after the descent began; the owner of the
  step takes it from there (a stand on the new stance, or the next step of a walk).

Vectors are world 3-vectors (m, m/s); plain float arithmetic per tick.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ...errors import ParameterError
from ..checks import nonnegative, positive
from .designs import kick_stiffness
from .law import centripetal_force, com_accel, support_force
from .stance import kick_rise_window
from .swing import hermite

KICK, SWING, DOWN = range(3)
PHASES = ("kick", "swing", "down")

#: leg K force (N) at or below which the kick is over (lift-off), Eq. (25)
LIFTOFF_FORCE_EPS = 1e-9


@dataclass
class PlacedStepDesign:
    """Parameters of a placed MVIIP step (lengths m, times s, speeds m/s, rates rad/s).

    increment, h_fraction  the kick (design I, Eq. (30)): neutral length raise and where
                           in the rise window (0 = its bottom, 1 = the top of S) h is
    max_rise               the rise h at most (m): a COG far from S's foot (a walk, a push)
                           has a tall window, whose middle would throw it up
    support_share          if given, the kick is softened so that Eq. (26) leaves leg S at
                           least this share of the weight when it starts (its foot stays
                           down); None: Eq. (30) as it comes (the fastest lift-off)
    support_increment      leg S's neutral length is raised by this over the stance's
                           (the paper's "incrementing the virtual neutral length of the
                           supporting leg"): the COG rises as it steps, which lowers omega
                           and leaves the swing hip more flexion (hoap1's binding limit)
    kick_timeout           the kick gives up (the step is abandoned) if the foot has not
                           lifted by then
    s_omega, s_zeta, s_ki  PID of leg S's length, as ``StepDesign``
    clearance              swing apex above the floor
    swing_time             lift-off to the planned touchdown
    rise_fraction          share of ``swing_time`` spent rising to the apex
    touchdown_speed        foot speed at the floor
    freeze                 the landing point is not moved less than this before touchdown
    """

    increment: float = 0.002
    h_fraction: float = 0.65
    max_rise: float = 0.002
    support_share: float | None = None
    support_increment: float = 0.01
    kick_timeout: float = 0.15
    s_omega: float = 20.0
    s_zeta: float = 1.0
    s_ki: float = 2000.0
    clearance: float = 0.01
    swing_time: float = 0.16
    rise_fraction: float = 0.4
    touchdown_speed: float = 0.1
    freeze: float = 0.04

    def __post_init__(self):
        for k in ("increment", "max_rise", "kick_timeout", "s_omega", "s_zeta", "clearance", "swing_time", "touchdown_speed"):
            setattr(self, k, positive(k, getattr(self, k), ""))
        self.s_ki = nonnegative("s_ki", self.s_ki, "1/s^3")
        self.freeze = nonnegative("freeze", self.freeze, "s")
        if self.support_share is not None:
            self.support_share = nonnegative("support_share", self.support_share, "")
        for k in ("h_fraction", "rise_fraction"):
            v = float(getattr(self, k))
            if not 0.0 < v < 1.0:
                raise ParameterError(f"{k}: got {v!r}; must be in (0, 1)")
            setattr(self, k, v)
        if self.s_ki >= 2.0 * self.s_zeta * self.s_omega ** 3:
            raise ParameterError(f"s_ki: got {self.s_ki!r} 1/s^3; must be < 2 s_zeta s_omega^3 (stable PID)")

    def as_dict(self) -> dict:
        return asdict(self)

    def scaled(self, s: float) -> "PlacedStepDesign":
        """hoap1's design for a robot ``s`` times its size: lengths x s, times x sqrt(s)."""
        r = math.sqrt(s)
        d = self.as_dict()
        for k in ("increment", "max_rise", "clearance", "support_increment"):
            d[k] *= s
        for k in ("kick_timeout", "swing_time", "freeze"):
            d[k] *= r
        d["touchdown_speed"] *= r
        d["s_omega"] /= r
        d["s_ki"] /= s * r
        return PlacedStepDesign(**d)


class PlacedStep:
    """The phase machine of one placed MVIIP step (module docstring).

    ``start(...)`` at the decision, then per tick ``update(...)`` (returns the phase) and,
    in the swing, ``swing_target(t)``. After a call ``f_K``, ``f_S`` (N), ``acc`` (Eq. (34),
    m/s^2), ``d_K``, ``d_S``, ``l_K``, ``l_S`` hold the tick's values; ``events`` the times."""

    def __init__(self, design: PlacedStepDesign | None = None, m: float = 6.0, g: float = 9.81):
        self.design = design or PlacedStepDesign()
        self.m, self.g = float(m), float(g)
        self.acc = np.zeros(3)
        self.d_K = np.zeros(3)
        self.d_S = np.zeros(3)
        self._pos = np.zeros(3)
        self._vel = np.zeros(3)
        self.phase = DOWN
        d = self.design
        self._kp, self._kd = d.s_omega ** 2, 2.0 * d.s_zeta * d.s_omega
        self.events: dict = {}

    def start(self, t: float, p_G, v_G, p_K, p_S, landing, floor_z: float, height: float | None = None) -> None:
        """Start the kick at time ``t``; ``landing`` is the landing sole centre (x, y).

        Leg S's neutral length is its length with the COG ``support_increment`` above
        ``height`` (m above the floor; default: the COG's height now) where it is now."""
        d, m, g = self.design, self.m, self.g
        pG = np.asarray(p_G, dtype=float)
        pS = np.asarray(p_S, dtype=float)
        self.l_K = l_K = float(np.linalg.norm(pG - np.asarray(p_K, dtype=float)))
        z = (float(pG[2]) if height is None else float(floor_z) + height) + d.support_increment
        self.l_ref_S = math.hypot(math.hypot(pG[0] - pS[0], pG[1] - pS[1]), z - float(pS[2]))
        try:
            h_lo, h_top = kick_rise_window(pG, p_S, p_K, d.increment)
            h = h_lo + d.h_fraction * (h_top - h_lo)
        except ValueError:  # the stance has no window (K beyond the top of S)
            h_lo = h_top = None
            h = d.max_rise
        h = min(max(h, 1e-6), d.max_rise)  # a COG far from S has a tall window: the kick stays short
        k = kick_stiffness(m, g, h, l_K + d.increment, l_K)  # Eq. (30), c = 0
        # leg S keeps f_S >= support_share m g at the start (Eq. (26) with f_K = k increment):
        # a kick that would lift S's foot is softened, its rise h follows from Eq. (30)
        rK, rS = pG - np.asarray(p_K, dtype=float), pG - pS
        dK, dS = rK / np.linalg.norm(rK), rS / np.linalg.norm(rS)
        f_max = (m * g * float(dS[2]) - (d.support_share or 0.0) * m * g) / max(float(dK @ dS), 1e-6)
        if d.support_share is not None and k * d.increment > f_max:
            k = max(f_max, 0.0) / d.increment
            h = 0.5 * k * d.increment ** 2 / (m * g)
        self.k = k
        self.l_ref_K = l_K + d.increment                             # Eq. (25)'s neutral length
        self.s_int = 0.0
        self.floor_z = float(floor_z)
        self.t0 = self._t_last = float(t)
        self.landing = [float(landing[0]), float(landing[1])]
        self.phase = KICK
        self.events = {"kick": float(t), "liftoff": None, "descent": None, "touchdown": None}
        self.values = {"k_kick": self.k, "h": h, "h_lo": h_lo, "h_top": h_top, "l_ref_kick": self.l_ref_K}
        self.f_K = self.f_S = math.nan
        self.forces(p_G, v_G, p_K, p_S, True)

    # -- the law --------------------------------------------------------------------------
    def forces(self, p_G, v_G, p_K, p_S, contact_K: bool) -> tuple[float, float]:
        """Eq. (25)-(29) for leg K (zero in the swing or off the floor), Eq. (26) with the
        centripetal term and the PID for leg S, Eq. (34) into ``acc``."""
        m, g = self.m, self.g
        gx, gy, gz = float(p_G[0]), float(p_G[1]), float(p_G[2])
        vx, vy, vz = float(v_G[0]), float(v_G[1]), float(v_G[2])
        rx, ry, rz = gx - float(p_K[0]), gy - float(p_K[1]), gz - float(p_K[2])
        lK = math.sqrt(rx * rx + ry * ry + rz * rz)
        kx, ky, kz = rx / lK, ry / lK, rz / lK                      # Eq. (27)-(28)
        rx, ry, rz = gx - float(p_S[0]), gy - float(p_S[1]), gz - float(p_S[2])
        lS = math.sqrt(rx * rx + ry * ry + rz * rz)
        sx, sy, sz = rx / lS, ry / lS, rz / lS                      # Eq. (29)
        ldS = vx * sx + vy * sy + vz * sz
        if self.phase == KICK and contact_K and lK < self.l_ref_K:  # Eq. (25), c = 0
            fK = self.k * (self.l_ref_K - lK)
        else:
            fK = 0.0
        dK, dS = (kx, ky, kz), (sx, sy, sz)
        fS = support_force(m, g, fK, dK, dS, centripetal_force(m, lS, ldS, (vx, vy, vz)))  # Eq. (26)
        e = self.l_ref_S - lS
        fS += m * (self._kp * e - self._kd * ldS + self.design.s_ki * self.s_int)
        if fS < 0.0:
            fS = 0.0
        com_accel(fK, dK, fS, dS, m, g, out=self.acc)               # Eq. (34)
        self.d_K[:] = dK
        self.d_S[:] = dS
        self.l_K, self.l_S, self.f_K, self.f_S = lK, lS, fK, fS
        return fK, fS

    # -- the phase machine ------------------------------------------------------------------
    def update(self, t: float, p_G, v_G, p_K, p_S, contact_K: bool) -> int:
        """Advance with the measured state; returns the phase (KICK, SWING, DOWN)."""
        d = self.design
        dt = t - self._t_last
        self._t_last = t
        if dt > 0.0:
            self.s_int += (self.l_ref_S - self.l_S) * dt
        ph = self.phase
        if ph == KICK:
            self.forces(p_G, v_G, p_K, p_S, contact_K)
            if self.f_K <= LIFTOFF_FORCE_EPS or not contact_K:
                self._lift(t, p_K)
        elif ph == SWING:
            if contact_K and self.events["descent"] is not None and t >= self.events["descent"]:
                self.events["touchdown"] = float(t)
                self.phase = DOWN
        self.forces(p_G, v_G, p_K, p_S, contact_K)
        return self.phase

    def kick_expired(self, t: float) -> bool:
        """The kick has run ``kick_timeout`` without lifting the foot."""
        return self.phase == KICK and t - self.t0 > self.design.kick_timeout

    def _lift(self, t, p_K) -> None:
        d = self.design
        self.phase = SWING
        self.events["liftoff"] = float(t)
        self.events["descent"] = float(t) + d.rise_fraction * d.swing_time
        self.t_land = float(t) + d.swing_time
        p = np.asarray(p_K, dtype=float)
        self._seg = (float(t), float(p[0]), float(p[1]), 0.0, 0.0)  # (t0, x0, y0, vx0, vy0)
        self._z0 = float(p[2])

    # -- the swing foot -----------------------------------------------------------------------
    def retarget(self, t: float, landing) -> bool:
        """Move the landing point to ``landing`` (x, y); refused (False) within ``freeze`` of
        the planned touchdown. In the kick the new point is simply kept."""
        if self.phase == KICK:
            self.landing[0], self.landing[1] = float(landing[0]), float(landing[1])
            return True
        if self.phase != SWING or self.t_land - t < self.design.freeze:
            return False
        self.swing_target(t)  # the target's current state starts the new cubic
        self._seg = (float(t), float(self._pos[0]), float(self._pos[1]), float(self._vel[0]), float(self._vel[1]))
        self.landing[0], self.landing[1] = float(landing[0]), float(landing[1])
        return True

    def swing_target(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The swing foot's target (position, velocity) at ``t`` (views, overwritten next call)."""
        d = self.design
        pos, vel = self._pos, self._vel
        t0, x0, y0, vx0, vy0 = self._seg
        T = self.t_land - t0
        s = min(max(t - t0, 0.0), T)
        if T > 1e-9:
            pos[0], vel[0] = hermite(x0, vx0, self.landing[0], 0.0, T, s)
            pos[1], vel[1] = hermite(y0, vy0, self.landing[1], 0.0, T, s)
        else:
            pos[0], pos[1], vel[0], vel[1] = self.landing[0], self.landing[1], 0.0, 0.0
        if t >= self.t_land:
            vel[0] = vel[1] = 0.0
        t_lo = self.events["liftoff"]
        t_up = d.rise_fraction * d.swing_time
        z_top = self.floor_z + d.clearance
        if t - t_lo <= t_up:
            pos[2], vel[2] = hermite(self._z0, 0.0, z_top, 0.0, t_up, max(t - t_lo, 0.0))
        elif t < self.t_land:
            pos[2], vel[2] = hermite(z_top, 0.0, self.floor_z, -d.touchdown_speed, self.t_land - self.events["descent"],
                                     t - self.events["descent"])
        else:
            pos[2] = self.floor_z - d.touchdown_speed * (t - self.t_land)
            vel[2] = -d.touchdown_speed
        return pos, vel
