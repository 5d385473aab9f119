"""The compiled base estimator (viip.estimation.compiled, src/viip/estimation/_estimator.cpp)
against the Python reference (viip.estimation.BaseEstimator), tick by tick.

Both are fed the same inputs; after every tick every output (base_pos, base_quat, base_rot,
base_linvel, base_angvel, com_pos, com_vel, cov_diag, contact, flags, t), ``d2``,
``calibrating`` and the filter's mean and covariance must agree.

Tolerance: ``|compiled - python| <= RTOL (|python| + scale)`` with RTOL = 1e-9 and a scale
per quantity (0.1 m, 1, 0.1 m/s, 0.1 rad/s) for the pose, twist, COG and the filter's R, v,
p, d; RTOL_COV = 1e-7 for the covariance and the two bias estimates. The two
compute the same equations in the same order; they differ only by rounding: fused
multiply-adds under -march=native, the summation order of the block products (the C++
propagates P by 3-row blocks, numpy by full 21x21 products), P H^T taken from P's rows rather
than its columns (P is symmetric only to rounding between updates) and the hand-written
kinematics against pinocchio's generic algorithms (equal to ~1e-17 m). The filter is
contractive, so these 1e-16 differences stay at ~1e-12 relative over a whole run (the
measured worst case is printed with ``-s``: ~1e-11 for the pose and twist); 1e-9 leaves two
orders of margin while any real difference -- a missing noise term, a wrong block, a flag --
is far larger. The covariance and the biases are ill-conditioned: the update P - K S K^T
cancels most of the prior variance, and the Python reference itself moves by ~5e-10 there
when its encoder readings change by one ulp (test_reference_sensitivity); the compiled
twin is within a few 1e-9, hence 1e-7. The covariance is compared entry by entry on the
scale sqrt(P_ii P_jj) (its off-diagonal entries cancel down to 1e-30); ``d2`` to
1e-7 (d2 + 1) (see RTOL_D2). The discrete decisions (contacts, gates, slips, flags) must
agree exactly.
"""

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from viip.bench.estimator import readings
from viip.estimation import BaseEstimator, EstimatorParams, Flag, make_estimator
from viip.estimation import compiled as C
from viip.estimation.params import FOOTHOLD_CREEP_MUJOCO
from viip.estimation.synthetic import PHASES, make_run
from viip.model.loading import load_robot
from viip.model.posture import standing_posture
from viip.sim.sensors import G0, SensorModel, SensorSuite, SensorTruth

pytestmark = pytest.mark.skipif(not C.AVAILABLE, reason=f"the compiled estimator is not available: {C.status()}")

RTOL = 1e-9
#: the covariance and the bias estimates: ill-conditioned (test_reference_sensitivity)
RTOL_COV = 1e-7
#: d2 = z^T S^-1 z: the innovation z (state minus kinematics, ~1e-5 m out of ~0.1 m) over its
#: ~1e-5 m standard deviation amplifies the state's rounding by ~1e4
RTOL_D2 = 1e-7
#: per-quantity scale of the absolute part of the tolerance
SCALES = {"base_pos": 0.1, "base_quat": 1.0, "base_rot": 1.0, "base_linvel": 0.1, "base_angvel": 0.1,
          "com_pos": 0.1, "com_vel": 0.1}
STATE_SCALES = {"R": 1.0, "v": 0.1, "p": 0.1, "d": 0.1}
BIAS_SCALES = {"bg": 1e-3, "ba": 1e-2}
WORST: dict = {}


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


@pytest.fixture(scope="module")
def q0(robot):
    return standing_posture(robot, 0.20)


@pytest.fixture(scope="module")
def run(robot, q0):
    """The run of tests/test_estimation.py: stand, sway, push, flight, landing, settle."""
    return make_run(robot.model, robot.foot_frame_ids, q0)


@pytest.fixture(scope="module")
def run_short_stand(robot, q0):
    """The sway starts at 0.2 s, inside the 0.5 s calibration (calibration with motion), and a
    longer flight."""
    return make_run(robot.model, robot.foot_frame_ids, q0, t_stand=0.2, t_flight=0.25)


def _close(name, a, b, scale, rtol=RTOL):
    a, b = np.asarray(a, float), np.asarray(b, float)
    nan_a, nan_b = np.isnan(a), np.isnan(b)
    assert (nan_a == nan_b).all(), f"{name}: NaN in one only"
    a, b = a[~nan_a], b[~nan_b]
    if a.size == 0:
        return
    err = np.abs(a - b) / (np.abs(b) + scale if scale > 0 else np.maximum(np.abs(b), 1e-300))
    w = float(err.max())
    WORST[name] = max(WORST.get(name, 0.0), w)
    assert w <= rtol, f"{name}: relative difference {w:.2e} > {rtol:.0e}\n{a}\n{b}"[:2000]


def _compare(tick, py, cc):
    ep, ec = py.est, cc.est
    where = f"tick {tick}"
    assert ep.flags == ec.flags, f"{where}: flags {Flag(ep.flags)!r} != {Flag(ec.flags)!r}"
    assert type(ec.flags) is int
    assert (ep.contact == ec.contact).all(), f"{where}: contact"
    assert py.calibrating == cc.calibrating, f"{where}: calibrating"
    assert ep.t == ec.t, f"{where}: t"
    for k, s in SCALES.items():
        _close(f"{where} {k}", getattr(ec, k), getattr(ep, k), s)
    _close(f"{where} cov_diag", ec.cov_diag, ep.cov_diag, 0.0, rtol=RTOL_COV)
    _close(f"{where} d2", cc.d2, py.d2, 1.0, rtol=RTOL_D2)
    if not py.calibrating:
        st = cc.filter_state()
        s = py.ekf.s
        for k, sc in STATE_SCALES.items():
            _close(f"{where} state {k}", st[k], getattr(s, k), sc)
        for k, sc in BIAS_SCALES.items():
            _close(f"{where} state {k}", st[k], getattr(s, k), sc, rtol=RTOL_COV)
        # each entry on the scale of its variances: |dP_ij| <= RTOL sqrt(P_ii P_jj)
        P, Pc = py.ekf.P, st["P"]
        sd = np.sqrt(np.abs(np.diagonal(P)))
        w = float((np.abs(Pc - P) / np.maximum(np.outer(sd, sd), 1e-300)).max())
        WORST[f"{where} state P"] = max(WORST.get(f"{where} state P", 0.0), w)
        assert w <= RTOL_COV, f"{where}: P differs by {w:.2e} of its scale"
        assert tuple(st["active"]) == tuple(bool(x) for x in py.ekf.active), f"{where}: active"


def _pair(robot, params, imu_placement=None, soles=False):
    kw = dict(sensor_frame_ids=robot.sensor_frame_ids, sole_half_extents=robot.sole_half_extents) if soles else {}
    py = BaseEstimator(robot.model, robot.foot_frame_ids, imu_placement, params, **kw)
    cc = C.CompiledEstimator(robot.model, robot.foot_frame_ids, imu_placement, params, **kw)
    return py, cc


def _drive(robot, run, model, seed=0, params=None, faults=(), contact=None, tamper=None, imu_placement=None,
           guess=True, truth_tamper=None, watch=None, forces=False, moments=False):
    """Both estimators on the same sensor readings of ``run``; compared after every tick.
    ``tamper(i, args)`` may rewrite the update's arguments (a list: t, q, v, gyro, acc,
    contact, fz[, forces]) of tick i; ``truth_tamper(i, truth)`` the true signals; ``watch(i, py, cc)``
    sees both after each tick; ``forces``: the ankle forces (2, 3) are passed too (the creep);
    ``moments``: and the moments (2, 3), to estimators that know the F/T frames and the soles
    (the foothold at the centre of pressure)."""
    suite = SensorSuite(model, robot, run.dt, seed)
    for f in faults:
        suite.add_fault(*f)
    params = params or EstimatorParams.from_sensor_model(model)
    py, cc = _pair(robot, params, imu_placement, soles=moments)
    tr = SensorTruth.zeros(robot.n_joints)
    flags = np.zeros(len(run.t), dtype=int)
    for i in range(len(run.t)):
        tr.gyro[:], tr.acc[:] = run.gyro[i], run.acc[i]
        tr.q[:], tr.v[:] = run.q_joints[i], run.v_joints[i]
        tr.wrench[:] = 0.0
        tr.wrench[:, 2] = run.fz[i]
        if truth_tamper is not None:
            truth_tamper(i, tr)
        r = suite.sample(tr)
        if i == 0:
            g = run.base_pos[0] if guess else None
            py.reset(r.q, r.acc, r.gyro, run.t[0], base_pos_guess=g, yaw=0.1)
            cc.reset(r.q, r.acc, r.gyro, run.t[0], base_pos_guess=g, yaw=0.1)
        else:
            c = (True, True) if contact is None else contact[i]
            args = [run.t[i], r.q, r.v, r.gyro if r.imu_valid else None, r.acc if r.imu_valid else None, c,
                    r.wrench[:, 2]]
            if forces or moments:
                args.append(r.wrench[:, 0:3])  # a strided view: the twin reads it in place
            if moments:
                args.append(r.wrench[:, 3:6])
            if tamper is not None:
                tamper(i, args)
            ep = py.update(*[a.copy() if isinstance(a, np.ndarray) else a for a in args])
            ec = cc.update(*args)
            assert ep is py.est and ec is cc.est
        _compare(i, py, cc)
        if watch is not None:
            watch(i, py, cc)
        flags[i] = cc.est.flags
    return py, cc, flags


@pytest.fixture(autouse=True, scope="module")
def _report():
    yield
    if WORST:
        by_kind: dict = {}
        for k, v in WORST.items():
            kind = k.split(" ", 2)[2]
            by_kind[kind] = max(by_kind.get(kind, 0.0), v)
        print("\nworst relative differences:", {k: f"{v:.1e}" for k, v in sorted(by_kind.items())})


# -- the runs of tests/test_estimation.py ----------------------------------------------------------
def test_ideal_sensors(robot, run):
    _, _, f = _drive(robot, run, SensorModel.ideal())
    assert (f & Flag.ANCHOR_LEFT).any()  # the landing re-anchors
    flight = np.flatnonzero(run.phase == PHASES.index("flight"))[2:]
    assert (f[flight] & (Flag.CONTACT_LEFT | Flag.CONTACT_RIGHT) == 0).all()


@pytest.mark.parametrize("level_start", [True, False], ids=["level start", "tilt from gravity"])
@pytest.mark.parametrize("seed", [1, 5])
def test_realistic_sensors(robot, run, seed, level_start):
    par = EstimatorParams.from_sensor_model(SensorModel.realistic(), level_start=level_start)
    _, cc, f = _drive(robot, run, SensorModel.realistic(), seed=seed, params=par)
    assert (f[1:400] & Flag.CALIBRATING).all() and not (f[600:] & Flag.CALIBRATING).any()


def test_realistic_nees_parameters(robot, run):
    m = SensorModel.realistic()
    par = EstimatorParams.from_sensor_model(m, fk_std=0.0, foothold_rw=1e-6, p0_std=1e-5, yaw0_std=1e-5)
    _drive(robot, run, m, seed=3, params=par)



def _nan_at(tick, k, index):
    """A tamper of ``_drive``: update argument ``k`` gets a NaN at ``index`` on ``tick``."""
    def tamper(i, args):
        if i == tick:
            args[k] = args[k].copy()
            args[k][index] = np.nan
    return tamper

def test_foothold_creep(robot, run):
    """The creep (viip.estimation.creep) with tangential loads on both soles, the offsets'
    calibration, a non-finite force (no creep that tick) and a short force array refused."""
    m = SensorModel.realistic()
    par = EstimatorParams.from_sensor_model(m, foothold_creep=FOOTHOLD_CREEP_MUJOCO)
    fy = 6.0 * np.sin(np.linspace(0.0, 12.0, len(run.t)))
    fy[:700] = 0.0  # none while it calibrates (standing still, the tangential loads relax to zero)

    def load(i, tr):
        tr.wrench[:, 0] = (0.5 * fy[i], -0.2 * fy[i])
        tr.wrench[:, 1] = (fy[i], -fy[i])

    seen = []
    py, cc, _ = _drive(robot, run, m, seed=2, params=par, forces=True, truth_tamper=load,
                       tamper=_nan_at(900, 7, (1, 0)),
                       watch=lambda i, p, c: seen.append(float(np.abs(p.creep_v).max())))
    assert max(seen) > 2e-3 and seen[900] == 0.0  # it crept (6 N: 2.8 mm/s), not on the NaN tick
    np.testing.assert_allclose(py.ft_offset[:, 0:2], SensorSuite(m, robot, run.dt, 2).ft_offset[:, 0:2], atol=0.1)
    with pytest.raises(ValueError, match="ankle_force"):
        cc.update(run.t[-1] + run.dt, run.q_joints[-1], run.v_joints[-1], run.gyro[-1], run.acc[-1], (True, True),
                  run.fz[-1], np.zeros((2, 2)))


def test_foothold_at_the_centre_of_pressure(robot, run):
    """The foothold at the centre of pressure (viip.estimation.cop) with the creep: the
    centres of pressure wander over both soles and past their edges (clamped), the F/T sits
    above the sole (hoap1's sensor frames), the flight's unloaded soles keep their points, a
    non-finite moment leaves them for that tick, and a short moment array is refused."""
    m = SensorModel.realistic()
    par = EstimatorParams.from_sensor_model(m, foothold_creep=FOOTHOLD_CREEP_MUJOCO, foothold_cop=True)
    s = np.linspace(0.0, 20.0, len(run.t))

    def load(i, tr):
        tr.wrench[:, 1] = (2.0 * np.sin(s[i]), -1.0)
        tr.wrench[:, 3] = tr.wrench[:, 2] * (0.04 * np.sin(1.3 * s[i]), -0.02)  # c_y up to 40 mm: clamped
        tr.wrench[:, 4] = tr.wrench[:, 2] * (-0.03 * np.cos(0.7 * s[i]), 0.01 * np.sin(s[i]))

    seen = []
    py, cc, _ = _drive(robot, run, m, seed=3, params=par, moments=True, truth_tamper=load,
                       tamper=_nan_at(900, 8, (0, 1)),
                       watch=lambda i, p, c: seen.append(p.cop.copy()))
    seen = np.array(seen)
    assert np.abs(seen[:, :, 1]).max() == pytest.approx(robot.sole_half_extents[1])  # clamped
    assert (seen[900] == seen[899]).all()
    with pytest.raises(ValueError, match="ankle_moment"):
        cc.update(run.t[-1] + run.dt, run.q_joints[-1], run.v_joints[-1], run.gyro[-1], run.acc[-1], (True, True),
                  run.fz[-1], np.zeros((2, 3)), np.zeros((2, 2)))


def test_caller_contact_flags(robot, run):
    """The caller's contact (False in flight) vetoes the F/T test."""
    _drive(robot, run, SensorModel.realistic(), seed=6, contact=run.contact)


def test_touchdown_window_after_a_flight(robot, run):
    """A foothold anchored after a flight (both soles off) settles for touchdown_window_flight,
    one anchored while the other sole stands for touchdown_window: the landing's soles, and
    the left sole lifted for 10 ticks in the settle (the caller's contact flag), on both
    estimators (the covariance, compared every tick, carries the windows' foothold noise)."""
    par = EstimatorParams.from_sensor_model(SensorModel.realistic(), touchdown_window=0.05,
                                            touchdown_window_flight=0.12)
    settle = np.flatnonzero(run.phase == PHASES.index("settle"))
    lift = settle[len(settle) // 2] + np.arange(10)
    contact = [(bool(run.contact[i, 0]) and i not in lift, bool(run.contact[i, 1])) for i in range(len(run.t))]
    anchored = []

    def watch(i, py, cc):
        for k, bit in enumerate((Flag.ANCHOR_LEFT, Flag.ANCHOR_RIGHT)):
            if cc.est.flags & bit:
                anchored.append((i, k, float(py.settle_end[k] - py.est.t)))

    _drive(robot, run, SensorModel.realistic(), seed=3, params=par, contact=contact, watch=watch)
    landing = [a for a in anchored if run.phase[a[0]] == PHASES.index("landing")]
    later = [a for a in anchored if a[0] > lift[0]]
    assert sorted(k for _, k, _ in landing) == [0, 1]
    assert all(w == pytest.approx(0.12) for _, _, w in landing)
    assert [(k, w) for _, k, w in later] == [(0, pytest.approx(0.05))]


def test_imu_faults_and_ft_spikes(robot, run):
    i_fl = int(np.flatnonzero(run.phase == 3)[50])
    up = np.zeros((2, 6))
    up[0, 2] = 60.0
    down = np.zeros((2, 6))
    down[1, 2] = -60.0
    faults = [("imu_nan", 900, 3), ("imu_drop", 1000), ("imu_nan", i_fl, 2), ("ft_spike", i_fl + 20, 1, up),
              ("ft_spike", 1200, 1, down), ("imu_nan", 300, 2)]
    _, _, f = _drive(robot, run, SensorModel.realistic(), seed=2, faults=faults)
    assert f[900] & Flag.IMU_FAULT and f[1000] & Flag.IMU_FAULT and f[300] & Flag.IMU_FAULT
    assert f[i_fl + 20] & Flag.CONTACT_GLITCH and f[1200] & Flag.CONTACT_GLITCH


def test_accelerometer_saturation(robot, run):
    m = replace(SensorModel.realistic(), acc_range=2.5 * G0)
    _, _, f = _drive(robot, run, m, seed=4, faults=[("acc_saturation", 1500, 20, 1.2 * G0)])
    assert (f & Flag.ACC_SATURATED).any()


def test_slip(robot, run):
    jid = robot.model.getJointId("l_hip_pitch") - 2
    q = run.q_joints.copy()
    ramp = np.clip((run.t - 1.0) / 0.1, 0.0, 1.0) * 0.05
    sl = run.phase == PHASES.index("sway")
    q[sl, jid] += ramp[sl]
    bad = replace(run, q_joints=q, v_joints=np.gradient(q, run.dt, axis=0))
    _, _, f = _drive(robot, bad, SensorModel.realistic(), seed=3)
    assert (f & Flag.SLIP_LEFT).any()


def test_both_feet_slip_all_bad(robot, run):
    """Both soles slide (both hip pitch encoders ramp): every foothold disagrees, the all-bad
    rule uses them at full weight."""
    q = run.q_joints.copy()
    ramp = np.clip((run.t - 1.0) / 0.05, 0.0, 1.0) * 0.08
    sl = run.phase == PHASES.index("sway")
    for name in ("l_hip_pitch", "r_hip_pitch"):
        q[sl, robot.model.getJointId(name) - 2] += ramp[sl]
    bad = replace(run, q_joints=q, v_joints=np.gradient(q, run.dt, axis=0))
    _drive(robot, bad, SensorModel.realistic(), seed=7)


# -- calibration -----------------------------------------------------------------------------------
def test_calibration_with_motion(robot, run_short_stand):
    """The sway starts inside the calibration, and a gyro bump at 0.1 s: the average restarts
    (CALIB_MOTION when the filter starts)."""
    def bump(i, tr):
        if 100 <= i < 110:
            tr.gyro[1] += 0.2

    _, _, f = _drive(robot, run_short_stand, SensorModel.realistic(), seed=8, truth_tamper=bump)
    assert (f & Flag.CALIB_MOTION).any()


@pytest.mark.parametrize("faults", [(), (("imu_nan", 0, 1),)], ids=["reset sample", "no sample"])
def test_calibration_timeout_without_stance(robot, run, faults):
    """The F/T says no contact for the first 2 s (below fz_on): nothing is averaged but the
    reset's sample (or nothing at all: a NaN one), the calibration times out (1.5 s) and the
    filter starts from the priors with both footholds anchored (the robot is taken to stand
    on both soles). Bug kept as a test: the loop of _start_filter marked the left sole in
    stance and then saw "a stance exists", so only the left foothold was anchored."""
    def light(i, args):
        if i < 2000:
            args[6] = np.full(2, 1.0)

    _, cc, f = _drive(robot, run, SensorModel.realistic(), seed=9, tamper=light, faults=faults)
    assert (f[1:1490] & Flag.CALIBRATING).all() and not (f[1510:] & Flag.CALIBRATING).any()
    i0 = int(np.flatnonzero(~(f & Flag.CALIBRATING).astype(bool))[1])
    assert f[i0] & Flag.CONTACT_LEFT and f[i0] & Flag.CONTACT_RIGHT


def test_calibration_short_average(robot, run):
    """Stance comes and goes during the calibration: a short average (under calib_min_time)
    at the timeout uses the priors."""
    def flicker(i, args):
        if i < 1600 and (i // 40) % 2 == 1:
            args[6] = np.zeros(2)

    par = EstimatorParams.from_sensor_model(SensorModel.realistic(), calib_time=0.8, calib_min_time=0.9)
    var_bg = {}

    def watch(i, py, cc):
        if not cc.calibrating and not var_bg:
            var_bg[i] = cc.est.cov_diag[15]

    _drive(robot, run, SensorModel.realistic(), seed=10, params=par, tamper=flicker, watch=watch)
    (i0, v), = var_bg.items()
    assert i0 > 1400 and v == pytest.approx(par.gyro_bias_spread ** 2, rel=1e-3)  # timeout, the prior


def test_no_calibration(robot, run):
    par = EstimatorParams.from_sensor_model(SensorModel.realistic(), calib_time=0.0)
    _, cc, f = _drive(robot, run, SensorModel.realistic(), seed=11, params=par)
    assert not (f & Flag.CALIBRATING).any()


def test_no_calibration_default_position(robot, run):
    """No position guess (the soles' mean height is 0), an IMU off the root joint."""
    par = EstimatorParams.from_sensor_model(SensorModel.realistic(), calib_time=0.0)
    pl = pin.SE3(pin.rpy.rpyToMatrix(0.02, -0.03, 0.4), np.array([0.01, -0.02, 0.05]))
    _drive(robot, run, SensorModel.realistic(), seed=12, params=par, imu_placement=pl, guess=False)


def test_imu_placement_with_calibration(robot, run):
    pl = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.1, -0.2), np.array([-0.02, 0.0, 0.03]))
    _drive(robot, run, SensorModel.realistic(), seed=13, imu_placement=pl, guess=False)


def test_reference_sensitivity(robot, run):
    """Why the covariance and the biases get RTOL_COV: without the level start (the tilt from
    the accelerometer, its horizontal bias unobservable standing still), the Python reference
    against itself with every encoder reading scaled by (1 + 2.2e-16) moves by more than RTOL
    there (while its pose and twist stay within RTOL). With the level start it does not
    (~1e-12), and the twins agree to ~1e-11 there too."""
    m = SensorModel.realistic()
    par = EstimatorParams.from_sensor_model(m, fk_std=0.0, foothold_rw=1e-6, p0_std=1e-5, yaw0_std=1e-5,
                                            level_start=False)
    ticks = readings(robot, run, seed=3)  # the realistic sensors, as the twins' runs read them
    outs = []
    for eps in (0.0, 2.2e-16):
        est = BaseEstimator(robot.model, robot.foot_frame_ids, None, par)
        o = []
        for i, (t, q_enc, v, gyro, acc, contact, fz) in enumerate(ticks):
            q = q_enc * (1.0 + eps)
            if i == 0:
                est.reset(q, acc, gyro, t, base_pos_guess=run.base_pos[0])
            else:
                est.update(t, q, v, gyro, acc, contact, fz)
            if not est.calibrating:
                o.append((est.est.cov_diag.copy(), est.ekf.s.ba.copy(), est.est.base_linvel.copy()))
        outs.append(o)
    cov = max(float(np.max(np.abs(a[0] - b[0])[b[0] > 0] / b[0][b[0] > 0])) for a, b in zip(*outs))
    ba = max(float(np.max(np.abs(a[1] - b[1]) / (np.abs(b[1]) + BIAS_SCALES["ba"]))) for a, b in zip(*outs))
    vel = max(float(np.max(np.abs(a[2] - b[2]) / (np.abs(b[2]) + SCALES["base_linvel"]))) for a, b in zip(*outs))
    print(f"\nPython vs Python (encoders +1 ulp): cov_diag {cov:.1e}, ba {ba:.1e}, base_linvel {vel:.1e}")
    assert max(cov, ba) > 0.1 * RTOL and vel < RTOL


# -- bad inputs ------------------------------------------------------------------------------------
def test_non_finite_and_odd_inputs(robot, run):
    """NaN / inf encoders, F/T, joint velocities, IMU; a missing v; a repeated and a
    backwards time stamp; lists and tuples for arrays: the same handling, never a NaN."""
    n = robot.n_joints

    def tamper(i, a):
        a[1], a[2] = a[1].copy(), a[2].copy()
        if i in (700, 1400):
            a[1][3] = np.nan                       # an encoder
        if i in (720, 1410):
            a[6] = np.array([np.nan, 30.0])        # the F/T
        if i == 730:
            a[6] = np.array([np.inf, -np.inf])
        if i in (740, 1420):
            a[2] = None                            # no joint velocities
        if i == 750:
            a[2][0] = np.inf
        if i == 760:
            a[3] = np.array([np.inf, 0.0, 0.0])    # gyro
        if i == 770:
            a[4] = [0.0, np.nan, 9.8]              # acc, a list
        if i == 780:
            a[0] = run.t[i - 1]                    # repeated time stamp (dt = 0)
        if i == 800:
            a[0] = run.t[i] - 0.01                 # backwards
        if i == 810:
            a[1] = a[1].tolist()                   # lists and tuples
            a[2] = tuple(a[2])
            a[5] = [1, 1]
            a[6] = (float(a[6][0]), float(a[6][1]))
        if i == 820:
            a[1] = a[1].astype(np.float32)         # another dtype
            a[5] = np.array([1.0, 1.0])
        if i == 830:
            a[1] = np.asfortranarray(np.tile(a[1], (2, 1)))[0]  # strided
        if i == 840:
            a[1] = np.full(n, 1e308)               # finite values whose sum overflows
        if 1500 <= i < 1505:
            a[3] = a[4] = None                     # dropped samples in a row

    _, cc, f = _drive(robot, run, SensorModel.realistic(), seed=14, tamper=tamper)
    assert f[700] & Flag.BAD_INPUT and f[720] & Flag.BAD_INPUT and f[740] & Flag.BAD_INPUT
    assert f[840] & Flag.BAD_INPUT and f[760] & Flag.IMU_FAULT and f[1502] & Flag.IMU_FAULT


def test_outputs_finite_after_bad_inputs(robot, run):
    par = EstimatorParams.from_sensor_model(SensorModel.realistic(), calib_time=0.0)
    cc = C.CompiledEstimator(robot.model, robot.foot_frame_ids, None, par)
    cc.reset(run.q_joints[0], run.acc[0], run.gyro[0], 0.0)
    rng = np.random.default_rng(0)
    bad = (np.nan, np.inf, -np.inf)
    for i in range(1, 600):
        q, v, g, a, fz = (x.copy() for x in (run.q_joints[i], run.v_joints[i], run.gyro[i], run.acc[i], run.fz[i]))
        for x in (q, v, g, a, fz):
            if rng.random() < 0.2:
                x[rng.integers(len(x))] = bad[rng.integers(3)]
        e = cc.update(run.t[i], q, v, g, a, (True, True), fz)
        for k in ("base_pos", "base_quat", "base_linvel", "base_angvel", "com_pos", "com_vel", "cov_diag"):
            assert np.isfinite(getattr(e, k)).all(), (i, k)


# -- refusals ----------------------------------------------------------------------------------------
@pytest.fixture()
def started(robot, run):
    par = EstimatorParams(calib_time=0.0)
    py, cc = _pair(robot, par)
    for e in (py, cc):
        e.reset(run.q_joints[0], run.acc[0], run.gyro[0], 0.0)
    return py, cc


def _args(run, i):
    return [run.t[i], run.q_joints[i], run.v_joints[i], run.gyro[i], run.acc[i], (True, True), run.fz[i]]


@pytest.mark.parametrize("pos,value,exc,words", [
    (1, np.zeros(5), ValueError, "q_joints"),
    (1, np.zeros((2, 20)), ValueError, "q_joints"),
    (1, 0.0, ValueError, "q_joints"),
    (1, "abc", TypeError, "q_joints"),
    (2, np.zeros(21), ValueError, "v_joints"),
    (3, np.zeros(4), ValueError, "gyro"),
    (3, np.zeros(2), ValueError, "gyro"),
    (4, np.zeros((3, 1)), ValueError, "acc"),
    (5, (True, True, True), ValueError, "contact"),
    (5, True, TypeError, "contact"),
    (5, np.ones((2, 1), dtype=bool), ValueError, "contact"),
    (6, np.zeros(3), ValueError, "ankle_fz"),
    (0, "soon", TypeError, None),
])
def test_refusals(started, run, pos, value, exc, words):
    """Wrong shapes and types are refused with the argument's name, before any state change:
    the next good tick still equals the Python reference's."""
    py, cc = started
    a = _args(run, 1)
    a[pos] = value
    with pytest.raises(exc, match=words):
        cc.update(*a)
    for i in (1, 2, 3):
        py.update(*_args(run, i))
        cc.update(*_args(run, i))
        _compare(i, py, cc)


def test_update_before_reset(robot, run):
    cc = C.CompiledEstimator(robot.model, robot.foot_frame_ids)
    with pytest.raises(RuntimeError, match="before reset"):
        cc.update(*_args(run, 1))


def test_reset_refusals(robot, run):
    cc = C.CompiledEstimator(robot.model, robot.foot_frame_ids)
    with pytest.raises(ValueError, match="q_joints"):
        cc.reset(np.zeros(3), run.acc[0], run.gyro[0], 0.0)
    with pytest.raises(ValueError, match="base_pos_guess"):
        cc.reset(run.q_joints[0], run.acc[0], run.gyro[0], 0.0, base_pos_guess=np.zeros(2))
    assert not cc.reset_called


def test_unsupported_models():
    m = pin.Model()
    j = m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    m.addJoint(j, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    m.addFrame(pin.Frame("sole", 1, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    with pytest.raises(ValueError, match="1-DOF"):
        C.CompiledEstimator(m, {"left": 1, "right": 1})
    assert isinstance(make_estimator(m, {"left": 1, "right": 1}), BaseEstimator)  # compiled=None falls back
    with pytest.raises(ValueError):
        make_estimator(m, {"left": 1, "right": 1}, compiled=True)


def test_bad_foot_frame(robot):
    with pytest.raises(ValueError, match="foot_frame_ids"):
        C.CompiledEstimator(robot.model, {"left": 10_000, "right": 1})


# -- the object ------------------------------------------------------------------------------------
def test_interface(robot, run):
    par = EstimatorParams(calib_time=0.0)
    cc = C.CompiledEstimator(robot.model, robot.foot_frame_ids, None, par)
    assert cc.params is par
    e = cc.est
    bufs = [id(getattr(e, k)) for k in SCALES] + [id(e.cov_diag), id(e.contact)]
    cc.reset(run.q_joints[0], run.acc[0], run.gyro[0], 0.0)
    for i in range(1, 50):
        assert cc.update(t=run.t[i], q_joints=run.q_joints[i], v_joints=run.v_joints[i], gyro=run.gyro[i],
                         acc=run.acc[i], contact=(True, True), ankle_fz=run.fz[i]) is e
    assert [id(getattr(e, k)) for k in SCALES] + [id(e.cov_diag), id(e.contact)] == bufs  # rewritten in place
    assert cc.d2.shape == (2,) and not cc.calibrating and e.flag_names()


def test_make_estimator(robot, monkeypatch):
    assert isinstance(make_estimator(robot.model, robot.foot_frame_ids), C.CompiledEstimator)
    assert isinstance(make_estimator(robot.model, robot.foot_frame_ids, compiled=False), BaseEstimator)
    assert isinstance(make_estimator(robot.model, robot.foot_frame_ids, compiled=True), C.CompiledEstimator)
    monkeypatch.setattr(C, "AVAILABLE", False)
    assert isinstance(make_estimator(robot.model, robot.foot_frame_ids), BaseEstimator)
    with pytest.raises(RuntimeError, match="compiled"):
        make_estimator(robot.model, robot.foot_frame_ids, compiled=True)


def test_kinematics_against_pinocchio(robot):
    """The hand-written kinematics equals pinocchio's algorithms at random configurations."""
    cc = C.CompiledEstimator(robot.model, robot.foot_frame_ids)
    rng = np.random.default_rng(1)
    for _ in range(20):
        d = cc._c.check_kinematics(rng.uniform(-2.0, 2.0, robot.n_joints))
        assert max(d.values()) < 1e-14, d


def test_kinematics_other_joint_types():
    """Revolute about any axis and prismatic joints (not in hoap1) against pinocchio."""
    m = pin.Model()
    root = m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3(pin.rpy.rpyToMatrix(0.1, 0.2, 0.3), np.ones(3) * 0.1),
                      "root")
    m.appendBodyToJoint(root, pin.Inertia.Random(), pin.SE3.Identity())
    feet = {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        parent = root
        for k, jm in enumerate([pin.JointModelRevoluteUnaligned(np.array([0.6, 0.0, 0.8])), pin.JointModelPZ(),
                                pin.JointModelRY(), pin.JointModelPX(), pin.JointModelRX(), pin.JointModelPY()]):
            pl = pin.SE3(pin.rpy.rpyToMatrix(0.1 * k, -0.2, 0.05 * sign), np.array([0.02, 0.05 * sign, -0.1]))
            parent = m.addJoint(parent, jm, pl, f"{side}{k}")
            m.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
        feet[side] = m.addFrame(pin.Frame(f"{side}_sole", parent, 0, pin.SE3(np.eye(3), np.array([0.0, 0.0, -0.05])),
                                          pin.FrameType.OP_FRAME))
    cc = C.CompiledEstimator(m, feet)
    rng = np.random.default_rng(2)
    for _ in range(10):
        d = cc._c.check_kinematics(rng.uniform(-1.0, 1.0, m.nv - 6))
        assert max(d.values()) < 1e-13, d
