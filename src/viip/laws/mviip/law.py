"""The MVIIP law: per-leg telescopic impedance (Sugihara & Nakamura, Section 5.2-5.3).

The model (Section 5.2, assumptions 1-4): the mass ``m`` is concentrated at the COG
``p_G``; each leg X in {S (supporting), K (kicking)} applies only a telescopic force
``f_X`` along the unit vector ``d_X`` from its foot to the COG; a foot touches the floor at
one point and leaves it when its force reaches zero; a foot in the air can be placed
anywhere.

* leg K is a one-sided spring-damper about the virtual neutral length ``ref l_K``,
  Eq. (25): ``f_K = k (ref l_K - l_K) + c (ref l_K' - l_K')`` while ``l_K < ref l_K``,
  else 0 (:func:`kick_force`, :class:`LegImpedance`);
* leg S carries the rest, Eq. (26): ``f_S = (m g - f_K d_K) . d_S``
  (:func:`support_force`), with ``l_X``, ``d_X`` of Eq. (27)-(29) (:func:`leg_geometry`);
* the sum of the leg forces is the referential COG acceleration, Eq. (34):
  ``ref p_G'' = (f_K d_K + f_S d_S) / m - g`` (:func:`com_accel`), which the whole-body
  controller turns into the COG block of its resolution (Eq. (20)).

Vectors ``g`` (written bold in the paper) are ``(0, 0, g)`` with ``g > 0``: gravity acts
along -z. SI units throughout (m, m/s, N, N/m, N s/m, kg).

**What Eq. (26) leaves out.** Eq. (26) makes the COG acceleration along ``d_S`` zero:
``p_G'' . d_S = 0``. The length of leg S, however, obeys
``l_S'' = p_G'' . d_S + (|v|^2 - l_S'^2) / l_S`` (``v`` the COG velocity relative to the S
foot): a COG swinging about the S foot at constant ``l_S`` needs the centripetal
acceleration ``-(|v|^2 - l_S'^2) / l_S`` along ``d_S``, and without it ``l_S'' >= 0``: the S
leg lengthens whenever the COG moves across it. The missing force is

    f_c = m (|v_G - v_S|^2 - l_S'^2) / l_S        (the COG's speed across leg S, squared, over l_S)

and ``f_S = (m g - f_K d_K) . d_S - f_c`` keeps ``l_S`` constant exactly (``l_S'' = 0`` when
``l_S' = 0``) (:func:`centripetal_force`, ``support_force(..., centripetal=f_c)``). The
paper removes the drift with a PID on ``l_S`` instead (Section 5.3); docs/step.md
compares the two.

The per-tick functions take plain sequences of floats (3-vectors, or planar 2-vectors
(horizontal, z)) and use float arithmetic: :class:`viip.laws.mviip.stepper.MviipStepper`
calls them every tick, and the point-mass model at every integration stage.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import ParameterError
from ..constants import G


def leg_geometry(p_G, p_X, v_G, v_X=None, out: np.ndarray | None = None):
    """Length, length rate and direction of leg X, Eq. (27)-(29).

    ``l = |p_G - p_X|`` (m), ``d = (p_G - p_X) / l`` (unit vector from the foot to the COG),
    ``l' = (v_G - v_X) . d`` (m/s). ``v_X`` is the foot velocity (default 0: a foot on the
    floor). Returns ``(l, ld, d)``; ``d`` is written into ``out`` if given (shape (3,) or
    (2,), matching the inputs). Raises ValueError if the COG is on the foot (``l = 0``).
    """
    p_G = np.asarray(p_G, dtype=float)
    r = p_G - np.asarray(p_X, dtype=float)
    l = float(math.sqrt(float(r @ r)))
    if not l > 0.0:
        raise ParameterError(f"leg length l = |p_G - p_X|: got {l!r} m; must be > 0 (the COG is on the foot)")
    d = np.divide(r, l, out=out) if out is not None else r / l
    v = np.asarray(v_G, dtype=float)
    if v_X is not None:
        v = v - np.asarray(v_X, dtype=float)
    return l, float(v @ d), d


def kick_force(k: float, c: float, l_ref: float, l: float, ld_ref: float = 0.0, ld: float = 0.0,
               f_min: float = 0.0) -> float:
    """Telescopic force of leg K (N), Eq. (25), one-sided.

    ``f = k (l_ref - l) + c (ld_ref - ld)`` while ``l < l_ref``; 0 when ``l >= l_ref`` (the
    spring is at or past its neutral length: the foot is free to leave, assumption 3).
    The point contact cannot pull, so the result is also floored at 0 (a damping term
    can make the expression negative while ``l < l_ref``).

    With ``f_min > 0`` (design III, "stay in contact") the force is instead
    ``max(f_min, k (l_ref - l) + c (ld_ref - ld))`` for every ``l``: the leg keeps pressing.

    ``k`` (N/m), ``c`` (N s/m), lengths (m), rates (m/s). Plain float arithmetic, no
    validation (per tick); a NaN input gives NaN.
    """
    f = k * (l_ref - l) + c * (ld_ref - ld)
    if f_min > 0.0:
        return f_min if f < f_min else f
    if l >= l_ref:  # Eq. (25), second case
        return 0.0
    return 0.0 if f < 0.0 else f


def centripetal_force(m: float, l_S: float, ld_S: float, v_rel) -> float:
    """Force (N) leg S must *not* exert to keep its length: ``m (|v|^2 - l_S'^2) / l_S``.

    ``v_rel`` is the COG velocity relative to the S foot (m/s, 3 floats or a planar 2), ``l_S`` (m) and
    ``l_S'`` (m/s) the leg's length and rate. ``|v|^2 - l_S'^2`` is the squared speed across
    the leg, so this is the centripetal term ``m v_perp^2 / l_S`` of the COG turning about
    the foot. Subtract it from Eq. (26) (``support_force(..., centripetal=...)``) and
    ``l_S'' = 0`` whenever ``l_S' = 0``; see the module docstring.
    """
    if len(v_rel) == 3:
        vx, vy, vz = v_rel[0], v_rel[1], v_rel[2]
        vp2 = vx * vx + vy * vy + vz * vz - ld_S * ld_S
    else:  # planar (horizontal, z)
        vx, vz = v_rel[0], v_rel[1]
        vp2 = vx * vx + vz * vz - ld_S * ld_S
    if vp2 < 0.0:
        vp2 = 0.0  # rounding
    return m * vp2 / l_S


def support_force(m: float, g: float, f_K: float, d_K, d_S, centripetal: float = 0.0) -> float:
    """Telescopic force of leg S (N), Eq. (26): ``(m g - f_K d_K) . d_S - centripetal``.

    ``g`` is the gravity magnitude (m/s^2, > 0; the vector is ``(0, 0, g)`` so
    ``m g . d_S = m g d_S,z``); ``d_K``, ``d_S`` unit vectors of Eq. (28)-(29), 3-vectors
    (or planar 2-vectors (horizontal, z)). ``centripetal`` (N, default 0: the paper's
    Eq. (26)) is the term of :func:`centripetal_force`. The result is not clamped: a
    negative value means leg S would have to pull (its foot would lift).
    """
    if len(d_S) == 3:
        dKdS = d_K[0] * d_S[0] + d_K[1] * d_S[1] + d_K[2] * d_S[2]
    else:
        dKdS = d_K[0] * d_S[0] + d_K[1] * d_S[1]
    return m * g * d_S[-1] - f_K * dKdS - centripetal  # Eq. (26)


def com_accel(f_K: float, d_K, f_S: float, d_S, m: float, g: float = G,
              out: np.ndarray | None = None) -> np.ndarray:
    """Referential COG acceleration (m/s^2), Eq. (34): ``(f_K d_K + f_S d_S) / m - g``.

    The leg forces (N) act along their unit vectors ``d_K``, ``d_S`` (3 floats, or 2 for a
    planar (horizontal, z) model); gravity ``g`` (m/s^2, > 0) along -z (last axis).
    Written into ``out`` when given (shape (3,) or (2,)).
    """
    n = len(d_K)
    if out is None:
        out = np.empty(n)
    for i in range(n):
        out[i] = (f_K * d_K[i] + f_S * d_S[i]) / m  # Eq. (34)
    out[n - 1] -= g
    return out


# -- impedance of one leg ---------------------------------------------------------------------
@dataclass(slots=True)
class LegImpedance:
    """Spring-damper of leg K, Eq. (25): stiffness ``k`` (N/m), damping ``c`` (N s/m),
    neutral length ``l_ref`` (m) and rate ``ld_ref`` (m/s), contact floor ``f_min`` (N; > 0
    only in design III)."""

    k: float
    c: float
    l_ref: float
    ld_ref: float = 0.0
    f_min: float = 0.0

    def force(self, l: float, ld: float) -> float:
        """Eq. (25) at length ``l`` and rate ``ld`` (:func:`kick_force`)."""
        return kick_force(self.k, self.c, self.l_ref, l, self.ld_ref, ld, self.f_min)
