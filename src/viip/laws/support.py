"""Support polygon geometry: sole rectangles, convex hull, margins, ZMP clamping.

All in the horizontal plane of the world frame, metres. Polygons are ``(m, 2)`` arrays of
vertices in counter-clockwise order without repeated or collinear vertices (what
:func:`convex_hull` and :func:`support_polygon` return); :func:`signed_margin` and
:func:`clamp_to_polygon` assume such a convex polygon and do not check it.

The functions run in the controller's tick, on polygons of at most 8 vertices (two
rectangular soles): they loop over plain Python floats, which at this size is several
times faster than numpy's per-call overhead, and allocate only the small result array.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError

#: Cross products (m^2) at or below this count as collinear / degenerate in the hull.
COLLINEAR_EPS = 1e-12


def _corners(center_xy, yaw, half_extents) -> list:
    """Validated sole corners as a list of 4 (x, y) tuples, counter-clockwise."""
    a, b = float(half_extents[0]), float(half_extents[1])
    if not (a > 0.0 and math.isfinite(a)):
        raise ParameterError(f"sole half length half_extents[0]: got {a!r} m; must be finite and > 0")
    if not (b > 0.0 and math.isfinite(b)):
        raise ParameterError(f"sole half width half_extents[1]: got {b!r} m; must be finite and > 0")
    cx, cy, yaw = float(center_xy[0]), float(center_xy[1]), float(yaw)
    if not (math.isfinite(cx) and math.isfinite(cy)):
        raise ParameterError(f"sole centre center_xy: got ({cx!r}, {cy!r}) m; must be finite")
    if not math.isfinite(yaw):
        raise ParameterError(f"sole yaw: got {yaw!r} rad; must be finite")
    c, s = math.cos(yaw), math.sin(yaw)
    ca, sa, cb, sb = c * a, s * a, c * b, s * b
    # local (a, -b), (a, b), (-a, b), (-a, -b) rotated by yaw: counter-clockwise
    return [
        (cx + ca + sb, cy + sa - cb),
        (cx + ca - sb, cy + sa + cb),
        (cx - ca - sb, cy - sa + cb),
        (cx - ca + sb, cy - sa - cb),
    ]


def sole_corners(center_xy, yaw: float, half_extents) -> np.ndarray:
    """Corners (m, shape (4, 2), counter-clockwise) of a rectangular sole.

    Parameters
    ----------
    center_xy : 2 floats
        Sole centre in the world horizontal plane (m).
    yaw : float
        Sole heading about z (rad); the sole's x axis is its length.
    half_extents : 2 floats
        (half length along the sole x axis, half width) (m), both finite and > 0.
    """
    return np.array(_corners(center_xy, yaw, half_extents))


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _hull_list(pts: list) -> list:
    """Monotone chain on a list of (x, y) tuples; CCW, no duplicate/collinear vertices."""
    pts = sorted(set(pts))
    if len(pts) <= 2:
        return pts
    lower: list = []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= COLLINEAR_EPS:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= COLLINEAR_EPS:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def convex_hull(points) -> np.ndarray:
    """Convex hull (shape (m, 2)) of 2-D points, counter-clockwise (Andrew's monotone chain).

    Exact duplicates and collinear points (cross product <= ``COLLINEAR_EPS``) are
    dropped. The first vertex is the lowest-x (then lowest-y) point. Degenerate inputs
    give 1 vertex (all points equal) or 2 (all collinear: the two extremes).
    """
    pts = [(float(p[0]), float(p[1])) for p in points]
    if not pts:
        raise ParameterError("points: got 0 points; need at least 1")
    for x, y in pts:
        if not (math.isfinite(x) and math.isfinite(y)):
            raise ParameterError(f"points: got ({x!r}, {y!r}); coordinates must be finite")
    return np.array(_hull_list(pts), dtype=float).reshape(-1, 2)


def support_polygon(soles, half_extents) -> np.ndarray:
    """Support polygon (shape (m, 2), CCW) of the soles in contact.

    Parameters
    ----------
    soles : sequence of (center_xy, yaw)
        The soles in contact (at least one).
    half_extents : 2 floats, or one pair per sole
        Sole (half length, half width) (m), see :func:`sole_corners`.

    One sole gives its rectangle; several give the convex hull of all their corners.
    """
    n = len(soles)
    if n == 0:
        raise ParameterError("soles: got 0 soles in contact; need at least 1")
    per_sole = len(half_extents) == n and hasattr(half_extents[0], "__len__")
    pts = []
    for i, (center, yaw) in enumerate(soles):
        pts.extend(_corners(center, yaw, half_extents[i] if per_sole else half_extents))
    return np.array(pts if n == 1 else _hull_list(pts))


def _point(p) -> tuple[float, float]:
    px, py = p.tolist() if type(p) is np.ndarray and p.shape == (2,) else (float(p[0]), float(p[1]))
    if not (math.isfinite(px) and math.isfinite(py)):
        raise ParameterError(f"point p: got ({px!r}, {py!r}) m; must be finite")
    return px, py


def _as_list(poly) -> list:
    return poly.tolist() if isinstance(poly, np.ndarray) else [(float(v[0]), float(v[1])) for v in poly]


def _point_segment_dist2(px, py, ax, ay, bx, by) -> tuple[float, float, float]:
    """Squared distance from p to segment ab, and the nearest point."""
    ex, ey = bx - ax, by - ay
    L2 = ex * ex + ey * ey
    t = 0.0 if L2 == 0.0 else ((px - ax) * ex + (py - ay) * ey) / L2
    if t < 0.0:
        t = 0.0
    elif t > 1.0:
        t = 1.0
    qx, qy = ax + t * ex, ay + t * ey
    dx, dy = px - qx, py - qy
    return dx * dx + dy * dy, qx, qy


def _nearest_on_boundary(px, py, vs: list) -> tuple[float, float, float]:
    """Squared distance and nearest point of the closed polyline through vs."""
    n = len(vs)
    if n == 1:
        qx, qy = vs[0][0], vs[0][1]
        return (px - qx) ** 2 + (py - qy) ** 2, qx, qy
    best = (math.inf, 0.0, 0.0)
    for i in range(n):
        a, b = vs[i], vs[(i + 1) % n]
        r = _point_segment_dist2(px, py, a[0], a[1], b[0], b[1])
        if r[0] < best[0]:
            best = r
    return best


def signed_margin(p, poly) -> float:
    """Signed distance (m) of the point ``p`` to the convex CCW polygon ``poly``.

    Positive inside: the distance to the nearest edge; zero on the boundary; negative
    outside: minus the distance to the polygon. A polygon of 1 or 2 vertices (a point or
    a segment) has no interior: the result is minus the distance to it.
    """
    px, py = _point(p)
    vs, edges, _ = _polygon(poly)
    if len(vs) >= 3:
        inside = math.inf
        for ax, ay, ex, ey, L in edges:
            s = (ex * (py - ay) - ey * (px - ax)) / L  # > 0 left of the edge = inside
            if s < inside:
                inside = s
        if inside >= 0.0:
            return inside
    d2, _, _ = _nearest_on_boundary(px, py, vs)
    return -math.sqrt(d2)


def _centroid(vs: list) -> tuple[float, float]:
    """Area centroid of a polygon (vertex mean if its area vanishes)."""
    n = len(vs)
    A = cx = cy = 0.0
    for i in range(n):
        x0, y0 = vs[i]
        x1, y1 = vs[(i + 1) % n]
        c = x0 * y1 - x1 * y0
        A += c
        cx += (x0 + x1) * c
        cy += (y0 + y1) * c
    if abs(A) <= COLLINEAR_EPS:
        return sum(v[0] for v in vs) / n, sum(v[1] for v in vs) / n
    return cx / (3.0 * A), cy / (3.0 * A)


def _shrink(vs: list, edges: list, margin: float) -> list:
    """The convex CCW polygon vs (its edges as :func:`_polygon` gives them) with every edge
    moved inwards by margin: the intersection of the inward-shifted half-planes, by
    Sutherland-Hodgman clipping of vs (exact for convex polygons, also when short edges
    vanish). May be empty."""
    out = vs
    for ax, ay, ex, ey, L in edges:
        # keep {q : (e x (q - a)) / L >= margin}
        nx, ny = -ey / L, ex / L
        c = nx * ax + ny * ay + margin
        src, out = out, []
        m = len(src)
        if m == 0:
            break
        for j in range(m):
            qx, qy = src[j]
            rx, ry = src[(j + 1) % m]
            sq = nx * qx + ny * qy - c
            sr = nx * rx + ny * ry - c
            if sq >= 0.0:
                out.append((qx, qy))
            if (sq >= 0.0) != (sr >= 0.0):
                t = sq / (sq - sr)
                out.append((qx + t * (rx - qx), qy + t * (ry - qy)))
    return out


_POLYGON_CACHE: dict = {}


def polygon_edges(poly) -> tuple[np.ndarray, int]:
    """The non-degenerate edges of ``poly`` as a (k, 5) array of rows (ax, ay, ex, ey, |e|)
    and the number of vertices (the compiled core's inside test)."""
    vs, _, arr = _polygon(poly)
    return arr, len(vs)


def _polygon(poly) -> tuple[list, list, np.ndarray]:
    """The vertices of ``poly`` as a list of (x, y), (ax, ay, ex, ey, |e|) of each
    non-degenerate edge of the closed polygon, and those edges as a (k, 5) array; cached
    by the polygon's contents (a scheme keeps one polygon for many ticks)."""
    cacheable = isinstance(poly, np.ndarray) and poly.dtype == np.float64 and poly.shape[1:] == (2,)
    key = poly.tobytes() if cacheable else None
    hit = _POLYGON_CACHE.get(key) if cacheable else None
    if hit is not None:
        return hit
    vs = _as_list(poly)
    edges = []
    n = len(vs)
    for i in range(n):
        ax, ay = vs[i]
        bx, by = vs[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        L = math.hypot(ex, ey)
        if L != 0.0:
            edges.append((ax, ay, ex, ey, L))
    entry = (vs, edges, np.array(edges, dtype=float).reshape(-1, 5))
    if cacheable:
        if len(_POLYGON_CACHE) >= 64:
            _POLYGON_CACHE.clear()
        _POLYGON_CACHE[key] = entry
    return entry


def _target(vs: list, edges: list, margin: float) -> list:
    """The polygon an outside point is clamped onto: vs shrunk by margin (vs itself at
    margin 0); a 1- or 2-vertex polygon only at margin 0. May be empty."""
    if len(vs) >= 3:
        return _shrink(vs, edges, margin) if margin > 0.0 else vs
    return vs if margin == 0.0 else []


def clamp_target(poly, margin: float) -> tuple[np.ndarray, tuple[float, float]]:
    """What :func:`clamp_to_polygon` clamps a point outside ``poly`` shrunk by ``margin``
    onto: the vertices (shape (t, 2), CCW) of the shrunk polygon, whose nearest boundary
    point is the result, and the area centroid of ``poly``, the result where the shrunk
    polygon is empty (t = 0). A compiled twin of the clamp is told both once per polygon."""
    if not (margin >= 0.0 and math.isfinite(margin)):
        raise ParameterError(f"polygon margin margin: got {margin!r} m; must be finite and >= 0")
    vs, edges, _ = _polygon(poly)
    if not vs:
        raise ParameterError("polygon poly: got 0 vertices; need at least 1")
    return np.array(_target(vs, edges, margin), dtype=float).reshape(-1, 2), _centroid(vs)


def clamp_to_polygon(p, poly, margin: float = 0.0, out: np.ndarray | None = None) -> np.ndarray:
    """Nearest point (m, shape (2,)) to ``p`` of the convex CCW polygon shrunk by ``margin``.

    Returns ``p`` itself (as a new array) if its :func:`signed_margin` is ``>= margin``;
    otherwise the nearest point of the polygon with every edge moved inwards by
    ``margin`` (computed exactly by clipping, so vanishing short edges are handled). If
    ``margin`` exceeds the polygon's inradius the shrunk polygon is empty and the area
    centroid of ``poly`` is returned. A 1- or 2-vertex polygon (point, segment) has no
    interior: with ``margin = 0`` the nearest point of it, with ``margin > 0`` its centroid.

    The common case (``p`` inside) costs one pass over the edges; ``out`` (shape (2,)) is
    written in place and returned if given.

    Parameters
    ----------
    p : 2 floats
        Point to clamp, e.g. the referential ZMP (m).
    poly : (m, 2)
        Convex polygon, counter-clockwise (e.g. :func:`support_polygon`).
    margin : float
        Inward margin (m), finite and >= 0.
    """
    if not (margin >= 0.0 and math.isfinite(margin)):
        raise ParameterError(f"polygon margin margin: got {margin!r} m; must be finite and >= 0")
    px, py = _point(p)
    vs, edges, _ = _polygon(poly)
    n = len(vs)
    if n == 0:
        raise ParameterError("polygon poly: got 0 vertices; need at least 1")
    if out is None:
        out = np.empty(2)
    if n >= 3:
        inside = True
        for ax, ay, ex, ey, L in edges:
            if (ex * (py - ay) - ey * (px - ax)) < margin * L:
                inside = False
                break
        if inside:
            out[0], out[1] = px, py
            return out
    target = _target(vs, edges, margin)
    if not target:
        out[0], out[1] = _centroid(vs)
        return out
    _, qx, qy = _nearest_on_boundary(px, py, target)
    out[0], out[1] = qx, qy
    return out
