"""The jump's compiled contact tick (``Core.jump``, src/viip/core/contact.hpp's JumpTick)
does what ``JumpScheme.step`` does on an ordinary tick of a contact phase (with reactive
steps, of the phases before the stand, where the stepping acts): the stoop's minimum-jerk
reference, the lift-off's online gain (Eq. 11 re-derived),
the phase's transition test, then the contact law. Held equal, bit for bit, to the Python
reference (``compiled_step = False``): whole closed loops, and each phase and transition
on states drawn around its thresholds.
"""

import math

import numpy as np
import pytest

from viip import core as viip_core
from viip.errors import ParameterError
from viip.laws.vertical import liftoff_gain_online
from viip.model.loading import load_robot
from viip.model.posture import standing_posture
from viip.schemes.jump import AERIAL, LANDING, LIFTOFF, STAND, STOOP, JumpScheme
from viip.schemes.stand import StandScheme
from viip.sim.harness import MujocoSim
from viip.sim.scenarios import run_jump
from viip.wbc.controller import Controller

import test_core_contact

settled = test_core_contact.settled  # the fixture: a measurement of hoap1 standing (50 ticks)

if not viip_core.AVAILABLE:
    pytest.skip("the compiled core is not available (or VIIP_NO_CORE is set)", allow_module_level=True)


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


def assert_same_log(a, b):
    """Two runs' logs equal field by field, bit for bit (NaN where both are)."""
    assert set(a) == set(b)
    for k in a:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        assert x.shape == y.shape and x.dtype == y.dtype, k
        assert np.array_equal(x, y, equal_nan=x.dtype.kind in "fc"), k


def _count_reference_ticks(monkeypatch):
    """Count the ticks on which step's Python reference writes the plan (``_write``)."""
    calls = []
    write = JumpScheme._write

    def spy(self, st, h, zd):
        calls.append(self.compiled_step)
        return write(self, st, h, zd)
    monkeypatch.setattr(JumpScheme, "_write", spy)
    return calls


def test_the_default_jump_logs_the_same_bit_for_bit(robot, monkeypatch):
    """run_jump's default jump with and without the compiled tick: every field of the
    log equal, bit for bit; the compiled tick ran on all but the reference's ticks (the
    first, each transition, the air)."""
    calls = _count_reference_ticks(monkeypatch)
    logs = []
    for compiled in (True, False):
        monkeypatch.setattr(JumpScheme, "compiled_step", compiled)
        res = run_jump(robot, None, plots=False, progress=False)
        assert res.status == "ok", res.reason
        logs.append(res.log)
    a, b = logs
    assert_same_log(a, b)
    phase = np.asarray(a["phase"])
    assert set(phase.tolist()) == {STOOP, LIFTOFF, AERIAL, LANDING, STAND}
    n_ticks, n_air = len(phase), int(np.sum(phase == AERIAL))
    by_python = calls.count(True)  # the compiled run's reference ticks
    assert calls.count(False) == n_ticks
    # the first tick, the air (its first tick the lift-off's transition) and the transitions
    # into the lift-off, the landing and the stand
    assert by_python == 1 + n_air + 3, (by_python, n_air)


def test_the_jump_with_reactive_steps_logs_the_same_bit_for_bit(robot, monkeypatch):
    """max_steps = 4, pushed 2.5 N s forward 50 ms after the touchdown: it steps in its
    stand. With and without the compiled tick every field of the log is equal, bit for bit
    (the stepping's own fields among them); the compiled tick ran in the stoop, the lift-off
    and the landing, and the stand and its steps ran the scheme's Python."""
    seen = []
    write = JumpScheme._write

    def spy(self, st, h, zd):
        seen.append((self.compiled_step, self.phase))
        return write(self, st, h, zd)
    monkeypatch.setattr(JumpScheme, "_write", spy)
    logs, steps = [], []
    for compiled in (True, False):
        monkeypatch.setattr(JumpScheme, "compiled_step", compiled)
        res = run_jump(robot, None, push=2.5, push_dir="0", push_after_touchdown=0.05, max_steps=4, plots=False,
                       progress=False)
        assert res.status == "ok", res.reason
        logs.append(res.log)
        steps.append(res.metrics["steps_taken"])
    assert_same_log(*logs)
    assert steps[0] == steps[1] >= 1 and np.isfinite(logs[0]["capture_point"]).any()
    by = {c: [ph for on, ph in seen if on == c] for c in (True, False)}
    for phase in (STOOP, LIFTOFF, LANDING):  # each phase's first tick, or none, by the Python
        assert by[False].count(phase) > 50 and by[True].count(phase) <= 2, phase
    assert by[True].count(STAND) == by[False].count(STAND) > 500


@pytest.mark.parametrize("online_gain", [False, True])
def test_the_jump_in_mujoco_is_the_reference_bit_for_bit(robot, online_gain):
    """The closed loop through lift-off, the air and the landing, with the lift-off's gain
    online or fixed: the same trajectory and plans as the Python reference, bit for bit."""
    runs = []
    for compiled in (True, False):
        sim = MujocoSim(robot)
        sim.set_state(standing_posture(robot, 0.22))
        scheme = JumpScheme(online_gain=online_gain)
        scheme.compiled_step = compiled
        ctrl = Controller(robot, scheme, core=True)
        ctrl.reset(sim.measure())
        rows, used = [], set()
        for _ in range(1500):
            sim.apply(ctrl.tick(sim.measure()))
            sim.step(ctrl.dt)
            p, imp = ctrl.plan, scheme.impedance
            rows.append(np.concatenate([sim.data.qpos, [p.phase, p.fz_ref, imp.z_ref, imp.zd_ref, imp.K_Pz],
                                        p.force_ref, p.zmp_ref, p.com_ref, p.targets["cog"].velocity, scheme.srv.v]))
            used.add((p.phase, scheme.compiled_tick is not None))
        runs.append((np.array(rows), used, dict(scheme.events), scheme.liftoff_velocity))
    (ra, ua, ea, va), (rb, ub, eb, vb) = runs
    assert {ph for ph, on in ua if on} == {STOOP, LIFTOFF, LANDING, STAND} and (AERIAL, True) not in ua
    assert not any(on for _, on in ub)
    assert np.array_equal(ra, rb, equal_nan=True)
    assert ea == eb and set(ea) >= {"liftoff", "aerial", "landing", "stand"} and va == vb


# -- each phase and transition, on states drawn about its thresholds ------------------------
def _pair(robot, m):
    """(compiled, reference) jump controllers reset on m."""
    out = []
    for compiled in (True, False):
        s = JumpScheme()
        s.compiled_step = compiled
        c = Controller(robot, s, core=True)
        c.reset(m)
        assert c.scheme.contact_twin is c.core
        out.append(c)
    return out


def _set(c, m, z, zd, t=None, vxy=(0.0, 0.0)):
    st = c.state
    st.update(m)
    st.com[2] = st.floor_z + z
    st.com_vel[:] = (vxy[0], vxy[1], zd)
    if t is not None:
        st.t = t
    return st


def _enter(c, m, phase):
    """Reset, into ``phase`` on an ordinary state of it, then one reference tick (which arms
    the compiled tick from the next)."""
    c.reset(m)
    s = c.scheme
    z, zd = {STOOP: (0.22, 0.0), LIFTOFF: (0.18, 0.3), LANDING: (0.22, -0.8), STAND: (0.2, 0.1)}[phase]
    st = _set(c, m, z, zd, t=s.t0 + 0.1)
    if phase != STOOP:
        s._enter(st, phase)
    s.step(st)
    assert s.phase == phase and (s.compiled_tick is c.core) == s.compiled_step


def _snapshot(c):
    s, p = c.scheme, c.plan
    imp = s.impedance
    return {"phase": (s.phase, p.phase), "active": p.active, "weights": dict(p.weights),
            "gains": p.gains is s.contact_gains, "fz_ref": np.array([p.fz_ref]), "force_ref": p.force_ref.copy(),
            "zmp_ref": p.zmp_ref.copy(), "com_ref": p.com_ref.copy(), "cog_velocity": p.targets["cog"].velocity.copy(),
            "srv": s.srv.v.copy(),
            "ff_soles": p.ff_soles.copy(), "support": p.support.copy(), "law_zmp": s.horizontal.zmp_ref.copy(),
            "law_accel": s.horizontal.accel_ref.copy(), "events": dict(s.events),
            "impedance": np.array([imp.K_Pz, imp.K_Dz, imp.z_ref, imp.zd_ref, imp.fz_min, imp.fz_min_ratio]),
            "measured": np.array([s.liftoff_velocity, s.touchdown_velocity, s.touchdown_height]),
            "air": np.concatenate([t.d for t in s._air])}


def _same(a, b):
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y, equal_nan=True), (k, x, y)
        else:
            assert x == y, (k, x, y)


def _draw(phase, rng, s):
    """(height above the floor, vertical speed, clock) about the phase's thresholds."""
    t = None
    if phase == STOOP:
        bottom = s.z_lo - s.z_d
        t = s.t0 + s.stoop_time * rng.choice([rng.uniform(-0.1, 1.3), 1.0 + rng.uniform(-1e-3, 1e-3)])
        z = bottom + rng.uniform(-4e-3, 4e-3)
        zd = rng.uniform(-0.04, 0.04)
        if rng.uniform() < 0.1:  # exactly on the thresholds
            t, z, zd = s.t0 + s.stoop_time, bottom, rng.choice([0.02, -0.02, 0.0])
    elif phase == LIFTOFF:
        # below z_lo (far, and close: the gain's cap), on it, above it
        z = s.z_lo - rng.choice([rng.uniform(0.0, 0.06), 10 ** rng.uniform(-5, -2), 0.0, -rng.uniform(0.0, 2e-3)])
        zd = rng.choice([rng.uniform(-0.3, 1.2), rng.uniform(0.95, 1.0)])  # 2 g z_H = 0.99^2
    elif phase == LANDING:
        z = rng.uniform(0.16, 0.22)
        zd = rng.choice([rng.uniform(-0.5, 0.1), rng.uniform(-1e-3, 1e-3), 0.0, -0.0])
    else:
        z, zd = rng.uniform(0.16, 0.23), rng.uniform(-0.3, 0.3)
    return z, zd, t


@pytest.mark.parametrize("phase", [STOOP, LIFTOFF, LANDING, STAND])
def test_each_phase_and_its_transition_is_the_reference_bit_for_bit(robot, settled, phase, monkeypatch):
    """In each contact phase, from a state armed by a reference tick: states drawn about the
    transition's thresholds (on them too), the horizontal state random. An ordinary tick
    runs compiled (no ``_write``), one whose transition is due runs the reference; both
    leave the scheme, its impedance and the plan as the reference does, bit for bit."""
    calls = _count_reference_ticks(monkeypatch)
    ctrls = _pair(robot, settled)
    rng = np.random.default_rng(11 + phase)
    compiled = switched = 0
    gains = set()
    for _ in range(120):
        z, zd, t = _draw(phase, rng, ctrls[0].scheme)
        vxy = rng.normal(scale=0.05, size=2)
        snaps = []
        for c in ctrls:
            _enter(c, settled, phase)
            st = _set(c, settled, z, zd, t, vxy)
            del calls[:]
            c.scheme.step(st)
            snaps.append((_snapshot(c), list(calls)))
        (a, ca), (b, cb) = snaps
        _same(a, b)
        assert cb == [False]
        if a["phase"][0] == phase:
            assert ca == [], "an ordinary tick ran the reference"
            compiled += 1
            gains.add(ctrls[0].scheme.impedance.K_Pz)
        else:
            assert ca == [True] and a["phase"][0] == {STOOP: LIFTOFF, LIFTOFF: AERIAL, LANDING: STAND}[phase]
            switched += 1
    assert compiled > 30 and (switched > 4 or phase == STAND), (compiled, switched)
    if phase == LIFTOFF:  # the online gain's branches before lift-off: 0, the cap, the ratio
        s = ctrls[0].scheme
        K0 = liftoff_gain_online(s.z_lo, 0.0, s.z_lo, s.z_H, s.g, z_d=s.z_d)  # Eq. (11)'s, at z_lo
        assert {0.0, 4.0 * K0} <= gains and len(gains) > 15, sorted(gains)


def test_the_stoop_reference_is_the_min_jerk_profile(robot, settled):
    """The compiled stoop writes the impedance's ref z_G, ref z_G' of the minimum-jerk
    descent from h0 to z_lo - z_d over the stoop time (s = 10 u^3 - 15 u^4 + 6 u^5), and
    keeps K_Pz."""
    c, _ = _pair(robot, settled)
    s = c.scheme
    _enter(c, settled, STOOP)
    K = s.impedance.K_Pz
    span = s.h0 - (s.z_lo - s.z_d)
    for u in np.linspace(-0.05, 1.05, 23):
        st = _set(c, settled, 0.21, 0.0, t=s.t0 + u * s.stoop_time)
        s.step(st)
        sv, sd = _min_jerk((st.t - s.t0) / s.stoop_time)
        assert s.impedance.z_ref == st.floor_z + s.h0 - span * sv
        assert s.impedance.zd_ref == -span * sd / s.stoop_time
        assert s.impedance.K_Pz == K and s.phase == STOOP
        assert c.plan.com_ref[2] == s.impedance.z_ref


def _min_jerk(u):
    if not 0.0 < u < 1.0:
        return float(u >= 1.0), 0.0
    return 10 * u**3 - 15 * u**4 + 6 * u**5, 30 * u**2 - 60 * u**3 + 30 * u**4


def test_outside_the_laws_domain_the_reference_runs_and_raises(robot, settled):
    """The COG below the pendulum's smallest height: the compiled tick writes nothing, the
    reference then runs and raises as on the Python path, leaving the same state."""
    ctrls = _pair(robot, settled)
    for phase in (STOOP, LIFTOFF, LANDING, STAND):
        snaps = []
        for c in ctrls:
            _enter(c, settled, phase)
            st = _set(c, settled, 1e-4, -0.1, t=c.scheme.t0 + 0.3)
            with pytest.raises(ParameterError, match="pendulum height"):
                c.scheme.step(st)
            snaps.append(_snapshot(c))
        _same(*snaps)


def test_no_compiled_tick_without_a_core_in_a_stand_with_steps_or_switched_off(robot, settled):
    for kw, core, on in (({}, True, True), ({}, False, False), ({"max_steps": 2}, True, True)):
        c = Controller(robot, JumpScheme(**kw), core=core)
        c.reset(settled)
        c.tick(settled)
        assert (c.scheme.compiled_tick is not None) == on, (kw, core)
    # with steps, none in the stand (the stepping's)
    c = Controller(robot, JumpScheme(max_steps=2), core=True)
    c.reset(settled)
    c.scheme._enter(c.state, STAND)
    c.tick(settled)
    assert c.scheme.phase == STAND and c.scheme.compiled_tick is None and c.scheme.contact_twin is c.core
    s = JumpScheme()
    s.compiled_step = False
    c = Controller(robot, s, core=True)
    c.reset(settled)
    c.tick(settled)
    assert s.contact_twin is c.core and s.compiled_tick is None


def test_bind_jump_names_the_bad_parameter(robot, settled):
    c, _ = _pair(robot, settled)
    s, core = c.scheme, c.core
    good = s._jump_params()
    for key, value, match in (("mode", "aerial", "mode"), ("stoop_time", 0.0, "stoop_time"),
                              ("z_lo", math.nan, "z_lo"), ("cap_ratio", 0.5, "cap_ratio"),
                              ("t0", math.inf, "t0"), ("impedance", object(), "impedance")):
        with pytest.raises(ValueError, match=match):
            core.bind_jump({**good, key: value})
    bad = dict(good)
    del bad["rest_speed"]
    with pytest.raises(ValueError, match="rest_speed"):
        core.bind_jump(bad)


def test_a_compiled_tick_before_its_binding_raises(robot, settled):
    c = Controller(robot, StandScheme(0.22), core=True)
    c.reset(settled)
    with pytest.raises(RuntimeError, match="bind_jump first"):
        c.core.jump(0.0, 0.0)
    j, _ = _pair(robot, settled)
    j.scheme.bind_contact_twin(j.state, j.scheme.impedance)  # the contact tick bound again
    with pytest.raises(RuntimeError, match="bound again"):
        j.core.jump(j.state.t, j.state.floor_z)
