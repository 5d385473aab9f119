"""Support polygon geometry: corners, hull, signed margin, clamping."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viip.laws.support import (
    clamp_target,
    clamp_to_polygon,
    convex_hull,
    signed_margin,
    sole_corners,
    support_polygon,
)

HALF = (0.05, 0.03)  # 10 cm x 6 cm sole


def polygon_area(poly) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def same_cycle(a, b, tol=1e-12) -> bool:
    """Same vertices in the same cyclic order (any starting vertex)."""
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape:
        return False
    return any(np.allclose(np.roll(a, k, axis=0), b, atol=tol) for k in range(len(a)))


def test_sole_corners_ccw_and_rotated():
    c = sole_corners((0.0, 0.0), 0.0, HALF)
    assert same_cycle(c, [[0.05, -0.03], [0.05, 0.03], [-0.05, 0.03], [-0.05, -0.03]])
    assert polygon_area(c) == pytest.approx(0.1 * 0.06)  # > 0: counter-clockwise
    r = sole_corners((1.0, 2.0), math.pi / 2, HALF)
    # length now along world y
    assert same_cycle(r, [[1.03, 2.05], [0.97, 2.05], [0.97, 1.95], [1.03, 1.95]])
    assert polygon_area(r) == pytest.approx(0.006)


def test_convex_hull_ccw_drops_duplicates_and_collinear():
    pts = [(0, 0), (1, 0), (2, 0), (2, 1), (2, 2), (1, 1), (0, 2), (0, 1), (0, 0), (2, 2)]
    h = convex_hull(pts)
    assert same_cycle(h, [[0, 0], [2, 0], [2, 2], [0, 2]])
    assert polygon_area(h) == pytest.approx(4.0)
    assert convex_hull([(1, 1), (1, 1)]).shape == (1, 2)
    assert same_cycle(convex_hull([(0, 0), (1, 1), (2, 2), (0.5, 0.5)]), [[0, 0], [2, 2]])


def test_hull_of_two_soles_side_by_side():
    # feet 10 cm apart laterally, parallel: the hull is the outer 4 corners
    soles = [((0.0, 0.05), 0.0), ((0.0, -0.05), 0.0)]
    poly = support_polygon(soles, HALF)
    assert same_cycle(poly, [[-0.05, -0.08], [0.05, -0.08], [0.05, 0.08], [-0.05, 0.08]])
    # one foot forward: six vertices, CCW, and every corner inside or on the hull
    soles = [((0.02, 0.05), 0.1), ((-0.03, -0.05), -0.2)]
    poly = support_polygon(soles, HALF)
    assert len(poly) == 6
    assert polygon_area(poly) > 0
    for center, yaw in soles:
        for c in sole_corners(center, yaw, HALF):
            assert signed_margin(c, poly) >= -1e-12
    # one sole -> its rectangle; per-sole half extents
    assert same_cycle(support_polygon([((0.0, 0.0), 0.0)], HALF), sole_corners((0, 0), 0.0, HALF))
    poly = support_polygon(soles, [HALF, (0.06, 0.04)])
    assert signed_margin((-0.09, -0.05), poly) > 0  # inside the larger second sole only


def test_signed_margin_known_points():
    sq = sole_corners((0.0, 0.0), 0.0, (0.05, 0.03))
    assert signed_margin((0.0, 0.0), sq) == pytest.approx(0.03)  # nearest edge: the sides
    assert signed_margin((0.04, 0.0), sq) == pytest.approx(0.01)  # nearest edge: the front
    assert signed_margin((0.05, 0.01), sq) == pytest.approx(0.0, abs=1e-15)  # on an edge
    assert signed_margin((0.08, 0.0), sq) == pytest.approx(-0.03)  # outside, facing an edge
    # outside near a vertex: minus the distance to that corner
    assert signed_margin((0.08, 0.07), sq) == pytest.approx(-0.05)
    # degenerate polygons: a segment
    seg = np.array([[0.0, 0.0], [1.0, 0.0]])
    assert signed_margin((0.5, 0.2), seg) == pytest.approx(-0.2)


def test_clamp_inside_and_to_nearest_boundary_point():
    sq = sole_corners((0.0, 0.0), 0.0, (0.05, 0.03))
    p = np.array([0.01, -0.01])
    assert clamp_to_polygon(p, sq) == pytest.approx(p)
    assert clamp_to_polygon(p, sq, margin=0.01) == pytest.approx(p)  # margin 0.02 >= 0.01
    # facing an edge: projected onto the edge (shifted by the margin)
    assert clamp_to_polygon((0.09, 0.01), sq) == pytest.approx([0.05, 0.01])
    assert clamp_to_polygon((0.09, 0.01), sq, margin=0.01) == pytest.approx([0.04, 0.01])
    # near a vertex: the vertex (of the shrunk polygon)
    assert clamp_to_polygon((0.08, 0.07), sq) == pytest.approx([0.05, 0.03])
    assert clamp_to_polygon((0.08, 0.07), sq, margin=0.01) == pytest.approx([0.04, 0.02])
    # inside the polygon but within the margin of an edge: pushed in to the margin
    assert clamp_to_polygon((0.0, 0.025), sq, margin=0.01) == pytest.approx([0.0, 0.02])
    # margin beyond the inradius (0.03): the centroid
    assert clamp_to_polygon((0.3, 0.1), sq, margin=0.031) == pytest.approx([0.0, 0.0], abs=1e-15)
    out = np.empty(2)
    assert clamp_to_polygon((0.3, 0.1), sq, out=out) is out


def test_clamp_handles_vanishing_short_edges():
    # a pentagon with a short edge that disappears at margin 0.02: the exact shrink is a
    # triangle-like region; the clamped point must still respect the margin everywhere
    poly = convex_hull([(0.0, 0.0), (0.2, 0.0), (0.21, 0.01), (0.2, 0.1), (0.0, 0.1)])
    for p in [(0.3, 0.02), (0.25, -0.05), (0.3, 0.2)]:
        q = clamp_to_polygon(p, poly, margin=0.02)
        assert signed_margin(q, poly) >= 0.02 - 1e-9


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clamp_random_points(seed):
    rng = np.random.default_rng(seed)
    soles = [((0.0, 0.05), rng.uniform(-0.4, 0.4)), ((rng.uniform(-0.05, 0.05), -0.05), rng.uniform(-0.4, 0.4))]
    poly = support_polygon(soles, HALF)
    for margin in (0.0, 0.005, 0.02):
        for p in rng.uniform(-0.2, 0.2, size=(300, 2)):
            q = clamp_to_polygon(p, poly, margin)
            assert signed_margin(q, poly) >= margin - 1e-9
            if signed_margin(p, poly) >= margin:
                assert np.array_equal(q, p)
            else:
                # nearest: no sampled point of the shrunk region is closer to p
                d = np.linalg.norm(q - p)
                assert d > 0
        # brute-force nearest-point check on a grid of admissible points
        grid = np.stack(np.meshgrid(np.linspace(-0.1, 0.1, 81), np.linspace(-0.1, 0.1, 81)), -1).reshape(-1, 2)
        ok = grid[[signed_margin(g, poly) >= margin for g in grid]]
        for p in rng.uniform(-0.2, 0.2, size=(20, 2)):
            q = clamp_to_polygon(p, poly, margin)
            assert np.linalg.norm(q - p) <= np.min(np.linalg.norm(ok - p, axis=1)) + 1e-9


@pytest.mark.parametrize("vertices", [4, 5, 2, 1])
def test_clamp_target_is_where_outside_points_go(vertices):
    """clamp_target (what a compiled clamp is told once per polygon): every clamped point
    is the nearest point of its boundary, or its centroid when it is empty; a segment or a
    point has a target only at margin 0."""
    rng = np.random.default_rng(vertices)
    poly = {4: sole_corners((0.01, 0.0), 0.3, HALF),
            5: convex_hull([(0.0, 0.0), (0.2, 0.0), (0.21, 0.01), (0.2, 0.1), (0.0, 0.1)]),
            2: np.array([[0.0, 0.0], [0.1, 0.05]]), 1: np.array([[0.02, -0.01]])}[vertices]
    for margin in (0.0, 0.004, 0.02, 1.0):
        target, centroid = clamp_target(poly, margin)
        assert target.shape[1:] == (2,)
        if vertices < 3:
            assert len(target) == (vertices if margin == 0.0 else 0)
        for p in rng.uniform(-0.3, 0.3, size=(50, 2)):
            if vertices >= 3 and signed_margin(p, poly) >= margin:
                continue  # inside: not clamped
            q = clamp_to_polygon(p, poly, margin)
            if len(target) == 0:
                np.testing.assert_array_equal(q, centroid)
            else:  # on the target's boundary (a segment, a point: on it)
                assert abs(signed_margin(q, target)) < 1e-12
    with pytest.raises(ValueError, match="margin: got -0.01 m"):
        clamp_target(poly, -0.01)


@pytest.mark.parametrize(
    "call, pattern",
    [
        (lambda: sole_corners((0, 0), 0.0, (0.0, 0.03)), r"half_extents\[0\]: got 0\.0 m; must be finite and > 0"),
        (lambda: sole_corners((0, 0), 0.0, (0.05, math.nan)), r"half_extents\[1\]: got nan m"),
        (lambda: sole_corners((math.inf, 0), 0.0, HALF), r"center_xy: got \(inf, 0\.0\) m; must be finite"),
        (lambda: sole_corners((0, 0), math.nan, HALF), r"sole yaw: got nan rad"),
        (lambda: support_polygon([], HALF), r"soles: got 0 soles"),
        (lambda: convex_hull([]), r"points: got 0 points"),
        (lambda: convex_hull([(0, math.nan)]), r"points: got \(0\.0, nan\)"),
        (lambda: clamp_to_polygon((0, 0), sole_corners((0, 0), 0, HALF), margin=-0.01), r"margin: got -0\.01 m; must be finite and >= 0"),
        (lambda: clamp_to_polygon((math.nan, 0), sole_corners((0, 0), 0, HALF)), r"point p: got \(nan, 0\.0\) m"),
        (lambda: signed_margin((0, math.inf), sole_corners((0, 0), 0, HALF)), r"point p: got \(0\.0, inf\) m"),
    ],
)
def test_validation_messages(call, pattern):
    with pytest.raises(ValueError, match=pattern):
        call()
