"""Initial postures: a standing configuration at a commanded COG height (robot-agnostic IK)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import ParameterError, PostureError
from .robot import SIDES, Robot

LOCAL = pin.ReferenceFrame.LOCAL


def standing_posture(robot: Robot, height: float, seed: np.ndarray | None = None,
                     com_offset_xy=(0.0, 0.0), floor_z: float = 0.0, tol: float = 1e-7,
                     max_iter: int = 200, stance_width: float | None = None) -> np.ndarray:
    """Configuration with both soles flat on the floor at their seed x-y and yaw, the base
    upright, upper-body joints at the seed and the COG ``height`` above the floor, centred
    between the soles (plus ``com_offset_xy``). ``stance_width`` (m) places the sole centres
    that far apart laterally, symmetric about their seed midpoint.

    Damped Gauss-Newton on all residuals, joints kept inside their limits.
    Raises ``PostureError`` naming the height when it cannot be reached.
    """
    if not (np.isfinite(height) and height > 0):
        raise ParameterError(f"height: got {height} m; must be finite and > 0")
    model, data = robot.model, robot.model.createData()
    q = (robot.default_seed() if seed is None else np.array(seed, dtype=float)).copy()
    pin.framesForwardKinematics(model, data, q)
    targets = {}
    for side in SIDES:
        oMf = data.oMf[robot.foot_frame_ids[side]]
        yaw = np.arctan2(oMf.rotation[1, 0], oMf.rotation[0, 0])
        R = pin.utils.rpyToMatrix(0.0, 0.0, yaw)
        p = oMf.translation.copy()
        p[2] = floor_z
        targets[side] = pin.SE3(R, p)
    if stance_width is not None:
        if not (np.isfinite(stance_width) and stance_width > 0):
            raise ParameterError(f"stance width: got {stance_width} m; must be finite and > 0")
        mid = 0.5 * (targets["left"].translation + targets["right"].translation)
        for side, sgn in (("left", 1.0), ("right", -1.0)):
            p = targets[side].translation.copy()
            p[1] = mid[1] + sgn * 0.5 * stance_width
            targets[side] = pin.SE3(targets[side].rotation, p)
    com_xy = 0.5 * (targets["left"].translation[:2] + targets["right"].translation[:2]) + np.asarray(com_offset_xy)
    com_target = np.array([com_xy[0], com_xy[1], floor_z + height])
    R_base = pin.utils.rpyToMatrix(0.0, 0.0, pin.utils.matrixToRpy(data.oMi[1].rotation)[2])
    # joints not on a leg keep the seed
    upper = robot.upper_joints
    upper_seed = q[7 + upper].copy()
    lo, hi = robot.lower, robot.upper
    nres = 6 + 6 + 3 + 3 + len(upper)
    r = np.zeros(nres)
    J = np.zeros((nres, model.nv))
    lam = 1e-6
    for it in range(max_iter):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        com = pin.centerOfMass(model, data, q)
        Jc = pin.jacobianCenterOfMass(model, data, q)
        row = 0
        for side in SIDES:
            fid = robot.foot_frame_ids[side]
            err = pin.log6(data.oMf[fid].inverse() * targets[side]).vector
            r[row:row + 6] = err
            J[row:row + 6] = pin.getFrameJacobian(model, data, fid, LOCAL)
            row += 6
        r[row:row + 3] = com_target - com
        J[row:row + 3] = Jc
        row += 3
        r[row:row + 3] = pin.log3(data.oMi[1].rotation.T @ R_base)
        J[row:row + 3] = 0.0
        J[row:row + 3, 3:6] = np.eye(3)
        row += 3
        r[row:] = upper_seed - q[7 + upper]
        J[row:] = 0.0
        J[row + np.arange(len(upper)), 6 + upper] = 1.0
        err = float(np.linalg.norm(r))
        if err < tol:
            return q
        H = J.T @ J + (lam + 1e-3 * err * err) * np.eye(model.nv)
        dv = np.linalg.solve(H, J.T @ r)
        q = pin.integrate(model, q, dv)
        q[7:] = np.clip(q[7:], lo, hi)
    raise PostureError(
        f"height: got {height} m; no standing posture of '{robot.name}' reaches it within the joint limits "
        f"(residual {err:.2e} after {max_iter} iterations)")
