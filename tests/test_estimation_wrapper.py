"""StateEstimator's compiled path against its Python reference, to the bit.

On the compiled filter ``StateEstimator.__call__`` and ``log`` are one C call each
(``viip.estimation.compiled.CompiledEstimator.bind_wrapper``: the wrench split, the update,
the log row in ``_estimator.cpp``); ``call_reference`` and ``log_reference`` are their Python.
Two estimators on the compiled filter, one on each path, are fed the same measurements of a
short closed-loop stand in MuJoCo (realistic sensors through ``RobotSensors``, the controller
on the compiled path): every tick their split (``_fz``, ``_force``, ``_moment``), estimate,
filter state, handed Measurement and log rows must be equal bit for bit -- on hoap1, whose F/T
frames are its soles' (``_R_fs`` None), and on iCub, whose are turned (``_R_fs`` a rotation by
a rounded pi: the products are inexact, so a reordered or fused sum shows), with dropped IMU
samples and a log that grows (its arrays replaced) many times.
"""

from __future__ import annotations

import numpy as np
import pytest

from viip import load_robot
from viip.estimation import EstimatorParams, Flag
from viip.estimation import compiled as C
from viip.estimation.base_state import StateEstimator
from viip.log import RunLog, schema_fields
from viip.model.posture import standing_posture
from viip.schemes.stand import StandScheme
from viip.sim.harness import MujocoSim
from viip.sim.sensors import RobotSensors, SensorModel
from viip.wbc.controller import Controller

pytestmark = pytest.mark.skipif(not C.AVAILABLE, reason=f"the compiled estimator is not available: {C.status()}")

#: the run log's fields StateEstimator.log writes
LOGGED = ("base_pos_est", "base_quat_est", "base_vel_est", "com_vel_est", "est_cov", "est_cov_rv", "est_flags")
#: the Estimate's arrays
ARRAYS = ("base_pos", "base_quat", "base_rot", "base_linvel", "base_angvel", "com_pos", "com_vel", "cov_diag",
          "contact")
#: dropped IMU samples (ticks from the reset; the calibration ends at ~0.05 s)
FAULTS = [("imu_drop", 120, 3), ("imu_drop", 200, 1)]


def _icub():
    import sys
    from pathlib import Path

    from viip.model.profile import load_with_profile

    for base in [Path(p) for p in sys.path if p]:
        urdf = base / "cmeel.prefix" / "share" / "example-robot-data" / "robots" / "icub_description" / "robots"
        if (urdf / "icub_reduced.urdf").is_file():
            return load_with_profile(urdf / "icub_reduced.urdf", sole_size=(0.12, 0.05))
    pytest.skip("example-robot-data not installed")


def _bits(a) -> bytes:
    return np.ascontiguousarray(a).tobytes()


def _pair(robot):
    params = EstimatorParams.from_sensor_model(SensorModel.realistic(), calib_time=0.05)
    fast, ref = StateEstimator(robot, params), StateEstimator(robot, params)
    assert fast._tick is not None and isinstance(fast.filter, C.CompiledEstimator)
    return fast, ref


def _assert_equal(fast, ref, k):
    assert fast.out is not ref.out
    for name in ("_fz", "_force", "_moment"):
        assert _bits(getattr(fast, name)) == _bits(getattr(ref, name)), (k, name)
    e, r = fast.estimate, ref.estimate
    for name in ARRAYS:
        assert _bits(getattr(e, name)) == _bits(getattr(r, name)), (k, name)
    assert e.flags == r.flags and e.t == r.t and fast.calibrating == ref.calibrating, k
    for name in ("t", "q_joints", "v_joints", "ankle_wrench", "imu_gyro", "imu_acc"):
        assert getattr(fast.out, name) is getattr(ref.out, name), (k, name)  # m's own objects
    for name in ("base_pos", "base_quat", "base_linvel", "base_angvel"):
        assert getattr(fast.out, name) is getattr(e, name), (k, name)        # the estimate's arrays


def _closed_loop(robot, ticks, scheme, gains=None):
    """A stand on ``fast`` (the controller's estimator) for ``ticks`` ticks, ``ref`` fed the
    same measurements on the reference path; both logged into logs that start at 8 rows."""
    fast, ref = _pair(robot)
    sim = MujocoSim(robot, imu=True)
    sim.set_state(standing_posture(robot, scheme.height))
    sens = RobotSensors(SensorModel.realistic(), robot, 0.001, seed=0, faults=FAULTS)
    ctrl = Controller(robot, scheme, dt=0.001, gains=gains, estimator=fast)
    m = sens(sim.measure())
    ctrl.reset(m)
    ref.reset(m)
    _assert_equal(fast, ref, -1)
    logs = [RunLog(schema_fields(estimate=True), capacity_hint=8) for _ in range(2)]
    seen = {"flags": 0, "grown": 0, "rows": 0}
    for k in range(ticks):
        m = sens(sim.measure())
        cmd = ctrl.tick(m)            # fast(m): the compiled path
        assert ref.call_reference(m) is ref.out
        _assert_equal(fast, ref, k)
        if ref._R_fs is not None:  # the reference's split: R w summed over j = 0, 1, 2 (Python floats)
            R, w = ref._R_fs.tolist(), m.ankle_wrench.tolist()
            for c in range(6):
                s, i = divmod(c, 3)
                r = R[s][i]
                assert ref._force[s, i] == r[0] * w[s][0] + r[1] * w[s][1] + r[2] * w[s][2], (k, s, i)
        if k % 25 == 0:
            sf, sr = fast.filter.filter_state(), ref.filter.filter_state()
            assert all(_bits(sf[n]) == _bits(sr[n]) for n in sf), k
        before = logs[0].buf["est_cov"]
        i = logs[0].next()
        assert logs[1].next() == i
        fast.log(logs[0].buf, i)
        ref.log_reference(logs[1].buf, i)
        seen["grown"] += logs[0].buf["est_cov"] is not before
        seen["flags"] |= fast.estimate.flags
        sim.apply(cmd)
        sim.step(0.001)
    a, b = logs[0].arrays(), logs[1].arrays()
    for name in LOGGED:
        assert a[name].dtype == b[name].dtype and _bits(a[name]) == _bits(b[name]), name
    seen["rows"] = len(logs[0])
    return fast, seen


def _check_run(fast, seen, ticks):
    assert not fast.calibrating                          # the filter ran, not only its calibration
    assert seen["flags"] & Flag.IMU_FAULT                # the dropped samples
    assert seen["flags"] & Flag.CONTACT_LEFT and seen["flags"] & Flag.CONTACT_RIGHT
    assert seen["rows"] == ticks and seen["grown"] >= 5  # 8 -> 16 -> ... rows: rebound each time


def test_hoap1_compiled_path_equals_the_reference():
    robot = load_robot("hoap1")
    ticks = 600
    fast, seen = _closed_loop(robot, ticks, StandScheme(height=0.22))
    assert fast._R_fs is None
    _check_run(fast, seen, ticks)


def test_icub_compiled_path_equals_the_reference():
    """iCub's F/T frames are turned in its soles: the split rotates the forces."""
    robot = _icub()
    prof = robot.profile
    ticks = 400
    fast, seen = _closed_loop(robot, ticks, StandScheme(height=prof.standing_height, tasks=prof.task_gains()),
                              gains=prof.joint_gains("contact"))
    assert fast._R_fs is not None and not np.isin(fast._R_fs, (-1.0, 0.0, 1.0)).all()
    _check_run(fast, seen, ticks)


@pytest.fixture(scope="module")
def hoap1_pair():
    """Two estimators reset and ticked on a few measurements of hoap1 standing."""
    robot = load_robot("hoap1")
    fast, ref = _pair(robot)
    sim = MujocoSim(robot, imu=True)
    sim.set_state(standing_posture(robot, 0.22))
    sens = RobotSensors(SensorModel.realistic(), robot, 0.001, seed=1)
    m = sens(sim.measure())
    fast.reset(m)
    ref.reset(m)
    for _ in range(5):
        sim.step(0.001)
        m = sens(sim.measure())
        fast(m)
        ref.call_reference(m)
    return fast, ref, m


def _log(rows=4):
    return RunLog(schema_fields(estimate=True), capacity_hint=rows).buf


def test_a_row_outside_the_log_is_refused(hoap1_pair):
    fast, ref, _ = hoap1_pair
    B = _log(4)
    copies = {n: B[n].copy() for n in LOGGED}
    for i in (4, 5, -5, 10**6):
        with pytest.raises(IndexError, match="i: row"):
            fast.log(B, i)
        with pytest.raises(IndexError):
            ref.log_reference(_log(4), i)
    assert all(_bits(B[n]) == _bits(copies[n]) for n in LOGGED)  # nothing written
    with pytest.raises(TypeError):
        fast.log(B, 1.0)
    Br = _log(4)
    fast.log(B, -1)  # from the end, as numpy indexes
    ref.log_reference(Br, -1)
    assert all(_bits(B[n]) == _bits(Br[n]) for n in LOGGED)


def test_the_log_is_bound_again_when_any_array_is_replaced(hoap1_pair):
    """A growing RunLog replaces all its arrays; a dict where one is replaced is bound again too."""
    fast, ref, _ = hoap1_pair
    B = _log(4)
    fast.log(B, 0)
    for name in LOGGED[:-1]:  # one at a time, each into a longer array: they disagree
        B[name] = np.zeros((6, *B[name].shape[1:]), dtype=B[name].dtype)
        with pytest.raises(ValueError, match="same rows"):
            fast.log(B, 1)
    B["est_flags"] = np.zeros(6, dtype=np.int64)
    fast.log(B, 5)  # all 6 rows long: bound again
    Br = {n: np.zeros_like(B[n]) for n in LOGGED}
    ref.log_reference(Br, 5)
    assert all(_bits(B[n]) == _bits(Br[n]) for n in LOGGED)
    old, B["est_cov"] = B["est_cov"], np.zeros((6, 21))  # one replaced by one of the same shape
    fast.log(B, 2)
    assert _bits(B["est_cov"][2]) == _bits(fast.estimate.cov_diag) and not old[2].any()


@pytest.mark.parametrize("name, bad, match", [
    ("est_cov", None, "has no 'est_cov'"),
    ("est_cov", np.zeros((4, 21), dtype=np.float32), r"B\['est_cov'\]: must be a writable C-contiguous float64"),
    ("est_cov_rv", np.zeros((4, 36)), r"B\['est_cov_rv'\]: .*\(N, 6, 6\)"),
    ("est_flags", np.zeros(4), r"B\['est_flags'\]: .*int64"),
    ("base_pos_est", np.zeros((4, 6))[:, ::2], r"B\['base_pos_est'\]: .*C-contiguous"),
])
def test_a_log_it_cannot_write_is_refused(hoap1_pair, name, bad, match):
    fast, _, _ = hoap1_pair
    B = _log(4)
    if bad is None:
        del B[name]
    else:
        B[name] = bad
    with pytest.raises(ValueError, match=match):
        fast.log(B, 0)
    with pytest.raises(TypeError, match="B: must be a dict"):
        fast.log(list(B.values()), 0)


def test_a_wrench_of_the_wrong_shape_is_refused(hoap1_pair):
    import dataclasses

    fast, _, m = hoap1_pair
    bad = dataclasses.replace(m, t=m.t + 1e-3, ankle_wrench=np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"ankle_wrench: must have shape \(2, 6\)"):
        fast(bad)


def test_out_is_the_estimates_arrays_on_both_filters():
    """``out``'s base arrays are the Estimate's (no copy): both filters rewrite them in place,
    through reset and update, and never rebind them."""
    robot = load_robot("hoap1")
    sim = MujocoSim(robot, imu=True)
    sim.set_state(standing_posture(robot, 0.22))
    sens = RobotSensors(SensorModel.realistic(), robot, 0.001, seed=2)
    params = EstimatorParams(calib_time=0.0)  # the filter from the reset
    for compiled in (False, True):
        est = StateEstimator(robot, params, compiled=compiled)
        e = est.estimate
        ids = {n: id(getattr(e, n)) for n in ARRAYS}
        for _ in range(2):  # reset twice: nothing rebound
            est.reset(sens(sim.measure()))
            for _ in range(12):
                sim.step(0.001)
                est(sens(sim.measure()))
        assert not est.calibrating and est.filter.est is e
        assert {n: id(getattr(e, n)) for n in ARRAYS} == ids
        assert est.out.base_pos is e.base_pos and est.out.base_quat is e.base_quat
        assert est.out.base_linvel is e.base_linvel and est.out.base_angvel is e.base_angvel
        assert np.isfinite(e.base_pos).all() and e.base_pos[2] > 0.1
