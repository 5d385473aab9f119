"""The VIIP vertical law and its impedance designs (Sugihara & Nakamura, Section 2.1-2.2).

A spring-damper of variable impedance on the COG height, Eq. (8)-(9), whose gains are
designed per phase: lift-off Eq. (10)-(11), touchdown Eq. (12), standing Eq. (13)-(15).

Conventions: SI units, z up, gravity along -z with magnitude ``g`` (a positive number),
so the referential vertical acceleration is ``fz / m - g`` (Eq. (5), (18)).

Design functions validate their inputs and raise :class:`viip.errors.ParameterError`
(a ``ValueError``) naming the parameter, its value and the allowed range. The per-tick
functions (:meth:`VerticalImpedance.fz_ref`, :func:`liftoff_gain_online`) use plain float
arithmetic and only the cheapest checks (comparisons that also reject NaN).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ParameterError
from .checks import finite, nonnegative, positive
from .constants import G

#: Default standing natural frequency (rad/s) and damping ratio; see standing_impedance.
STANDING_OMEGA = 12.0
STANDING_ZETA = 1.2
#: The default cap of liftoff_gain_online, in multiples of Eq. (11)'s gain.
LIFTOFF_GAIN_CAP_RATIO = 4.0


# -- VIIP vertical impedance, Eq. (8) ------------------------------------------------------
@dataclass(slots=True)
class VerticalImpedance:
    """Variable vertical impedance of the VIIP model, Eq. (8)-(9).

    Attributes
    ----------
    K_Pz : float
        Stiffness per unit mass (1/s^2), >= 0.
    K_Dz : float
        Damping per unit mass (1/s), >= 0.
    z_ref : float
        Referential COG height ``ref z_G`` (m): the neutral point of the spring.
    zd_ref : float
        Referential COG vertical speed ``ref z_G'`` (m/s), default 0.
    fz_min : float
        Lower bound of the referential vertical force (N), default 0. Eq. (7) requires
        ``f_z >= 0``; standing keeps contact with ``f_z >= f_z,min > 0``, Eq. (15).
    fz_min_ratio : float
        Lower bound expressed in body weights (dimensionless), default 0: the force
        floor applied by :meth:`fz_ref` is ``max(fz_min, fz_min_ratio * m * g, 0)``, so a
        design can state Eq. (15) without knowing the mass.

    The fields are mutable so a phase machine can retune one object in place; values
    are validated at construction (call :meth:`validate` after editing by hand).
    """

    K_Pz: float
    K_Dz: float
    z_ref: float
    zd_ref: float = 0.0
    fz_min: float = 0.0
    fz_min_ratio: float = 0.0

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ValueError if a field is non-finite or out of range."""
        self.K_Pz = nonnegative("stiffness K_Pz", self.K_Pz, "1/s^2")
        self.K_Dz = nonnegative("damping K_Dz", self.K_Dz, "1/s")
        self.z_ref = finite("reference height z_ref", self.z_ref, "m")
        self.zd_ref = finite("reference speed zd_ref", self.zd_ref, "m/s")
        self.fz_min = nonnegative("minimum force fz_min", self.fz_min, "N")
        self.fz_min_ratio = nonnegative("minimum force ratio fz_min_ratio", self.fz_min_ratio, "")

    def fz_ref(self, z: float, zd: float, m: float, g: float = G) -> float:
        """Referential vertical reaction force (N), Eq. (8) clamped by Eq. (7)/(15).

        ``ref f_z = m {K_Pz (ref z_G - z_G) + K_Dz (ref z_G' - z_G') + g}``, then raised to
        at least ``max(fz_min, fz_min_ratio m g, 0)``.

        Parameters: COG height ``z`` (m) and vertical speed ``zd`` (m/s), total mass ``m``
        (kg, > 0), gravity ``g`` (m/s^2). A NaN state propagates to the result (it is
        not silently clamped away).
        """
        if not m > 0.0:
            raise ParameterError(f"mass m: got {m!r} kg; must be finite and > 0")
        # Eq. (8): ref f_z = m {K_Pz (ref z - z) + K_Dz (ref zd - zd) + g}
        f = m * (self.K_Pz * (self.z_ref - z) + self.K_Dz * (self.zd_ref - zd) + g)
        floor = self.fz_min
        r = self.fz_min_ratio * m * g  # Eq. (15): ref f_z >= ref f_z,min > 0
        if r > floor:
            floor = r
        if floor < 0.0:
            floor = 0.0  # Eq. (7): f_z >= 0
        return floor if f < floor else f  # NaN f stays NaN

    def twin_params(self) -> dict:
        """The fields a compiled twin of :meth:`fz_ref` is told once (``Core.bind_contact``);
        those a phase machine retunes per tick (``z_ref``, ``zd_ref``, ``K_Pz``) it is
        given at every call."""
        return {"K_Dz": self.K_Dz, "fz_min": self.fz_min, "fz_min_ratio": self.fz_min_ratio}

    def accel_ref(self, z: float, zd: float, m: float, g: float = G) -> float:
        """Referential COG vertical acceleration (m/s^2), Eq. (18): ``ref f_z / m - g``.

        Uses the clamped force of :meth:`fz_ref`; without clamping this is Eq. (9),
        ``K_Pz (ref z - z) + K_Dz (ref zd - zd)``.
        """
        # Eq. (18): ref z'' = ref f_z / m - g
        return self.fz_ref(z, zd, m, g) / m - g


# -- impedance designs, Section 2.2 --------------------------------------------------------
def liftoff_velocity(z_H: float, g: float = G) -> float:
    """Vertical COG speed at lift-off (m/s) that reaches the apex ``z_H`` above the
    lift-off point in ballistic flight: ``sqrt(2 g z_H)``."""
    z_H = nonnegative("jump height z_H", z_H, "m")
    g = positive("gravity g", g, "m/s^2")
    return math.sqrt(2.0 * g * z_H)


def liftoff_impedance(z_lo: float, z_d: float, z_H: float, g: float = G) -> VerticalImpedance:
    """Lift-off (kick) impedance, Eq. (10)-(11).

    The COG starts at rest at the bottom of the stoop ``z_lo - z_d`` and the spring is
    neutral at the lift-off height ``z_lo``; the spring energy ``1/2 m K_Pz z_d^2`` becomes
    the kinetic energy at lift-off, which the flight turns into the height ``z_H`` above
    ``z_lo``. Gravity is compensated inside Eq. (8), so the flight is the only place
    where gravity does work.

    Parameters
    ----------
    z_lo : float
        COG height at lift-off (m); ``z_lo - z_d`` (the stoop bottom) must be > 0.
    z_d : float
        Stoop depth below ``z_lo`` (m), > 0.
    z_H : float
        Planned apex height above ``z_lo`` (m), >= 0.
    g : float
        Gravity (m/s^2), > 0.
    """
    z_d = positive("stoop depth z_d", z_d, "m")
    z_H = nonnegative("jump height z_H", z_H, "m")
    z_lo = finite("lift-off height z_lo", z_lo, "m")
    g = positive("gravity g", g, "m/s^2")
    if not z_lo > z_d:
        raise ParameterError(
            f"lift-off height z_lo: got {z_lo!r} m; must be > stoop depth z_d = {z_d!r} m "
            "(the stoop bottom z_lo - z_d must be above the ground)"
        )
    # Eq. (10): K_Dz = 0 (all spring energy goes into the lift-off speed)
    # Eq. (11): 1/2 m K_Pz z_d^2 = m g z_H  <=>  K_Pz = 2 g z_H / z_d^2
    K_Pz = 2.0 * g * z_H / (z_d * z_d) if z_d * z_d > 0.0 else math.inf
    if not math.isfinite(K_Pz):
        raise ParameterError(f"stoop depth z_d: got {z_d!r} m; too small: the lift-off stiffness "
                             f"K_Pz = 2 g z_H / z_d^2 of Eq. (11) overflows")
    return VerticalImpedance(K_Pz=K_Pz, K_Dz=0.0, z_ref=z_lo)


def liftoff_gain_online(
    z: float,
    zd: float,
    z_lo: float,
    z_H: float,
    g: float = G,
    *,
    z_d: float,
    cap_ratio: float = LIFTOFF_GAIN_CAP_RATIO,
) -> float:
    """Lift-off stiffness re-planned from the current state (1/s^2), per tick.

    Eq. (11) balances energy over the whole stoop assuming the COG starts at rest at
    ``z_lo - z_d`` and then follows Eq. (9) exactly. If the COG lags (servo tracking,
    discretisation), that error reaches the apex unchanged. Applying the same balance to
    the *remaining* distance ``z_lo - z`` from the current state,

        1/2 zd^2 + 1/2 K_Pz (z_lo - z)^2 = g z_H
        <=>  K_Pz = (2 g z_H - zd^2) / (z_lo - z)^2,

    makes the lift-off speed ``sqrt(2 g z_H)`` again the target of each tick, so errors
    made earlier are corrected instead of accumulated. At the design start (at rest at
    ``z_lo - z_d``) this equals the Eq. (11) gain; along an exact Eq. (9) trajectory it
    stays constant. It holds for ``zd < 0`` too (still sinking into the stoop).

    Where it does not apply the result is:

    * ``z >= z_lo`` (at or past the spring's neutral point, lift-off is due): the design
      gain ``K_0 = 2 g z_H / z_d^2`` of Eq. (11);
    * ``zd^2 >= 2 g z_H`` (already as fast as the lift-off speed): 0, i.e. pure gravity
      compensation; the stiffness is kept >= 0 (no "negative spring");
    * near ``z_lo`` the ratio is 0/0-like and a residual speed deficit over a vanishing
      distance would blow up: the result is capped at ``cap_ratio * K_0`` (default 4,
      the stiffness Eq. (11) gives for half the stoop depth, i.e. at most twice the
      design's peak kick force above body weight). The cap is tested before the
      division, so ``z -> z_lo`` never divides by zero.

    Parameters
    ----------
    z, zd : float
        Current COG height (m) and vertical speed (m/s).
    z_lo : float
        Lift-off height (m), the spring's neutral point ``ref z_G``.
    z_H : float
        Planned apex height above ``z_lo`` (m).
    g : float
        Gravity (m/s^2).
    z_d : float
        Planned stoop depth (m), > 0: defines the design gain ``K_0`` and the cap.
    cap_ratio : float
        Cap on the gain as a multiple of ``K_0``, >= 1.
    """
    if not (z_d > 0.0 and math.isfinite(z_d)):
        raise ParameterError(f"stoop depth z_d: got {z_d!r} m; must be finite and > 0")
    if not (cap_ratio >= 1.0 and math.isfinite(cap_ratio)):
        raise ParameterError(f"gain cap ratio cap_ratio: got {cap_ratio!r}; must be finite and >= 1")
    num = 2.0 * g * z_H  # (lift-off speed)^2
    K0 = num / (z_d * z_d)  # Eq. (11)
    d = z_lo - z  # remaining distance to lift-off
    if d <= 0.0:
        return K0  # (a NaN state falls through and returns NaN)
    num -= zd * zd  # 2 g z_H - zd^2: kinetic energy (per unit mass, x2) still to add
    if num <= 0.0:
        return 0.0
    K_max = cap_ratio * K0
    if num >= K_max * d * d:
        return K_max
    return num / (d * d)


def touchdown_impedance(z_td: float, zd_minus: float, z_d: float) -> VerticalImpedance:
    """Touchdown (shock-absorbing) impedance, Eq. (12).

    The spring is neutral at the COG height at touchdown ``z_td`` and absorbs the
    kinetic energy of the falling speed ``|zd_minus|`` over the depth ``z_d``:
    ``1/2 m zd_-^2 = 1/2 m K_Pz z_d^2``. With gravity compensated in Eq. (8) the COG stops
    exactly ``z_d`` below ``z_td`` with a peak force of ``1 + zd_-^2 / (g z_d)`` body
    weights (:func:`model_peak_grf_bw`).

    Parameters
    ----------
    z_td : float
        COG height at touchdown (m).
    zd_minus : float
        Vertical COG speed just before contact (m/s); either sign, its magnitude is used.
    z_d : float
        Desired stoop depth below ``z_td`` (m), > 0.
    """
    z_td = finite("touchdown height z_td", z_td, "m")
    zd_minus = finite("touchdown speed zd_minus", zd_minus, "m/s")
    z_d = positive("stoop depth z_d", z_d, "m")
    r = zd_minus / z_d
    # Eq. (12): K_Dz = 0, K_Pz = (zd_G- / z_d)^2
    if not math.isfinite(r * r):
        raise ParameterError(f"stoop depth z_d: got {z_d!r} m; too small: the touchdown stiffness "
                             f"K_Pz = (zd_- / z_d)^2 of Eq. (12) overflows")
    return VerticalImpedance(K_Pz=r * r, K_Dz=0.0, z_ref=z_td)


def standing_impedance(
    z_ref: float,
    K_Pz: float | None = None,
    K_Dz: float | None = None,
    zeta: float | None = None,
    omega: float | None = None,
    fz_min_ratio: float = 0.1,
    m: float | None = None,
    allow_underdamped: bool = False,
    g: float = G,
) -> VerticalImpedance:
    """Standing impedance, Eq. (13)-(15).

    Eq. (9) with ``K_Pz, K_Dz > 0`` is a second-order lag with ``omega = sqrt(K_Pz)`` and
    ``zeta = K_Dz / (2 sqrt(K_Pz))`` (Eq. (13)); it converges without overshoot when
    over-damped, ``zeta > 1 <=> K_Dz^2 - 4 K_Pz > 0`` (Eq. (14)).

    The stiffness comes from ``K_Pz`` or else ``omega``; the damping from ``K_Dz`` or else
    ``zeta`` (giving both members of a pair is an error). Defaults: ``omega = 12 rad/s``,
    ``zeta = 1.2``, i.e. ``K_Pz = 144 1/s^2``, ``K_Dz = 28.8 1/s``, closed-loop poles at
    ``-omega (zeta -+ sqrt(zeta^2 - 1))`` = -6.0 and -22.4 rad/s. Chosen for a 0.22 m-tall,
    6 kg robot (HOAP-1 class): the slow pole is close to the horizontal pendulum rate
    ``sqrt(g / 0.22) = 6.7 rad/s`` (the height settles on the same time scale as the COG
    sways, ~0.65 s to 2 %), the stiffness is below the touchdown spring of the paper's
    jump (``(0.99 / 0.05)^2 = 392 1/s^2``, omega 19.8) so standing softens the landing
    spring rather than stiffening it, the fast pole is far below what a 1 kHz loop and
    PD joint servos can track, and zeta = 1.2 leaves margin on Eq. (14) for gain or mass
    errors. A 1 cm height error asks for 1.44 m/s^2, 15 % of body weight.

    Eq. (15): the force is floored at ``fz_min_ratio * m * g`` (default 0.1 body weight:
    contact is kept with margin while allowing down-accelerations up to 0.9 g). The
    ratio is stored in the result (``fz_min_ratio``) so the mass may be given later, at
    :meth:`VerticalImpedance.fz_ref`; if ``m`` is given here, ``fz_min`` (N) is set too.

    Raises ValueError if the gains are not over-damped (``K_Dz^2 - 4 K_Pz <= 0``) unless
    ``allow_underdamped=True``.
    """
    z_ref = finite("reference height z_ref", z_ref, "m")
    g = positive("gravity g", g, "m/s^2")
    if K_Pz is not None and omega is not None:
        raise ParameterError(f"stiffness: got K_Pz={K_Pz!r} 1/s^2 and omega={omega!r} rad/s; give at most one")
    if K_Dz is not None and zeta is not None:
        raise ParameterError(f"damping: got K_Dz={K_Dz!r} 1/s and zeta={zeta!r}; give at most one")
    if K_Pz is None:
        w = STANDING_OMEGA if omega is None else positive("natural frequency omega", omega, "rad/s")
        K_Pz = w * w  # Eq. (13): omega = sqrt(K_Pz)
    else:
        K_Pz = positive("stiffness K_Pz", K_Pz, "1/s^2")
        w = math.sqrt(K_Pz)
    if K_Dz is None:
        z = STANDING_ZETA if zeta is None else positive("damping ratio zeta", zeta, "")
        K_Dz = 2.0 * z * w  # Eq. (13): zeta = K_Dz / (2 sqrt(K_Pz))
    else:
        K_Dz = positive("damping K_Dz", K_Dz, "1/s")
    # Eq. (14): zeta > 1 <=> K_Dz^2 - 4 K_Pz > 0
    disc = K_Dz * K_Dz - 4.0 * K_Pz
    if not allow_underdamped and not disc > 0.0:
        raise ParameterError(
            f"damping ratio zeta = K_Dz / (2 sqrt(K_Pz)): got {K_Dz / (2.0 * w)!r} "
            f"(K_Pz={K_Pz!r} 1/s^2, K_Dz={K_Dz!r} 1/s); must be > 1 (over-damped, Eq. (14)) "
            "unless allow_underdamped=True"
        )
    fz_min_ratio = nonnegative("minimum force ratio fz_min_ratio", fz_min_ratio, "")
    if fz_min_ratio >= 1.0:
        raise ParameterError(
            f"minimum force ratio fz_min_ratio: got {fz_min_ratio!r}; must be in [0, 1) "
            "(a floor at or above body weight forbids settling)"
        )
    fz_min = 0.0
    if m is not None:
        m = positive("mass m", m, "kg")
        fz_min = fz_min_ratio * m * g  # Eq. (15)
    return VerticalImpedance(
        K_Pz=K_Pz, K_Dz=K_Dz, z_ref=z_ref, zd_ref=0.0, fz_min=fz_min, fz_min_ratio=fz_min_ratio
    )


def model_peak_grf_bw(v: float, z_d: float, g: float = G) -> float:
    """Peak vertical force of the touchdown spring, in body weights (dimensionless).

    Landing at speed ``v`` (either sign) on the Eq. (12) spring stops the COG at depth
    ``z_d`` where the spring acceleration is ``K_Pz z_d = v^2 / z_d``; on top of the
    gravity compensation ``m g`` of Eq. (8) the force is ``m g (1 + v^2 / (g z_d))``.
    """
    v = finite("landing speed v", v, "m/s")
    z_d = positive("stoop depth z_d", z_d, "m")
    g = positive("gravity g", g, "m/s^2")
    return 1.0 + v * v / (g * z_d)
