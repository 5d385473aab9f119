"""The runner's compiled loop (``Harness.periods``, ``runner.COMPILED_LOOP``) runs the
periods its reference, the runner's own loop, runs, one period at a time: the default jump's
whole log bit-equal with the compiled loop on and off, also where a period needs the
runner's Python mid-run (a command that is not the controller's own, a plan log value it
cannot copy), with the plan's own log values (the jump with reactive steps), where the
controller raises (the rows before it kept), with the progress line, and where the log is
full (the harness hands the tick back).
"""

import math

import numpy as np
import pytest

from viip.log import RunLog, schema_fields
from viip.model.loading import load_robot
from viip.model.posture import standing_posture
from viip.schemes.jump import JumpScheme
from viip.sim import harness, runner
from viip.sim.harness import MujocoSim
from viip.wbc.controller import Controller

pytestmark = pytest.mark.skipif(not harness.COMPILED, reason=f"compiled harness: {harness.compiled_status()}")

JUMP_S = 1.3


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


class _Counting:
    """The harness with its Python-side calls of ``period`` and ``periods`` counted."""

    def __init__(self, twin):
        self._twin, self.calls = twin, {"period": 0, "periods": 0}

    def __getattr__(self, name):
        if name in self.calls:
            self.calls[name] += 1
        return getattr(self._twin, name)


def _run(robot, tmp_path, name, looped, monkeypatch, duration=JUMP_S, progress=False, **scheme):
    monkeypatch.setattr(runner, "COMPILED_LOOP", looped)
    sim = MujocoSim(robot, compiled=True)
    sim.set_state(standing_posture(robot, 0.22))
    sim.twin = counting = _Counting(sim.twin)
    ctrl = Controller(robot, JumpScheme(**scheme), dt=0.001)
    res = runner.run(ctrl, sim, duration, tmp_path / name, {"motion": "jump"}, progress=progress)
    with np.load(res.out_dir / "log.npz") as z:
        return res, {k: z[k] for k in z.files}, counting.calls


def _equal(a: dict, b: dict):
    assert set(a) == set(b)
    for k in a:
        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), k


def test_the_jump_log_is_bit_equal_with_the_compiled_loop(robot, tmp_path, monkeypatch):
    rc, lc, cc = _run(robot, tmp_path, "c", True, monkeypatch)
    rp, lp, cp = _run(robot, tmp_path, "p", False, monkeypatch)
    assert (rc.status, rc.reason) == (rp.status, rp.reason) == ("ok", f"completed {JUMP_S:g} s")
    _equal(lc, lp)
    n = len(lp["t"])
    assert n == round(JUMP_S / 0.001) and set(lc["phase"]) == set(lp["phase"]) and len(set(lp["phase"])) >= 4
    # the reference calls the period once a tick; the compiled loop, once, ran them all
    assert cp == {"period": n, "periods": 0} and cc == {"period": 0, "periods": 1}


def test_the_plans_own_log_values_are_written_by_the_compiled_loop(robot, tmp_path, monkeypatch):
    """The jump with reactive steps (its stepping logs the capture point, the decision, the
    swing leg and the landing target each tick): bit-equal on and off, in one call."""
    rc, lc, cc = _run(robot, tmp_path, "c", True, monkeypatch, duration=2.0, max_steps=4)
    rp, lp, cp = _run(robot, tmp_path, "p", False, monkeypatch, duration=2.0, max_steps=4)
    assert (rc.status, rc.reason) == (rp.status, rp.reason) == ("ok", "completed 2 s")
    _equal(lc, lp)
    assert np.isfinite(lc["capture_point"]).sum() > 1000 and (lc["step_decision"] == 0.0).sum() > 500
    assert cc == {"period": 0, "periods": 1} and cp["period"] == len(lp["t"])


@pytest.mark.parametrize("as_", [tuple, lambda a: np.asarray(a).reshape(1, 2)], ids=["tuple", "shape (1, 2)"])
def test_a_plan_log_value_the_harness_cannot_copy_goes_back_to_the_runner(robot, tmp_path, monkeypatch, as_):
    """From the 100th tick on the plan logs its capture point as a Python tuple, or as an
    array of shape (1, 2) (numpy takes both, broadcasting the second; the harness copies
    float64 arrays of the row's shape only): those periods are the runner's, equal."""
    tick = Controller.tick

    def as_tuple(self, m):
        cmd = tick(self, m)
        if self.tick_count >= 100:
            self.plan.log["capture_point"] = as_(np.asarray(self.plan.log["capture_point"], dtype=float).ravel())
        return cmd

    monkeypatch.setattr(Controller, "tick", as_tuple)
    rc, lc, cc = _run(robot, tmp_path, "c", True, monkeypatch, duration=0.3, max_steps=4)
    rp, lp, cp = _run(robot, tmp_path, "p", False, monkeypatch, duration=0.3, max_steps=4)
    assert (rc.status, rc.reason) == (rp.status, rp.reason)
    _equal(lc, lp)
    assert cc == {"period": 300 - 99, "periods": 300 - 99} and cp["period"] == 300  # the last one ends the run


def test_a_period_that_needs_the_runners_python_goes_back_to_it(robot, tmp_path, monkeypatch):
    """The 7th, 8th and 300th ticks hand back a command of their own (not the controller's, one joint
    reference 0.01 rad off): the runner applies and logs those periods in Python, and the
    compiled loop goes on after."""
    tick = Controller.tick

    def copies(self, m):
        cmd = tick(self, m)
        if self.tick_count in (7, 8, 300):
            theta = cmd.theta_ref.copy()
            theta[3] += 0.01
            return type(cmd)(theta, cmd.theta_dot_ref.copy(), cmd.tau_ff.copy(), cmd.kp.copy(), cmd.kd.copy(),
                             dict(cmd.info))
        return cmd

    monkeypatch.setattr(Controller, "tick", copies)
    rc, lc, cc = _run(robot, tmp_path, "c", True, monkeypatch, duration=0.4)
    rp, lp, cp = _run(robot, tmp_path, "p", False, monkeypatch, duration=0.4)
    assert (rc.status, rc.reason) == (rp.status, rp.reason) == ("ok", "completed 0.4 s")
    _equal(lc, lp)
    assert cc == {"period": 0, "periods": 4} and cp["period"] == 400 - 3
    # those commands moved the robot: a loop that applied the controller's own would show
    monkeypatch.setattr(Controller, "tick", tick)
    _, lo, _ = _run(robot, tmp_path, "o", True, monkeypatch, duration=0.4)
    same = [np.array_equal(lo["com"][i], lc["com"][i]) for i in range(400)]
    assert all(same[:7]) and not any(same[7:])  # the 7th tick's command moves row 7's COG on


def test_a_controller_that_raises_keeps_the_rows_before(robot, tmp_path, monkeypatch):
    """Ctrl-C inside the 51st tick, within the compiled loop: the 50 complete rows are the
    log, equal to the reference's, and the run says where it stopped."""
    tick = Controller.tick

    def interrupted(self, m):
        if self.tick_count == 50:
            raise KeyboardInterrupt
        return tick(self, m)

    monkeypatch.setattr(Controller, "tick", interrupted)
    rc, lc, _ = _run(robot, tmp_path, "c", True, monkeypatch, duration=0.2)
    rp, lp, _ = _run(robot, tmp_path, "p", False, monkeypatch, duration=0.2)
    assert rc.status == rp.status == "interrupted" and rc.reason == rp.reason
    assert "SIGINT at t = 0.050 s, in the loop" in rc.reason
    assert len(lc["t"]) == 50
    _equal(lc, lp)


def test_the_progress_line_is_drawn_from_the_compiled_loop(robot, tmp_path, monkeypatch, capsys):
    rc, _, cc = _run(robot, tmp_path, "c", True, monkeypatch, duration=1.0, progress=True)
    err = capsys.readouterr().err
    assert rc.status == "ok" and cc["periods"] == 1
    shown = [float(s.split("t = ")[1].split(" /")[0]) for s in err.split("\r") if "t = " in s]
    # every 0.25 s of the run's clock, as Progress.update draws it from the reference loop
    assert shown == pytest.approx([0.0, 0.25, 0.5, 0.75], abs=1.5e-3)


def test_a_full_log_hands_the_tick_back(robot):
    """Harness.periods on a log of 3 rows: 3 periods, then tick 3 ran and is handed back
    (code 5, its time and the controller's command) with nothing written for it."""
    sim = MujocoSim(robot, compiled=True)
    sim.set_state(standing_posture(robot, 0.22))
    ctrl = Controller(robot, JumpScheme(), dt=0.001)
    ctrl.reset(sim.measure())
    log = RunLog(schema_fields(nq=robot.nq, nu=robot.n_joints, n_residual=len(ctrl.stack.block_names)),
                 capacity_hint=3)
    runner._bind_twin(sim.twin, log, ctrl)
    code, k, t, cmd = sim.twin.periods(0, 10, 0, 0.0, sim.measure_call(), ctrl.tick, ctrl, None, 2)
    assert (code, k, sim.twin.rows) == (5, 3, 3) and cmd is ctrl.command and ctrl.tick_count == 4
    assert t == pytest.approx(3 * 0.001) and t == sim.time
    np.testing.assert_allclose(log.buf["t"], [0.0, 0.001, 0.002], rtol=0, atol=1e-15)
    log.seek(3)
    with pytest.raises(Exception, match=r"RunLog.seek: n: got 2; must be in \[3, 3\]"):
        log.seek(2)
    with pytest.raises(RuntimeError, match="bind_command and bind_log first"):
        MujocoSim(robot, compiled=True).twin.periods(0, 1, 0, 0.0, sim.measure_call(), ctrl.tick, ctrl, None, 2)
    assert math.isfinite(log.buf["com"][2][0])
