"""Stance geometry of the MVIIP model in the vertical plane of the feet (Section 5.2, Fig. 9).

Where the COG is for given leg lengths, which design-I rises end in a step in place,
the static share of the weight, and the linearised stance mode that design III damps.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from ...errors import ParameterError
from ..checks import positive


class StanceFrame(NamedTuple):
    """The vertical plane through both feet: origin at the S foot, ``u`` the horizontal
    unit vector from the S foot towards the K foot, ``D`` the horizontal foot distance (m)."""

    origin: np.ndarray
    u: np.ndarray
    D: float


def stance_frame(p_S, p_K) -> StanceFrame:
    """:class:`StanceFrame` of two feet (3-vectors, m); the feet must be horizontally apart."""
    p_S = np.asarray(p_S, dtype=float)
    p_K = np.asarray(p_K, dtype=float)
    du = np.array([p_K[0] - p_S[0], p_K[1] - p_S[1], 0.0])
    D = float(np.hypot(du[0], du[1]))
    if not D > 0.0:
        raise ParameterError(f"foot distance D: got {D!r} m; the feet must be horizontally apart (> 0)")
    return StanceFrame(p_S.copy(), du / D, D)


def stance_point(p_S, p_K, l_S: float, l_K: float) -> np.ndarray:
    """COG position (3-vector, m) at the lengths ``l_S``, ``l_K`` in the vertical plane of
    the feet (above the floor; the feet at the same height). Raises ValueError when the
    two lengths cannot meet over the foot distance."""
    fr = stance_frame(p_S, p_K)
    l_S = positive("support leg length l_S", l_S, "m")
    l_K = positive("kick leg length l_K", l_K, "m")
    a = (l_S * l_S - l_K * l_K + fr.D * fr.D) / (2.0 * fr.D)  # along u from the S foot
    z2 = l_S * l_S - a * a
    if not z2 > 0.0:
        raise ParameterError(
            f"leg lengths l_S={l_S!r} m, l_K={l_K!r} m: cannot meet above the floor over the foot "
            f"distance D={fr.D!r} m (need |l_S - l_K| < D < ... with a positive height)"
        )
    return fr.origin + a * fr.u + np.array([0.0, 0.0, math.sqrt(z2)])


def kick_rise_window(p_G, p_S, p_K, increment: float) -> tuple[float, float]:
    """The design-I rises ``(h_lo, h_top)`` (m) that make a kick end in a step in place.

    With leg S at constant length ``l_S`` the COG moves on a circle about the S foot; the
    kick spring, neutral at ``l_K + increment``, detaches where that circle reaches
    ``l_K = l_K + increment``, ``h_lo`` above the start. The top of S is ``h_top = l_S - min h``
    above it. Eq. (30)'s rise ``h`` must satisfy ``h_lo < h < h_top``: below ``h_lo`` the
    spring's energy runs out before the foot can leave; above ``h_top`` the COG goes over
    the peak (Eq. (31)). ``p_G`` is the COG at rest at the increment (3-vectors, m).
    """
    increment = positive("increment", increment, "m")
    p_G = np.asarray(p_G, dtype=float)
    l_S = float(np.linalg.norm(p_G - np.asarray(p_S, dtype=float)))
    l_K = float(np.linalg.norm(p_G - np.asarray(p_K, dtype=float)))
    fr = stance_frame(p_S, p_K)
    z0 = float(p_G[2] - fr.origin[2])
    try:
        p_lo = stance_point(p_S, p_K, l_S, l_K + increment)
    except ValueError:
        raise ParameterError(
            f"increment: got {increment!r} m; leg K cannot reach l_K + increment = {l_K + increment!r} m "
            f"while leg S keeps l_S = {l_S!r} m (at most {l_S + fr.D!r} m)"
        ) from None
    a_lo = float((p_lo - fr.origin) @ fr.u)
    if a_lo < 0.0:  # the detach point is past the top of S: every kick that detaches goes over
        raise ParameterError(
            f"increment: got {increment!r} m; leg K reaches l_K + increment only past the top of leg S "
            f"(needs increment < {math.hypot(fr.D, l_S) - l_K!r} m for a step in place)"
        )
    return float(p_lo[2] - fr.origin[2]) - z0, l_S - z0


def static_leg_forces(m: float, g: float, d_K, d_S) -> tuple[float, float]:
    """Leg forces (f_K, f_S) (N) that hold the mass at rest: ``f_K d_K + f_S d_S = m g``.

    Solved in the plane of the two unit vectors (3-vectors); the weight's component out
    of that plane (a COG off the plane of the feet) is left out. Raises ValueError if
    the legs are parallel.
    """
    d_K = np.asarray(d_K, dtype=float)
    d_S = np.asarray(d_S, dtype=float)
    a = float(d_K @ d_K)
    b = float(d_K @ d_S)
    cc = float(d_S @ d_S)
    det = a * cc - b * b
    if not det > 1e-12:
        raise ParameterError(f"leg directions d_K, d_S: got parallel legs (1 - (d_K.d_S)^2 = {det!r}); cannot share the weight")
    w = m * g
    rK = w * float(d_K[-1])
    rS = w * float(d_S[-1])
    # normal equations of [d_K d_S] f = w e_z
    return (cc * rK - b * rS) / det, (a * rS - b * rK) / det


class StanceMode(NamedTuple):
    """Linearised stance of :func:`stance_linearization` (the S-pendulum with leg K's impedance)."""

    inertia: float  # M = m l_S^2 (kg m^2)
    stiffness: float  # K_eff (N m/rad); <= 0: unstable
    damping: float  # C_eff (N m s/rad)
    omega: float  # sqrt(K_eff / M) (rad/s), NaN if K_eff <= 0
    zeta: float  # C_eff / (2 sqrt(K_eff M)), NaN if K_eff <= 0
    lever: float  # J = dl_K/dphi (m/rad)


def stance_linearization(m: float, g: float, k: float, c: float, f_K: float, p_G, p_S, p_K) -> StanceMode:
    """Linearise the two-leg stance with leg S at constant length (Fig. 9, right).

    The COG turns about the S foot by the angle ``phi`` (from the vertical, towards K), with
    ``l_S`` fixed; leg K, a spring-damper ``k``, ``c`` carrying ``f_K`` at ``p_G``, acts through
    the lever ``J = dl_K/dphi = -D z / l_K``. With ``a``, ``z`` the COG's horizontal (towards
    K) and vertical coordinates from the S foot and ``D`` the foot distance::

        m l_S^2 phi'' = m g a + f_K J
        K_eff = k J^2 - m g z - f_K dJ/dphi,   dJ/dphi = D (a l_K + z J) / l_K^2
        C_eff = c J^2

    ``m g z`` is gravity's negative stiffness (the inverted pendulum on S). Planar, in the
    vertical plane of the feet. Used to pick a design-III damping that is over-damped on
    the real mode, not only along the leg (Eq. (33)).
    """
    fr = stance_frame(p_S, p_K)
    r = np.asarray(p_G, dtype=float) - fr.origin
    a = float(r @ fr.u)
    z = float(r[2])
    l_S = math.hypot(a, z)
    l_K = math.hypot(a - fr.D, z)
    J = -fr.D * z / l_K
    dJ = fr.D * (a * l_K + z * J) / (l_K * l_K)
    M = m * l_S * l_S
    K_eff = k * J * J - m * g * z - f_K * dJ
    C_eff = c * J * J
    if K_eff > 0.0:
        omega = math.sqrt(K_eff / M)
        zeta = C_eff / (2.0 * math.sqrt(K_eff * M))
    else:
        omega = zeta = float("nan")
    return StanceMode(M, K_eff, C_eff, omega, zeta, J)
