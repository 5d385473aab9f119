"""Every constraint block of the controller (viip.wbc.blocks), in one loop.

Rows: each block's J applied to random joint rates equals the finite-difference rate of
the quantity it constrains -- with the base velocity eliminated through the support
sole's 6-D constraint for the contact blocks (the paper's appendix, Eq. (39)-(42)), with
the base at rest for the blocks written relative to it. Right-hand sides: with a target
off the current value, the minimum-norm rate J^+ v moves the quantity toward the target
at the block's gain. A block added to the table without a check here fails
``test_every_block_is_checked``.
"""

import numpy as np
import pinocchio as pin
import pytest

from viip.interface import Measurement
from viip.model.loading import load_robot
from viip.model.robot import SIDES
from viip.schemes.stand import StandScheme
from viip.wbc.controller import Controller

LOCAL = pin.ReferenceFrame.LOCAL
EPS = 1e-6


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


@pytest.fixture(scope="module")
def ctrl(robot):
    return Controller(robot, StandScheme(0.22), core=False)


def cases(robot, n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = robot.neutral()
        q[:3] = rng.uniform(-0.3, 0.3, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        q[7:] = rng.uniform(robot.lower, robot.upper)
        yield q, rng.normal(size=robot.n_joints)


def measurement(q, v=None):
    """The Measurement of configuration q and pinocchio velocity v (default at rest)."""
    n = len(q) - 7
    v = np.zeros(n + 6) if v is None else v
    R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
    return Measurement(0.0, q[7:].copy(), v[6:].copy(), q[:3].copy(), q[3:7].copy(), R @ v[:3], v[3:6].copy(),
                       np.zeros((2, 6)))


def base_velocity(robot, q, qd, support):
    """The base twist (pinocchio, base frame) keeping ``support`` at rest; zero for None."""
    if support is None:
        return np.zeros(6)
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    JF = pin.getFrameJacobian(robot.model, data, robot.foot_frame_ids[support], LOCAL)
    return -np.linalg.solve(JF[:, :6], JF[:, 6:] @ qd)


def frame_pose(robot, q, fid):
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[fid].translation.copy(), data.oMf[fid].rotation.copy()


def base_rotation(robot, q):
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    return data.oMi[1].rotation.copy()


def cog(robot, q):
    return pin.centerOfMass(robot.model, robot.model.createData(), q).copy()


def other(side):
    return "right" if side == "left" else "left"


def sole(side, relative_to_cog=False):
    """The quantity of a sole's rows: its position (or offset from the COG) and orientation."""
    def quantity(r, q, s):
        p, R = frame_pose(r, q, r.foot_frame_ids[side])
        return [(p - cog(r, q) if relative_to_cog else p, "vec"), (R, "rot")]
    return quantity


# block name -> (whose rest eliminates the base: "support" or None (the base at rest),
#                quantity(robot, q, support) -> [(value, "vec" | "rot")] in row order)
QUANTITIES = {
    "cog": ("support", lambda r, q, s: [(cog(r, q), "vec")]),
    "foot_rel": ("support", lambda r, q, s: sole(other(s))(r, q, s)),
    "attitude": ("support", lambda r, q, s: [(base_rotation(r, q), "rot")]),
    "upper_posture": (None, lambda r, q, s: [(q[7:][r.upper_joints], "vec")]),
    "foot_left_base": (None, sole("left")),
    "foot_right_base": (None, sole("right")),
}


def fd_rate(robot, q, v, quantity, support):
    """Central finite difference of the quantity along the generalized velocity v."""
    qp = pin.integrate(robot.model, q, EPS * v)
    qm = pin.integrate(robot.model, q, -EPS * v)
    parts = []
    for (a, kind), (b, _) in zip(quantity(robot, qp, support), quantity(robot, qm, support)):
        parts.append((a - b) / (2 * EPS) if kind == "vec" else pin.log3(a @ b.T) / (2 * EPS))
    return np.concatenate(parts)


def write(ctrl, name, st):
    block = next(b for b in ctrl.blocks if b.name == name)
    J, v = np.zeros((block.rows, ctrl.n)), np.zeros(block.rows)
    block.init_rows(J)  # the constant part, written once by the controller
    block.write(st, ctrl.plan, J, v)
    return J, v


def test_every_block_is_checked(ctrl):
    assert {b.name for b in ctrl.blocks} == set(QUANTITIES) | {"ang_mom"}


@pytest.mark.parametrize("support", SIDES)
def test_rows_are_the_rate_of_their_quantity(robot, ctrl, support):
    ctrl.plan.set_support(support)
    for q, qd in cases(robot, 15, 7 if support == "left" else 8):
        st = ctrl.state.update(measurement(q))
        for block in ctrl.blocks:
            J, v = write(ctrl, block.name, st)
            if block.name == "ang_mom":  # a momentum, not the rate of a configuration quantity
                full = np.concatenate([base_velocity(robot, q, qd, support), qd])
                h = pin.computeCentroidalMomentum(robot.model, robot.model.createData(), q, full)
                np.testing.assert_allclose(J @ qd, h.angular, rtol=0, atol=1e-9)
                continue
            mode, quantity = QUANTITIES[block.name]
            full = np.concatenate([base_velocity(robot, q, qd, support if mode else None), qd])
            expect = fd_rate(robot, q, full, quantity, support)
            np.testing.assert_allclose(J @ qd, expect, rtol=0, atol=2e-6, err_msg=block.name)


def _error(robot, q, quantity, target, support):
    err = []
    for (val, kind), (goal, _) in zip(quantity(robot, q, support), target):
        err.append(goal - val if kind == "vec" else pin.log3(goal @ val.T))
    return float(np.linalg.norm(np.concatenate(err)))


@pytest.mark.parametrize("support", SIDES)
def test_right_hand_sides_drive_the_quantity_to_its_target(robot, ctrl, support):
    """A target off by a small offset: J^+ v over dt closes the error by k dt (to 5 %; a
    wrong sign would open it by k dt)."""
    plan = ctrl.plan
    plan.set_support(support)
    T = plan.targets
    k, dt = 10.0, 0.02
    rng = np.random.default_rng(3)
    o = other(support)
    for q, _ in cases(robot, 5, 11):
        st = ctrl.state.update(measurement(q))
        dp = rng.normal(scale=0.01, size=3)
        dR = pin.exp3(rng.normal(scale=0.05, size=3))
        Rs, ps = st.foot_rot[support].copy(), st.foot_pos[support].copy()
        goals = {}
        t = T["foot_rel"]
        t.gain[0], t.v_ff[:] = k, 0.0
        t.p[:] = Rs.T @ (st.foot_pos[o] + dp - ps)
        t.R[:] = Rs.T @ dR @ st.foot_rot[o]
        goals["foot_rel"] = [(st.foot_pos[o] + dp, "vec"), (dR @ st.foot_rot[o], "rot")]
        t = T["attitude"]
        t.gain[0] = k
        t.R[:] = dR @ st.R_base
        goals["attitude"] = [(t.R.copy(), "rot")]
        t = T["upper_posture"]
        t.gain[0] = k
        t.nominal[:] = q[7:][robot.upper_joints] + rng.normal(scale=0.05, size=len(robot.upper_joints))
        ctrl.theta_ref[:] = q[7:]
        goals["upper_posture"] = [(t.nominal.copy(), "vec")]
        for name, target in goals.items():
            mode, quantity = QUANTITIES[name]
            J, v = write(ctrl, name, st)
            qd = np.linalg.pinv(J) @ v
            full = np.concatenate([base_velocity(robot, q, qd, support if mode else None), qd])
            before = _error(robot, q, quantity, target, support)
            after = _error(robot, pin.integrate(robot.model, q, dt * full), quantity, target, support)
            assert after == pytest.approx((1 - k * dt) * before, rel=0.05), name


def test_aerial_sole_rows_hold_the_offset_from_the_cog(robot, ctrl):
    """In the air: each sole's rows move it to its offset from the COG (the base at rest,
    no base or COG motion measured, so v = k (p_G + d - p) and k log(R R_sole^T))."""
    T = ctrl.plan.targets
    rng = np.random.default_rng(4)
    k, dt = 10.0, 1e-3
    for q, _ in cases(robot, 5, 12):
        st = ctrl.state.update(measurement(q))
        for side in SIDES:
            name = f"foot_{side}_base"
            d0 = st.foot_pos[side] - st.com
            dp = rng.normal(scale=0.01, size=3)
            dR = pin.exp3(rng.normal(scale=0.05, size=3))
            T[name].gain[0] = k
            T[name].d[:] = d0 + dp
            T[name].R[:] = dR @ st.foot_rot[side]
            J, v = write(ctrl, name, st)
            np.testing.assert_allclose(v[:3], k * dp, rtol=0, atol=1e-12)
            np.testing.assert_allclose(v[3:], k * pin.log3(dR), rtol=0, atol=1e-12)
            qd = np.linalg.pinv(J) @ v
            q2 = pin.integrate(robot.model, q, dt * np.concatenate([np.zeros(6), qd]))
            target = [(T[name].d.copy(), "vec"), (T[name].R.copy(), "rot")]
            before = _error(robot, q, sole(side, True), target, None)
            after = _error(robot, q2, sole(side, True), target, None)
            assert after < before, name


def test_aerial_rows_subtract_the_measured_base_motion(robot, ctrl):
    """With the base moving (measured twist), the rows ask the joints to cancel it: for a
    target at the current offset and a COG at rest, J θ̇ = -(v_0 + w_0 x r, w_0)."""
    T = ctrl.plan.targets
    rng = np.random.default_rng(6)
    for q, _ in cases(robot, 3, 14):
        full = np.concatenate([rng.normal(size=6), np.zeros(robot.n_joints)])
        st = ctrl.state.update(measurement(q, full))
        for side in SIDES:
            name = f"foot_{side}_base"
            T[name].d[:] = st.foot_pos[side] - st.com
            T[name].R[:] = st.foot_rot[side]
            _, v = write(ctrl, name, st)
            R = st.R_base
            w, vb = R @ full[3:6], R @ full[:3]
            r = st.foot_pos[side] - st.q[:3]
            np.testing.assert_allclose(v[:3], st.com_vel - vb - np.cross(w, r), atol=1e-12)
            np.testing.assert_allclose(v[3:], -w, atol=1e-12)


def test_cog_rows_carry_the_srv_and_equal_the_robot_cog_jacobian(robot, ctrl):
    """The COG block's v is the SRV target; its J is Robot.cog_jacobian (one formula)."""
    plan = ctrl.plan
    for support in SIDES:
        plan.set_support(support)
        for q, _ in cases(robot, 5, 13):
            st = ctrl.state.update(measurement(q))
            plan.targets["cog"].velocity[:] = (0.1, -0.2, 0.3)
            J, v = write(ctrl, "cog", st)
            np.testing.assert_array_equal(v, (0.1, -0.2, 0.3))
            np.testing.assert_allclose(J, robot.cog_jacobian(q, support), rtol=0, atol=1e-13)


def test_angular_momentum_rhs_drives_the_momentum_to_zero(robot, ctrl):
    plan = ctrl.plan
    plan.set_support("left")
    plan.targets["ang_mom"].gain[0] = 2.0
    rng = np.random.default_rng(5)
    for q, qd in cases(robot, 5, 17):
        full = np.concatenate([rng.normal(size=6), qd])
        st = ctrl.state.update(measurement(q, full))
        _, v = write(ctrl, "ang_mom", st)
        h = pin.computeCentroidalMomentum(robot.model, robot.model.createData(), q, full)
        np.testing.assert_allclose(v, -2.0 * h.angular, rtol=1e-12, atol=1e-12)
