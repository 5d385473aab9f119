"""The footholds' creep (viip.estimation.creep, docs/estimation.md "Foothold creep"): the
velocity against the tangential load, the rotation term the filter neglects, the offsets'
calibration, the foothold's motion in the filter, nothing without the forces, and the step in
MuJoCo on it."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from viip import load_robot
from viip.estimation import BaseEstimator, EstimatorParams
from viip.estimation.creep import calibrated_offset, creep_variance, creep_velocity
from viip.estimation.lie import so3_exp
from viip.estimation.params import FOOTHOLD_CREEP_MUJOCO
from viip.sim.sensors import SensorModel, SensorSuite, SensorTruth

from test_estimation import robot, run  # noqa: F401  (fixtures: the same hoap1 and synthetic run)

C = FOOTHOLD_CREEP_MUJOCO


def test_creep_velocity_is_the_horizontal_load_through_the_compliance():
    """u = -c (I - e_z e_z^T) R R_s (f - f_0), for any rotations."""
    rng = np.random.default_rng(0)
    Ph = np.diag([1.0, 1.0, 0.0])
    for _ in range(5):
        R, Rs = so3_exp(rng.normal(0, 0.3, 3)), so3_exp(rng.normal(0, 0.3, 3))
        f, f0 = rng.normal(0, 5, 3), np.r_[rng.normal(0, 1, 2), 0.0]
        out = np.zeros(3)
        speed = creep_velocity(R, Rs, f, f0, C, out)
        np.testing.assert_allclose(out, -C * Ph @ R @ Rs @ (f - f0), rtol=1e-12, atol=1e-18)
        assert speed == pytest.approx(np.linalg.norm(out), rel=1e-12)
    out = np.zeros(3)
    creep_velocity(np.eye(3), np.eye(3), (0.0, 5.0, 60.0), np.zeros(3), C, out)
    assert out == pytest.approx((0.0, -5.0 * C, 0.0))  # against the load; the normal load does not creep


def test_the_neglected_rotation_term_is_below_the_filters_resolution():
    """The filter moves the foothold by u(R_hat) dt and leaves the creep out of Phi: the
    missing column d(u dt)/d xi_R (central differences; a tilt turns the normal load into a
    tangential one) is bounded by c |f| dt. Under 63 N (the robot's weight on one sole and
    20 N of shear) a 1 mrad tilt error moves the creep by c |f| 1e-3 = 0.03 mm/s, over ten
    times below the filter's velocity standard deviation (0.5 mm/s)."""
    rng = np.random.default_rng(1)
    dt, f = 1e-3, np.array([12.0, -16.0, 60.0])
    R, Rs = so3_exp(rng.normal(0, 0.2, 3)), so3_exp(rng.normal(0, 0.05, 3))
    J = np.zeros((3, 3))
    eps = 1e-6
    for i in range(3):
        a, b = np.zeros(3), np.zeros(3)
        creep_velocity(so3_exp(eps * np.eye(3)[i]) @ R, Rs, f, np.zeros(3), C, a)
        creep_velocity(so3_exp(-eps * np.eye(3)[i]) @ R, Rs, f, np.zeros(3), C, b)
        J[:, i] = (a - b) * dt / (2 * eps)
    assert np.linalg.norm(J, 2) <= C * np.linalg.norm(f) * dt * (1 + 1e-6)
    assert C * np.linalg.norm(f) * 1e-3 < 0.1 * 0.5e-3


def test_creep_variance_and_offset():
    assert creep_variance(2e-3, C, 0.2, 0.3, 0.5, 1e-3) == pytest.approx((0.2 * 2e-3) ** 2 * 0.3 + (C * 0.5) ** 2 * 1e-3)
    out = np.ones(3)
    calibrated_offset(np.array([10.0, -20.0, 3000.0]), 10, out)
    assert tuple(out) == (1.0, -2.0, 0.0)
    calibrated_offset(np.zeros(3), 0, out)
    assert tuple(out) == (0.0, 0.0, 0.0)


def _stand(robot, run, params, load=None, forces=True, seed=4):
    """The synthetic run's stand and sway (1.5 s) with realistic sensors; ``load(i)`` (2, 3)
    true ankle forces added. Returns the estimator and the per-tick creep velocities."""
    m = SensorModel.realistic()
    suite = SensorSuite(m, robot, run.dt, seed)
    est = BaseEstimator(robot.model, robot.foot_frame_ids, pin.SE3.Identity(), params)
    tr = SensorTruth.zeros(robot.n_joints)
    creep, pos = [], []
    for i in range(1500):
        tr.gyro[:], tr.acc[:] = run.gyro[i], run.acc[i]
        tr.q[:], tr.v[:] = run.q_joints[i], run.v_joints[i]
        tr.wrench[:] = 0.0
        tr.wrench[:, 2] = run.fz[i]
        if load is not None:
            tr.wrench[:, 0:3] += load(i)
        r = suite.sample(tr)
        if i == 0:
            est.reset(r.q, r.acc, r.gyro, run.t[0], base_pos_guess=run.base_pos[0])
        else:
            est.update(run.t[i], r.q, r.v, r.gyro, r.acc, (True, True), r.wrench[:, 2],
                       r.wrench[:, 0:3] if forces else None)
        creep.append(est.creep_v.copy())
        pos.append(est.est.base_pos.copy())
    return est, suite, np.array(creep), np.array(pos)


def test_offsets_calibrated_and_the_foothold_creeps(robot, run):
    """Standing still the tangential forces are the F/T offsets (1 % of full scale: up to
    1 N), which the calibration takes out (to the noise: 0.5 N / sqrt(500)); then a 4 N
    lateral load on the left sole makes it creep at -c 4 N (1.9 mm/s) in y, the right not."""
    par = EstimatorParams.from_sensor_model(SensorModel.realistic(), foothold_creep=C)

    def load(i):
        return np.array([[0.0, 4.0, 0.0], [0.0, 0.0, 0.0]]) if i >= 700 else np.zeros((2, 3))

    est, suite, creep, _ = _stand(robot, run, par, load)
    np.testing.assert_allclose(est.ft_offset[:, 0:2], suite.ft_offset[:, 0:2], atol=0.1)
    assert (est.ft_offset[:, 2] == 0.0).all()
    late = creep[800:]
    assert late[:, 0, 1].mean() == pytest.approx(-4.0 * C, abs=0.1 * C * 4.0)
    assert abs(late[:, 1, 1].mean()) < 0.1 * C * 4.0
    assert (creep[:, :, 2] == 0.0).all()


def test_no_forces_or_no_compliance_is_the_filter_without_creep(robot, run):
    """Without the forces, or with foothold_creep = 0, the estimate is the old one exactly."""
    m = SensorModel.realistic()
    on = EstimatorParams.from_sensor_model(m, foothold_creep=C)
    off = EstimatorParams.from_sensor_model(m, foothold_creep=0.0)
    _, _, c1, p1 = _stand(robot, run, on, forces=False)
    _, _, c2, p2 = _stand(robot, run, off, forces=True)
    assert (c1 == 0).all() and (c2 == 0).all()
    np.testing.assert_array_equal(p1, p2)


def test_step_on_the_creeping_foothold(tmp_path, monkeypatch):
    """MuJoCo, the 0.02 m step, seed 0, realistic sensors: with the creep the support sole's
    sideways slide (0.47 mm/s/N under ~5 N in single support) is in the model. On the sole
    centres (foothold_cop off: the creep alone), without it: base velocity RMS 2.0 mm/s, NEES
    inside 64 % of the ticks; with it 1.3 mm/s and 85 % (tolerances: < 1.6 mm/s, > 75 %)."""
    from viip.sim.scenarios import run_step

    base = EstimatorParams.from_sensor_model.__func__
    monkeypatch.setattr(EstimatorParams, "from_sensor_model", classmethod(
        lambda cls, model, **kw: base(cls, model, **{"foothold_creep": C, "foothold_cop": False, **kw})))
    r = run_step(load_robot("hoap1"), tmp_path / "step", estimator="ekf", seed=0, plots=False, progress=False)
    e = r.metrics["estimate"]
    assert e["base_vel_err_rms"]["contact"] < 1.6e-3
    assert e["nees_inside_95"] > 0.75
