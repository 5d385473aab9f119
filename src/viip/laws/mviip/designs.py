"""MVIIP impedance designs, Eq. (30)-(33) (Sugihara & Nakamura, Section 5.2).

Validated: each raises :class:`viip.errors.ParameterError` (a ``ValueError``) naming the
parameter, its value and the allowed range.

* I, kick against gravity: ``c = 0``, ``k = 2 m g h / (ref l_K - min l_K)^2``, Eq. (30)
  (:func:`kick_stiffness`); over the peak at ``v = sqrt(2 g (h - l_S + min h))`` if
  ``h > l_S - min h``, Eq. (31) (:func:`speed_over_peak`);
* II, touchdown: ``c = 0``, ``k = m v_-^2 / (ref l_K - min l_K)^2``, Eq. (32)
  (:func:`touchdown_stiffness`);
* III, stay standing: ``k > 0``, ``c > 0``, over-damped, Eq. (33)
  (:func:`stay_standing_impedance`), with ``f_K >= f_K,min > 0``.
"""

from __future__ import annotations

import math

from ...errors import ParameterError
from ..checks import finite, nonnegative, positive


def kick_stiffness(m: float, g: float, h: float, l_ref: float, l_min: float) -> float:
    """Design I, kick against gravity: ``k = 2 m g h / (ref l_K - min l_K)^2`` (N/m), Eq. (30).

    With ``c = 0`` the spring compressed from ``min l_K`` (at rest, at the bottom of the
    stoop) to its neutral length ``ref l_K`` stores ``1/2 k (ref l_K - min l_K)^2 = m g h``:
    enough to lift the COG by ``h`` against gravity. Leg K detaches at ``l_K = ref l_K``
    (Eq. (25)), once the stroke is spent.

    Parameters: mass ``m`` (kg, > 0), gravity ``g`` (m/s^2, > 0), rise ``h`` (m, > 0),
    ``l_ref`` the neutral length and ``l_min`` the length at the bottom (m), with
    ``l_ref > l_min > 0``.
    """
    m = positive("mass m", m, "kg")
    g = positive("gravity g", g, "m/s^2")
    h = positive("rise h", h, "m")
    l_min = positive("minimum length l_min", l_min, "m")
    l_ref = finite("neutral length l_ref", l_ref, "m")
    if not l_ref > l_min:
        raise ParameterError(f"neutral length l_ref: got {l_ref!r} m; must be > minimum length l_min = {l_min!r} m")
    s = l_ref - l_min
    return 2.0 * m * g * h / (s * s)  # Eq. (30)


def speed_over_peak(g: float, h: float, l_S: float, min_h: float) -> float:
    """COG speed (m/s) over the peak of leg S, Eq. (31): ``sqrt(2 g (h - l_S + min h))``.

    The COG, lifted by ``h`` from the stoop bottom at height ``min h`` while leg S keeps its
    length ``l_S``, reaches the top of S (height ``l_S``) only if ``h > l_S - min h``; the
    energy left there is ``m g (h - (l_S - min h))``. ``h`` must be >= ``l_S - min h`` (at
    equality the COG stops on the peak, v = 0); below that the COG stops short and
    swings back (Section 5.1, "stay standing"), and this raises ValueError.
    """
    g = positive("gravity g", g, "m/s^2")
    h = positive("rise h", h, "m")
    l_S = positive("support leg length l_S", l_S, "m")
    min_h = positive("stoop-bottom height min_h", min_h, "m")
    if min_h > l_S:
        raise ParameterError(f"stoop-bottom height min_h: got {min_h!r} m; must be <= support leg length l_S = {l_S!r} m")
    top = l_S - min_h
    if h < top:
        raise ParameterError(
            f"rise h: got {h!r} m; must be >= l_S - min_h = {top!r} m for the COG to pass the peak "
            "(below it the COG stops short of the top of leg S, Eq. (31) does not apply)"
        )
    return math.sqrt(2.0 * g * (h - top))  # Eq. (31)


def touchdown_stiffness(m: float, v_minus: float, l_ref: float, l_min: float) -> float:
    """Design II, touchdown: ``k = m v_-^2 / (ref l_K - min l_K)^2`` (N/m), Eq. (32), ``c = 0``.

    The spring, neutral at the touchdown length ``ref l_K``, stores the kinetic energy
    ``1/2 m v_-^2`` when compressed to ``min l_K``: ``1/2 k (ref l_K - min l_K)^2 = 1/2 m v_-^2``.
    ``v_minus`` (m/s, either sign; its magnitude is used) is the speed to absorb: the
    paper takes the vertical COG speed just before touchdown. For a COG that also falls
    while the leg compresses, pass the energy-equivalent speed (see
    :meth:`MviipStepper` ``landing_speed="energy"`` and docs/step.md).
    """
    m = positive("mass m", m, "kg")
    v_minus = finite("touchdown speed v_minus", v_minus, "m/s")
    l_min = positive("minimum length l_min", l_min, "m")
    l_ref = finite("touchdown length l_ref", l_ref, "m")
    if not l_ref > l_min:
        raise ParameterError(f"touchdown length l_ref: got {l_ref!r} m; must be > minimum length l_min = {l_min!r} m")
    s = l_ref - l_min
    return m * v_minus * v_minus / (s * s)  # Eq. (32)


def stay_standing_impedance(m: float, k: float, c: float, f_min: float = 0.0) -> tuple[float, float]:
    """Design III, stay standing, Eq. (33): returns the validated ``(k, c)``.

    The paper writes Eq. (33) per unit mass, ``k > 0, c > 0, c^2 - 4 k > 0`` (as Eq. (14),
    ``K_Dz^2 - 4 K_Pz > 0``). With ``k`` in N/m and ``c`` in N s/m the leg's spring-damper on
    the mass ``m`` is over-damped when ``(c/m)^2 - 4 (k/m) > 0``, i.e. ``c^2 - 4 m k > 0``,
    which is what is checked. ``f_min`` (N, >= 0) is the contact floor ``f_K,min`` and is
    only validated here.

    This is the condition on a mass moving along the leg. On the MVIIP stance the COG
    turns about the S foot and leg K acts through a lever, and gravity adds a negative
    stiffness: :func:`stance_linearization` gives the damping ratio of that mode, which
    needs a larger ``c`` than Eq. (33) (docs/step.md).
    """
    m = positive("mass m", m, "kg")
    k = positive("stiffness k", k, "N/m")
    c = positive("damping c", c, "N*s/m")
    nonnegative("minimum force f_min", f_min, "N")
    disc = c * c - 4.0 * m * k
    if not disc > 0.0:  # Eq. (33), per unit mass: (c/m)^2 - 4 k/m > 0
        raise ParameterError(
            f"damping c: got {c!r} N*s/m with k={k!r} N/m, m={m!r} kg; must satisfy c^2 - 4 m k > 0, "
            f"i.e. c > {2.0 * math.sqrt(m * k)!r} N*s/m (over-damped, Eq. (33))"
        )
    return k, c
