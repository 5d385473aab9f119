"""The compiled tick core (viip.core._core) computes what the Python reference path computes.

Each piece is run on both paths from the same inputs: the state update on random
measurements (also off-unit quaternions, with and without contact), every compiled block
for both support soles on random states and targets, the damped solve on random stacks
(wide, tall, weighted, non-finite), the horizontal law, the feed-forward, and whole
closed loops (stand, the default jump through every phase, the hoap1 step) in MuJoCo,
where the two paths must give the same trajectory.
"""

import math

import numpy as np
import pytest

from viip import core as viip_core
from viip.errors import NonFiniteInputError
from viip.model.posture import standing_posture
from viip.model.loading import load_robot
from viip.model.robot import SIDES
from viip.schemes.jump import JumpScheme
from viip.schemes.stand import StandScheme
from viip.schemes.step import StepScheme
from viip.laws.mviip.step_design import StepDesign
from viip.sim.harness import MujocoSim
from viip.state import RobotState
from viip.wbc.blocks import default_blocks
from viip.wbc.controller import Controller
from viip.wbc.solve import damped_solve
from viip.wbc.stack import ConstraintStack

from test_fast_paths import random_measurement, reference_state

if not viip_core.AVAILABLE and viip_core.DISABLED:
    pytest.skip("VIIP_NO_CORE is set: the compiled core is switched off", allow_module_level=True)


def test_core_is_built():
    """The install builds the core (setup.py); a missing core is a failed build, not a skip."""
    assert viip_core.AVAILABLE, viip_core.status()


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


STATE_FIELDS = ("q", "v", "com", "com_vel", "Jcom", "J_feet", "R_base", "wrench_world", "gravity_torque")


def test_state_update_matches_python_path(robot):
    rng = np.random.default_rng(7)
    a, b = RobotState(robot, core=True), RobotState(robot, core=False)
    assert a.core is not None and b.core is None
    seen = set()
    for i in range(60):
        m = random_measurement(robot, rng, quat_scale=1.0 if i % 3 else 1.2)
        if i % 4 == 0:  # no contact: the floor height must be held
            m.ankle_wrench[:, 2] = 0.0
        a.update(m)
        b.update(m)
        for f in STATE_FIELDS:
            np.testing.assert_allclose(getattr(a, f), getattr(b, f), rtol=0, atol=1e-12, err_msg=f)
        for s in SIDES:
            np.testing.assert_allclose(a.foot_pos[s], b.foot_pos[s], rtol=0, atol=1e-12)
            np.testing.assert_allclose(a.foot_rot[s], b.foot_rot[s], rtol=0, atol=1e-12)
        assert np.array_equal(a.in_contact, b.in_contact)
        np.testing.assert_allclose(a.zmp, b.zmp, rtol=0, atol=1e-12)  # NaN where both are NaN
        assert a.floor_z == pytest.approx(b.floor_z, abs=1e-12)
        seen.add(tuple(b.in_contact))
    assert len(seen) == 4  # every contact combination was exercised
    # and against the plain pinocchio formulas
    ref = reference_state(robot, m)
    np.testing.assert_allclose(a.gravity_torque, ref["gravity_torque"], atol=1e-10)
    np.testing.assert_allclose(a.J_foot["left"], ref["J_left"], atol=1e-12)


def test_centroidal_map_after_the_update_is_pinocchios_to_the_bit(robot):
    """The core's A_g reuses the update's kinematics pass when q is unchanged: the same bits
    as the core's pinocchio computeCentroidalMap with its own pass (``full``), which is
    pinocchio's Python binding's to rounding (the core is built for this machine, FMA
    included); after q changed without an update it runs the full pass again."""
    import pinocchio as pin
    rng = np.random.default_rng(11)
    st = RobotState(robot, core=True)
    data = robot.model.createData()
    for i in range(20):
        st.update(random_measurement(robot, rng, quat_scale=1.0 if i % 3 else 1.2))
        fast = st.centroidal_map().copy()
        st.core.centroidal_map(True)
        assert np.array_equal(fast, st.Ag), i
        np.testing.assert_allclose(fast, pin.computeCentroidalMap(robot.model, data, st.q), rtol=0, atol=1e-13)
    st.q[7:] += 0.1  # the buffer moved behind the core's back: no stale kinematics
    np.testing.assert_allclose(st.centroidal_map(), pin.computeCentroidalMap(robot.model, data, st.q), rtol=0,
                               atol=1e-13)


def test_state_arrays_keep_their_identity(robot):
    st = RobotState(robot, core=True)
    ids = {f: id(getattr(st, f)) for f in STATE_FIELDS}
    st.update(random_measurement(robot, np.random.default_rng(1)))
    assert ids == {f: id(getattr(st, f)) for f in STATE_FIELDS}


def test_bad_measurement_is_a_clear_error(robot):
    st = RobotState(robot, core=True)
    m = random_measurement(robot, np.random.default_rng(2))
    m.q_joints = m.q_joints[:-1]
    with pytest.raises(ValueError, match="q_joints"):
        st.update(m)


def test_tick_calls_bound_without_the_generic_dispatch(robot):
    """Core.update, Core.contact and Core.run (bound as fast method descriptors) take their
    positional arguments, update's ``checked`` defaulting to False, and refuse and raise as
    pybind11's bindings do: a wrong count or type is a TypeError, the core's own refusals
    keep their types (MeasurementFault is a ValueError, a missing field an AttributeError)."""
    ctrl, _ = _settled_controller(robot, StandScheme(0.22), True, ticks=3)
    core, st = ctrl.core, ctrl.state
    m = random_measurement(robot, np.random.default_rng(3))
    assert core.update(m, 0.0) == core.update(m, 0.0, False)
    for call, args in ((core.update, (m,)), (core.contact, (0.0, 0.2, 0.0)), (core.run, (0, 0.0, 0.0, True)),
                       (core.contact, ("x", 0.2, 0.0, 1.0)), (core.run, (0.5, 0.0, 0.0, True, 0.001))):
        with pytest.raises(TypeError):
            call(*args)
    with pytest.raises(AttributeError, match="base_pos"):
        core.update(object(), 0.0)
    m.q_joints = m.q_joints.copy()
    m.q_joints[0] = 1e3
    with pytest.raises(viip_core._core.MeasurementFault) as err:
        core.update(m, st.floor_z, True)
    assert isinstance(err.value, ValueError)
    with pytest.raises(ValueError, match="bad handle"):
        core.run(10 ** 6, 0.0, 0.0, True, 0.001)


def _settled_controller(robot, scheme, core, ticks=50):
    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, 0.22))
    ctrl = Controller(robot, scheme, core=core)
    ctrl.reset(sim.measure())
    for _ in range(ticks):
        sim.apply(ctrl.tick(sim.measure()))
        sim.step(ctrl.dt)
    return ctrl, sim


def _fill_targets(plan, rng):
    """Random targets and gains for every block (what a scheme could ask)."""
    import pinocchio as pin
    for name, t in plan.targets.items():
        for attr in ("velocity", "p", "v_ff", "d", "nominal"):
            if hasattr(t, attr):
                getattr(t, attr)[:] = rng.normal(scale=0.1, size=getattr(t, attr).shape)
        if hasattr(t, "R"):
            t.R[:] = pin.exp3(rng.normal(scale=0.5, size=3))  # away from pi, where log3 is ill-conditioned
        if hasattr(t, "gain"):
            t.gain[0] = rng.uniform(1.0, 20.0)


def test_every_block_has_its_compiled_twin(robot):
    """The default table's blocks all name a writer the core has (none falls back silently)."""
    ctrl = Controller(robot, StandScheme(0.22), core=True)
    assert {b.twin for b in default_blocks(robot, ctrl.theta_ref)} <= set(viip_core.WRITERS)
    assert set(ctrl._twin_ids) == {b.name for b in ctrl.blocks}


@pytest.mark.parametrize("support", SIDES)
def test_every_block_matches_the_python_path(robot, support):
    """Each block written by the core and by its Python reference, same state and plan."""
    rng = np.random.default_rng(7 if support == "left" else 8)
    a = Controller(robot, StandScheme(0.22), core=True)
    b = Controller(robot, StandScheme(0.22), core=False)
    for trial in range(10):
        m = random_measurement(robot, rng)
        a.reset(m)
        b.reset(m)
        plan_rng = np.random.default_rng(trial)
        _fill_targets(a.plan, plan_rng)
        _fill_targets(b.plan, np.random.default_rng(trial))
        a.theta_ref[:] = b.theta_ref[:] = rng.uniform(robot.lower, robot.upper)
        for c in (a, b):
            c.plan.set_support(support)
        names = tuple(blk.name for blk in a.blocks)
        a.core.write_blocks(a._set_writers(names).native)
        for blk in b.blocks:
            blk.write(b.state, b.plan, b.stack.J(blk.name), b.stack.v(blk.name))
        for name in names:
            np.testing.assert_allclose(a.stack.J(name), b.stack.J(name), rtol=0, atol=1e-12, err_msg=name)
            np.testing.assert_allclose(a.stack.v(name), b.stack.v(name), rtol=1e-11, atol=1e-12, err_msg=name)


def _random_stack(rng, n, blocks, weights):
    return ConstraintStack(n, blocks, joint_weights=rng.uniform(0.5, 2.0, n) if weights else None)


@pytest.mark.parametrize("rows,weights", [((5, 3), False), ((5, 3), True), ((12, 9), True), ((1, 1), False)])
def test_solver_matches_python_path(rows, weights):
    """Wide (m <= n) and tall (m > n) active sets, unit and non-unit weights."""
    rng = np.random.default_rng(sum(rows))
    n = 10
    blocks = {"a": rows[0], "b": rows[1]}
    stacks = [_random_stack(np.random.default_rng(5), n, blocks, weights) for _ in (True, False)]
    for trial in range(10):
        Ja, va = rng.normal(size=(rows[0], n)), rng.normal(size=rows[0])
        Jb, vb = rng.normal(size=(rows[1], n)), rng.normal(size=rows[1])
        out = []
        for S, core in zip(stacks, (True, False)):
            S.J("a")[:] = Ja
            S.v("a")[:] = va
            S.J("b")[:] = Jb
            S.v("b")[:] = vb
            if weights:
                S.set_task_weight("b", 0.1 + trial)
            S.set_active(("a", "b") if trial % 3 else ("a",))
            out.append(damped_solve(S, core=core))
        assert out[0].native is not None and out[1].native is None
        np.testing.assert_allclose(out[0].theta_dot, out[1].theta_dot, rtol=1e-10, atol=1e-12)
        assert out[0].damping == pytest.approx(out[1].damping, rel=1e-12)
        np.testing.assert_allclose(out[0].residual_array(), out[1].residual_array(), rtol=1e-8, atol=1e-12)


@pytest.mark.parametrize("weights", [False, True])
def test_solver_with_selection_rows_matches_python_path(weights):
    """The wide solve eliminates the rows with one non-zero entry (a posture block's) in
    closed form: the same θ̇ as the reference's full system, also when two such rows share
    a column (demanding the same rate), when every row is one, when a row of another block
    has a single non-zero entry, and at Talos' and hoap1's sizes (n = 32, 12 rows and 20
    selection rows; n = 20, 12 and 8)."""
    rng = np.random.default_rng(11)
    for n, dense, cols in ((10, 3, (4, 7, 9)), (10, 2, (1, 1, 5, 6)), (10, 0, (0, 3, 8)), (32, 12, tuple(range(12, 32))),
                           (20, 12, (12, 13, 14, 15, 16, 17, 18, 19))):
        blocks = {"a": max(dense, 1), "p": len(cols)}
        stacks = [_random_stack(np.random.default_rng(5), n, blocks, weights) for _ in (True, False)]
        sel = np.zeros((len(cols), n))
        sel[np.arange(len(cols)), cols] = 1.0
        for trial in range(6):
            Ja, va = rng.normal(size=(blocks["a"], n)), rng.normal(size=blocks["a"])
            if trial == 1 and dense:  # a row of the other block with a single non-zero entry
                Ja[0] = 0.0
                Ja[0, min(set(range(n)) - set(cols))] = 2.0
            vp = 0.1 * rng.normal(size=len(cols))
            vp[1:][np.diff(cols) == 0] = vp[:-1][np.diff(cols) == 0]  # two rows on one column agree
            out = []
            for S, core in zip(stacks, (True, False)):
                S.J("a")[:] = Ja
                S.v("a")[:] = va
                S.J("p")[:] = sel
                S.v("p")[:] = vp
                if weights:
                    S.set_task_weight("p", 0.5 + trial)
                S.set_active(("a", "p") if dense else ("p",))
                out.append(damped_solve(S, core=core))
            assert out[0].native is not None and out[1].native is None
            scale = max(1.0, float(np.abs(out[1].theta_dot).max()))  # random square blocks: rates up to ~100
            np.testing.assert_allclose(out[0].theta_dot, out[1].theta_dot, rtol=1e-10, atol=1e-12 * scale)
            assert out[0].damping == pytest.approx(out[1].damping, rel=1e-12)
            np.testing.assert_allclose(out[0].residual_array(), out[1].residual_array(), rtol=1e-8, atol=1e-12 * scale)


def test_solver_special_cases_follow_python_path():
    n = 6
    for core in (True, False):
        S = ConstraintStack(n, {"a": 3})
        S.set_active(("a",))
        S.J("a")[:] = np.eye(3, n)
        assert not damped_solve(S, core=core).theta_dot.any()  # v = 0: zero rates
        S.v("a")[:] = (1.0, 2.0, 3.0)
        x = damped_solve(S, damping_floor=0.0, damping_gain=0.0, core=core).theta_dot  # exactly Eq. (23)
        np.testing.assert_allclose(x, [1, 2, 3, 0, 0, 0], atol=1e-14)
        S.J("a")[0, 0] = math.nan
        with pytest.raises(NonFiniteInputError, match="J\\('a'\\)"):
            damped_solve(S, core=core)


def _closed_loop(robot, make_scheme, core, ticks, height=0.22, stance=None):
    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, height, stance_width=stance))
    scheme = make_scheme()
    ctrl = Controller(robot, scheme, core=core)
    ctrl.reset(sim.measure())
    qpos, phases = [], set()
    for _ in range(ticks):
        sim.apply(ctrl.tick(sim.measure()))
        sim.step(ctrl.dt)
        qpos.append(sim.data.qpos.copy())
        phases.add(ctrl.plan.phase)
    return np.array(qpos), phases, ctrl


@pytest.mark.parametrize("motion", ["stand", "jump", "step"])
def test_closed_loop_is_the_same_on_both_paths(robot, motion):
    """The whole loop in MuJoCo: the compiled core changes no trajectory (beyond rounding);
    the jump goes through all five phases within the window, the step through kick, swing
    and landing."""
    if motion == "stand":
        make, ticks, height, stance = (lambda: StandScheme(0.22)), 400, 0.22, None
    elif motion == "jump":
        make, ticks, height, stance = (lambda: JumpScheme(0.22, 0.05, 0.05, 0.05, 0.22)), 1500, 0.22, None
    else:
        design = StepDesign(increment=0.012, support_law="centripetal+pid")
        make, ticks, height, stance = (lambda: StepScheme(design, support="right")), 700, 0.20, 0.10
    qa, pa, ca = _closed_loop(robot, make, True, ticks, height, stance)
    qb, pb, cb = _closed_loop(robot, make, False, ticks, height, stance)
    assert ca.core is not None and cb.core is None
    assert pa == pb
    if motion == "jump":
        assert pa == set(range(5))
    if motion == "step":
        assert {1, 2, 3} <= pa
    assert np.abs(qa - qb).max() < 1e-9


def test_horizontal_law_matches_python_path(robot):
    """ZMP manipulation, the polygon clamp and Eq. (16)-(19): the core's common case
    (ZMP inside) and the hand-over to Python (ZMP clamped) give the Python path's numbers."""
    ctrl, sim = _settled_controller(robot, StandScheme(0.22), True)
    m = sim.measure()
    py = Controller(robot, StandScheme(0.22), core=False)
    py.reset(m)
    ctrl.reset(m)
    rng = np.random.default_rng(11)
    clamped = inside = 0
    for trial in range(200):
        xy_ref = ctrl.scheme.xy_ref + rng.normal(scale=0.03, size=2)
        fz = float(rng.uniform(0.0, 120.0))
        vel = rng.normal(scale=0.1, size=3)
        out = []
        for c in (ctrl, py):
            c.state.update(m)
            c.state.com_vel[:] = vel
            law = c.scheme.horizontal
            a = law.step(c.state, fz, c.scheme.polygon, xy_ref).copy()
            out.append((a, law.zmp_ref.copy()))
        np.testing.assert_allclose(out[0][0], out[1][0], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out[0][1], out[1][1], rtol=0, atol=1e-14)
        unclamped = py.scheme.horizontal.manipulator.zmp_ref(py.state.com[:2], vel[:2], xy_ref,
                                              math.sqrt(max(fz, 1e-9) / (robot.mass * (py.state.com[2] - py.state.floor_z))))
        if np.allclose(unclamped, out[1][1], atol=1e-15):
            inside += 1
        else:
            clamped += 1
    assert inside > 20 and clamped > 20  # both branches were exercised


def test_unsupported_joint_types_take_the_python_path():
    """A model the core cannot rebuild (here a spherical joint) gives no core, not a wrong one."""
    import pinocchio as pin

    model = pin.Model()
    root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    model.addJoint(root, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    assert viip_core.joint_spec(model) is None
    model = pin.Model()
    model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "fixed_base")
    assert viip_core.joint_spec(model) is None  # the core needs the free flyer first


def test_core_true_without_the_core_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(viip_core, "AVAILABLE", False)
    with pytest.raises(RuntimeError, match="core=True"):
        viip_core.wanted(True)
    assert viip_core.wanted(None) is False


@pytest.mark.parametrize("soles", [(), ("left",), ("right",), ("left", "right")])
def test_feedforward_matches_python_path(robot, soles):
    """tau_ff = g - J^T F with an off-centre ZMP, one sole, the other, both, none."""
    ctrl, sim = _settled_controller(robot, StandScheme(0.22), True, ticks=5)
    py = Controller(robot, StandScheme(0.22), core=False)
    m = sim.measure()
    py.reset(m)
    ctrl.reset(m)
    for c in (ctrl, py):
        c.state.update(m)
        c.plan.set_feedforward((1.0, -2.0, 50.0), c.state.foot_pos["left"][:2] + (0.01, 0.02), soles)
    ctrl.core.finish(0.0)
    py._feedforward(py.state, py.plan)
    np.testing.assert_allclose(ctrl.tau_ff, py.tau_ff, rtol=0, atol=1e-12)
    if not soles:
        assert not py.tau_ff.any()


def test_core_refuses_blocks_that_do_not_fit(robot):
    """Rows and buffers are checked when bound, so a wrong block is an error, not a stray write."""
    ctrl = Controller(robot, StandScheme(0.22), core=True)
    M = ctrl.stack.rows_array
    t = ctrl.plan.targets["cog"]
    with pytest.raises(ValueError, match="cog.*do not fit"):
        ctrl.core.bind_block("cog", M.shape[0] - 1, 3, {"velocity": t.velocity})
    with pytest.raises(ValueError, match="must have 3"):
        ctrl.core.bind_block("cog", 0, 5, {"velocity": t.velocity})
    with pytest.raises(ValueError, match="velocity.*missing"):
        ctrl.core.bind_block("cog", 0, 3, {})
    with pytest.raises(ValueError, match="not compiled"):
        ctrl.core.bind_block("hand", 0, 3, {})
