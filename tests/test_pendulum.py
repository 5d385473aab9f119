"""VIIP laws against the paper's energy balances and the pendulum equations (Eq. 1-20)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from viip.laws.constants import G
from viip.laws.srv import SrvIntegrator
from viip.laws.vertical import (
    VerticalImpedance,
    liftoff_gain_online,
    liftoff_impedance,
    liftoff_velocity,
    model_peak_grf_bw,
    standing_impedance,
    touchdown_impedance,
)
from viip.laws.zmp import ZmpManipulator, cog_accel_ref

# the paper's HOAP-1 jump (Section 4): stoop 50 mm, lift-off at 220 mm, apex +50 mm
M = 6.0
Z_LO = 0.22
Z_D = 0.05
Z_H = 0.05


# -- integration helpers ------------------------------------------------------------------
def rk4_step(f, y, h):
    k1 = f(y)
    k2 = f(y + 0.5 * h * k1)
    k3 = f(y + 0.5 * h * k2)
    k4 = f(y + h * k3)
    return y + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)


def integrate_until(f, y0, event, h=1e-4, t_max=5.0):
    """RK4 until event(y) changes from <0 to >=0; the crossing is located by bisection
    on the length of the last step (each trial an RK4 step from the previous state)."""
    y = np.asarray(y0, dtype=float)
    t = 0.0
    while t < t_max:
        y_new = rk4_step(f, y, h)
        if event(y_new) >= 0.0:
            lo, hi = 0.0, h
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if event(rk4_step(f, y, mid)) >= 0.0:
                    hi = mid
                else:
                    lo = mid
            return t + hi, rk4_step(f, y, hi)
        y, t = y_new, t + h
    raise AssertionError("event not reached")


def vertical_dynamics(imp, m=M, g=G):
    """True vertical COG dynamics, Eq. (5), under the referential force of Eq. (8)."""
    return lambda y: np.array([y[1], imp.fz_ref(y[0], y[1], m, g) / m - g])


def ballistic(y):
    return np.array([y[1], -G])


# -- lift-off, Eq. (10)-(11) ---------------------------------------------------------------
def test_liftoff_design_gains():
    imp = liftoff_impedance(Z_LO, Z_D, Z_H)
    assert imp.K_Dz == 0.0  # Eq. (10)
    assert imp.K_Pz == pytest.approx(2 * G * Z_H / Z_D**2, rel=1e-15)  # Eq. (11)
    assert imp.z_ref == Z_LO
    assert liftoff_velocity(Z_H) == pytest.approx(math.sqrt(2 * G * Z_H), rel=1e-15)


def test_liftoff_reaches_speed_and_apex():
    imp = liftoff_impedance(Z_LO, Z_D, Z_H)
    # kick from rest at the stoop bottom until the COG reaches z_lo
    _, (z, zd) = integrate_until(vertical_dynamics(imp), [Z_LO - Z_D, 0.0], lambda y: y[0] - Z_LO)
    assert z == pytest.approx(Z_LO, abs=1e-12)
    assert zd == pytest.approx(math.sqrt(2 * G * Z_H), rel=1e-6)
    # ballistic flight from there to the apex (zd = 0)
    _, (z_apex, _) = integrate_until(ballistic, [z, zd], lambda y: -y[1])
    assert z_apex == pytest.approx(Z_LO + Z_H, rel=1e-6)


def euler_liftoff_apex(online: bool, dt: float = 1e-3) -> float:
    """Crude explicit Euler at the control period; apex of the exact flight that follows
    the (linearly interpolated) crossing of z_lo."""
    imp = liftoff_impedance(Z_LO, Z_D, Z_H)
    z, zd = Z_LO - Z_D, 0.0
    for _ in range(10_000):
        if online:
            imp.K_Pz = liftoff_gain_online(z, zd, Z_LO, Z_H, G, z_d=Z_D)
        a = imp.accel_ref(z, zd, M)
        z_new, zd_new = z + zd * dt, zd + a * dt
        if z_new >= Z_LO:
            s = (Z_LO - z) / (z_new - z)
            zd_lo = zd + s * (zd_new - zd)
            return Z_LO + zd_lo**2 / (2 * G)
        z, zd = z_new, zd_new
    raise AssertionError("no lift-off")


def test_online_liftoff_gain_corrects_integration_error():
    target = Z_LO + Z_H
    err_fixed = abs(euler_liftoff_apex(online=False) - target)
    err_online = abs(euler_liftoff_apex(online=True) - target)
    # explicit Euler gains energy: the fixed gain overshoots the apex by ~1.6 mm
    assert err_fixed > 1e-3
    assert err_online < 0.05 * err_fixed
    assert err_online < 1e-4


def test_online_liftoff_gain_cases():
    K0 = 2 * G * Z_H / Z_D**2
    # at the design start it is the Eq. (11) gain
    assert liftoff_gain_online(Z_LO - Z_D, 0.0, Z_LO, Z_H, G, z_d=Z_D) == pytest.approx(K0, rel=1e-12)
    # constant along the exact Eq. (9) trajectory z = z_lo - z_d cos(w t)
    w = math.sqrt(K0)
    for t in (0.01, 0.03, 0.05, 0.07):
        z, zd = Z_LO - Z_D * math.cos(w * t), Z_D * w * math.sin(w * t)
        assert liftoff_gain_online(z, zd, Z_LO, Z_H, G, z_d=Z_D) == pytest.approx(K0, rel=1e-9)
    # at/after z_lo: the design gain; already fast enough: 0; a lagging state near z_lo: capped
    assert liftoff_gain_online(Z_LO, 0.5, Z_LO, Z_H, G, z_d=Z_D) == K0
    assert liftoff_gain_online(Z_LO - 0.01, 1.2, Z_LO, Z_H, G, z_d=Z_D) == 0.0
    assert liftoff_gain_online(Z_LO - 1e-9, 0.0, Z_LO, Z_H, G, z_d=Z_D) == 4.0 * K0
    assert liftoff_gain_online(Z_LO - 1e-9, 0.0, Z_LO, Z_H, G, z_d=Z_D, cap_ratio=2.0) == 2.0 * K0
    assert math.isnan(liftoff_gain_online(math.nan, 0.0, Z_LO, Z_H, G, z_d=Z_D))


# -- touchdown, Eq. (12) -------------------------------------------------------------------
@pytest.mark.parametrize("v", [0.5, math.sqrt(2 * G * Z_H), 1.5])
def test_touchdown_stops_at_depth_with_peak_force(v):
    z_td = 0.22
    imp = touchdown_impedance(z_td, -v, Z_D)
    assert imp.K_Dz == 0.0
    assert imp.K_Pz == pytest.approx((v / Z_D) ** 2, rel=1e-15)
    assert touchdown_impedance(z_td, +v, Z_D).K_Pz == imp.K_Pz  # magnitude of the speed
    # fall onto the spring until the COG stops (zd = 0)
    _, (z_min, _) = integrate_until(vertical_dynamics(imp), [z_td, -v], lambda y: y[1])
    assert z_min == pytest.approx(z_td - Z_D, rel=1e-6)
    peak_bw = imp.fz_ref(z_min, 0.0, M) / (M * G)
    assert peak_bw == pytest.approx(1 + v**2 / (G * Z_D), rel=1e-6)
    assert model_peak_grf_bw(v, Z_D) == pytest.approx(peak_bw, rel=1e-6)
    assert model_peak_grf_bw(-v, Z_D) == model_peak_grf_bw(v, Z_D)


# -- standing, Eq. (13)-(15) ---------------------------------------------------------------
def test_standing_defaults_are_overdamped():
    imp = standing_impedance(0.22, m=M)
    assert imp.K_Pz == pytest.approx(12.0**2)
    assert imp.K_Dz == pytest.approx(2 * 1.2 * 12.0)
    assert imp.K_Dz**2 - 4 * imp.K_Pz > 0  # Eq. (14)
    assert imp.fz_min == pytest.approx(0.1 * M * G)  # Eq. (15)
    assert imp.fz_min_ratio == 0.1
    # explicit gains and zeta/omega give the same object
    imp2 = standing_impedance(0.22, K_Pz=144.0, K_Dz=28.8, m=M)
    assert (imp2.K_Pz, imp2.K_Dz, imp2.fz_min) == pytest.approx((imp.K_Pz, imp.K_Dz, imp.fz_min))
    imp3 = standing_impedance(0.22, K_Pz=100.0, zeta=2.0)
    assert imp3.K_Dz == pytest.approx(40.0)


@pytest.mark.parametrize("offset", [-0.03, -0.01, 0.01, 0.03])
def test_standing_converges_without_overshoot(offset):
    z_ref = 0.22
    imp = standing_impedance(z_ref, m=M)
    f = vertical_dynamics(imp)
    y = np.array([z_ref + offset, 0.0])
    errs = [offset]
    for _ in range(3000):  # 3 s at 1 ms
        y = rk4_step(f, y, 1e-3)
        errs.append(y[0] - z_ref)
    errs = np.array(errs)
    assert np.all(errs * np.sign(offset) >= -1e-12)  # never crosses the reference
    assert np.all(np.diff(np.abs(errs)) <= 1e-12)  # monotone
    assert abs(errs[-1]) < 1e-3 * abs(offset)


def test_standing_force_floor():
    z_ref = 0.22
    imp = standing_impedance(z_ref, m=M)
    fz_min = 0.1 * M * G
    # a large upward offset would ask for less than 0.1 body weight (and even a pull)
    assert M * (imp.K_Pz * (z_ref - (z_ref + 0.1)) + G) < 0
    f = vertical_dynamics(imp)
    y = np.array([z_ref + 0.1, 0.0])
    forces, errs = [], []
    for _ in range(3000):
        forces.append(imp.fz_ref(y[0], y[1], M))
        y = rk4_step(f, y, 1e-3)
        errs.append(y[0] - z_ref)
    forces, errs = np.array(forces), np.array(errs)
    assert forces.min() >= fz_min - 1e-12
    assert np.isclose(forces.min(), fz_min)  # the floor was active
    assert np.all(errs >= 0) and np.all(np.diff(errs) <= 1e-12)  # still no overshoot
    assert abs(y[0] - z_ref) < 1e-3
    # the ratio alone (mass given only at fz_ref) gives the same floor
    imp_nom = standing_impedance(z_ref)
    assert imp_nom.fz_ref(z_ref + 0.1, 0.0, M) == pytest.approx(fz_min)


def test_fz_ref_eq8_and_clamp():
    imp = VerticalImpedance(K_Pz=100.0, K_Dz=20.0, z_ref=0.2, zd_ref=0.1)
    z, zd = 0.19, -0.05
    expected = M * (100.0 * 0.01 + 20.0 * 0.15 + G)  # Eq. (8)
    assert imp.fz_ref(z, zd, M) == pytest.approx(expected)
    assert imp.accel_ref(z, zd, M) == pytest.approx(100.0 * 0.01 + 20.0 * 0.15)  # Eq. (9)
    # Eq. (7): never a pull
    assert imp.fz_ref(1.0, 5.0, M) == 0.0
    assert imp.accel_ref(1.0, 5.0, M) == pytest.approx(-G)
    imp.fz_min = 3.0
    assert imp.fz_ref(1.0, 5.0, M) == 3.0
    assert math.isnan(imp.fz_ref(math.nan, 0.0, M))


# -- ZMP manipulation (ref. [7]) -----------------------------------------------------------
def test_zmp_manipulator_poles_from_closed_loop():
    omega = math.sqrt(G / 0.22)
    q1, q2 = 1.5, 2.5
    zm = ZmpManipulator(q1, q2)
    assert zm.k1 == pytest.approx(1 + q1 * q2)
    assert zm.k2(omega) == pytest.approx((q1 + q2) / omega)
    # closed-loop matrix of the LIPM x'' = w^2 (x - x_Z), read column-wise from zmp_ref
    A = np.zeros((2, 2))
    for j, (x, xd) in enumerate([(1.0, 0.0), (0.0, 1.0)]):
        A[:, j] = [xd, omega**2 * (x - zm.zmp_ref(x, xd, 0.0, omega))]
    poles = np.sort(np.linalg.eigvals(A).real)
    assert poles == pytest.approx(np.sort([-q2 * omega, -q1 * omega]), rel=1e-12)


def test_zmp_manipulator_converges_without_overshoot():
    omega = math.sqrt(G / 0.22)
    q1, q2 = 1.5, 2.5
    zm = ZmpManipulator(q1, q2)
    x_ref = np.array([0.01, -0.02])  # both axes at once
    y = np.array([0.04, 0.01, 0.0, 0.0])  # x, y, xd, yd: at rest, offset

    def f(s):
        zmp = zm.zmp_ref(s[:2], s[2:], x_ref, omega)
        return np.concatenate([s[2:], omega**2 * (s[:2] - zmp)])

    dt, n = 1e-3, 2000
    traj = [y]
    for _ in range(n):
        y = rk4_step(f, y, dt)
        traj.append(y)
    e = np.array(traj)[:, :2] - x_ref
    e0 = e[0]
    assert np.all(e * np.sign(e0) >= -1e-12)  # no overshoot
    assert np.all(np.diff(np.abs(e), axis=0) <= 1e-12)  # monotone
    # late decay rate is the slow pole q1 * omega
    t1, t2 = 1000, 1500
    rate = -np.log(np.abs(e[t2] / e[t1])) / ((t2 - t1) * dt)
    assert rate == pytest.approx(q1 * omega, rel=1e-3)
    # exact solution from rest: e(t) = e0 (q2 e^{-q1 w t} - q1 e^{-q2 w t}) / (q2 - q1)
    t = 0.3
    exact = e0 * (q2 * math.exp(-q1 * omega * t) - q1 * math.exp(-q2 * omega * t)) / (q2 - q1)
    assert e[300] == pytest.approx(exact, rel=1e-8)


# -- Eq. (16)-(19) ---------------------------------------------------------------------------
def test_cog_accel_ref_consistent_with_eq3_to_5_and_eq2():
    com = np.array([0.03, -0.02, 0.21])
    zmp = (0.01, 0.005)
    z_Z = 0.0
    fz = 70.0
    n_xy = (0.4, -0.7)
    a = cog_accel_ref(com, zmp, z_Z, fz, M, n_xy)
    h = com[2] - z_Z
    # Eq. (5): the vertical force this acceleration implies is ref f_z
    fz_back = M * (a[2] + G)
    assert fz_back == pytest.approx(fz, rel=1e-14)
    # Eq. (6), (3), (4) with ZMP = zmp_ref give back the same accelerations
    w2 = fz_back / (M * h)
    assert a[0] == pytest.approx(w2 * (com[0] - zmp[0]) - n_xy[1] / (M * h), rel=1e-14)
    assert a[1] == pytest.approx(w2 * (com[1] - zmp[1]) + n_xy[0] / (M * h), rel=1e-14)
    # ... and solving Eq. (3)-(4) for the ZMP recovers zmp_ref
    x_Z = com[0] - (a[0] + n_xy[1] / (M * h)) / w2
    y_Z = com[1] - (a[1] - n_xy[0] / (M * h)) / w2
    assert (x_Z, y_Z) == pytest.approx(zmp, abs=1e-15)
    # independent check on Eq. (1)-(2): with f_G = m (a + g) the moment about the ZMP has
    # no horizontal component
    f_G = M * (a + np.array([0.0, 0.0, G]))
    n_G = np.array([n_xy[0], n_xy[1], 0.0])
    n_Z = np.cross(com - np.array([zmp[0], zmp[1], z_Z]), f_G) + n_G
    assert n_Z[:2] == pytest.approx([0.0, 0.0], abs=1e-12)


def test_cog_accel_ref_moment_signs_and_out():
    com = (0.0, 0.0, 0.2)
    a0 = cog_accel_ref(com, (0.0, 0.0), 0.0, M * G, M)
    assert a0 == pytest.approx([0.0, 0.0, 0.0])
    # + n_y pushes the COG towards -x; + n_x towards +y (Eq. (16), (17))
    ay = cog_accel_ref(com, (0.0, 0.0), 0.0, M * G, M, n_xy=(0.0, 1.0))
    assert ay[0] == pytest.approx(-1.0 / (M * 0.2)) and ay[1] == 0.0
    ax = cog_accel_ref(com, (0.0, 0.0), 0.0, M * G, M, n_xy=(1.0, 0.0))
    assert ax[1] == pytest.approx(1.0 / (M * 0.2)) and ax[0] == 0.0
    # COG ahead of the ZMP accelerates forward (inverted pendulum)
    assert cog_accel_ref((0.01, 0.0, 0.2), (0.0, 0.0), 0.0, M * G, M)[0] > 0
    # aerial phase: free fall
    assert cog_accel_ref(com, (0.05, 0.05), 0.0, 0.0, M) == pytest.approx([0.0, 0.0, -G])
    out = np.empty(3)
    res = cog_accel_ref(com, (0.0, 0.0), 0.0, 2 * M * G, M, out=out)
    assert res is out and out[2] == pytest.approx(G)


def test_cog_accel_ref_guards():
    with pytest.raises(ValueError, match=r"z_G - z_Z: got 0\.0005 m"):
        cog_accel_ref((0.0, 0.0, 0.0005), (0.0, 0.0), 0.0, 50.0, M)
    with pytest.raises(ValueError, match=r"z_G - z_Z: got nan"):
        cog_accel_ref((0.0, 0.0, math.nan), (0.0, 0.0), 0.0, 50.0, M)
    with pytest.raises(ValueError, match=r"fz_ref: got -1\.0 N"):
        cog_accel_ref((0.0, 0.0, 0.2), (0.0, 0.0), 0.0, -1.0, M)
    with pytest.raises(ValueError, match=r"mass m: got 0\.0 kg"):
        cog_accel_ref((0.0, 0.0, 0.2), (0.0, 0.0), 0.0, 1.0, 0.0)


def test_the_horizontal_law_refuses_a_cog_at_the_floor_as_a_fall():
    """A COG at or below the floor (the robot collapsed) is the law's domain error
    (ParameterError: the runner ends the run as fallen), not a math error from Eq. (19)'s
    square root (it was a ValueError that escaped the run: iCub's step at a 0.217 m stance)."""
    from types import SimpleNamespace

    from viip.errors import ParameterError
    from viip.laws.zmp import HorizontalLaw
    square = np.array([[-0.1, -0.1], [0.1, -0.1], [0.1, 0.1], [-0.1, 0.1]])
    law = HorizontalLaw()
    for z in (0.0, -0.01):
        st = SimpleNamespace(robot=SimpleNamespace(mass=M), floor_z=0.0, com=np.array([0.0, 0.0, z]),
                             com_vel=np.zeros(3))
        with pytest.raises(ParameterError, match=r"z_G - z_Z: got"):
            law.step(st, M * G, square, np.zeros(2))
    st.com[2] = 0.2
    assert np.all(np.isfinite(law.step(st, M * G, square, np.zeros(2))))


# -- SRV, input of Eq. (20) ----------------------------------------------------------------
def test_srv_integrator_modes():
    dt = 1e-3
    srv = SrvIntegrator(dt)
    a = np.array([1.0, -2.0, 3.0])
    for _ in range(500):
        v = srv.step(a)
    assert v == pytest.approx(0.5 * a, rel=1e-12)
    srv.reset((0.1, 0.0, 0.0))
    assert srv.step(a) == pytest.approx([0.1 + 1e-3, -2e-3, 3e-3])
    out = np.empty(3)
    assert srv.step(a, out=out) is out
    meas = SrvIntegrator(dt, mode="measured")
    v_meas = np.array([0.2, 0.1, -0.3])
    assert meas.step(a, v_meas) == pytest.approx(v_meas + a * dt)
    assert meas.step(a, v_meas) == pytest.approx(v_meas + a * dt)  # no accumulation
    with pytest.raises(ValueError, match="v_measured: got None"):
        meas.step(a)


# -- validation messages -------------------------------------------------------------------
@pytest.mark.parametrize(
    "call, pattern",
    [
        (lambda: liftoff_impedance(0.22, -0.01, 0.05), r"stoop depth z_d: got -0\.01 m; must be finite and > 0"),
        (lambda: liftoff_impedance(0.22, math.nan, 0.05), r"stoop depth z_d: got nan m"),
        (lambda: liftoff_impedance(0.22, 0.05, -0.02), r"jump height z_H: got -0\.02 m; must be finite and >= 0"),
        (lambda: liftoff_impedance(0.22, 0.05, math.inf), r"jump height z_H: got inf m"),
        (lambda: liftoff_impedance(0.04, 0.05, 0.05), r"lift-off height z_lo: got 0\.04 m; must be > stoop depth"),
        (lambda: liftoff_impedance(math.nan, 0.05, 0.05), r"lift-off height z_lo: got nan m; must be finite"),
        (lambda: liftoff_impedance(0.22, 0.05, 0.05, g=0.0), r"gravity g: got 0\.0 m/s\^2; must be finite and > 0"),
        (lambda: liftoff_velocity(-1.0), r"jump height z_H: got -1\.0 m"),
        (lambda: liftoff_gain_online(0.2, 0.0, 0.22, 0.05, G, z_d=0.0), r"stoop depth z_d: got 0\.0 m"),
        (lambda: liftoff_gain_online(0.2, 0.0, 0.22, 0.05, G, z_d=0.05, cap_ratio=0.5), r"cap_ratio: got 0\.5; must be finite and >= 1"),
        (lambda: touchdown_impedance(0.22, -1.0, 0.0), r"stoop depth z_d: got 0\.0 m"),
        (lambda: touchdown_impedance(0.22, math.inf, 0.05), r"touchdown speed zd_minus: got inf m/s; must be finite"),
        (lambda: touchdown_impedance(math.nan, -1.0, 0.05), r"touchdown height z_td: got nan m"),
        (lambda: standing_impedance(0.22, K_Pz=100.0, K_Dz=10.0), r"damping ratio zeta .*: got 0\.5 .*must be > 1"),
        (lambda: standing_impedance(0.22, zeta=1.0), r"damping ratio zeta .*: got 1\.0 .*must be > 1"),
        (lambda: standing_impedance(0.22, K_Pz=-1.0), r"stiffness K_Pz: got -1\.0 1/s\^2; must be finite and > 0"),
        (lambda: standing_impedance(0.22, K_Dz=math.nan), r"damping K_Dz: got nan 1/s"),
        (lambda: standing_impedance(0.22, omega=0.0), r"natural frequency omega: got 0\.0 rad/s"),
        (lambda: standing_impedance(0.22, zeta=-2.0), r"damping ratio zeta: got -2\.0; must be finite and > 0"),
        (lambda: standing_impedance(0.22, K_Pz=1.0, omega=1.0), r"stiffness: got K_Pz=1\.0 1/s\^2 and omega=1\.0"),
        (lambda: standing_impedance(0.22, K_Dz=1.0, zeta=1.5), r"damping: got K_Dz=1\.0 1/s and zeta=1\.5"),
        (lambda: standing_impedance(0.22, fz_min_ratio=1.0), r"fz_min_ratio: got 1\.0; must be in \[0, 1\)"),
        (lambda: standing_impedance(0.22, fz_min_ratio=-0.1), r"fz_min_ratio: got -0\.1; must be finite and >= 0"),
        (lambda: standing_impedance(0.22, m=-6.0), r"mass m: got -6\.0 kg"),
        (lambda: standing_impedance(math.inf), r"reference height z_ref: got inf m"),
        (lambda: model_peak_grf_bw(1.0, -0.05), r"stoop depth z_d: got -0\.05 m"),
        (lambda: model_peak_grf_bw(math.nan, 0.05), r"landing speed v: got nan m/s"),
        (lambda: VerticalImpedance(K_Pz=-1.0, K_Dz=0.0, z_ref=0.2), r"stiffness K_Pz: got -1\.0 1/s\^2; must be finite and >= 0"),
        (lambda: VerticalImpedance(K_Pz=1.0, K_Dz=0.0, z_ref=0.2, fz_min=-3.0), r"minimum force fz_min: got -3\.0 N"),
        (lambda: VerticalImpedance(1.0, 0.0, 0.2).fz_ref(0.2, 0.0, 0.0), r"mass m: got 0\.0 kg"),
        (lambda: ZmpManipulator(0.0, 1.0), r"pole ratio q1: got 0\.0; must be finite and > 0"),
        (lambda: ZmpManipulator(1.0, math.inf), r"pole ratio q2: got inf; must be finite and > 0"),
        (lambda: ZmpManipulator(1.0, 2.0).zmp_ref(0.0, 0.0, 0.0, -1.0), r"pendulum rate omega: got -1\.0 rad/s"),
        (lambda: SrvIntegrator(0.0), r"control period dt: got 0\.0 s; must be finite and > 0"),
        (lambda: SrvIntegrator(1e-3, mode="velocity"), r"SRV source mode: got 'velocity'"),
        (lambda: SrvIntegrator(1e-3).reset((0.0, math.nan, 0.0)), r"velocity v\[1\]: got nan m/s"),
        (lambda: liftoff_impedance(0.22, "a", 0.05), r"stoop depth z_d: got 'a'"),
    ],
)
def test_validation_messages(call, pattern):
    with pytest.raises(ValueError, match=pattern):
        call()


def test_underdamped_allowed_on_request():
    imp = standing_impedance(0.22, K_Pz=100.0, K_Dz=10.0, allow_underdamped=True)
    assert (imp.K_Pz, imp.K_Dz) == (100.0, 10.0)
