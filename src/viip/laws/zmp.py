"""Horizontal COG control: ZMP manipulation and the external-force manipulator
(Sugihara & Nakamura, Section 2.1 and 2.3).

* The inverted pendulum of Eq. (3)-(4), steered by manipulating the ZMP (the authors'
  earlier control, ref. [7]): :class:`ZmpManipulator`.
* The external-force manipulator of Section 2.3: the referential force and ZMP become a
  referential COG acceleration, Eq. (16)-(19): :func:`cog_accel_ref`.
* :class:`HorizontalLaw`: the two together with the ZMP clamped into the support polygon,
  as a scheme uses them every contact tick (with a compiled twin of its common case).

Per-tick functions use plain float arithmetic and only the cheapest checks.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError
from .checks import nonnegative, positive
from .constants import G, MIN_OMEGA_FORCE, MIN_PENDULUM_HEIGHT
from .support import clamp_target, clamp_to_polygon, polygon_edges

_ndarray = np.ndarray
_array = np.array
_XY = (2,)


# -- horizontal COG control by ZMP manipulation (ref. [7]) --------------------------------
class ZmpManipulator:
    """Horizontal COG regulation by ZMP manipulation (ref. [7] of the paper).

    ``x_Z = x_ref + k1 (x - x_ref) + k2 x'`` with ``k1 = 1 + q1 q2``, ``k2 = (q1 + q2) / omega``.

    With the linear inverted pendulum ``x'' = omega^2 (x - x_Z)`` (Eq. (3) without the
    moment term, ``omega^2 = f_z / (m (z_G - z_Z))``, Eq. (6)) and a constant ``x_ref``:

        x'' = omega^2 (x - x_ref - k1 (x - x_ref) - k2 x')
            = omega^2 (1 - k1)(x - x_ref) - omega^2 k2 x'
            = -omega^2 q1 q2 (x - x_ref) - omega (q1 + q2) x',

    whose characteristic polynomial ``s^2 + omega (q1 + q2) s + omega^2 q1 q2
    = (s + q1 omega)(s + q2 omega)`` has the poles ``-q1 omega`` and ``-q2 omega``. Real
    negative poles (``q1, q2 > 0``) give a non-oscillating convergence; starting at rest
    there is no overshoot.

    Note ``k1 > 1``: the ZMP is pushed beyond the COG (away from the reference) to pull
    the COG back, the inverted-pendulum non-minimum-phase behaviour. Clamp the result to
    the support polygon (:func:`viip.laws.support.clamp_to_polygon`).

    Parameters
    ----------
    q1, q2 : float
        Pole placements as multiples of ``omega`` (dimensionless), finite and > 0.
    """

    __slots__ = ("q1", "q2", "k1", "qsum")

    def __init__(self, q1: float, q2: float):
        self.q1 = positive("pole ratio q1", q1, "")
        self.q2 = positive("pole ratio q2", q2, "")
        self.k1 = 1.0 + self.q1 * self.q2
        self.qsum = self.q1 + self.q2

    def k2(self, omega: float) -> float:
        """Velocity gain ``k2 = (q1 + q2) / omega`` (s)."""
        return self.qsum / omega

    def zmp_ref(self, x, xd, x_ref, omega: float):
        """Referential ZMP (m) along a horizontal axis (float) or both (2-vectors).

        ``x_Z = x_ref + k1 (x - x_ref) + k2 x'``; ``x`` COG position (m), ``xd`` COG
        velocity (m/s), ``x_ref`` its reference (m), ``omega`` the pendulum rate (rad/s),
        ``sqrt(g / (z_G - z_Z))`` or ``ref omega_G`` of Eq. (19). Floats in, float out; numpy
        arrays broadcast (one new array).
        """
        if not omega > 0.0:
            raise ParameterError(f"pendulum rate omega: got {omega!r} rad/s; must be finite and > 0")
        k2 = self.qsum / omega
        if (type(x) is _ndarray and type(xd) is _ndarray and type(x_ref) is _ndarray
                and x.shape == _XY and xd.shape == _XY and x_ref.shape == _XY):
            # the tick's case (two horizontal axes): float arithmetic, one small array
            x0, x1 = x.tolist()
            v0, v1 = xd.tolist()
            r0, r1 = x_ref.tolist()
            k1 = self.k1
            return _array((r0 + k1 * (x0 - r0) + k2 * v0, r1 + k1 * (x1 - r1) + k2 * v1))
        return x_ref + self.k1 * (x - x_ref) + k2 * xd


# -- external force manipulator, Eq. (16)-(19) ---------------------------------------------
def _check_pendulum_height(h: float) -> None:
    if not h >= MIN_PENDULUM_HEIGHT:
        raise ParameterError(
            f"pendulum height z_G - z_Z: got {float(h)!r} m; must be >= {MIN_PENDULUM_HEIGHT} m "
            "(the COG must be above the ZMP plane)"
        )


def cog_accel_ref(
    com,
    zmp_ref_xy,
    z_zmp: float,
    fz_ref: float,
    m: float,
    n_xy=(0.0, 0.0),
    g: float = G,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Referential COG acceleration (m/s^2, shape (3,)) realising a ZMP and vertical force.

    Section 2.3, Eq. (16)-(19): given instantaneously to the COG, this acceleration makes
    the ZMP and the vertical reaction coincide with ``ref p_Z`` and ``ref f_z`` through
    Eq. (3)-(5)::

        ref omega_G^2 = ref f_z / (m (z_G - ref z_Z))                         (19)
        ref x''  = ref omega_G^2 (x_G - ref x_Z) - n_y / (m (z_G - ref z_Z))   (16)
        ref y''  = ref omega_G^2 (y_G - ref y_Z) + n_x / (m (z_G - ref z_Z))   (17)
        ref z''  = ref f_z / m - g                                             (18)

    ``n_xy = (n_x, n_y)`` is the current moment acting at the COG (N m), Eq. (2), which the
    paper treats as constant over a short term.

    Parameters
    ----------
    com : sequence of 3 floats
        COG position ``p_G`` (m, world).
    zmp_ref_xy : sequence of 2 floats
        Referential ZMP ``(ref x_Z, ref y_Z)`` (m, world).
    z_zmp : float
        Height of the ZMP plane ``ref z_Z`` (m); the ground height.
    fz_ref : float
        Referential vertical force (N), >= 0 (e.g. :meth:`VerticalImpedance.fz_ref`).
        With ``fz_ref = 0`` (aerial) this is free fall.
    m : float
        Total mass (kg), > 0.
    n_xy : sequence of 2 floats
        Moment at the COG ``(n_x, n_y)`` (N m).
    out : ndarray (3,), optional
        Written in place and returned (no allocation).

    Raises
    ------
    ValueError
        If ``z_G - ref z_Z < MIN_PENDULUM_HEIGHT`` (1 mm) or is NaN. The COG at or below
        the ZMP plane is not a pendulum: Eq. (19) would divide by ~0 and any clamp would
        just return an arbitrary, huge horizontal acceleration, so the caller (the phase
        machine: the robot has fallen) must handle it. Also if ``m <= 0`` or
        ``fz_ref < 0``.
    """
    xG, yG, zG = com.tolist() if type(com) is _ndarray else (com[0], com[1], com[2])
    h = zG - z_zmp
    _check_pendulum_height(h)
    if not m > 0.0:
        raise ParameterError(f"mass m: got {m!r} kg; must be finite and > 0")
    if not fz_ref >= 0.0:
        raise ParameterError(f"vertical force fz_ref: got {fz_ref!r} N; must be finite and >= 0 (Eq. (7))")
    mh = m * h
    w2 = fz_ref / mh  # Eq. (19): ref omega_G^2 = ref f_z / (m (z_G - ref z_Z))
    zx, zy = zmp_ref_xy.tolist() if type(zmp_ref_xy) is _ndarray else (zmp_ref_xy[0], zmp_ref_xy[1])
    nx, ny = n_xy
    a = (w2 * (xG - zx) - ny / mh,  # Eq. (16)
         w2 * (yG - zy) + nx / mh,  # Eq. (17)
         fz_ref / m - g)  # Eq. (18)
    if out is None:
        return _array(a)
    out[:] = a
    return out


class HorizontalLaw:
    """The horizontal COG law of every contact tick (Section 2.3 with ref. [7]).

    ZMP manipulation (:class:`ZmpManipulator`, with ``ref omega_G`` of Eq. (19) from the
    referential vertical force) gives the referential ZMP; it is clamped into the support
    polygon shrunk by ``margin`` (:func:`viip.laws.support.clamp_to_polygon`); Eq. (16)-(18)
    turn it and ``ref f_z`` into the referential COG acceleration, with ``n_x = n_y = 0``
    (the angular-momentum block keeps dL/dt small).

    :meth:`step` writes into the fixed buffers ``zmp_ref`` (2,) and ``accel_ref`` (3,) and
    returns them. With a compiled twin bound (:meth:`bind`, the state's ``viip.core``
    object), its common case -- the ZMP inside the polygon -- runs there; the clamped case
    and every input outside the law's domain run here.

    Parameters
    ----------
    q1, q2 : float
        Pole placements of the ZMP manipulation (multiples of omega), > 0.
    margin : float
        Inward margin of the support polygon the ZMP is kept in (m), >= 0.
    """

    __slots__ = ("manipulator", "margin", "zmp_ref", "accel_ref", "_twin")

    def __init__(self, q1: float = 1.0, q2: float = 1.5, margin: float = 0.004):
        self.manipulator = ZmpManipulator(q1, q2)
        self.margin = nonnegative("ZMP margin", margin, "m")
        self.zmp_ref = np.full(2, np.nan)
        self.accel_ref = np.zeros(3)
        self._twin = None

    def bind(self, twin) -> None:
        """Use ``twin.horizontal`` (the compiled common case) from now on; None: Python only."""
        self._twin = twin

    def twin_buffers(self, polygon, xy_ref) -> dict:
        """What a compiled contact tick is told of this law (``Core.bind_contact``): the
        manipulation's gains, the margin, the polygon's edges and where an outside ZMP is
        clamped to (:func:`viip.laws.support.clamp_target`), the COG's horizontal reference
        and the law's output buffers ``zmp_ref`` and ``accel_ref``."""
        edges, n_vertices = polygon_edges(polygon)
        target, centroid = clamp_target(polygon, self.margin)
        law = self.manipulator
        return {"k1": law.k1, "qsum": law.qsum, "margin": self.margin, "edges": edges, "n_vertices": n_vertices,
                "target": target, "centroid": np.array(centroid, dtype=float), "xy_ref": xy_ref,
                "zmp": self.zmp_ref, "accel": self.accel_ref}

    def step(self, state, fz_ref: float, polygon, xy_ref) -> np.ndarray:
        """The referential COG acceleration (m/s^2) for ``ref f_z`` (N) from the state's COG.

        ``polygon`` is the support polygon (CCW, world xy), ``xy_ref`` the COG's horizontal
        reference (m). Returns ``accel_ref``; ``zmp_ref`` holds the referential ZMP."""
        twin = self._twin
        zmp, acc = self.zmp_ref, self.accel_ref
        if twin is not None:
            edges, nv = polygon_edges(polygon)
            law = self.manipulator
            xr, yr = xy_ref.tolist()
            if twin.horizontal(fz_ref, state.floor_z, xr, yr, law.k1, law.qsum, self.margin, edges, nv, zmp, acc):
                return acc
        m = state.robot.mass
        zf = state.floor_z
        h = state.com[2] - zf
        _check_pendulum_height(h)  # a COG at the floor: the robot fell (ParameterError, not a math error)
        omega = math.sqrt(max(fz_ref, MIN_OMEGA_FORCE) / (m * h))  # Eq. (19) with the ref force
        zmp[:] = self.manipulator.zmp_ref(state.com[:2], state.com_vel[:2], xy_ref, omega)
        clamp_to_polygon(zmp, polygon, self.margin, out=zmp)
        # n_x, n_y: taken as zero (the angular-momentum block keeps dL/dt small), Eq. (16)-(17)
        cog_accel_ref(state.com, zmp, zf, fz_ref, m, out=acc)
        return acc
