"""The parameters of an MVIIP step in place, validated (Section 5.3's scenario by default)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ...errors import ParameterError
from ..checks import nonnegative, number, positive

#: the support-leg laws of :class:`StepDesign` (see docs/step.md)
SUPPORT_LAWS = ("eq26", "centripetal", "pid", "centripetal+pid")


@dataclass
class StepDesign:
    """Parameters of a step in place by MVIIP (defaults: the paper's scenario, Section 5.3).

    Kick (design I, Eq. (30)):
      increment        raise of the neutral length (m) at ``increment_time`` (s)
      increment_leg    "K": the kick spring's neutral length is ``l_K + increment`` (Eq. (25)
                       defines ``ref l_K`` for leg K); "S": the paper's literal text, the
                       S leg's length set-point is raised by ``increment`` and leg K keeps
                       its force (see docs/step.md)
      h                design-I rise (m); None: ``h_lo + h_fraction (h_top - h_lo)`` from
                       :func:`kick_rise_window` (K reading), ``h_top`` - 1 mm (S reading)
      k_kick           stiffness (N/m) overriding Eq. (30)
      kick_preload     False (default): the kick spring's stroke is the increment, from
                       rest (``min l_K`` = l_K at the increment, as Eq. (30) assumes);
                       True: the increment is added on top of the standing share, neutral
                       length ``l_K + f_K,static / k + increment`` (stores far more than
                       ``m g h``; docs/step.md measures it)
    Support leg S:
      support_law      "centripetal" (Eq. (26) minus the centripetal term, default),
                       "eq26" (the paper's equation alone), "pid" (Eq. (26) plus a PID on
                       l_S, the paper's fix), "centripetal+pid"
      s_omega, s_zeta  PD of the S-length servo: ``m (w^2 e - 2 zeta w l_S')`` (rad/s, -);
                       used by the "pid" laws and by increment_leg "S"
      s_ki             integral gain of the PID (1/s^3), ``m s_ki int e dt``
    Swing (assumption 4: the foot is placed freely):
      clearance        swing-foot apex above the floor (m)
      swing_rise_time  lift-off to the apex (s)
      swing_descent_time  from the start of the descent to the floor (s); the descent
                       starts at the apex once the COG moves back towards leg K and (with
                       landing_stroke) leg K would touch down no longer than
                       ``min l_K + landing_stroke``
      landing_stroke   planned ``ref l_K - min l_K`` of Eq. (32) (m); None: descend as soon
                       as the COG heads back
      touchdown_speed  foot speed (m/s) at the floor, so contact is met at a finite rate
      landing_offset   landing point minus the K foot's start point (m, 3 floats)
    Landing (design II, Eq. (32)) and settling (design III, Eq. (33)):
      landing_speed    "energy": ``v_-^2 = |v_G|^2 + 2 g (z_td - z_land)`` (the spring also
                       stops the fall to the landing stance); "vertical": the paper's
                       vertical COG speed
      landing_length   ``min l_K`` of Eq. (32) (m); None: the K length that puts the COG
                       back at its starting horizontal place with the current l_S
      min_landing_stroke  shortest ``ref l_K - min l_K`` (m) for design II; a shorter one
                       goes straight to design III
      k_stand          design-III stiffness (N/m) (also holds the stance before the kick)
      zeta_stand       damping ratio of the stance mode (:func:`stance_linearization`)
                       from which ``c`` is chosen; must also pass Eq. (33)
      f_min_ratio      design-III contact floor in body weights
    """

    increment: float = 0.02
    increment_leg: str = "K"
    increment_time: float = 0.1
    h: float | None = None
    h_fraction: float = 0.5
    k_kick: float | None = None
    kick_preload: bool = False
    support_law: str = "centripetal"
    s_omega: float = 20.0
    s_zeta: float = 1.0
    s_ki: float = 2000.0
    clearance: float = 0.01
    swing_rise_time: float = 0.06
    swing_descent_time: float = 0.08
    touchdown_speed: float = 0.05
    landing_offset: tuple = (0.0, 0.0, 0.0)
    landing_speed: str = "energy"
    landing_length: float | None = None
    landing_stroke: float | None = 0.015
    min_landing_stroke: float = 0.002
    k_stand: float = 4000.0
    zeta_stand: float = 1.5
    f_min_ratio: float = 0.05

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError naming the first field out of range."""
        self.increment = positive("increment", self.increment, "m")
        if self.increment_leg not in ("K", "S"):
            raise ParameterError(f"increment_leg: got {self.increment_leg!r}; must be 'K' or 'S'")
        self.increment_time = nonnegative("increment_time", self.increment_time, "s")
        if self.h is not None:
            self.h = positive("rise h", self.h, "m")
        hf = number("h_fraction", self.h_fraction, "")
        if not (0.0 < hf < 1.0):
            raise ParameterError(f"h_fraction: got {self.h_fraction!r}; must be in (0, 1)")
        self.h_fraction = hf
        if self.k_kick is not None:
            self.k_kick = positive("kick stiffness k_kick", self.k_kick, "N/m")
        if not isinstance(self.kick_preload, (bool, np.bool_)):
            raise ParameterError(f"kick_preload: got {self.kick_preload!r}; must be True or False")
        self.kick_preload = bool(self.kick_preload)
        if self.support_law not in SUPPORT_LAWS:
            raise ParameterError(f"support_law: got {self.support_law!r}; must be one of {', '.join(SUPPORT_LAWS)}")
        self.s_omega = positive("S servo s_omega", self.s_omega, "rad/s")
        self.s_zeta = positive("S servo s_zeta", self.s_zeta, "")
        self.s_ki = nonnegative("S servo s_ki", self.s_ki, "1/s^3")
        kd, kp = 2.0 * self.s_zeta * self.s_omega, self.s_omega ** 2
        if self.support_law in ("pid", "centripetal+pid") and self.s_ki >= kd * kp:
            # Routh: s^3 + kd s^2 + kp s + ki is stable iff kd kp > ki
            raise ParameterError(
                f"S servo s_ki: got {self.s_ki!r} 1/s^3; must be < 2 s_zeta s_omega^3 = {kd * kp!r} (stable PID)"
            )
        self.clearance = positive("clearance", self.clearance, "m")
        self.swing_rise_time = positive("swing_rise_time", self.swing_rise_time, "s")
        self.swing_descent_time = positive("swing_descent_time", self.swing_descent_time, "s")
        self.touchdown_speed = positive("touchdown_speed", self.touchdown_speed, "m/s")
        try:
            off = tuple(float(x) for x in self.landing_offset)
        except (TypeError, ValueError):
            off = ()
        if len(off) != 3 or not all(math.isfinite(x) for x in off):
            raise ParameterError(f"landing_offset: got {self.landing_offset!r}; must be 3 finite numbers (m)")
        if abs(off[2]) > 0.0:
            raise ParameterError(f"landing_offset: got z = {off[2]!r} m; must be 0 (the landing point is on the floor)")
        self.landing_offset = off
        if self.landing_speed not in ("energy", "vertical"):
            raise ParameterError(f"landing_speed: got {self.landing_speed!r}; must be 'energy' or 'vertical'")
        if self.landing_length is not None:
            self.landing_length = positive("landing_length", self.landing_length, "m")
        if self.landing_stroke is not None:
            self.landing_stroke = positive("landing_stroke", self.landing_stroke, "m")
        self.min_landing_stroke = positive("min_landing_stroke", self.min_landing_stroke, "m")
        self.k_stand = positive("stand stiffness k_stand", self.k_stand, "N/m")
        self.zeta_stand = positive("stand damping ratio zeta_stand", self.zeta_stand, "")
        r = nonnegative("f_min_ratio", self.f_min_ratio, "")
        if not r < 1.0:
            raise ParameterError(f"f_min_ratio: got {r!r}; must be in [0, 1)")
        self.f_min_ratio = r

    def as_dict(self) -> dict:
        return asdict(self)
