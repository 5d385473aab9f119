"""The capture point, the footstep of a reactive step, the walk's footprints and the placed
MVIIP step, offline (no simulator): each against its formula or an independent oracle."""

import math

import numpy as np
import pytest

from viip.errors import ParameterError
from viip.laws.mviip.capture import (CaptureRegion, box_zmp_law, capture_point, pendulum_rate,
                                     predict_capture_point, rollout_capture_point)
from viip.laws.mviip.footstep import (StepReach, capture_depth, choose_step, clear_length, clip_to_reach, landing_point,
                                      sole_rectangle, wants_near)
from viip.laws.mviip.placed_step import KICK, SWING, PlacedStep, PlacedStepDesign
from viip.laws.mviip.walk_plan import path_point, plan_walk

G = 9.81
HALF = (0.0475, 0.031)


def lip(x0, v0, zmp, omega, T, dt=1e-5):
    """The pendulum x'' = omega^2 (x - zmp) integrated finely (the oracle)."""
    x, v = np.array(x0, float), np.array(v0, float)
    for _ in range(int(round(T / dt))):
        v += dt * omega ** 2 * (x - zmp)
        x += dt * v
    return x, v


def test_capture_point_is_where_the_pendulum_comes_to_rest():
    """p + p'/omega: with the ZMP held there the COG of Eq. (3)-(4) stops on it."""
    com, vel = np.array([0.01, -0.02, 0.22]), np.array([0.4, 0.15, 0.0])
    xi = np.array(capture_point(com, vel, 0.0))
    w = math.sqrt(G / 0.22)
    assert xi == pytest.approx(com[:2] + vel[:2] / w, abs=1e-15)
    # only the convergent mode is left: p - xi = (p0 - xi) e^(-omega t) (the integrator's own
    # error feeds the divergent mode, so the run is kept short)
    x, v = lip(com[:2], vel[:2], xi, w, 0.6)
    left = np.linalg.norm(com[:2] - xi) * math.exp(-w * 0.6)
    assert np.linalg.norm(x - xi) == pytest.approx(left, abs=1e-4) and np.linalg.norm(v) == pytest.approx(w * left, abs=1e-3)


def test_predicted_capture_point_against_the_integrated_pendulum():
    com, vel, zmp = np.array([0.0, 0.0]), np.array([0.3, -0.1]), np.array([0.04, -0.01])
    w = pendulum_rate(0.22, 0.0)
    x, v = lip(com, vel, zmp, w, 0.2)
    got = predict_capture_point(com + vel / w, zmp, w, 0.2)
    assert np.allclose(got, x + v / w, atol=1e-5)
    # the rollout with the ZMP held by the law is the same, with the controller's 12 steps
    roll = rollout_capture_point(com, vel, w, 0.2, lambda *a: tuple(zmp))
    assert np.allclose(roll, got, atol=1e-12)


def test_pendulum_rate_refuses_a_cog_on_the_floor():
    with pytest.raises(ParameterError, match="pendulum height"):
        pendulum_rate(0.0005, 0.0)


def test_capture_region_depth_and_margin():
    r = CaptureRegion(sole_rectangle(0.0, 0.0, 0.0, HALF), margin=0.004)
    assert r.depth(0.0, 0.0) == pytest.approx(0.031 - 0.004)
    assert r.depth(0.0475, 0.0) == pytest.approx(-0.004)
    assert not r.contains(0.05, 0.0) and r.contains(0.04, 0.02)


def test_box_zmp_law_clamps_into_the_shrunk_sole():
    law = box_zmp_law(2.5, 0.37, (0.0, 0.0), (0.0, 0.0), 0.0, HALF, 0.016)
    zx, zy = law(0.02, 0.0, 0.5, 0.0)  # wants the ZMP far ahead: the front edge less the margin
    assert zx == pytest.approx(0.0475 - 0.016) and zy == pytest.approx(0.0)


def test_landing_goes_beyond_the_capture_point_when_reachable():
    reach = StepReach()
    xt, zmp = (0.10, 0.035), (0.03, 0.02)  # S = right sole at (0, -0.039)
    lx, ly, clipped = landing_point(xt, zmp, (0.0, -0.039), 0.0, 1.0, HALF, reach)
    d = np.array([xt[0] - zmp[0], xt[1] - zmp[1]])
    want = np.array(xt) + reach.offset * d / np.linalg.norm(d)
    assert not clipped and np.allclose((lx, ly), want, atol=1e-12)


def test_landing_never_overlaps_the_other_sole():
    """A capture point across S's line: K lands beside S, its soles apart by ``narrow``."""
    reach = StepReach()
    lx, ly, clipped = landing_point((0.02, -0.06), (0.0, -0.05), (0.0, -0.039), 0.0, 1.0, HALF, reach)
    assert clipped and ly - (-0.039) >= reach.narrow - 1e-12


def test_clipped_landing_searches_the_deepest_capture():
    """45 deg: K (right) cannot reach a capture point on the left; the grid finds a point
    ahead that holds it deeper than the clip of the point beyond it."""
    reach = StepReach()
    S = (0.01, 0.039)
    xt, zmp = (0.075, 0.05), (0.0435, 0.055)
    lx, ly, clipped = landing_point(xt, zmp, S, 0.0, -1.0, HALF, reach)
    a = xt[0] + reach.offset * 0.6 - S[0]
    plain = (S[0] + min(a, reach.forward), S[1] - reach.narrow)
    assert clipped
    assert capture_depth(xt, S, 0.0, (lx, ly), 0.0, HALF, reach.margin) > \
        capture_depth(xt, S, 0.0, plain, 0.0, HALF, reach.margin)


def _overlap(a, b):
    """Whether two convex rectangles (corner lists) intersect (separating axes)."""
    for poly in (a, b):
        for i in range(4):
            (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % 4]
            nx, ny = y0 - y1, x1 - x0
            pa = [nx * x + ny * y for x, y in a]
            pb = [nx * x + ny * y for x, y in b]
            if max(pa) <= min(pb) or max(pb) <= min(pa):
                return False
    return True


def test_the_reach_nearer_s_line_only_clear_ahead_or_behind():
    """``near``: b may go down to clear_narrow where the sole is clear ahead of or behind S
    (|a| >= clear_length), else to narrow as without it; the clip takes the nearer of both."""
    reach = StepReach()
    L = clear_length(reach, HALF)
    assert L == pytest.approx(2 * HALF[0] + reach.narrow - 2 * HALF[1])
    assert clip_to_reach(0.13, 0.01, reach, HALF) == (0.13, reach.narrow)  # the rectangle
    assert clip_to_reach(0.13, 0.01, reach, HALF, near=True) == (0.13, reach.clear_narrow)
    assert clip_to_reach(0.13, 0.04, reach, HALF, near=True) == (0.13, 0.04)
    assert clip_to_reach(0.02, 0.04, reach, HALF, near=True) == (0.02, reach.narrow)  # beside S
    assert clip_to_reach(0.09, 0.03, reach, HALF, near=True) == pytest.approx((L, 0.03))  # nearer ahead
    assert clip_to_reach(-0.2, 0.0, reach, HALF, near=True) == (-reach.back, reach.clear_narrow)
    for a in np.linspace(-reach.back, reach.forward, 41):
        for b in np.linspace(-0.05, 0.2, 26):
            aa, bb = clip_to_reach(a, b, reach, HALF, near=True)  # S at the origin, K on its left
            assert not _overlap(sole_rectangle(0.0, 0.0, 0.0, HALF), sole_rectangle(aa, bb, 0.0, HALF))


def test_a_capture_point_near_s_line_ahead_is_held_by_a_sole_in_front_of_s():
    """45 deg: S = the loaded left sole, K = the right leg. The capture point (as predicted
    mid-swing on hoap1) lies within S's width ahead of it: no landing 0.07 m across holds it
    4 mm deep; with ``near`` the sole lands ahead of S, nearer its line, and holds it 10 mm
    deep, without overlapping S. 60 deg (the capture point beyond S's outer edge) and a
    forward push do not ask for it."""
    reach = StepReach()
    S = (0.01, 0.039)
    xt, zmp = (0.09, 0.05), (0.0416, 0.0541)
    assert wants_near(xt, zmp, S, 0.0, -1.0, HALF, reach)
    assert not wants_near((0.056, 0.088), (0.04, 0.054), S, 0.0, -1.0, HALF, reach)  # beyond S's outer edge
    assert not wants_near((0.0893, 0.0613), (0.03, 0.0), (0.01, -0.039), 0.0, 1.0, HALF, reach)  # forward
    far = landing_point(xt, zmp, S, 0.0, -1.0, HALF, reach)
    lx, ly, clipped = landing_point(xt, zmp, S, 0.0, -1.0, HALF, reach, near=True)
    assert clipped and S[1] - ly < reach.narrow and lx - S[0] >= clear_length(reach, HALF) - 1e-12
    assert capture_depth(xt, S, 0.0, (lx, ly), 0.0, HALF, reach.margin) > \
        capture_depth(xt, S, 0.0, far[:2], 0.0, HALF, reach.margin) + 0.005
    assert not _overlap(sole_rectangle(*S, 0.0, HALF), sole_rectangle(lx, ly, 0.0, HALF))
    feet, yaws = {"left": S, "right": (0.01, -0.039)}, {"left": 0.0, "right": 0.0}
    ch = choose_step(lambda k, s: (xt, zmp) if k == "right" else ((0.3, 0.3), (0.01, -0.02)), feet, yaws, HALF, reach)
    assert ch.kick == "right" and ch.near


def test_choose_step_takes_the_leg_that_captures():
    feet = {"left": (0.0, 0.039), "right": (0.0, -0.039)}
    yaws = {"left": 0.0, "right": 0.0}

    def predict(kick, support):  # a forward push: the left leg's step ends with the CP inside it
        return ((0.10, 0.02), (0.04, 0.03)) if kick == "left" else ((0.30, 0.2), (0.04, -0.02))

    ch = choose_step(predict, feet, yaws, HALF, StepReach())
    assert ch.kick == "left" and ch.support == "right" and ch.depth > 0.0


def test_walk_footprints():
    prints, end = plan_walk((0.0, 0.05), (0.0, -0.05), 0.0, 4, 0.03, 0.1)
    assert [p.side for p in prints] == ["left", "right", "left", "right", "left"]
    assert [p.x for p in prints] == pytest.approx([0.03, 0.06, 0.09, 0.12, 0.12])
    assert prints[-1].y - prints[-2].y == pytest.approx(0.1)  # side by side at the end
    assert end[:2] == pytest.approx((0.12, 0.0))


def test_turning_walk_ends_on_the_arc():
    turn = math.radians(30.0)
    prints, end = plan_walk((0.0, 0.05), (0.0, -0.05), 0.0, 10, 0.03, 0.11, turn)
    R = 0.3 / turn
    assert end[0] == pytest.approx(R * math.sin(turn)) and end[1] == pytest.approx(R * (1 - math.cos(turn)))
    assert end[2] == pytest.approx(turn) and prints[0].side == "left"
    mid = ((prints[-1].x + prints[-2].x) / 2, (prints[-1].y + prints[-2].y) / 2)
    assert mid == pytest.approx(end[:2], abs=1e-12)
    # the path's length is N L (arc length by small chords)
    s = np.linspace(0, 0.3, 3001)
    pts = np.array([path_point((0, 0), 0.0, 0.3, turn, x)[:2] for x in s])
    assert np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)) == pytest.approx(0.3, rel=1e-6)


def test_plan_walk_refuses_bad_input():
    with pytest.raises(ParameterError, match="steps"):
        plan_walk((0, 0.05), (0, -0.05), 0.0, 0, 0.03, 0.1)
    with pytest.raises(ParameterError, match="step width"):
        plan_walk((0, 0.05), (0, -0.05), 0.0, 3, 0.03, 0.0)


def test_placed_step_kick_is_eq30_and_lifts_when_the_spring_is_spent():
    """Design I: k = 2 m g h / increment^2 (Eq. (30)); leg K's force reaches zero when l_K
    reaches l_K + increment (Eq. (25)) and the step swings."""
    d = PlacedStepDesign(increment=0.002, max_rise=0.002)
    ps = PlacedStep(d, m=6.0, g=G)
    pG, pK, pS = np.array([0.0, 0.0, 0.22]), np.array([0.0, 0.039, 0.0]), np.array([0.0, -0.039, 0.0])
    ps.start(0.0, pG, np.zeros(3), pK, pS, (0.05, 0.039), 0.0)
    h = ps.values["h"]
    assert ps.k == pytest.approx(2 * 6.0 * G * h / 0.002 ** 2, rel=1e-12)
    assert ps.f_K == pytest.approx(ps.k * 0.002, rel=1e-9)
    assert ps.update(0.001, pG, np.zeros(3), pK, pS, True) == KICK
    far = pG + np.array([0.0, -0.02, 0.0])  # leg K stretched past its neutral length
    assert ps.update(0.002, far, np.zeros(3), pK, pS, True) == SWING and ps.f_K == 0.0
    pos, _ = ps.swing_target(0.002 + d.swing_time)
    assert pos[:2] == pytest.approx((0.05, 0.039)) and pos[2] == pytest.approx(0.0)


def test_softened_kick_leaves_leg_s_its_share():
    """support_share: the kick is softened so that Eq. (26) still gives S that share."""
    d = PlacedStepDesign(support_share=0.2)
    ps = PlacedStep(d, m=6.0, g=G)
    pG, pK, pS = np.array([0.0, 0.0, 0.22]), np.array([0.0, 0.039, 0.0]), np.array([0.0, -0.039, 0.0])
    ps.start(0.0, pG, np.zeros(3), pK, pS, (0.05, 0.039), 0.0)
    dK, dS = (pG - pK) / np.linalg.norm(pG - pK), (pG - pS) / np.linalg.norm(pG - pS)
    f_S = 6.0 * G * dS[2] - ps.k * d.increment * float(dK @ dS)  # Eq. (26) at the start, no PID yet
    assert f_S == pytest.approx(0.2 * 6.0 * G, rel=1e-9)
