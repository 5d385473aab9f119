"""The capture point: where the COG can still be stopped, and whether standing can stop it.

With ``f_z = m g`` and ``n_G = 0``, Eq. (3)-(4) are the linear inverted pendulum
``x'' = omega^2 (x - x_Z)`` with ``omega^2 = g / (z_G - z_Z)`` (Eq. (6)). Its divergent
component, the *instantaneous capture point*

    xi = p + p' / omega                                    (p, p': horizontal COG, world)

obeys ``xi' = omega (xi - p_Z)``: it runs away from the ZMP. With the ZMP held at ``p_Z``
for a time ``T`` it is ``p_Z + (xi - p_Z) e^(omega T)`` (:func:`predict_capture_point`),
and the COG comes to rest over ``xi`` when the ZMP is put there. Standing (the ZMP
anywhere in the support polygon, Eq. (16)-(19)) can stop the COG only while ``xi`` is
inside the polygon; a ``xi`` outside it says a foot must be put down beyond it.

The per-tick functions take floats and sequences of floats and allocate nothing but
their tuple results; :class:`CaptureRegion` keeps a polygon as half-planes so the tick's
test is a few multiplications per edge.
"""

from __future__ import annotations

import math

from ...errors import ParameterError
from ..constants import G, MIN_PENDULUM_HEIGHT


def pendulum_rate(z_com: float, z_floor: float, g: float = G) -> float:
    """``omega = sqrt(g / (z_G - z_Z))`` (rad/s), Eq. (6) with ``f_z = m g``.

    Raises ParameterError when the COG is less than ``MIN_PENDULUM_HEIGHT`` above the floor."""
    h = float(z_com) - float(z_floor)
    if not h >= MIN_PENDULUM_HEIGHT:
        raise ParameterError(f"pendulum height z_G - z_Z: got {h!r} m; must be >= {MIN_PENDULUM_HEIGHT} m")
    return math.sqrt(g / h)


def capture_point(com, com_vel, z_floor: float, g: float = G) -> tuple[float, float]:
    """The instantaneous capture point ``xi = p + p'/omega`` (m, world xy) of the COG ``com``
    (3 floats, m) moving at ``com_vel`` (3 floats, m/s) above the floor at ``z_floor``."""
    w = pendulum_rate(com[2], z_floor, g)
    return float(com[0]) + float(com_vel[0]) / w, float(com[1]) + float(com_vel[1]) / w


def predict_capture_point(xi, zmp, omega: float, T: float) -> tuple[float, float]:
    """The capture point after ``T`` s with the ZMP held at ``zmp`` (both xy, m):
    ``p_Z + (xi - p_Z) e^(omega T)`` (the solution of ``xi' = omega (xi - p_Z)``)."""
    e = math.exp(omega * T)
    return zmp[0] + (xi[0] - zmp[0]) * e, zmp[1] + (xi[1] - zmp[1]) * e


def time_to_reach(xi, zmp, omega: float, distance: float) -> float:
    """How long (s) the capture point takes to get ``distance`` m farther from ``zmp`` than
    it is (the ZMP held there); ``inf`` when it sits on the ZMP."""
    d0 = math.hypot(xi[0] - zmp[0], xi[1] - zmp[1])
    if d0 <= 0.0:
        return math.inf
    return math.log((d0 + distance) / d0) / omega


class CaptureRegion:
    """A convex polygon (CCW vertices, m) shrunk by ``margin`` (m, >= 0; negative grows it),
    as half-planes: :meth:`depth` is the signed distance of a point to the shrunk region's
    edge lines (positive inside), the tick's test of "can standing capture ``xi``?".

    For a point outside near a corner the value is the largest edge violation (not the
    Euclidean distance): what matters per tick is its sign."""

    __slots__ = ("edges", "margin", "vertices")

    def __init__(self, polygon, margin: float = 0.0):
        vs = [(float(p[0]), float(p[1])) for p in polygon]
        if len(vs) < 3:
            raise ParameterError(f"capture region: got a polygon of {len(vs)} vertices; needs at least 3")
        self.margin = float(margin)
        self.vertices = vs
        edges = []
        n = len(vs)
        for i in range(n):
            ax, ay = vs[i]
            bx, by = vs[(i + 1) % n]
            ex, ey = bx - ax, by - ay
            L = math.hypot(ex, ey)
            if L > 0.0:
                nx, ny = -ey / L, ex / L  # inward normal of a CCW polygon
                edges.append((nx, ny, nx * ax + ny * ay + self.margin))
        self.edges = tuple(edges)

    def depth(self, x: float, y: float) -> float:
        """min over edges of ``n . p - c`` (m): > 0 inside the shrunk polygon."""
        d = math.inf
        for nx, ny, c in self.edges:
            s = nx * x + ny * y - c
            if s < d:
                d = s
        return d

    def contains(self, x: float, y: float) -> bool:
        return self.depth(x, y) >= 0.0


def rollout_capture_point(com, vel, omega: float, T: float, zmp_law, n: int = 12) -> tuple[float, float]:
    """The capture point after ``T`` s of the pendulum ``p'' = omega^2 (p - p_Z)`` with the
    ZMP given by ``zmp_law(x, y, vx, vy) -> (zx, zy)`` (a ZMP manipulation clamped into a
    sole, say), from the COG ``com`` (x, y) m moving at ``vel`` (m/s): ``n`` steps, each the
    pendulum's exact motion with the ZMP the law gives at its start (so with the ZMP held
    at one point this is :func:`predict_capture_point` to rounding)."""
    x, y = float(com[0]), float(com[1])
    vx, vy = float(vel[0]), float(vel[1])
    if T > 0.0:
        h = T / n
        ch, sh = math.cosh(omega * h), math.sinh(omega * h)
        for _ in range(n):
            zx, zy = zmp_law(x, y, vx, vy)
            ex, ey = x - zx, y - zy
            x, vx = zx + ex * ch + vx * sh / omega, ex * omega * sh + vx * ch
            y, vy = zy + ey * ch + vy * sh / omega, ey * omega * sh + vy * ch
    return x + vx / omega, y + vy / omega


def box_zmp_law(k1: float, k2: float, ref, centre, yaw: float, half, margin: float):
    """The ZMP manipulation ``p_Z = ref + k1 (p - ref) + k2 p'`` (ref. [7], Eq. (16)-(19)'s
    law) clamped into the rectangle of half extents ``half`` (shrunk by ``margin``) centred
    at ``centre`` with heading ``yaw``: the law the swing's single support uses, for
    :func:`rollout_capture_point`."""
    rx, ry = float(ref[0]), float(ref[1])
    cx, cy = float(centre[0]), float(centre[1])
    c, s = math.cos(yaw), math.sin(yaw)
    ha, hb = max(float(half[0]) - margin, 0.0), max(float(half[1]) - margin, 0.0)

    def law(x, y, vx, vy):
        zx = rx + k1 * (x - rx) + k2 * vx
        zy = ry + k1 * (y - ry) + k2 * vy
        a = c * (zx - cx) + s * (zy - cy)
        b = -s * (zx - cx) + c * (zy - cy)
        a = min(max(a, -ha), ha)
        b = min(max(b, -hb), hb)
        return cx + c * a - s * b, cy + s * a + c * b

    return law
