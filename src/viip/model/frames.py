"""The kinematic tree of a compiled MuJoCo model as the scene builder needs it: which
moving body each body or site is rigidly attached to, and where (4x4 placements, m).

A *moving* body is one with joints, or the robot's root (the first body of the worldbody,
which gets the free joint). Static bodies (URDF fixed links kept with ``fusestatic`` off)
belong to their nearest moving ancestor, where MuJoCo fuses them at compile time.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np


def pose(pos, quat_wxyz) -> np.ndarray:
    """4x4 homogeneous transform from a position (m) and a unit quaternion (w, x, y, z)."""
    T = np.eye(4)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, np.asarray(quat_wxyz, dtype=float))
    T[:3, :3] = R.reshape(3, 3)
    T[:3, 3] = pos
    return T


def quat_of(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) of a rotation matrix."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).reshape(9))
    return q


def inverse(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform."""
    Ti = np.eye(4)
    Ti[:3, :3] = T[:3, :3].T
    Ti[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return Ti


@dataclass
class Frame:
    """A body or site of the robot, seen from the moving body it is rigidly attached to."""

    name: str
    kind: str  # "body" or "site"
    body: int  # the body it is attached to (a body: itself)
    moving: int  # its moving body
    placement: np.ndarray  # 4x4 pose in the moving body's frame


class Tree:
    """Bodies and sites of the robot (the subtree of body 1) of a compiled model.

    Attributes
    ----------
    model : mujoco.MjModel
    root : int — the robot's root body (1)
    bodies : list[int] — the robot's bodies, parents before children
    moving : (nbody,) int — each body's moving body (itself when it moves)
    in_moving : list of 4x4 — each body's pose in its moving body's frame
    world : list of 4x4 — each body's world pose at the model's reference configuration
    frames : dict name -> Frame — the robot's named bodies, then its named sites
    """

    def __init__(self, model: mujoco.MjModel):
        if model.nbody < 2:
            raise ValueError("model: no body in the worldbody")
        self.model = model
        self.root = 1
        parent = model.body_parentid
        self.bodies = [b for b in range(1, model.nbody) if self._under_root(b)]
        self._robot = set(self.bodies)
        self.moving = np.arange(model.nbody)
        self.in_moving = [np.eye(4) for _ in range(model.nbody)]
        self.world = [np.eye(4) for _ in range(model.nbody)]
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        for b in range(1, model.nbody):
            self.world[b] = pose(data.xpos[b], data.xquat[b])
        for b in self.bodies:
            if b != self.root and model.body_jntnum[b] == 0:
                p = parent[b]
                self.moving[b] = self.moving[p]
                self.in_moving[b] = self.in_moving[p] @ pose(model.body_pos[b], model.body_quat[b])
        self.frames: dict[str, Frame] = {}
        for b in self.bodies:
            name = model.body(b).name
            if name:
                self.frames[name] = Frame(name, "body", b, int(self.moving[b]), self.in_moving[b])
        for s in range(model.nsite):
            b = int(model.site_bodyid[s])
            name = model.site(s).name
            if b in self._robot and name and name not in self.frames:
                T = self.in_moving[b] @ pose(model.site_pos[s], model.site_quat[s])
                self.frames[name] = Frame(name, "site", b, int(self.moving[b]), T)

    def _under_root(self, b: int) -> bool:
        parent = self.model.body_parentid
        while b > self.root:
            b = parent[b]
        return b == self.root

    def name(self, body: int) -> str:
        return self.model.body(body).name

    def is_ancestor(self, a: int, b: int) -> bool:
        """True when body ``a`` is ``b`` or one of its ancestors."""
        parent = self.model.body_parentid
        while b > 0:
            if b == a:
                return True
            b = parent[b]
        return a == 0

    def moving_bodies(self) -> list[int]:
        return [b for b in self.bodies if self.moving[b] == b]

    def leaves(self) -> list[int]:
        """Moving bodies with no moving descendant (the ends of the kinematic chains)."""
        mov = self.moving_bodies()
        has_child = {self.moving[self.model.body_parentid[b]] for b in mov if b != self.root}
        return [b for b in mov if b not in has_child]

    def world_of(self, frame: Frame) -> np.ndarray:
        """World pose of a frame at the reference configuration."""
        return self.world[frame.moving] @ frame.placement

    def collision_geoms(self, moving: int) -> list[int]:
        """Geoms that take part in contacts (contype or conaffinity set) attached, directly or
        through static bodies, to the moving body ``moving``."""
        m = self.model
        return [g for g in range(m.ngeom) if self.moving[m.geom_bodyid[g]] == moving
                and (m.geom_contype[g] or m.geom_conaffinity[g]) and m.geom_bodyid[g] in self._robot]

    def geom_in_moving(self, g: int) -> np.ndarray:
        """Pose of geom ``g`` in its moving body's frame."""
        m = self.model
        return self.in_moving[m.geom_bodyid[g]] @ pose(m.geom_pos[g], m.geom_quat[g])
