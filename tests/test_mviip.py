"""MVIIP law and designs (Sugihara & Nakamura, Eq. 25-34) against geometry and energy balances."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viip.laws.mviip import (
    STEP_PHASES as PHASES,
    LegImpedance,
    MviipStepper,
    StepDesign,
    centripetal_force,
    com_accel,
    kick_force,
    kick_rise_window,
    kick_stiffness,
    leg_geometry,
    speed_over_peak,
    stance_linearization,
    stance_point,
    stay_standing_impedance as standing_impedance,
    static_leg_forces,
    support_force,
    touchdown_stiffness,
)
from viip.laws.constants import G

M = 6.0
# the paper's stance (Section 5.3): feet 0.10 m apart, COG 0.20 m high, centred; S right
P_S = np.array([0.0, -0.05, 0.0])
P_K = np.array([0.0, 0.05, 0.0])
P_G = np.array([0.0, 0.0, 0.20])
L0 = math.hypot(0.05, 0.20)


def rk4(f, y, h):
    k1 = f(y)
    k2 = f(y + 0.5 * h * k1)
    k3 = f(y + 0.5 * h * k2)
    k4 = f(y + h * k3)
    return y + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


# -- Eq. (27)-(29) ----------------------------------------------------------------------------
def test_leg_geometry_length_direction_and_rate_against_finite_differences():
    v = np.array([0.0, -0.3, 0.1])
    l, ld, d = leg_geometry(P_G, P_K, v)
    assert l == pytest.approx(L0, abs=1e-15)
    np.testing.assert_allclose(d, (P_G - P_K) / L0, atol=1e-15)
    eps = 1e-7
    l2, _, _ = leg_geometry(P_G + eps * v, P_K, v)
    assert ld == pytest.approx((l2 - l) / eps, rel=1e-5)
    # a moving foot: only the relative velocity counts
    _, ld_rel, _ = leg_geometry(P_G, P_K, v, v_X=v)
    assert ld_rel == pytest.approx(0.0, abs=1e-15)
    out = np.empty(3)
    _, _, d_out = leg_geometry(P_G, P_S, v, out=out)
    assert d_out is out


def test_leg_geometry_rejects_a_cog_on_the_foot():
    with pytest.raises(ValueError, match=r"leg length l = \|p_G - p_X\|: got 0.0 m"):
        leg_geometry(P_K, P_K, np.zeros(3))


# -- Eq. (25) ---------------------------------------------------------------------------------
def test_kick_force_values_and_one_sidedness():
    k, c = 1800.0, 50.0
    # compressed: spring plus damper, Eq. (25) first case
    assert kick_force(k, c, 0.22, 0.21, 0.0, -0.1) == pytest.approx(k * 0.01 + c * 0.1)
    assert kick_force(k, 0.0, 0.22, 0.21) == pytest.approx(18.0)
    # at or past the neutral length: zero, Eq. (25) second case
    assert kick_force(k, c, 0.22, 0.22, 0.0, -1.0) == 0.0
    assert kick_force(k, c, 0.22, 0.25, 0.0, -1.0) == 0.0
    # the point contact cannot pull, even while l < ref l (the damper extending fast)
    assert kick_force(k, c, 0.22, 0.219, 0.0, 1.0) == 0.0
    # design III: floored at f_min > 0 for every length (stays in contact)
    assert kick_force(k, c, 0.22, 0.25, 0.0, 0.0, f_min=3.0) == 3.0
    assert kick_force(k, c, 0.22, 0.20, 0.0, 0.0, f_min=3.0) == pytest.approx(36.0)
    assert math.isnan(kick_force(k, c, 0.22, float("nan"), f_min=3.0))
    assert LegImpedance(k, c, 0.22).force(0.21, 0.0) == pytest.approx(18.0)


# -- Eq. (26), (34) ----------------------------------------------------------------------------
def test_support_force_symmetric_stance_and_f_K_zero():
    _, _, dK = leg_geometry(P_G, P_K, np.zeros(3))
    _, _, dS = leg_geometry(P_G, P_S, np.zeros(3))
    # f_K = 0: leg S carries the weight projected on its axis, m g (d_S . z)
    assert support_force(M, G, 0.0, dK, dS) == pytest.approx(M * G * dS[2])
    assert support_force(M, G, 0.0, dK, dS) == pytest.approx(M * G * 0.20 / L0)
    # symmetric static share: f_K = f_S = m g / (2 cos theta), the COG at rest (Eq. 34 = 0)
    fK, fS_static = static_leg_forces(M, G, dK, dS)
    assert fK == pytest.approx(M * G * L0 / (2 * 0.20))
    fS = support_force(M, G, fK, dK, dS)
    assert fS == pytest.approx(fS_static, rel=1e-12)
    np.testing.assert_allclose(com_accel(fK, dK, fS, dS, M, G), 0.0, atol=1e-12)
    # Eq. (26) + Eq. (34): no COG acceleration along d_S for any f_K
    for f in (0.0, 10.0, 35.0, 60.0):
        a = com_accel(f, dK, support_force(M, G, f, dK, dS), dS, M, G)
        assert float(a @ dS) == pytest.approx(0.0, abs=1e-12)
    # planar (horizontal, z) vectors work too
    assert support_force(M, G, 0.0, dK[1:], dS[1:]) == pytest.approx(M * G * dS[2])
    assert com_accel(0.0, dK[1:], M * G, np.array([0.0, 1.0]), M, G) == pytest.approx([0.0, 0.0])


def test_centripetal_term_keeps_the_support_length_eq26_alone_drifts():
    """A COG swinging on leg S with f_K = 0: Eq. (26) alone lengthens S by the integral of
    v_perp^2 / l (l'' = v_perp^2 / l >= 0); minus m v_perp^2 / l_S it stays constant."""
    pS = P_S[1:]

    def dyn(centripetal):
        def f(y):
            p, v = y[:2], y[2:]
            r = p - pS
            l = math.sqrt(r @ r)
            d = r / l
            ld = v @ d
            fc = centripetal_force(M, l, ld, v) if centripetal else 0.0
            fS = support_force(M, G, 0.0, np.zeros(2), d, centripetal=fc)
            return np.concatenate([v, com_accel(0.0, np.zeros(2), fS, d, M, G)])
        return f

    tangent = np.array([0.20, -0.05]) / L0  # across leg S (d_S = (0.05, 0.20) / L0)
    y0 = np.concatenate([P_G[1:], 0.3 * tangent])  # l_S' = 0, moving across the leg at 0.3 m/s
    for cen, check in ((True, lambda dl: abs(dl) < 1e-9), (False, lambda dl: dl > 5e-4)):
        y, f = y0.copy(), dyn(cen)
        for _ in range(1000):  # 0.1 s
            y = rk4(f, y, 1e-4)
        dl = math.hypot(*(y[:2] - pS)) - L0
        assert check(dl), (cen, dl)
    # the term is m v_perp^2 / l: here the whole speed is across the leg at the start
    _, ld, d = leg_geometry(P_G, P_S, np.array([0.0, 0.2, -0.05]))
    v = np.array([0.0, 0.2, -0.05])
    assert centripetal_force(M, L0, ld, v) == pytest.approx(M * (v @ v - (v @ d) ** 2) / L0)


# -- Eq. (30): kick against gravity --------------------------------------------------------------
def _rigid_S_dynamics(k, l_ref):
    """The point mass's state derivative (p, v) -> (v, a) with leg K kicking by Eq. (25)
    (c = 0) and leg S rigid (Eq. 26 with the centripetal term)."""
    pS, pK = P_S[1:], P_K[1:]

    def f(y):
        p, v = y[:2], y[2:]
        rK = p - pK
        lK = math.sqrt(rK @ rK)
        dK = rK / lK
        rS = p - pS
        lS = math.sqrt(rS @ rS)
        dS = rS / lS
        fK = kick_force(k, 0.0, l_ref, lK)
        fS = support_force(M, G, fK, dK, dS, centripetal=centripetal_force(M, lS, v @ dS, v))
        return np.concatenate([v, com_accel(fK, dK, fS, dS, M, G)])

    return f


def _kick_on_rigid_S(k, l_ref, h_step=5e-5, T=1.5):
    """The point-mass kick from rest at the paper's stance with leg S rigid (Eq. 26 with
    the centripetal term) and f_K by Eq. (25), c = 0: returns (max COG rise, lift-off
    reached, leg K's length when the COG turned back towards K (None: not before T))."""
    pK = P_K[1:]
    f = _rigid_S_dynamics(k, l_ref)

    y = np.array([0.0, 0.20, 0.0, 0.0])
    rise, lifted = 0.0, False
    for _ in range(int(T / h_step)):
        y = rk4(f, y, h_step)
        rise = max(rise, y[1] - 0.20)
        lifted |= bool(np.linalg.norm(y[:2] - pK) >= l_ref)
        if y[2] > 0.0 and rise > 0.0:  # turned back towards K
            return rise, lifted, np.linalg.norm(y[:2] - pK)
    return rise, lifted, None


def test_kick_stiffness_energy_balance():
    """Eq. (30): the spring's work from min l to ref l is 1/2 k (ref l - min l)^2 = m g h,
    and on the stance (leg S rigid, c = 0, the only other force gravity) the COG rises by
    exactly h before it turns back."""
    l_min, l_ref = L0, L0 + 0.02
    k = kick_stiffness(M, G, 0.006, l_ref, l_min)
    assert k == pytest.approx(2 * M * G * 0.006 / 0.02 ** 2)
    assert k == pytest.approx(1765.8, rel=1e-4)  # the paper's scenario: about 1.8 kN/m
    # the work of Eq. (25) over the stroke (trapezoid on a fine grid)
    ls = np.linspace(l_min, l_ref, 20001)
    work = np.trapezoid([kick_force(k, 0.0, l_ref, x) for x in ls], ls)
    assert work == pytest.approx(M * G * 0.006, rel=1e-8)
    # closed loop: inside the window (h_lo < h < h_top) the spring is spent, the foot
    # lifts off and the COG peaks at exactly h, short of the top of S
    h_lo, h_top = kick_rise_window(P_G, P_S, P_K, 0.02)
    h = 0.5 * (h_lo + h_top)
    k = kick_stiffness(M, G, h, l_ref, l_min)
    rise, lifted, l_turn = _kick_on_rigid_S(k, l_ref)
    assert lifted and l_turn is not None
    assert rise == pytest.approx(h, rel=1e-5)
    # below h_lo the COG turns back before the spring is spent (no lift-off); the energy
    # still balances: m g rise = 1/2 k (stroke^2 - (ref l - l_turn)^2)
    k = kick_stiffness(M, G, 0.0055, l_ref, l_min)
    rise, lifted, l_turn = _kick_on_rigid_S(k, l_ref)
    assert not lifted and l_turn is not None and rise < 0.0055
    assert M * G * rise == pytest.approx(0.5 * k * (0.02 ** 2 - (l_ref - l_turn) ** 2), rel=1e-4)


def test_kick_rise_window_of_the_paper_scenario():
    h_lo, h_top = kick_rise_window(P_G, P_S, P_K, 0.02)
    assert h_top == pytest.approx(L0 - 0.20)  # the top of leg S: l_S - min h = 6.155 mm
    assert h_top == pytest.approx(6.155e-3, abs=1e-6)
    # leg K reaches l_K + 0.02 on the S circle only 0.11 mm below the top
    p_lo = stance_point(P_S, P_K, L0, L0 + 0.02)
    assert np.linalg.norm(p_lo - P_K) == pytest.approx(L0 + 0.02)
    assert h_lo == pytest.approx(p_lo[2] - 0.20)
    assert h_lo == pytest.approx(6.044e-3, abs=1e-6)
    # a smaller increment opens the window
    h_lo12, _ = kick_rise_window(P_G, P_S, P_K, 0.012)
    assert h_lo12 == pytest.approx(4.689e-3, abs=1e-6)
    with pytest.raises(ValueError, match=r"increment: got 0.05 m; leg K reaches l_K \+ increment only past the top"):
        kick_rise_window(P_G, P_S, P_K, 0.05)


# -- Eq. (31): over the peak ---------------------------------------------------------------------
def test_speed_over_peak_against_the_pendulum_energy():
    """Kick with h above l_S - min h on the point mass with leg S held rigid (Eq. 26 with the
    centripetal term): the COG passes over the S foot at Eq. (31)'s speed."""
    l_ref = L0 + 0.02
    h = 0.0075  # > l_S - min h = 6.155 mm
    k = kick_stiffness(M, G, h, l_ref, L0)
    v31 = speed_over_peak(G, h, L0, 0.20)
    assert v31 == pytest.approx(math.sqrt(2 * G * (h - (L0 - 0.20))))
    pS = P_S[1:]
    f = _rigid_S_dynamics(k, l_ref)

    y = np.array([0.0, 0.20, 0.0, 0.0])
    for _ in range(200000):
        y1 = rk4(f, y, 5e-5)
        if y1[0] <= pS[0]:  # crossing over the S foot
            lam = (y[0] - pS[0]) / (y[0] - y1[0])
            v_top = np.linalg.norm((1 - lam) * y[2:] + lam * y1[2:])
            break
        y = y1
    else:
        raise AssertionError("the COG never reached the top of leg S")
    assert v_top == pytest.approx(v31, rel=1e-4)
    # at the threshold the COG stops on the peak; below it Eq. (31) does not apply
    assert speed_over_peak(G, L0 - 0.20, L0, 0.20) == pytest.approx(0.0, abs=1e-9)
    with pytest.raises(ValueError, match=r"rise h: got 0.006 m; must be >= l_S - min_h"):
        speed_over_peak(G, 0.006, L0, 0.20)


# -- Eq. (32): touchdown --------------------------------------------------------------------------
def test_touchdown_stiffness_energy_balance():
    """1/2 m v^2 = 1/2 k (ref l - min l)^2: landing at v on the Eq. (32) spring (c = 0,
    gravity carried elsewhere) stops the mass exactly at min l."""
    v, l_ref, l_min = 0.6, 0.22, 0.20
    k = touchdown_stiffness(M, v, l_ref, l_min)
    assert k == pytest.approx(M * v * v / 0.02 ** 2)
    assert touchdown_stiffness(M, -v, l_ref, l_min) == k  # either sign

    def f(y):
        return np.array([y[1], kick_force(k, 0.0, l_ref, y[0]) / M])

    y = np.array([l_ref, -v])
    low = l_ref
    for _ in range(20000):
        y = rk4(f, y, 1e-5)
        low = min(low, y[0])
        if y[1] > 0:
            break
    assert low == pytest.approx(l_min, abs=1e-7)
    assert 0.5 * k * (l_ref - low) ** 2 == pytest.approx(0.5 * M * v * v, rel=1e-5)


# -- Eq. (33): stay standing ----------------------------------------------------------------------
def _overshoot(m, k, c, x0=0.01, T=2.0, h=1e-4):
    """Max overshoot (past 0, m) of m x'' = -k x - c x' from rest at x0 > 0."""
    y = np.array([x0, 0.0])
    worst = 0.0
    for _ in range(int(T / h)):
        y = rk4(lambda s: np.array([s[1], (-k * s[0] - c * s[1]) / m]), y, h)
        worst = max(worst, -y[0])
    return worst


def test_standing_impedance_overdamped_means_no_overshoot():
    k = 4000.0
    c_crit = 2 * math.sqrt(M * k)  # per unit mass: (c/m)^2 = 4 k/m
    assert standing_impedance(M, k, 1.05 * c_crit) == (k, 1.05 * c_crit)
    assert _overshoot(M, k, 1.05 * c_crit) == 0.0
    # below the Eq. (33) bound: refused, and it would overshoot
    with pytest.raises(ValueError, match=r"damping c: got .* must satisfy c\^2 - 4 m k > 0"):
        standing_impedance(M, k, 0.9 * c_crit)
    assert _overshoot(M, k, 0.9 * c_crit) > 1e-5


def test_stance_mode_needs_more_damping_than_eq33():
    """On the stance the COG turns about the S foot and leg K acts through the lever J:
    c just above Eq. (33) is under-damped there; the stepper's c (zeta_stand 1.5) is not."""
    k = 4000.0
    fK, _ = static_leg_forces(M, G, (P_G - P_K) / L0, (P_G - P_S) / L0)
    c33 = 1.05 * 2 * math.sqrt(M * k)
    mode = stance_linearization(M, G, k, c33, fK, P_G, P_S, P_K)
    assert mode.lever == pytest.approx(-0.10 * 0.20 / L0)
    assert mode.zeta < 1.0
    # the linearisation's stiffness against a finite difference of the generalised force
    def Q(phi):
        p = P_S + L0 * np.array([0.0, math.sin(phi), math.cos(phi)])
        lK = np.linalg.norm(p - P_K)
        f = fK + k * (L0 - lK)  # the spring passes through f_K at the stance
        dK = (p - P_K) / lK
        tangent = L0 * np.array([0.0, math.cos(phi), -math.sin(phi)])
        return M * G * L0 * math.sin(phi) + f * float(dK @ tangent)
    phi0 = math.atan2(0.05, 0.20)
    e = 1e-6
    assert -(Q(phi0 + e) - Q(phi0 - e)) / (2 * e) == pytest.approx(mode.stiffness, rel=1e-6)
    st = MviipStepper(StepDesign(), m=M)
    st.reset(0.0, P_G, P_K, P_S)
    mode_st = stance_linearization(M, G, st.imp_K.k, st.imp_K.c, fK, P_G, P_S, P_K)
    assert mode_st.zeta == pytest.approx(1.5)
    assert st.imp_K.c ** 2 - 4 * M * st.imp_K.k > 0  # Eq. (33) too


# -- validation: every error names the parameter and the value -------------------------------------
@pytest.mark.parametrize(
    "call, pattern",
    [
        (lambda: kick_stiffness(0.0, G, 0.006, 0.22, 0.20), r"mass m: got 0.0 kg"),
        (lambda: kick_stiffness(M, -9.81, 0.006, 0.22, 0.20), r"gravity g: got -9.81 m/s\^2"),
        (lambda: kick_stiffness(M, G, -0.001, 0.22, 0.20), r"rise h: got -0.001 m; must be finite and > 0"),
        (lambda: kick_stiffness(M, G, 0.006, 0.19, 0.20), r"neutral length l_ref: got 0.19 m; must be > minimum length l_min = 0.2 m"),
        (lambda: kick_stiffness(M, G, float("nan"), 0.22, 0.20), r"rise h: got nan m"),
        (lambda: kick_stiffness(M, G, "a", 0.22, 0.20), r"rise h: got 'a'"),
        (lambda: speed_over_peak(G, 0.001, 0.2, 0.25), r"stoop-bottom height min_h: got 0.25 m; must be <= support leg length"),
        (lambda: touchdown_stiffness(M, float("inf"), 0.22, 0.2), r"touchdown speed v_minus: got inf m/s"),
        (lambda: touchdown_stiffness(M, 0.5, 0.2, 0.2), r"touchdown length l_ref: got 0.2 m; must be > minimum length"),
        (lambda: touchdown_stiffness(M, 0.5, 0.22, -0.1), r"minimum length l_min: got -0.1 m"),
        (lambda: standing_impedance(M, -1.0, 400.0), r"stiffness k: got -1.0 N/m"),
        (lambda: standing_impedance(M, 4000.0, 0.0), r"damping c: got 0.0 N\*s/m"),
        (lambda: standing_impedance(M, 4000.0, 400.0, f_min=-1.0), r"minimum force f_min: got -1.0 N"),
        (lambda: StepDesign(increment=0.0), r"increment: got 0.0 m"),
        (lambda: StepDesign(increment_leg="X"), r"increment_leg: got 'X'; must be 'K' or 'S'"),
        (lambda: StepDesign(support_law="magic"), r"support_law: got 'magic'; must be one of eq26"),
        (lambda: StepDesign(support_law="pid", s_ki=1e9), r"S servo s_ki: got 1000000000.0 1/s\^3; must be < "),
        (lambda: StepDesign(h_fraction=1.0), r"h_fraction: got 1.0; must be in \(0, 1\)"),
        (lambda: StepDesign(landing_offset=(0, 0)), r"landing_offset: got \(0, 0\); must be 3 finite numbers"),
        (lambda: StepDesign(landing_speed="fast"), r"landing_speed: got 'fast'"),
        (lambda: StepDesign(f_min_ratio=1.5), r"f_min_ratio: got 1.5; must be in \[0, 1\)"),
        (lambda: StepDesign(k_stand=float("nan")), r"stand stiffness k_stand: got nan N/m"),
        (lambda: stance_point(P_S, P_K, 0.1, 0.3), r"leg lengths l_S=0.1 m, l_K=0.3 m: cannot meet"),
        (lambda: MviipStepper(StepDesign(k_stand=500.0)).reset(0.0, P_G, P_K, P_S),
         r"stand stiffness k_stand: got 500.0 N/m; too soft to hold the stance"),
    ],
)
def test_validation_errors_name_parameter_and_value(call, pattern):
    with pytest.raises(ValueError, match=pattern):
        call()


# -- the phase machine -------------------------------------------------------------------------
def test_stepper_phases_and_stand_holds_the_static_stance():
    assert PHASES == ("stand", "kick", "swing", "landing", "settle")
    st = MviipStepper(StepDesign(increment_time=0.05), m=M)
    st.reset(0.0, P_G, P_K, P_S)
    v0 = np.zeros(3)
    assert st.update(0.0, P_G, v0, P_K, P_S, True, True) == 0
    fK, fS = st.leg_forces(P_G, v0, P_K, P_S)
    assert fK == pytest.approx(M * G * L0 / 0.40) and fS == pytest.approx(fK)
    np.testing.assert_allclose(st.acc, 0.0, atol=1e-12)
    # the increment: design I with ref l_K = l_K + 0.02 and k by Eq. (30)
    assert st.update(0.05, P_G, v0, P_K, P_S, True, True) == 1
    dv = st.design_values
    assert st.imp_K.c == 0.0 and st.imp_K.l_ref == pytest.approx(L0 + 0.02)
    assert dv["h_lo"] < dv["h"] < dv["h_top"]
    assert st.imp_K.k == pytest.approx(kick_stiffness(M, G, dv["h"], L0 + 0.02, L0))
    fK, _ = st.leg_forces(P_G, v0, P_K, P_S)
    assert fK == pytest.approx(st.imp_K.k * 0.02)
    # the COG at the lift-off length: the spring is spent, the stepper goes to swing
    p_lo = stance_point(P_S, P_K, L0, L0 + 0.02 + 1e-9)
    assert st.update(0.7, p_lo, np.array([0.0, -0.03, 0.0]), P_K, P_S, True, True) == 2
    assert st.leg_forces(p_lo, v0, P_K, P_S)[0] == 0.0
    pos, vel = st.swing_target(0.7 + st.design.swing_rise_time)
    assert pos[2] == pytest.approx(st.design.clearance) and vel[2] == pytest.approx(0.0)
    with pytest.raises(RuntimeError, match="reset"):
        MviipStepper().update(0.0, P_G, v0, P_K, P_S, True)


def test_step_returns_forces_acceleration_and_swing_target():
    st = MviipStepper(StepDesign(increment_time=0.0), m=M)
    st.reset(0.0, P_G, P_K, P_S)
    cmd = st.step(0.0, P_G, np.zeros(3), P_K, P_S, True, True)
    assert cmd.phase_name == "kick" and cmd.swing_pos is None
    assert cmd.f_K == pytest.approx(st.imp_K.k * 0.02)
    _, _, dK = leg_geometry(P_G, P_K, np.zeros(3))
    _, _, dS = leg_geometry(P_G, P_S, np.zeros(3))
    np.testing.assert_allclose(cmd.acc, com_accel(cmd.f_K, dK, cmd.f_S, dS, M, G), atol=1e-12)
    assert cmd.acc[1] < 0.0  # towards S
    p_lo = stance_point(P_S, P_K, L0, L0 + 0.02 + 1e-9)
    cmd = st.step(0.7, p_lo, np.array([0.0, -0.03, 0.0]), P_K, P_S, True, True)
    assert cmd.phase_name == "swing" and cmd.f_K == 0.0
    np.testing.assert_allclose(cmd.swing_pos, P_K, atol=1e-12)  # at lift-off, still on the floor
