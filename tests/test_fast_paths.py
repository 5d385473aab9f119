"""The per-tick fast paths compute what the plain formulas compute.

RobotState keeps pinocchio's results as live views and writes everything in place; the
block writers, the feed-forward, the SRV, the ZMP law, the polygon clamp and the
solve's weight cache take shortcuts that must not change a number (beyond rounding).
"""

import math

import numpy as np
import pinocchio as pin
import pytest

from viip.interface import Measurement
from viip.laws.srv import SrvIntegrator
from viip.laws.zmp import ZmpManipulator, cog_accel_ref
from viip.wbc.solve import damped_solve
from viip.wbc.stack import ConstraintStack
from viip.model.loading import load_robot
from viip.model.robot import SIDES
from viip.state import RobotState, quat_xyzw_to_matrix
from viip.laws.support import clamp_to_polygon, support_polygon

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


def random_measurement(robot, rng, quat_scale=1.0):
    quat = rng.normal(size=4)
    quat *= quat_scale / np.linalg.norm(quat)
    return Measurement(float(rng.uniform()), rng.uniform(robot.lower, robot.upper),
                       rng.normal(size=robot.n_joints), rng.uniform(-0.2, 0.2, 3), quat,
                       rng.normal(size=3), rng.normal(size=3),
                       np.array([[1.0, -2.0, 30.0, 0.1, -0.2, 0.05], [-1.0, 0.5, 25.0, -0.1, 0.3, 0.0]]))


def reference_state(robot, m):
    """The quantities of RobotState, computed the plain way on a fresh pinocchio Data."""
    model, data = robot.model, robot.model.createData()
    quat = np.asarray(m.base_quat, float) / np.linalg.norm(m.base_quat)
    q = np.concatenate([m.base_pos, quat, m.q_joints])
    R = quat_xyzw_to_matrix(*quat)
    v = np.concatenate([R.T @ m.base_linvel, m.base_angvel, m.v_joints])
    pin.computeJointJacobians(model, data, q)
    Jcom = pin.jacobianCenterOfMass(model, data, q).copy()
    pin.updateFramePlacements(model, data)
    out = {"q": q, "v": v, "R_base": R, "com": data.com[0].copy(), "Jcom": Jcom, "com_vel": Jcom @ v,
           "gravity_torque": pin.computeGeneralizedGravity(model, data, q)[6:].copy()}
    wrench = np.zeros((2, 6))
    for k, side in enumerate(SIDES):
        fid, sid = robot.foot_frame_ids[side], robot.sensor_frame_ids[side]
        out[f"J_{side}"] = pin.getFrameJacobian(model, data, fid, LWA).copy()
        out[f"pos_{side}"] = data.oMf[fid].translation.copy()
        out[f"rot_{side}"] = data.oMf[fid].rotation.copy()
        Rs = data.oMf[sid].rotation
        f = Rs @ m.ankle_wrench[k, :3]
        n = Rs @ m.ankle_wrench[k, 3:] + np.cross(data.oMf[sid].translation - out[f"pos_{side}"], f)
        wrench[k] = np.concatenate([f, n])
    out["wrench_world"] = wrench
    return out


def test_state_views_follow_every_update(robot):
    rng = np.random.default_rng(3)
    st = RobotState(robot)
    held = {"com": st.com, "Jcom": st.Jcom, "R_base": st.R_base, "gravity_torque": st.gravity_torque,
            "pos_left": st.foot_pos["left"], "rot_right": st.foot_rot["right"], "J_left": st.J_foot["left"]}
    for scale in (1.0, 1.0 + 1e-6, 0.5):  # unit, slightly off, far off the unit sphere
        m = random_measurement(robot, rng, scale)
        st.update(m)
        ref = reference_state(robot, m)
        for name in ("q", "v", "R_base", "com", "Jcom", "com_vel", "gravity_torque", "wrench_world"):
            assert np.allclose(getattr(st, name), ref[name], atol=1e-10, rtol=1e-10), name
        for side in SIDES:
            assert np.allclose(st.J_foot[side], ref[f"J_{side}"], atol=1e-12)
            assert np.allclose(st.foot_pos[side], ref[f"pos_{side}"], atol=1e-12)
            assert np.allclose(st.foot_rot[side], ref[f"rot_{side}"], atol=1e-12)
        # the held references are the same objects and show this tick's values
        assert np.allclose(held["com"], ref["com"]) and np.allclose(held["R_base"], ref["R_base"])
        assert np.allclose(held["pos_left"], ref["pos_left"]) and np.allclose(held["rot_right"], ref["rot_right"])
        assert np.allclose(held["J_left"], ref["J_left"]) and np.allclose(held["gravity_torque"], ref["gravity_torque"])
        assert held["com"] is st.com and held["J_left"] is st.J_foot["left"]
        assert np.allclose(st.R_base @ st.R_base.T, np.eye(3), atol=1e-12)
        # joint-column views
        assert np.array_equal(st.Jj_feet, st.J_feet[:, 6:]) and np.array_equal(st.Jj_com, st.Jcom[:, 6:])
        assert np.array_equal(st.fz, st.wrench_world[:, 2])


def test_srv_zmp_and_cog_accel_fast_paths_equal_the_formulas():
    rng = np.random.default_rng(0)
    law = ZmpManipulator(1.0, 1.5)
    for _ in range(20):
        x, xd, xr = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
        w = float(rng.uniform(1, 10))
        expect = xr + law.k1 * (x - xr) + (law.qsum / w) * xd
        got = law.zmp_ref(x, xd, xr, w)
        assert isinstance(got, np.ndarray) and got.shape == (2,)
        assert np.allclose(got, expect, rtol=1e-15, atol=1e-15)
        assert law.zmp_ref(float(x[0]), float(xd[0]), float(xr[0]), w) == pytest.approx(expect[0], rel=1e-15)
        com, zmp = rng.normal(size=3) * [1, 1, 0.1] + [0, 0, 1.0], rng.normal(size=2)
        a = cog_accel_ref(com, zmp, 0.0, 50.0, 6.0)
        w2 = 50.0 / (6.0 * com[2])
        assert np.allclose(a, [w2 * (com[0] - zmp[0]), w2 * (com[1] - zmp[1]), 50.0 / 6.0 - 9.81], rtol=1e-14)
        assert np.allclose(cog_accel_ref(list(com), list(zmp), 0.0, 50.0, 6.0), a, rtol=0, atol=0)
    for mode in SrvIntegrator.MODES:
        s = SrvIntegrator(0.001, mode=mode, tau=0.02)
        v = np.zeros(3)
        for _ in range(10):
            acc, vm = rng.normal(size=3), rng.normal(size=3)
            if mode == "measured":
                v = vm + acc * 0.001
            else:
                v = v + acc * 0.001
                if mode == "blend":
                    v = v + 0.05 * (vm - v)
            assert np.allclose(s.step(acc, vm), v, rtol=1e-14, atol=1e-15)
    with pytest.raises(ValueError, match="v_measured"):
        SrvIntegrator(0.001, mode="blend").step(np.zeros(3))


def test_clamp_cache_follows_the_polygon_contents():
    half = (0.05, 0.03)
    poly = support_polygon([((0.0, 0.05), 0.0), ((0.0, -0.05), 0.0)], half)
    p = np.array([0.2, 0.0])
    a = clamp_to_polygon(p, poly, 0.004).copy()
    assert a[0] == pytest.approx(0.05 - 0.004)
    poly *= 2.0  # the same array, other contents: the cache must not answer for it
    b = clamp_to_polygon(p, poly, 0.004)
    assert b[0] == pytest.approx(0.1 - 0.004)
    inside = np.array([0.01, 0.02])
    assert np.array_equal(clamp_to_polygon(inside, poly, 0.004), inside)


def test_unchanged_task_weight_keeps_the_scale_and_a_changed_one_applies():
    rng = np.random.default_rng(1)
    st = ConstraintStack(4, {"a": 2, "b": 3})
    st.set_active(("a", "b"))
    st.J("a")[:] = rng.normal(size=(2, 4))
    st.J("b")[:] = rng.normal(size=(3, 4))
    st.v("a")[:] = rng.normal(size=2)
    st.v("b")[:] = rng.normal(size=3)
    st.set_task_weight("b", 0.01)
    x1 = damped_solve(st).theta_dot.copy()
    version = st.weights_version
    st.set_task_weight("b", 0.01)  # unchanged: no rebuild
    assert st.weights_version == version
    assert np.array_equal(damped_solve(st).theta_dot, x1)
    st.set_task_weight("b", 100.0)
    assert st.weights_version == version + 1
    x2 = damped_solve(st).theta_dot
    assert not np.allclose(x1, x2)
    st.set_task_weight("b", np.array([0.01, 0.01, 0.01]))  # an array always applies
    st.set_task_weight("b", 0.01)
    ws = damped_solve(st)
    assert np.allclose(ws.theta_dot, x1, rtol=1e-12)
    assert math.isfinite(ws.damping)
