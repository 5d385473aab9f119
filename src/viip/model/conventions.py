"""MuJoCo <-> pinocchio state conversion: the one place the two conventions meet.

Conventions of viip (both sides): z up, gravity along -z, SI units.

| quantity                 | MuJoCo (free joint)            | pinocchio (free flyer)          |
|--------------------------|--------------------------------|---------------------------------|
| base position            | qpos[0:3], world               | q[0:3], world                   |
| base orientation         | qpos[3:7], quaternion w x y z  | q[3:7], quaternion x y z w      |
| base linear velocity     | qvel[0:3], **world** frame     | v[0:3], **base (local)** frame  |
| base angular velocity    | qvel[3:6], base (local) frame  | v[3:6], base (local) frame      |
| joints                   | MJCF tree order                | pinocchio joint order           |

Joint order is matched by joint name once, when the converter is built, so a model
whose two parsers order joints differently still converts correctly.
"""

from __future__ import annotations

import numpy as np

from ..errors import RobotModelError


def quat_wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """Reorder a quaternion from MuJoCo's (w, x, y, z) to pinocchio's (x, y, z, w)."""
    return np.array([q[1], q[2], q[3], q[0]], dtype=float)


def quat_xyzw_to_wxyz(q: np.ndarray) -> np.ndarray:
    """Reorder a quaternion from pinocchio's (x, y, z, w) to MuJoCo's (w, x, y, z)."""
    return np.array([q[3], q[0], q[1], q[2]], dtype=float)


def quat_wxyz_to_matrix(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (world <- body) of a unit quaternion in (w, x, y, z) order."""
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


class StateConverter:
    """Converts full states between a MuJoCo model and a pinocchio model of one robot.

    Both models must have a free root joint (first in MuJoCo's qpos, a free flyer in
    pinocchio) and the same actuated joint names. Built once; each call is a few
    numpy index operations.

    Parameters
    ----------
    mj_model : mujoco.MjModel
    pin_model : pinocchio.Model
        Free-flyer root; joint names equal to the MuJoCo joint names.
    """

    def __init__(self, mj_model, pin_model):
        import mujoco

        if mj_model.njnt < 1 or mj_model.jnt_type[0] != mujoco.mjtJoint.mjJNT_FREE:
            raise RobotModelError("mj_model: the first joint must be a free joint (the floating base)")
        if pin_model.nq < 7 or pin_model.joints[1].shortname() != "JointModelFreeFlyer":
            raise RobotModelError("pin_model: joint 1 must be a free flyer (the floating base)")
        # joint-space index maps: pinocchio joint k (k >= 2) <-> MuJoCo joint by name
        self.joint_names: list[str] = []
        pin_q_idx, mj_q_idx, pin_v_idx, mj_v_idx = [], [], [], []
        for jid in range(2, pin_model.njoints):
            name = pin_model.names[jid]
            if pin_model.nqs[jid] != 1 or pin_model.nvs[jid] != 1:
                raise RobotModelError(f"pin_model: joint '{name}' is not a 1-DOF joint; only revolute/prismatic joints are supported below the base")
            mj_id = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if mj_id < 0:
                raise RobotModelError(f"joint '{name}' of the pinocchio model is missing from the MuJoCo model")
            self.joint_names.append(name)
            pin_q_idx.append(pin_model.idx_qs[jid])
            pin_v_idx.append(pin_model.idx_vs[jid])
            mj_q_idx.append(mj_model.jnt_qposadr[mj_id])
            mj_v_idx.append(mj_model.jnt_dofadr[mj_id])
        self.pin_q_idx = np.array(pin_q_idx, dtype=int)
        self.pin_v_idx = np.array(pin_v_idx, dtype=int)
        #: MuJoCo qpos / qvel addresses of the actuated joints, in pinocchio joint order
        self.mj_q_idx = np.array(mj_q_idx, dtype=int)
        self.mj_v_idx = np.array(mj_v_idx, dtype=int)
        self.nq_pin = pin_model.nq
        self.nv_pin = pin_model.nv
        self.nq_mj = mj_model.nq
        self.nv_mj = mj_model.nv

    # -- configuration ---------------------------------------------------------------
    def q_mj_to_pin(self, qpos: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """pinocchio configuration q (nq_pin) from MuJoCo qpos."""
        q = np.empty(self.nq_pin) if out is None else out
        q[0:3] = qpos[0:3]
        q[3:6] = qpos[4:7]
        q[6] = qpos[3]
        q[self.pin_q_idx] = qpos[self.mj_q_idx]
        return q

    def q_pin_to_mj(self, q: np.ndarray, qpos: np.ndarray) -> np.ndarray:
        """Write pinocchio configuration q into MuJoCo qpos (in place; other entries kept)."""
        qpos[0:3] = q[0:3]
        qpos[3] = q[6]
        qpos[4:7] = q[3:6]
        qpos[self.mj_q_idx] = q[self.pin_q_idx]
        return qpos

    # -- velocity --------------------------------------------------------------------
    def v_mj_to_pin(self, qpos: np.ndarray, qvel: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """pinocchio velocity v (base-frame twist, then joints) from MuJoCo qpos, qvel."""
        v = np.empty(self.nv_pin) if out is None else out
        R = quat_wxyz_to_matrix(qpos[3:7])
        v[0:3] = R.T @ qvel[0:3]  # world -> base frame
        v[3:6] = qvel[3:6]
        v[self.pin_v_idx] = qvel[self.mj_v_idx]
        return v

    def v_pin_to_mj(self, q: np.ndarray, v: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """Write pinocchio velocity v (at configuration q) into MuJoCo qvel (in place)."""
        R = quat_wxyz_to_matrix(quat_xyzw_to_wxyz(q[3:7]))
        qvel[0:3] = R @ v[0:3]  # base -> world frame
        qvel[3:6] = v[3:6]
        qvel[self.mj_v_idx] = v[self.pin_v_idx]
        return qvel
