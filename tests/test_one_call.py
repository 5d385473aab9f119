"""The whole ordinary tick in one core call (``Core.tick``: the checked update, the scheme's
compiled step ``Core.jump``, the blocks, the solve and the end of the tick), which the
controller takes where the scheme's next step is compiled and the last tick's set ran in
the core. Held equal, bit for bit, to the separate calls (``Controller.one_call = False``),
and every change made between two ticks is seen by it as by them.
"""

import math

import numpy as np
import pytest

from viip import core as viip_core
from viip.errors import MeasurementError, ParameterError
from viip.model.loading import load_robot
from viip.model.posture import standing_posture
from viip.schemes.jump import AERIAL, JumpScheme
from viip.sim.harness import MujocoSim
from viip.sim.scenarios import run_jump
from viip.wbc.controller import Controller
from viip.wbc.gains import Gains

from test_jump_twin import assert_same_log

if not viip_core.AVAILABLE:
    pytest.skip("the compiled core is not available (or VIIP_NO_CORE is set)", allow_module_level=True)


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


def _count_steps(monkeypatch):
    """The ticks on which the scheme's Python step runs (``JumpScheme.step``)."""
    calls = []
    step = JumpScheme.step

    def spy(self, st):
        calls.append(st.t)
        return step(self, st)
    monkeypatch.setattr(JumpScheme, "step", spy)
    return calls


def test_the_default_jump_logs_the_same_bit_for_bit(robot, monkeypatch):
    """run_jump with and without the single call: every log field equal, bit for bit; the
    scheme's Python step ran only in the air and around the transitions."""
    calls = _count_steps(monkeypatch)
    logs, steps = [], []
    for one in (True, False):
        monkeypatch.setattr(Controller, "one_call", one)
        calls.clear()
        res = run_jump(robot, None, plots=False, progress=False)
        assert res.status == "ok", res.reason
        logs.append(res.log)
        steps.append(len(calls))
    a, b = logs
    assert_same_log(a, b)
    n_ticks, n_air = len(a["t"]), int(np.sum(np.asarray(a["phase"]) == AERIAL))
    assert steps[1] == n_ticks
    # the air, the first tick, the first tick of each contact phase (its Python step arms
    # the next) and the ticks whose transitions the compiled step declined
    assert n_air < steps[0] <= n_air + 12, (steps[0], n_air)


def _armed(robot, one_call, ticks=300):
    """A jump's controller in its stoop on MuJoCo, after ``ticks`` ticks."""
    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, 0.22))
    ctrl = Controller(robot, JumpScheme(), core=True)
    ctrl.one_call = one_call
    ctrl.reset(sim.measure())
    for _ in range(ticks):
        sim.apply(ctrl.tick(sim.measure()))
        sim.step(ctrl.dt)
    assert (ctrl._armed is not None) == one_call
    return ctrl, sim


def test_a_refused_measurement_is_refused_the_same_way(robot):
    """A bad sample on the single call: the same MeasurementError as the separate calls
    (the guard names the field), the state not moved; the next good tick is the same too."""
    out = []
    for one in (True, False):
        ctrl, sim = _armed(robot, one)
        st = ctrl.state
        before = (st.t, st.floor_z, st.com.copy())
        m = sim.measure()
        m.q_joints[3] = math.nan
        with pytest.raises(MeasurementError) as err:
            ctrl.tick(m)
        assert (st.t, st.floor_z) == before[:2] and np.array_equal(st.com, before[2])
        cmd = ctrl.tick(sim.measure())
        out.append((str(err.value), cmd.theta_ref.copy(), cmd.tau_ff.copy(), ctrl.plan.fz_ref))
    assert "q_joints" in out[0][0] and out[0][0] == out[1][0]
    for x, y in zip(out[0][1:], out[1][1:]):
        assert np.array_equal(x, y)


def test_changes_between_ticks_are_seen(robot):
    """New gains, a new task weight, an active set selected on the stack and a bad damping
    floor, each made between two ticks: the single call's commands are the separate
    calls', bit for bit, and the bad floor is refused naming it."""
    (a, sim), (b, _) = _armed(robot, True), _armed(robot, False)
    changes = {3: lambda c: setattr(c.plan, "gains", Gains(kp_leg=80.0)),
               6: lambda c: c.plan.set_weight("upper_posture", 0.5),
               9: lambda c: c.stack.set_active(("cog",))}
    for k in range(14):
        if k in changes:
            changes[k](a)
            changes[k](b)
        m = sim.measure()
        ca, cb = a.tick(m), b.tick(m)
        for f in ("theta_ref", "theta_dot_ref", "tau_ff", "kp", "kd"):
            assert np.array_equal(getattr(ca, f), getattr(cb, f)), (k, f)
        assert a.stack.active() == b.stack.active() and a.plan.fz_ref == b.plan.fz_ref
        sim.apply(cb)
        sim.step(b.dt)
    assert a._armed is not None
    a.damping_floor = -1.0
    with pytest.raises(ParameterError, match="damping_floor"):
        a.tick(sim.measure())


def test_an_impedance_retuned_between_ticks_is_seen(robot):
    """The stoop's stiffness (and the stand's reference) changed by hand between two ticks:
    the compiled step reads the impedance's fields each tick, as the Python reference does."""
    runs = []
    for compiled in (True, False):
        sim = MujocoSim(robot)
        sim.set_state(standing_posture(robot, 0.22))
        scheme = JumpScheme()
        scheme.compiled_step = compiled
        ctrl = Controller(robot, scheme, core=True)
        ctrl.reset(sim.measure())
        rows = []
        for k in range(120):
            if k == 60:
                scheme.impedance.K_Pz *= 1.2
            if k == 90:
                scheme.impedance.zd_ref = 0.0  # the stoop writes its own again next tick
            cmd = ctrl.tick(sim.measure())
            rows.append(np.concatenate([cmd.theta_ref, cmd.tau_ff, [ctrl.plan.fz_ref]]))
            sim.apply(cmd)
            sim.step(ctrl.dt)
        assert (scheme.compiled_tick is not None) == compiled
        runs.append(np.array(rows))
    assert np.array_equal(runs[0], runs[1])


def test_a_controller_is_freed_once_unreferenced(robot):
    """Nothing the core keeps refers back to the controller's state or plan (the state holds
    the core: a reference back is a cycle the garbage collector cannot see through, and every
    controller of a sweep's worker would stay in memory)."""
    import gc
    import weakref
    ctrl, sim = _armed(robot, True, ticks=50)
    refs = [weakref.ref(x) for x in (ctrl, ctrl.state, ctrl.plan, ctrl.scheme)]
    del ctrl
    gc.collect()
    assert [r() is None for r in refs] == [True] * 4
