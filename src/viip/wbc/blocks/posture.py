"""The upper body's posture: the joints off the legs held at a nominal posture."""

from __future__ import annotations

import numpy as np

from .base import Block, gain_buffer


class PostureTarget:
    """``nominal`` (rad, one per joint of the block): the posture to hold; ``gain`` (1/s)."""

    __slots__ = ("nominal", "gain", "joints")

    def __init__(self, joints: np.ndarray):
        self.joints = joints
        self.nominal = np.zeros(len(joints))
        self.gain = gain_buffer()


class PostureBlock(Block):
    """``θ̇_j = k (nominal_j - θ_ref,j)`` for the joints ``joints`` (J a constant selection).

    It reads the controller's last ``theta_ref`` (the array is given at construction),
    so the posture is held on the reference, not on the noisy encoders."""

    twin = "posture"

    def __init__(self, joints, theta_ref: np.ndarray, name: str = "upper_posture"):
        self.joints = np.asarray(joints, dtype=np.int64)
        super().__init__(name, len(self.joints))
        self.theta_ref = theta_ref

    def new_target(self):
        return PostureTarget(self.joints)

    def init_rows(self, J):
        J[:] = 0.0
        J[np.arange(self.rows), self.joints] = 1.0

    def write(self, state, plan, J, v):
        t = plan.targets[self.name]
        np.subtract(t.nominal, self.theta_ref.take(self.joints), out=v)
        v *= t.gain[0]

    def twin_buffers(self, target, plan):
        return {"nominal": target.nominal, "gain": target.gain, "joints": self.joints, "theta_ref": self.theta_ref}
