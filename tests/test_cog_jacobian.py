"""COG Jacobian with the support foot fixed (appendix, Eq. 35-42).

Checked two independent ways over 100+ random configurations and both feet:
1. against pinocchio's full jacobianCenterOfMass with the base eliminated through the
   support foot's 6-D constraint J_F,base v_base + J_F,joints theta_dot = 0;
2. against central finite differences of the COG while the support foot is held fixed
   (the base is re-placed so that the sole frame keeps its world pose).
"""

import numpy as np
import pinocchio as pin
import pytest

from viip.model.loading import load_robot
from viip.model.robot import SIDES


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


def random_configurations(robot, n, seed):
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    for _ in range(n):
        q = robot.neutral()
        q[:3] = rng.uniform(-0.5, 0.5, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        q[7:] = rng.uniform(lo, hi)
        yield q


def eliminated_com_jacobian(robot, q, side):
    """Reference: full COM Jacobian, base velocity eliminated through the foot's 6-D constraint."""
    model, data = robot.model, robot.model.createData()
    Jc = pin.jacobianCenterOfMass(model, data, q)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    JF = pin.getFrameJacobian(model, data, robot.foot_frame_ids[side], pin.ReferenceFrame.LOCAL)
    # J_F,b v_b + J_F,j qd = 0  ->  v_b = -J_F,b^-1 J_F,j qd
    E = np.linalg.solve(JF[:, :6], JF[:, 6:])
    return Jc[:, 6:] - Jc[:, :6] @ E


def com_with_foot_fixed(robot, q0, side, dtheta):
    """COG after changing the joints by dtheta while the sole keeps its world pose."""
    model, data = robot.model, robot.model.createData()
    fid = robot.foot_frame_ids[side]
    pin.framesForwardKinematics(model, data, q0)
    oMf = data.oMf[fid].copy()
    q = q0.copy()
    q[7:] += dtheta
    pin.framesForwardKinematics(model, data, q)
    oMb = data.oMi[1]
    bMf = oMb.inverse() * data.oMf[fid]
    new_oMb = oMf * bMf.inverse()
    q[:3] = new_oMb.translation
    q[3:7] = pin.Quaternion(new_oMb.rotation).coeffs()
    return pin.centerOfMass(model, data, q)


@pytest.mark.parametrize("side", SIDES)
def test_cog_jacobian_matches_base_elimination(robot, side):
    worst = 0.0
    for q in random_configurations(robot, 100, seed=1 if side == "left" else 2):
        J = robot.cog_jacobian(q, side)
        assert J.shape == (3, robot.n_joints)
        worst = max(worst, np.abs(J - eliminated_com_jacobian(robot, q, side)).max())
    assert worst <= 1e-8, worst


@pytest.mark.parametrize("side", SIDES)
def test_cog_jacobian_matches_finite_differences(robot, side):
    h = 1e-6
    worst = 0.0
    for q in random_configurations(robot, 100, seed=3 if side == "left" else 4):
        J = robot.cog_jacobian(q, side)
        Jfd = np.empty_like(J)
        for k in range(robot.n_joints):
            d = np.zeros(robot.n_joints)
            d[k] = h
            Jfd[:, k] = (com_with_foot_fixed(robot, q, side, d) - com_with_foot_fixed(robot, q, side, -d)) / (2 * h)
        worst = max(worst, np.abs(J - Jfd).max())
    assert worst <= 1e-6, worst


def test_cog_jacobian_rejects_bad_input(robot):
    q = robot.neutral()
    with pytest.raises(ValueError, match="support"):
        robot.cog_jacobian(q, "middle")
    with pytest.raises(ValueError, match="q: got shape"):
        robot.cog_jacobian(q[:-1], "left")
    bad = q.copy()
    bad[8] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        robot.cog_jacobian(bad, "left")
