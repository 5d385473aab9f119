"""The compiled contact tick (``Core.contact``, src/viip/core/contact.hpp) computes what the
stand's Python contact tick computes: the VIIP vertical law (Eq. 8, 15), the horizontal law
with its clamp into the support polygon (Eq. 16-19), the SRV and the plan's contact writes.

Three controllers read the same states: the compiled contact tick; the core without it
(the horizontal law's common case compiled, the rest in Python: the path the compiled
traces were recorded on), which it must reproduce bit for bit; and the Python path, which
it must match to rounding. Then whole closed loops, a push included.
"""

import math

import numpy as np
import pytest

from viip import core as viip_core
from viip.errors import ParameterError
from viip.laws.support import clamp_target, clamp_to_polygon, signed_margin
from viip.model.loading import load_robot
from viip.model.posture import standing_posture
from viip.schemes.jump import JumpScheme
from viip.schemes.stand import StandScheme
from viip.sim.harness import MujocoSim
from viip.wbc.controller import Controller

if not viip_core.AVAILABLE and viip_core.DISABLED:
    pytest.skip("VIIP_NO_CORE is set: the compiled core is switched off", allow_module_level=True)


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


@pytest.fixture(scope="module")
def settled(robot):
    """A measurement of hoap1 standing (50 ticks of the closed loop)."""
    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, 0.22))
    ctrl = Controller(robot, StandScheme(0.22), core=True)
    ctrl.reset(sim.measure())
    for _ in range(50):
        sim.apply(ctrl.tick(sim.measure()))
        sim.step(ctrl.dt)
    return sim.measure()


def _three(robot, m, **kw):
    """(compiled contact tick, the core without it, the Python path), reset on m."""
    out = []
    for core, twin in ((True, True), (True, False), (False, False)):
        c = Controller(robot, StandScheme(0.22, **kw), core=core)
        c.reset(m)
        assert (c.scheme.contact_twin is not None) == core
        if not twin:
            c.scheme.contact_twin = None
        out.append(c)
    return out


def _outputs(c):
    s, p = c.scheme, c.plan
    return {"fz_ref": np.array([p.fz_ref]), "force_ref": p.force_ref.copy(), "zmp_ref": p.zmp_ref.copy(),
            "com_ref": p.com_ref.copy(), "cog_velocity": p.targets["cog"].velocity.copy(), "srv": s.srv.v.copy(),
            "law_zmp": s.horizontal.zmp_ref.copy(), "law_accel": s.horizontal.accel_ref.copy(),
            "support": p.support.copy(), "ff_soles": p.ff_soles.copy()}


@pytest.mark.parametrize("srv_mode", ["blend", "reference", "measured"])
@pytest.mark.parametrize("use_ang_mom", [False, True])
def test_contact_tick_matches_both_references(robot, settled, srv_mode, use_ang_mom):
    """Random COG heights, velocities, references and SRV states: inside the polygon and
    clamped, above the force floor and on it."""
    ctrls = _three(robot, settled, srv_mode=srv_mode, use_ang_mom=use_ang_mom)
    rng = np.random.default_rng(3)
    law = ctrls[2].scheme.horizontal
    clamped = inside = floored = 0
    xy0 = ctrls[0].scheme.xy_ref.copy()
    for trial in range(150):
        dz = rng.uniform(-0.07, 0.07)
        vel = rng.normal(scale=(0.05, 0.05, 0.3))
        xy = xy0 + rng.normal(scale=0.01, size=2)
        v0 = rng.normal(scale=0.05, size=3)
        outs = []
        for c in ctrls:
            c.state.update(settled)
            c.state.com[2] += dz
            c.state.com_vel[:] = vel
            c.scheme.xy_ref[:] = xy
            c.scheme.srv.v[:] = v0
            plan = c.scheme.step(c.state)
            assert plan.active == c.scheme._contact_sets[use_ang_mom]
            outs.append(_outputs(c))
        for k in outs[0]:
            assert np.array_equal(outs[0][k], outs[1][k]), (k, outs[0][k], outs[1][k])  # bit for bit
            np.testing.assert_allclose(outs[0][k], outs[2][k], rtol=1e-12, atol=1e-12, err_msg=k)
        assert ctrls[0].plan.weights == ctrls[2].plan.weights
        st = ctrls[2].state
        fz = outs[2]["fz_ref"][0]
        floored += fz == pytest.approx(0.1 * robot.mass * robot.gravity, rel=1e-12)
        omega = math.sqrt(max(fz, 1e-9) / (robot.mass * (st.com[2] - st.floor_z)))
        free = law.manipulator.zmp_ref(st.com[:2], vel[:2], xy, omega)
        if np.allclose(free, outs[2]["law_zmp"], rtol=0, atol=1e-15):
            inside += 1
        else:
            clamped += 1
    print(inside, clamped, floored)
    assert inside > 20 and clamped > 20 and floored > 5, (inside, clamped, floored)


def test_clamp_target_is_what_the_clamp_projects_onto(robot, settled):
    """clamp_target (what the compiled clamp is told) gives clamp_to_polygon's results."""
    c = Controller(robot, StandScheme(0.22), core=False)
    c.reset(settled)
    poly, margin = c.scheme.polygon, c.scheme.horizontal.margin
    target, centroid = clamp_target(poly, margin)
    rng = np.random.default_rng(5)
    for _ in range(100):
        p = poly.mean(axis=0) + rng.normal(scale=0.08, size=2)
        q = clamp_to_polygon(p, poly, margin)
        if signed_margin(p, poly) < margin:  # clamped: a point of the shrunk polygon's boundary
            assert abs(signed_margin(q, target)) < 1e-12
    assert clamp_target(poly, 1.0)[0].shape == (0, 2)  # shrunk away: the centroid
    np.testing.assert_allclose(clamp_to_polygon((1.0, 1.0), poly, 1.0), clamp_target(poly, 1.0)[1], atol=1e-15)


def test_outside_its_domain_the_python_lines_raise(robot, settled):
    """The COG below the pendulum's smallest height: the twin writes nothing, and the Python
    lines that run instead raise as they do on the Python path."""
    a, _, b = _three(robot, settled)
    for c in (a, b):
        c.state.update(settled)
        c.state.com[2] = c.state.floor_z + 1e-4
        v = c.scheme.srv.v.copy()
        with pytest.raises(ParameterError, match="pendulum height"):
            c.scheme.step(c.state)
        assert np.array_equal(c.scheme.srv.v, v)


def test_the_stand_binds_its_contact_tick_with_and_without_steps(robot, settled):
    for steps in (0, 2):
        c = Controller(robot, StandScheme(0.22, max_steps=steps), core=True)
        c.reset(settled)
        c.tick(settled)
        assert c.scheme.contact_twin is c.core, steps


def _stepping_stand(robot, twin, ticks=1800, push_tick=100, dv=0.55):
    """The stand with reactive steps in MuJoCo, its base given dv (m/s) forward at
    push_tick: it steps, then stands on the new stance."""
    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, 0.22))
    scheme = StandScheme(0.22, max_steps=4)
    if not twin:  # the core path as it was: no contact tick, before or after the steps
        scheme.bind_contact_twin = lambda *a, **k: False
        scheme.contact_twin_for = lambda *a, **k: None
    ctrl = Controller(robot, scheme, core=True)
    ctrl.reset(sim.measure())
    polygons = set()

    def each():
        if scheme.contact_twin is not None and scheme._twin_key is not None:
            polygons.add(id(scheme._twin_key[1]))

    qpos = _pushed_loop(sim, ctrl, ticks, push_tick, 0, dv, each)
    return qpos, scheme, polygons


def _pushed_loop(sim, ctrl, ticks, push_tick, axis, dv, each):
    """The closed loop for ``ticks``, the base's velocity along ``axis`` raised by dv (m/s)
    at push_tick, ``each()`` after every step; the qpos of every tick."""
    qpos = []
    for i in range(ticks):
        if i == push_tick:
            sim.data.qvel[axis] += dv
        sim.apply(ctrl.tick(sim.measure()))
        sim.step(ctrl.dt)
        qpos.append(sim.data.qpos.copy())
        each()
    return np.array(qpos)


def test_the_stand_with_steps_is_the_core_path_bit_for_bit(robot):
    """Standing between reactive steps runs the compiled contact tick, bound again on each
    new stance and loaded sole: the same trajectory as the core path without it, bit for
    bit, through a push that takes a step."""
    qa, sa, pa = _stepping_stand(robot, True)
    qb, sb, _ = _stepping_stand(robot, False)
    assert sa.stepping.steps_taken >= 1 and sb.stepping.steps_taken == sa.stepping.steps_taken
    assert len(pa) >= 2  # bound on the first stance and again on the one after the step
    assert np.array_equal(qa, qb)


def _pushed_stand(robot, twin, ticks=700, push_tick=100, dv=0.3):
    """The stand in MuJoCo, its base given dv (m/s) sideways at push_tick."""
    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, 0.22))
    ctrl = Controller(robot, StandScheme(0.22), core=True)
    ctrl.reset(sim.measure())
    if not twin:
        ctrl.scheme.contact_twin = None
    zmp = []
    qpos = _pushed_loop(sim, ctrl, ticks, push_tick, 1, dv, lambda: zmp.append(ctrl.plan.zmp_ref.copy()))
    return qpos, np.array(zmp), ctrl


def test_closed_loop_with_a_push_is_the_core_path_bit_for_bit(robot):
    """Standing, pushed until the ZMP is clamped: the same trajectory as the core path
    without the compiled contact tick, bit for bit."""
    qa, za, ca = _pushed_stand(robot, True)
    qb, zb, cb = _pushed_stand(robot, False)
    assert ca.scheme.contact_twin is not None and cb.scheme.contact_twin is None
    assert np.array_equal(qa, qb) and np.array_equal(za, zb)
    margin = ca.scheme.horizontal.margin
    on_edge = sum(abs(signed_margin(z, ca.scheme.polygon) - margin) < 1e-12 for z in za)
    assert on_edge > 20, on_edge  # the clamp was exercised


def _jump(robot, twin, ticks=1500):
    """The default jump in MuJoCo (every phase within the window), with or without the
    compiled contact tick."""
    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, 0.22))
    scheme = JumpScheme(0.22, 0.05, 0.05, 0.05, 0.22)
    if not twin:  # the core path as it was: no contact tick bound, in any phase
        scheme.bind_contact_twin = lambda *a, **k: False
    ctrl = Controller(robot, scheme, core=True)
    ctrl.reset(sim.measure())
    qpos, plans, twins = [], [], set()
    for _ in range(ticks):
        sim.apply(ctrl.tick(sim.measure()))
        sim.step(ctrl.dt)
        qpos.append(sim.data.qpos.copy())
        p = ctrl.plan
        plans.append(np.concatenate([[p.phase, p.fz_ref], p.force_ref, p.zmp_ref, p.com_ref,
                                     p.targets["cog"].velocity]))
        twins.add((p.phase, scheme.contact_twin is not None))
    return np.array(qpos), np.array(plans), twins


def test_jump_with_the_contact_tick_is_the_core_path_bit_for_bit(robot):
    """The jump's contact phases (stoop, lift-off with its online gain, landing, stand) on
    the compiled contact tick, rebound at each phase's entry: the same trajectory and plans
    as the core path without it, bit for bit."""
    qa, pa, ta = _jump(robot, True)
    qb, pb, tb = _jump(robot, False)
    assert {ph for ph, bound in ta if bound} == {0, 1, 2, 3, 4}  # bound in every phase (unused in the air)
    assert not any(bound for _, bound in tb)
    assert np.array_equal(qa, qb)
    assert np.array_equal(pa, pb, equal_nan=True)


def test_the_jump_with_steps_binds_its_contact_tick(robot, settled):
    c = Controller(robot, JumpScheme(max_steps=2), core=True)
    c.reset(settled)
    assert c.scheme.contact_twin is c.core


def test_a_second_reset_binds_the_new_laws(robot):
    """reset makes a new SRV integrator, polygon and reference: the contact tick follows
    them (the same commands as the core path without it after a second reset)."""
    sims, ctrls = [], []
    for twin in (True, False):
        sim = MujocoSim(robot)
        sim.set_state(standing_posture(robot, 0.22))
        ctrl = Controller(robot, StandScheme(0.22), core=True)
        if not twin:
            ctrl.scheme.bind_contact_twin = lambda *a, **k: False
        sims.append(sim)
        ctrls.append(ctrl)
    for run in range(2):
        for sim, ctrl in zip(sims, ctrls):
            if run:
                sim.data.qvel[1] += 0.1  # the second reset starts from a moving robot
            ctrl.reset(sim.measure())
        for _ in range(100):
            for sim, ctrl in zip(sims, ctrls):
                sim.apply(ctrl.tick(sim.measure()))
                sim.step(ctrl.dt)
            assert np.array_equal(sims[0].data.qpos, sims[1].data.qpos)
            assert np.array_equal(ctrls[0].scheme.srv.v, ctrls[1].scheme.srv.v)
    assert ctrls[0].scheme.contact_twin is not None and ctrls[1].scheme.contact_twin is None
