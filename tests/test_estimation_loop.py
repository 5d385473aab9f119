"""The controller on the base estimator in MuJoCo: the harness's IMU, the robot's sensors
(``RobotSensors``), ``Controller(..., estimator=StateEstimator)``, its start-up hold, and the
motions' verdicts with realistic sensors (docs/estimation.md, "Closed loop")."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from viip import load_robot
from viip.estimation import Flag
from viip.estimation.base_state import StateEstimator
from viip.log import load_log
from viip.model.posture import standing_posture
from viip.schemes.stand import StandScheme
from viip.sim.harness import MujocoSim
from viip.sim.scenarios import run_jump, run_stand
from viip.sim.sensors import RobotSensors, SensorModel
from viip.wbc.controller import Controller


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


@pytest.mark.parametrize("compiled", [False, None], ids=["python harness", "compiled where built"])
def test_imu_of_the_harness_at_rest_and_in_free_fall(robot, compiled):
    """The IMU sample is the mean specific force over the period: +g along the base's
    vertical standing still, zero in free fall; the gyro the base's angular velocity."""
    sim = MujocoSim(robot, imu=True, compiled=compiled)
    sim.set_state(standing_posture(robot, 0.22))
    m = sim.measure()
    R = sim.data.xmat[sim.base_body].reshape(3, 3)
    assert np.allclose(m.imu_acc, R.T @ [0.0, 0.0, 9.81], atol=1e-9)
    assert np.allclose(m.imu_gyro, 0.0)
    sim.set_floor(-10.0)        # nothing under the feet: the robot falls freely
    sim.data.ctrl[:] = 0.0
    sim.model.actuator_biasprm[:, 1:3] = 0.0
    for _ in range(20):
        sim.step(0.001)
    m = sim.measure()
    assert np.abs(m.imu_acc).max() < 1e-6
    w_base = sim.data.qvel[3:6]  # MuJoCo free joint: base frame
    assert np.allclose(m.imu_gyro, w_base, atol=1e-3)
    assert MujocoSim(robot).measure().imu_acc is None   # without imu=True: no IMU fields


def test_robot_sensors_give_no_base_state(robot):
    sim = MujocoSim(robot, imu=True)
    sim.set_state(standing_posture(robot, 0.22))
    sens = RobotSensors(SensorModel.realistic(), robot, 0.001, seed=3)
    m = sens(sim.measure())
    assert m.base_pos is None and m.base_quat is None and m.base_linvel is None and m.base_angvel is None
    assert m.imu_acc.shape == (3,) and abs(np.linalg.norm(m.imu_acc) - 9.81) < 0.5
    with pytest.raises(ValueError, match="imu=True"):
        sens(MujocoSim(robot).measure())
    with pytest.raises(ValueError, match="imu=True"):
        sens.sense(MujocoSim(robot))


@pytest.mark.parametrize("faults", [(), (("imu_drop", 40, 5, None), ("ft_spike", 90, 2, np.full((2, 6), 3.0)))],
                         ids=["no faults", "faults"])
@pytest.mark.parametrize("compiled", [True, False], ids=["compiled harness", "python harness"])
def test_robot_sensors_sense_is_their_call_on_the_measurement(robot, compiled, faults):
    """RobotSensors.sense(sim) (on the compiled harness: the truth written straight into the
    sensor models by Harness.measure_truth) gives the numbers of RobotSensors(sim.measure()),
    to the bit, tick by tick, also through faults; and the readings' arrays are the suite's
    own, not the simulator's."""
    from viip.sim.harness import COMPILED
    if compiled and not COMPILED:
        pytest.skip("the compiled harness is not built")
    sim = MujocoSim(robot, imu=True, compiled=compiled)
    sim.set_state(standing_posture(robot, 0.22))
    model = SensorModel.realistic()
    fused, ref = (RobotSensors(model, robot, 0.001, seed=5, faults=faults) for _ in range(2))
    rng = np.random.default_rng(1)
    fields = ("q_joints", "v_joints", "ankle_wrench", "imu_gyro", "imu_acc")
    for k in range(150):
        a = fused.sense(sim)
        b = ref(sim.measure())
        assert a.t == b.t and type(a.t) is float, k
        for f in fields:
            x, y = getattr(a, f), getattr(b, f)
            assert (x is None) == (y is None) and (x is None or np.array_equal(x, y)), (k, f)
            assert x is None or not np.shares_memory(x, sim.data.qpos), (k, f)
        assert (a.imu_gyro is None) == (faults != () and 40 <= k < 45), k
        assert a.base_pos is None and a.base_linvel is None and a.base_quat is None and a.base_angvel is None
        sim.data.ctrl[:] = rng.normal(0.0, 0.5, sim.data.ctrl.shape)  # the robot moves: the numbers change
        sim.step(0.001)
    assert fused.suite.rng.bit_generator.state == ref.suite.rng.bit_generator.state


def _controller(robot, sensor_model, seed=0, scheme=None, **params):
    from viip.estimation import EstimatorParams

    sim = MujocoSim(robot, imu=True)
    sim.set_state(standing_posture(robot, 0.22))
    sens = RobotSensors(sensor_model, robot, 0.001, seed)
    est = StateEstimator(robot, EstimatorParams.from_sensor_model(sensor_model, **params))
    ctrl = Controller(robot, scheme or StandScheme(height=0.22), dt=0.001, estimator=est)
    return sim, sens, est, ctrl


def test_calibration_hold_then_scheme(robot):
    """While the estimator calibrates the controller holds the joints where reset found
    them with a constant feed-forward (finite); the scheme starts when it ends (0.5 s of
    still samples, the debounce's 3 ticks before)."""
    sim, sens, est, ctrl = _controller(robot, SensorModel.realistic())
    ctrl.reset(sens(sim.measure()))
    theta0 = ctrl.theta_ref.copy()
    assert ctrl.calibrating
    taus, n = [], 0
    while True:
        cmd = ctrl.tick(sens(sim.measure()))
        n += 1
        if not ctrl.calibrating:   # the calibration ended in this tick: the scheme's first
            break
        assert np.array_equal(cmd.theta_ref, theta0) and not cmd.theta_dot_ref.any()
        taus.append(cmd.tau_ff.copy())
        sim.apply(cmd)
        sim.step(0.001)
        assert n < 1600
    assert 500 <= n <= 520                  # calib_time 0.5 s (+ the contact debounce)
    assert np.isfinite(taus).all() and np.ptp(np.array(taus), axis=0).max() == 0.0
    assert np.abs(taus[0]).max() > 0.1      # the weight is fed forward, not left to the PD
    assert not np.array_equal(cmd.theta_ref, theta0) and np.isfinite(cmd.theta_ref).all()


def test_level_start_resolves_the_accelerometer_offset(robot):
    """Bug kept as a test: with the tilt taken from gravity, a 20 mg accelerometer offset
    read as a 20 mrad tilt (the two cannot be told apart standing still), which pushed the
    jump sideways at lift-off and made the step lift its support foot. Standing flat on a
    level floor, the soles give the tilt (encoders) and the whole offset is calibrated."""
    model = dataclasses.replace(SensorModel.ideal(), acc_bias_bound=0.2)   # up to 20 mg per axis
    for level, bound in ((True, 1e-3), (False, None)):
        sim, sens, est, ctrl = _controller(robot, model, seed=1, level_start=level)
        ctrl.reset(sens(sim.measure()))
        while ctrl.calibrating:
            sim.apply(ctrl.tick(sens(sim.measure())))
            sim.step(0.001)
        ctrl.tick(sens(sim.measure()))
        R_est = est.estimate.base_rot
        R_true = sim.data.xmat[sim.base_body].reshape(3, 3)
        tilt = math.acos(min(1.0, float(R_est[:, 2] @ R_true[:, 2])))
        offset = sens.suite.acc_bias0
        if level:
            assert tilt < bound
            ba = est.filter.filter_state()["ba"] if hasattr(est.filter, "filter_state") else est.filter.ekf.s.ba
            assert np.allclose(ba, offset, atol=0.01)
        else:   # the horizontal offset is read as a tilt: offset / g
            assert tilt == pytest.approx(np.linalg.norm(offset[:2]) / 9.81, rel=0.2)


@pytest.mark.closed_loop
def test_stand_on_the_estimator(robot, tmp_path):
    """3 s stand, realistic sensors: base velocity RMS <= 1 cm/s, base height drift <= 2 mm
    (issue targets), the stand's verdict; the log holds the estimate beside the truth and
    starts where the scheme starts, after the calibration."""
    res = run_stand(robot, tmp_path / "stand", estimator="ekf", seed=0, plots=True, progress=False)
    assert res.status == "ok" and res.metrics["verdict"] == "pass", res.metrics.get("targets")
    e = res.metrics["estimate"]
    assert e["finite"] and e["base_vel_err_rms"]["contact"] <= 0.01 and abs(e["height_drift_m"]) <= 2e-3
    log = load_log(tmp_path / "stand")
    assert log["t"][0] == pytest.approx(0.0) and log.config["calibration_s"] == pytest.approx(0.5, abs=0.01)
    # the real-time factor counts every second simulated in its wall time: the hold's too (MuJoCo's clock)
    simulated = res.metrics["realtime_factor"] * res.metrics["wall_time_s"]
    assert simulated == pytest.approx(log.config["sim_time_s"], abs=2e-3), (simulated, log.config["sim_time_s"])
    for name in ("base_pos_est", "base_quat_est", "base_vel_est", "base_vel", "com_vel_est", "est_cov", "est_cov_rv"):
        assert np.isfinite(log[name]).all(), name
    assert (tmp_path / "stand" / "estimate.png").stat().st_size > 20_000


@pytest.mark.closed_loop
@pytest.mark.parametrize("offset", [0.0, 0.02])
def test_jump_on_the_estimator(robot, tmp_path, offset):
    """The paper's jump, realistic sensors, seed 0, on a level and an unseen +20 mm floor:
    the jump's verdict; base velocity RMS <= 1 cm/s in contact and <= 2 cm/s over the 50 ms
    after touchdown (issue targets)."""
    res = run_jump(robot, tmp_path, estimator="ekf", seed=0, ground_offset=offset, plots=False, progress=False)
    assert res.status == "ok" and res.metrics["verdict"] == "pass", res.metrics.get("targets")
    e = res.metrics["estimate"]["base_vel_err_rms"]
    assert e["contact"] <= 0.01 and e["landing"] <= 0.02 and e["flight"] <= 0.02


@pytest.mark.closed_loop
def test_jump_absorbs_sensor_faults(robot, tmp_path):
    """Faults at the worst moments (ticks from the start of the calibration, ~503 ticks
    before t = 0): IMU samples dropped (5 ticks) and NaN (3 ticks) in the lift-off, a 100 N
    spike on one F/T sensor in the rising flight (2 ticks), and an accelerometer of 2.5 g
    range that the 3.7 g landing saturates. The estimator flags them and stays finite; the
    jump still meets its verdict. Saturated, the velocity is off by up to 0.3 m/s for ~60 ms
    of the landing (the specific force is clipped by a g); it is back within 1 cm/s 0.4 s
    after the touchdown."""
    faults = [("imu_drop", 1240, 5), ("imu_nan", 1255, 3),
              ("ft_spike", 1300, 2, np.array([[0, 0, 100.0, 0, 0, 0], [0] * 6]))]
    model = dataclasses.replace(SensorModel.realistic(), acc_range=2.5 * 9.81)
    res = run_jump(robot, tmp_path, estimator="ekf", sensor_model=model, seed=2, sensor_faults=faults, plots=False,
                   progress=False)
    assert res.status == "ok" and res.metrics["verdict"] == "pass", (res.reason, res.metrics.get("targets"))
    e = res.metrics["estimate"]
    assert e["finite"]
    assert e["flags_seen"] & Flag.IMU_FAULT and e["flags_seen"] & Flag.ACC_SATURATED
    assert e["flags_seen"] & Flag.CONTACT_GLITCH     # the spike, ignored
    log = load_log(tmp_path)
    err = np.linalg.norm(np.asarray(log["base_vel_est"]) - np.asarray(log["base_vel"]), axis=1)
    t = np.asarray(log["t"])
    after = t > res.scheme.events["landing"] + 0.4
    assert err.max() < 0.5 and err[after].max() < 0.01
