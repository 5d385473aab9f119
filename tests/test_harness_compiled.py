"""The compiled harness (viip.sim._harness) computes what the Python harness computes.

Two simulators of the same robot, one on each path (``MujocoSim(compiled=True / False)``),
each driven by its own controller through the default jump (stand, stoop, lift-off,
flight, landing): every measurement, every actuator input and gain, every physics state
after a period, and the whole run log written by the runner (the controller's side and
the truth) must agree to 1e-12 (floats; they agree to the bit today), flags and counts
exactly; the same with the IMU averaged over the substeps. The ways a run ends in the
compiled period (a non-finite state, a geom on the floor) give the Python loop's status
and reason, and a log that grows is bound again.
"""

import math

import numpy as np
import pytest

from viip.interface import Command
from viip.log import RunLog, schema_fields
from viip.model.loading import load_robot
from viip.model.posture import standing_posture
from viip.schemes.jump import JumpScheme
from viip.sim import harness
from viip.sim.harness import MujocoSim
from viip.sim.runner import run
from viip.wbc.controller import Controller

pytestmark = pytest.mark.skipif(not harness.COMPILED, reason=f"compiled harness: {harness.compiled_status()}")

ATOL = 1e-12
JUMP_S = 1.3
FIELDS = ("t", "q_joints", "v_joints", "base_pos", "base_quat", "base_linvel", "base_angvel", "ankle_wrench",
          "imu_gyro", "imu_acc")


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


def _loop(robot, compiled, imu=False):
    sim = MujocoSim(robot, imu=imu, compiled=compiled)
    assert (sim.twin is not None) == compiled
    sim.set_state(standing_posture(robot, 0.22))
    ctrl = Controller(robot, JumpScheme(), dt=0.001)
    return ctrl, sim


def _same(a, b, where):
    if a is None or b is None:
        assert a is None and b is None, where
        return
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype, where
    if a.dtype.kind in "biU":
        assert np.array_equal(a, b), where
    else:
        np.testing.assert_allclose(a, b, rtol=0, atol=ATOL, err_msg=where)


@pytest.mark.parametrize("imu", [False, True], ids=["truth", "imu"])
def test_measure_apply_step_match_the_python_harness(robot, imu):
    (cc, sc), (cp, sp) = _loop(robot, True, imu), _loop(robot, False, imu)
    for ctrl, sim in ((cc, sc), (cp, sp)):
        ctrl.reset(sim.measure())
    phases = set()
    for k in range(int(round(JUMP_S / cc.dt))):
        mc, mp = sc.measure(), sp.measure()
        for f in FIELDS:
            _same(getattr(mc, f), getattr(mp, f), f"tick {k}: {f}")
        assert type(mc.t) is float
        a = {s: getattr(mc, s) for s in FIELDS[1:8]}
        assert not any(np.shares_memory(x, sc.data.qpos) or np.shares_memory(x, sc.data.sensordata)
                       for x in a.values())
        sc.apply(cc.tick(mc))
        sp.apply(cp.tick(mp))
        _same(sc.data.ctrl, sp.data.ctrl, f"tick {k}: ctrl")
        _same(sc.model.actuator_biasprm, sp.model.actuator_biasprm, f"tick {k}: gains")
        sc.step(cc.dt)
        sp.step(cp.dt)
        for f in ("qpos", "qvel", "xfrc_applied"):
            _same(getattr(sc.data, f), getattr(sp.data, f), f"tick {k}: {f}")
        phases.add(cc.scheme.phase_names[cc.scheme.phase])
    assert {"stoop", "liftoff", "aerial", "landing"} <= phases


def test_gains_written_only_when_they_change(robot):
    sim = MujocoSim(robot, compiled=True)
    n = robot.n_joints
    cmd = Command(np.zeros(n), np.zeros(n), np.zeros(n), np.full(n, 30.0), np.full(n, 0.5))
    sim.apply(cmd)
    bias = sim.model.actuator_biasprm
    assert np.array_equal(bias[sim.act, 1], -cmd.kp) and np.array_equal(bias[sim.act, 2], -cmd.kd)
    bias[sim.act, 1] = 0.0
    sim.apply(cmd)
    assert np.array_equal(bias[sim.act, 1], np.zeros(n)), "same gains: no rewrite"
    cmd.kd[2] = 0.7
    sim.apply(cmd)
    assert np.array_equal(bias[sim.act, 1], -cmd.kp) and bias[sim.act[2], 2] == -0.7


def _run_log(robot, compiled, tmp_path, duration=JUMP_S, setup=None):
    ctrl, sim = _loop(robot, compiled)
    if setup is not None:
        setup(sim)
    res = run(ctrl, sim, duration, tmp_path / ("c" if compiled else "p"), {"motion": "jump"}, progress=False)
    with np.load(res.out_dir / "log.npz") as z:
        return res, {k: z[k] for k in z.files}


def test_the_run_log_matches_the_python_harness(robot, tmp_path):
    rc, lc = _run_log(robot, True, tmp_path)
    rp, lp = _run_log(robot, False, tmp_path)
    assert (rc.status, rc.reason) == (rp.status, rp.reason) == ("ok", f"completed {JUMP_S:g} s")
    assert set(lc) == set(lp)
    for k in lp:
        _same(lc[k], lp[k], f"log {k}")
    assert lc["contact"].any() and not lc["contact"].all() and np.isnan(lc["zmp_ref"][:, 0]).any()


@pytest.mark.parametrize("how", ["torso_down", "tilted"])
def test_a_run_ends_the_same_way(robot, tmp_path, how):
    """A geom other than the soles on the floor, or the torso tilted past the fall tilt."""
    def setup(sim):
        q = standing_posture(robot, 0.22)
        if how == "torso_down":
            q[2] = 0.05
        else:  # 60 degrees about x, high above the floor
            q[2] = 1.0
            q[3:7] = (math.sin(math.pi / 6), 0.0, 0.0, math.cos(math.pi / 6))
        sim.set_state(q)

    rc, lc = _run_log(robot, True, tmp_path, 0.01, setup)
    rp, lp = _run_log(robot, False, tmp_path, 0.01, setup)
    assert (rc.status, rc.reason) == (rp.status, rp.reason)
    assert rc.status == "fell" and ("touched the floor" if how == "torso_down" else "torso tilt 60 deg") in rc.reason
    assert len(lc["t"]) == len(lp["t"]) == 1
    for k in lp:
        _same(lc[k], lp[k], f"log {k}")


def _bound(robot, capacity):
    ctrl, sim = _loop(robot, True)
    ctrl.reset(sim.measure())
    log = RunLog(schema_fields(nq=robot.nq, nu=robot.n_joints, n_residual=len(ctrl.stack.block_names)),
                 capacity_hint=capacity)
    buffers = {"zmp": ctrl.state.zmp, "zmp_ref": ctrl.plan.zmp_ref, "com_ref": ctrl.plan.com_ref}
    sim.twin.bind_command(ctrl.command)
    assert sim.twin.bind_log(log.buf, buffers, 1.0) == capacity
    return ctrl, sim, log, buffers


def test_a_state_that_is_not_finite_ends_the_period(robot):
    """The row is written, then the check stops the run before the physics step (code 1)."""
    ctrl, sim, log, _ = _bound(robot, 4)
    ctrl.tick(sim.measure())
    assert sim.twin.apply_checked()
    sim.data.qvel[7] = math.nan
    t0 = sim.time
    i = log.next()
    assert sim.twin.record_step(i, 0.0, ctrl.plan.phase, ctrl.plan.fz_ref, False, ctrl.residual_array, 2) == 1
    assert sim.time == t0 and log.buf["t"][i] == 0.0 and np.isfinite(log.buf["com"][i]).all()
    ctrl.theta_ref[0] = math.inf
    assert not sim.twin.apply_checked()


def test_period_applies_records_and_steps_only_a_finite_command(robot):
    """Harness.period is apply_checked then record_step: 4, and nothing applied, written or
    stepped, when the command is not finite; else record_step's code and the same row."""
    ctrl, sim, log, _ = _bound(robot, 4)
    ctrl.tick(sim.measure())
    ctrl_before, t0 = sim.data.ctrl.copy(), sim.time
    ctrl.tau_ff[3] = math.nan
    i = log.next()
    assert sim.twin.period(i, 0.0, ctrl.plan.phase, ctrl.plan.fz_ref, False, ctrl.residual_array, 2) == 4
    assert sim.time == t0 and np.isnan(log.buf["com"][i]).all()
    np.testing.assert_array_equal(sim.data.ctrl, ctrl_before)
    ctrl.tau_ff[3] = 0.0
    assert sim.twin.period(i, 0.0, ctrl.plan.phase, ctrl.plan.fz_ref, False, ctrl.residual_array, 2) == 0
    assert sim.time == pytest.approx(t0 + 2 * sim.model.opt.timestep) and np.isfinite(log.buf["com"][i]).all()
    assert sim.twin.clock() == sim.time


def test_a_command_that_is_not_finite_ends_the_run_the_same_way(robot, tmp_path, monkeypatch):
    """The runner's own check of the command (a controller that hands back a non-finite one):
    "diverged" at the same tick on both harness paths, that tick not logged."""
    tick = Controller.tick

    def bad_at_tick_5(self, m):
        cmd = tick(self, m)
        if self.tick_count == 5:
            cmd.theta_ref[2] = math.inf
        return cmd

    monkeypatch.setattr(Controller, "tick", bad_at_tick_5)
    rc, lc = _run_log(robot, True, tmp_path, 0.05)
    rp, lp = _run_log(robot, False, tmp_path, 0.05)
    assert (rc.status, rc.reason) == (rp.status, rp.reason) == ("diverged", "non-finite joint command at t = 0.0040 s")
    assert len(lc["t"]) == len(lp["t"]) == 4
    for k in lp:
        _same(lc[k], lp[k], f"log {k}")


def test_a_log_that_grows_is_bound_again(robot):
    ctrl, sim, log, buffers = _bound(robot, 2)
    tw = sim.twin
    for k in range(5):
        ctrl.tick(sim.measure())
        assert tw.apply_checked()
        i = log.next()
        args = (i, 0.001 * k, ctrl.plan.phase, ctrl.plan.fz_ref, False, ctrl.residual_array, 2)
        code = tw.record_step(*args)
        if i >= 2 and i == tw.capacity:
            assert code == -1  # past the bound arrays: nothing written
        if code == -1:
            tw.bind_log(log.buf, buffers, 1.0)
            code = tw.record_step(*args)
        assert code == 0
    assert len(log) == 5 and tw.capacity == 8
    np.testing.assert_array_equal(log.buf["t"][:5], 0.001 * np.arange(5))
    assert np.isfinite(log.buf["com"][:5]).all() and np.isnan(log.buf["com"][5:]).all()


def test_bad_buffers_are_refused(robot):
    sim = MujocoSim(robot, compiled=True)
    log = RunLog(schema_fields(nq=robot.nq, nu=robot.n_joints), capacity_hint=3)
    ok = {"zmp": np.zeros(2), "zmp_ref": np.zeros(2), "com_ref": np.zeros(3)}
    with pytest.raises(ValueError, match="zmp_ref"):
        sim.twin.bind_log(log.buf, dict(ok, zmp_ref=np.zeros(3)), 1.0)
    del log.buf["grf"]
    with pytest.raises(ValueError, match="'grf' missing"):
        sim.twin.bind_log(log.buf, ok, 1.0)
    with pytest.raises(RuntimeError, match="bind_command first"):
        sim.twin.apply_checked()
    with pytest.raises(ValueError, match="nstep"):
        sim.twin.step(0)


def test_measure_call_is_the_harness_own_only_where_measure_is_mujocosims(robot, monkeypatch):
    """The runner's ideal truth reads ``measure_call()``: the compiled ``measure`` itself, but
    a subclass's or a patched ``measure`` where one replaced MujocoSim's (fault injection)."""
    sim = MujocoSim(robot, compiled=True)
    assert sim.measure_call() == sim.twin.measure

    class Faulty(MujocoSim):
        def measure(self):
            m = super().measure()
            m.ankle_wrench[:] = 0.0
            return m

    faulty = Faulty(robot, compiled=True)
    assert faulty.measure_call() == faulty.measure and not faulty.measure_call()().ankle_wrench.any()
    monkeypatch.setattr(MujocoSim, "measure", lambda self: "patched")
    assert sim.measure_call()() == "patched"
    assert MujocoSim(robot, compiled=False).measure_call()() == "patched"
