"""The controller's input: every bad measurement is refused at the interface on both tick
paths, naming the field ("raise"), or held ("hold": the last good posture, finite and within
every limit, latched until reset); the commands of good runs are never touched (the traces).

The matrix: each field of a Measurement x NaN / inf / wrong shape / not numbers / out of
range, and the time x NaN / None / stuck / backwards / stale, on ``core=True`` and
``core=False`` under both policies."""

import dataclasses
import math

import numpy as np
import pytest

from viip import core as viip_core
from viip.errors import MeasurementError, ParameterError, ViipError
from viip.guard import RULES
from viip.model.posture import standing_posture
from viip import load_robot
from viip.schemes.stand import StandScheme
from viip.sim.harness import MujocoSim
from viip.wbc.controller import Controller

PATHS = [pytest.param(True, id="core"), pytest.param(False, id="python")]
if not viip_core.AVAILABLE:
    PATHS[0] = pytest.param(True, id="core", marks=pytest.mark.skip(reason=viip_core.status()))


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


@pytest.fixture(scope="module")
def recorded(robot):
    """40 measurements of hoap1 standing in MuJoCo (closed loop), to replay open loop."""
    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, 0.22))
    ctrl = Controller(robot, StandScheme(0.22), core=False)
    ms = []
    ctrl.reset(sim.measure())
    for _ in range(40):  # one sample per tick, time increasing
        m = sim.measure()
        ms.append(m)
        sim.apply(ctrl.tick(m))
        sim.step(ctrl.dt)
    return ms


def _copy(m, **change):
    fields = {f.name: getattr(m, f.name) for f in dataclasses.fields(m)}
    fields = {k: (np.array(v, dtype=float) if isinstance(v, np.ndarray) else v) for k, v in fields.items()}
    fields.update(change)
    return type(m)(**fields)


def _set(m, name, index, value):
    a = np.array(getattr(m, name), dtype=float)
    a[index] = value
    return _copy(m, **{name: a})


def _bad_cases(robot):
    """(id, field, make(m_good, m_last) -> bad measurement)."""
    n = robot.n_joints
    knee = robot.joint_names.index(next(j for j in robot.joint_names if "knee" in j))
    cases = []
    for name, index in (("base_pos", 2), ("base_quat", 3), ("q_joints", knee), ("v_joints", 1),
                        ("base_linvel", 0), ("base_angvel", 2), ("ankle_wrench", (0, 2))):
        cases += [(f"{name}-nan", name, lambda m, last, a=name, i=index: _set(m, a, i, math.nan)),
                  (f"{name}-inf", name, lambda m, last, a=name, i=index: _set(m, a, i, math.inf)),
                  (f"{name}-None", name, lambda m, last, a=name: _copy(m, **{a: None})),
                  (f"{name}-text", name, lambda m, last, a=name: _copy(m, **{a: "0.1"}))]
    shapes = {"base_pos": np.zeros(2), "base_quat": np.zeros((2, 2)), "q_joints": np.zeros(n - 1),
              "v_joints": np.zeros(n + 1), "base_linvel": np.zeros(4), "base_angvel": np.zeros((3, 1)),
              "ankle_wrench": np.zeros(12)}
    cases += [(f"{k}-shape", k, lambda m, last, a=k, v=v: _copy(m, **{a: v})) for k, v in shapes.items()]
    hi = robot.upper[knee] + RULES.joint_margin + 1e-3
    cases += [
        ("base_pos-range", "base_pos", lambda m, last: _set(m, "base_pos", 0, 1e200)),
        ("base_quat-zero", "base_quat", lambda m, last: _copy(m, base_quat=np.zeros(4))),
        ("base_quat-norm", "base_quat", lambda m, last: _copy(m, base_quat=np.asarray(m.base_quat) * 1.05)),
        ("q_joints-range", "q_joints", lambda m, last: _set(m, "q_joints", knee, hi)),
        ("v_joints-range", "v_joints", lambda m, last: _set(m, "v_joints", 0, 1e6)),
        ("base_linvel-range", "base_linvel", lambda m, last: _set(m, "base_linvel", 1, -1e4)),
        ("base_angvel-range", "base_angvel", lambda m, last: _set(m, "base_angvel", 0, 1e5)),
        ("ankle_wrench-range", "ankle_wrench", lambda m, last: _set(m, "ankle_wrench", (1, 4), 1e9)),
        ("t-nan", "t", lambda m, last: _copy(m, t=math.nan)),
        ("t-inf", "t", lambda m, last: _copy(m, t=math.inf)),
        ("t-None", "t", lambda m, last: _copy(m, t=None)),
        ("t-text", "t", lambda m, last: _copy(m, t="0.1")),
        ("t-stuck", "t", lambda m, last: _copy(m, t=last.t)),
        ("t-backwards", "t", lambda m, last: _copy(m, t=last.t - 0.5e-3)),
        ("t-stale", "t", lambda m, last: _copy(m, t=last.t + 0.5)),
    ]
    return cases


CASES = _bad_cases(load_robot("hoap1"))
IDS = [c[0] for c in CASES]


def _assert_command_ok(robot, cmd):
    for name in ("theta_ref", "theta_dot_ref", "tau_ff", "kp", "kd"):
        assert np.all(np.isfinite(getattr(cmd, name))), name
    assert np.all(cmd.theta_ref >= robot.lower) and np.all(cmd.theta_ref <= robot.upper)
    vlim = np.where(np.isfinite(robot.velocity_limit), robot.velocity_limit, 1e3)
    assert np.all(np.abs(cmd.theta_dot_ref) <= vlim)
    tlim = np.where(np.isfinite(robot.torque_limit) & (robot.torque_limit > 0), robot.torque_limit, np.inf)
    assert np.all(np.abs(cmd.tau_ff) <= tlim)
    assert np.all(cmd.kp >= 0) and np.all(cmd.kd >= 0)


def _started(robot, recorded, core, policy, ticks=10):
    ctrl = Controller(robot, StandScheme(0.22), core=core, fault_policy=policy)
    ctrl.reset(recorded[0])
    for m in recorded[1:ticks + 1]:
        _assert_command_ok(robot, ctrl.tick(m))
    return ctrl


@pytest.mark.parametrize("core", PATHS)
@pytest.mark.parametrize("case_id,field,make", CASES, ids=IDS)
def test_raise_names_the_field_and_keeps_the_state(robot, recorded, core, case_id, field, make):
    ctrl = _started(robot, recorded, core, "raise")
    q_before = ctrl.state.q.copy()
    theta_before = ctrl.theta_ref.copy()
    bad = make(recorded[11], recorded[10])
    with pytest.raises(MeasurementError) as info:
        ctrl.tick(bad)
    assert isinstance(info.value, ViipError)
    msg = str(info.value)
    assert info.value.field == field and msg.startswith(f"measurement {field}"), msg
    assert "compiled core" not in msg and "\n" not in msg
    assert np.array_equal(ctrl.state.q, q_before) and np.array_equal(ctrl.theta_ref, theta_before)
    # the next good sample is taken (within the watchdog of the last good one)
    _assert_command_ok(robot, ctrl.tick(recorded[11]))


@pytest.mark.parametrize("core", PATHS)
@pytest.mark.parametrize("case_id,field,make", CASES, ids=IDS)
def test_hold_keeps_every_command_finite_and_within_limits(robot, recorded, core, case_id, field, make):
    ctrl = _started(robot, recorded, core, "hold")
    theta = ctrl.theta_ref.copy()
    cmd = ctrl.tick(make(recorded[11], recorded[10]))
    _assert_command_ok(robot, cmd)
    assert ctrl.fault and ctrl.fault.startswith(f"measurement {field}") and cmd.info["fault"] == ctrl.fault
    assert np.array_equal(cmd.theta_ref, theta) and not cmd.theta_dot_ref.any()
    for m in recorded[12:20]:  # latched: good samples do not end the hold
        cmd = ctrl.tick(m)
        _assert_command_ok(robot, cmd)
        assert np.array_equal(cmd.theta_ref, theta) and ctrl.fault
    ctrl.reset(recorded[20])
    assert ctrl.fault is None and "fault" not in ctrl.command.info
    _assert_command_ok(robot, ctrl.tick(recorded[21]))


@pytest.mark.parametrize("core", PATHS)
def test_reset_refuses_a_bad_measurement_whatever_the_policy(robot, recorded, core):
    ctrl = Controller(robot, StandScheme(0.22), core=core, fault_policy="hold")
    with pytest.raises(MeasurementError, match="base_quat"):
        ctrl.reset(_copy(recorded[0], base_quat=np.zeros(4)))


@pytest.mark.parametrize("core", PATHS)
def test_first_tick_may_repeat_the_reset_sample_and_then_time_must_advance(robot, recorded, core):
    ctrl = Controller(robot, StandScheme(0.22), core=core)
    ctrl.reset(recorded[0])
    ctrl.tick(recorded[0])          # the runner's first tick measures at the reset's time
    ctrl.tick(recorded[1])
    with pytest.raises(MeasurementError, match="stuck"):
        ctrl.tick(recorded[1])


@pytest.mark.parametrize("core", PATHS)
def test_a_huge_base_position_is_refused_not_turned_into_a_fast_command(robot, recorded, core):
    ctrl = _started(robot, recorded, core, "raise")
    with pytest.raises(MeasurementError, match=r"base_pos\[0\]: got 1e\+200 m"):
        ctrl.tick(_set(recorded[11], "base_pos", 0, 1e200))


def test_both_paths_word_every_refusal_alike(robot, recorded):
    if not viip_core.AVAILABLE:
        pytest.skip(viip_core.status())
    for case_id, field, make in CASES:
        msgs = []
        for core in (True, False):
            ctrl = _started(robot, recorded, core, "raise", ticks=3)
            with pytest.raises(MeasurementError) as info:
                ctrl.tick(make(recorded[4], recorded[3]))
            msgs.append(str(info.value))
        assert msgs[0] == msgs[1], case_id


def test_the_watchdog_and_the_policy_are_checked(robot):
    with pytest.raises(ParameterError, match="fault_policy"):
        Controller(robot, StandScheme(0.22), fault_policy="ignore")
    with pytest.raises(ParameterError, match="watchdog"):
        Controller(robot, StandScheme(0.22), watchdog=0.0)
    ctrl = Controller(robot, StandScheme(0.22), dt=0.002)
    assert ctrl.guard.watchdog == pytest.approx(RULES.watchdog_periods * 0.002)


@pytest.mark.parametrize("core", PATHS)
def test_a_non_finite_solve_is_held_not_commanded(robot, recorded, core):
    """A good measurement but a diverged solve (NaN rates): "hold" keeps the last good posture."""
    ctrl = _started(robot, recorded, core, "hold")
    theta = ctrl.theta_ref.copy()
    # the solve's last step, theta_dot = W^-1/2 y, on either path (the compiled one solves,
    # integrates and finishes in one call): joint 3's rate comes out NaN from finite rows
    ctrl.stack.inv_sqrt_joint_weights[3] = math.nan
    cmd = ctrl.tick(recorded[11])
    _assert_command_ok(robot, cmd)
    assert "theta_dot_ref[3]" in ctrl.fault and np.array_equal(cmd.theta_ref, theta)


# -- closed loops ---------------------------------------------------------------------------------


def _nan_wrench_after(monkeypatch, when):
    """From ``when()`` on, the simulator's ankle sensors read f_z = NaN."""
    def measure(self, _real=MujocoSim.measure):
        m = _real(self)
        if when(self):
            m.ankle_wrench[:, 2] = math.nan
        return m
    monkeypatch.setattr(MujocoSim, "measure", measure)


@pytest.mark.closed_loop
def test_a_nan_wrench_from_lift_off_on_ends_the_jump_naming_the_sensor(robot, tmp_path, monkeypatch):
    """It was taken as "no contact": the jump never saw touchdown and ended crouched, no error."""
    from viip.schemes import jump as jump_scheme
    from viip.sim.scenarios import run_jump
    lifted = []
    enter = jump_scheme.JumpScheme._enter

    def spy(self, st, phase):
        if phase == jump_scheme.LIFTOFF:
            lifted.append(st.t)
        return enter(self, st, phase)
    monkeypatch.setattr(jump_scheme.JumpScheme, "_enter", spy)
    _nan_wrench_after(monkeypatch, lambda sim: bool(lifted))
    res = run_jump(robot, tmp_path / "j", plots=False, progress=False)
    assert res.status == "faulted" and "ankle_wrench[0, 2] (left f_z): got nan N" in res.reason, res.reason
    from viip.log import load_log
    log = load_log(tmp_path / "j")
    assert log.t[-1] <= lifted[0] + 0.002 and not log.fault.any()


@pytest.mark.closed_loop
def test_hold_keeps_a_standing_robot_up_and_logs_the_fault(robot, tmp_path, monkeypatch):
    from viip.log import load_log
    from viip.sim.scenarios import run_stand
    _nan_wrench_after(monkeypatch, lambda sim: sim.time >= 0.1)
    res = run_stand(robot, tmp_path / "s", duration=0.5, plots=False, progress=False, fault_policy="hold")
    assert res.status == "faulted" and "held its last good posture from t = 0.099 s" in res.reason, res.reason
    log = load_log(tmp_path / "s")
    first = int(np.argmax(log.fault))
    assert log.fault[first:].all() and not log.fault[:first].any() and abs(log.t[first] - 0.1) < 1.5e-3
    assert np.all(np.isfinite(log.q)) and log.torso_tilt.max() < 0.05
    assert abs((log.com[-1, 2] - log.floor_z[-1]) - 0.22) < 0.02  # still standing, near its height


@pytest.mark.parametrize("core", PATHS)
def test_gains_that_are_not_finite_never_reach_the_command(robot, recorded, core):
    from viip.wbc.gains import Gains
    ctrl = _started(robot, recorded, core, "hold")
    bad = Gains()
    bad.kd_leg = -1.0  # past Gains' own check
    ctrl.plan.gains = bad
    with pytest.raises(ParameterError, match="gains"):
        ctrl.tick(recorded[11])
