"""The foothold at the sole's centre of pressure (viip.estimation.cop, docs/estimation.md
"Foothold at the centre of pressure"): the COP of a wrench, a COP that moves over a flat sole
moves no estimate, and the step in MuJoCo, whose soles turn on their edges, on it."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from viip import load_robot
from viip.estimation import BaseEstimator, EstimatorParams
from viip.estimation.cop import sole_cop
from viip.estimation.lie import so3_exp
from viip.sim.sensors import SensorModel, SensorSuite, SensorTruth

from test_estimation import robot, run  # noqa: F401  (fixtures: the same hoap1 and synthetic run)


def test_cop_is_where_the_force_acts():
    """A ground force f applied at the sole point c (sole frame, z = 0) seen by a sensor
    turned by R_fs and set off by r from the sole origin: the sensor's moment at its origin is
    R_fs^T ((c - r) x f_s); sole_cop gives c back, clamps it into the sole and refuses a
    normal force that does not press."""
    rng = np.random.default_rng(0)
    for _ in range(5):
        R_fs = so3_exp(rng.normal(0, 0.2, 3))
        r = np.array([-0.01, 0.0, 0.04]) + rng.normal(0, 0.005, 3)
        c = np.r_[rng.uniform(-0.04, 0.04), rng.uniform(-0.025, 0.025), 0.0]
        f_s = np.r_[rng.normal(0, 5, 2), rng.uniform(5.0, 80.0)]
        n_s = np.cross(c - r, f_s)
        out = np.zeros(3)
        assert sole_cop(R_fs.T @ f_s, R_fs.T @ n_s, R_fs, r, (0.0475, 0.031), out)
        np.testing.assert_allclose(out, c, atol=1e-12)
    out = np.zeros(3)
    assert sole_cop((0.0, 0.0, 10.0), (1.0, -1.0, 0.0), np.eye(3), np.zeros(3), (0.0475, 0.031), out)
    assert tuple(out) == (0.0475, 0.031, 0.0)  # 0.1 m out: on the sole's corner
    out[:] = 7.0
    assert not sole_cop((1.0, 0.0, 0.0), (0.0, 0.1, 0.0), np.eye(3), np.zeros(3), None, out)
    assert (out == 7.0).all()


def _stand(robot, run, params, cop=None, seed=4):
    """The synthetic run's stand and sway (1.5 s), realistic sensors; ``cop(i)`` (2, 2): where
    on each sole the ground force acts (the ankle moments that puts it there). Returns the
    base positions and velocities estimated."""
    m = SensorModel.realistic()
    suite = SensorSuite(m, robot, run.dt, seed)
    est = BaseEstimator(robot.model, robot.foot_frame_ids, pin.SE3.Identity(), params,
                        sole_half_extents=robot.sole_half_extents)
    tr = SensorTruth.zeros(robot.n_joints)
    pos, vel = [], []
    for i in range(1500):
        tr.gyro[:], tr.acc[:] = run.gyro[i], run.acc[i]
        tr.q[:], tr.v[:] = run.q_joints[i], run.v_joints[i]
        tr.wrench[:] = 0.0
        tr.wrench[:, 2] = run.fz[i]
        if cop is not None:  # n_x = c_y f_z, n_y = -c_x f_z (the F/T at the sole frame)
            c = cop(i)
            tr.wrench[:, 3] = c[:, 1] * run.fz[i]
            tr.wrench[:, 4] = -c[:, 0] * run.fz[i]
        r = suite.sample(tr)
        if i == 0:
            est.reset(r.q, r.acc, r.gyro, run.t[0], base_pos_guess=run.base_pos[0])
        else:
            est.update(run.t[i], r.q, r.v, r.gyro, r.acc, (True, True), r.wrench[:, 2], r.wrench[:, 0:3],
                       r.wrench[:, 3:6])
        pos.append(est.est.base_pos.copy())
        vel.append(est.est.base_linvel.copy())
    return np.array(pos), np.array(vel)


def test_a_cop_moving_over_a_flat_sole_moves_no_estimate(robot, run):
    """The soles stay flat on the floor while their centres of pressure jump by up to 60 mm
    every 0.1 s (a sole loaded on its heel, its toes, its edges): each jump is a new foothold
    point, moved by the jump and measured there through the kinematics, so the estimate does
    not follow it. Against the sole-centre foothold on the same readings: 0.07 mm and
    0.16 mm/s apart at most (measured; the encoders' noise mapped to another point is the only
    change), tolerances 0.2 mm and 0.5 mm/s. Without the relabelling the filter reads the
    jumps as the base moving: 100 mm and 0.44 m/s apart."""
    rng = np.random.default_rng(2)
    table = np.column_stack([rng.uniform(-0.03, 0.03, (15, 2)), rng.uniform(-0.02, 0.02, (15, 2))]).reshape(15, 2, 2)
    m = SensorModel.realistic()
    on = EstimatorParams.from_sensor_model(m, foothold_cop=True)
    off = EstimatorParams.from_sensor_model(m, foothold_cop=False)
    p1, v1 = _stand(robot, run, on, cop=lambda i: table[i // 100])
    p0, v0 = _stand(robot, run, off, cop=lambda i: table[i // 100])
    assert np.abs(p1 - p0).max() < 2e-4
    assert np.abs(v1 - v0).max() < 5e-4
    p2, v2 = _stand(robot, run, off)  # without moments at all: the old filter, exactly
    np.testing.assert_array_equal(p0, p2)


def test_step_on_the_footholds_at_the_centre_of_pressure(tmp_path, monkeypatch):
    """MuJoCo, the 0.02 m step, seed 0, realistic sensors, the creep on: at the kick's end the
    kicking sole peels off over its outer edge (its centre rises 1 mm while it still carries
    10-18 N). On its centre the filter reads that as the base moving down: the vertical
    velocity error reaches 2.8 mm/s in the 80 ms around the lift-off (measured), the base
    velocity RMS is 1.29 mm/s and the NEES is inside its bounds on 85 % of the ticks. On the
    centre of pressure: 1.2 mm/s, 1.07 mm/s and 91 % (tolerances: < 2, < 1.2 mm/s, > 88 %)."""
    import json

    from viip.analysis.step import step_events
    from viip.estimation.params import FOOTHOLD_CREEP_MUJOCO
    from viip.sim.scenarios import run_step

    base = EstimatorParams.from_sensor_model.__func__
    monkeypatch.setattr(EstimatorParams, "from_sensor_model", classmethod(
        lambda cls, model, **kw: base(cls, model, **{"foothold_creep": FOOTHOLD_CREEP_MUJOCO, "foothold_cop": True,
                                                      **kw})))
    r = run_step(load_robot("hoap1"), tmp_path / "step", estimator="ekf", seed=0, plots=False, progress=False)
    e = r.metrics["estimate"]
    assert r.metrics["verdict"] == "pass"
    assert e["base_vel_err_rms"]["contact"] < 1.2e-3
    assert e["nees_inside_95"] > 0.88
    log = dict(np.load(tmp_path / "step" / "log.npz"))
    i = step_events(log, json.loads((tmp_path / "step" / "config.json").read_text())).liftoff
    err = log["base_vel_est"][i - 60:i + 20, 2] - log["base_vel"][i - 60:i + 20, 2]
    assert np.abs(err).max() < 2e-3
