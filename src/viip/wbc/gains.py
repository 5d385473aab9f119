"""Joint PD gains of the servo that follows the controller's reference (Command.kp, kd)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError


class Gains:
    """Joint PD gains by joint group (N m/rad, N m s/rad): legs, ankles (the last two
    joints of each leg; default the legs'), and the rest (arms, head: ``arm``)."""

    def __init__(self, kp_leg=60.0, kd_leg=1.0, kp_arm=20.0, kd_arm=0.4, kp_ankle=None, kd_ankle=None):
        self.kp_leg, self.kd_leg = float(kp_leg), float(kd_leg)
        self.kp_arm, self.kd_arm = float(kp_arm), float(kd_arm)
        self.kp_ankle = self.kp_leg if kp_ankle is None else float(kp_ankle)
        self.kd_ankle = self.kd_leg if kd_ankle is None else float(kd_ankle)
        for k, v in vars(self).items():
            if not (math.isfinite(v) and v >= 0):
                raise ParameterError(f"gain {k}: got {v}; must be finite and >= 0")

    def as_dict(self) -> dict:
        return dict(vars(self))

    def fill(self, robot, kp, kd) -> None:
        """Write the per-joint gains of ``robot`` into the arrays ``kp``, ``kd`` (n_joints,)."""
        kp[:] = self.kp_leg
        kd[:] = self.kd_leg
        kp[robot.ankle_joints] = self.kp_ankle
        kd[robot.ankle_joints] = self.kd_ankle
        kp[robot.upper_joints] = self.kp_arm
        kd[robot.upper_joints] = self.kd_arm


class JointGains:
    """Joint PD gains per joint name: ``kp`` (N m/rad) and ``kd`` (N m s/rad), dicts
    {joint name: gain} covering every joint of the robot (``viip.model.profile``)."""

    def __init__(self, kp: dict, kd: dict):
        self.kp, self.kd = {str(j): float(v) for j, v in kp.items()}, {str(j): float(v) for j, v in kd.items()}
        for which, table in (("kp", self.kp), ("kd", self.kd)):
            for j, v in table.items():
                if not (math.isfinite(v) and v >= 0):
                    raise ParameterError(f"gain {which} of joint {j!r}: got {v}; must be finite and >= 0")
        self._cache = None

    def as_dict(self) -> dict:
        return {"kp": dict(self.kp), "kd": dict(self.kd)}

    def fill(self, robot, kp, kd) -> None:
        if self._cache is None or self._cache[0] is not robot:
            missing = [j for j in robot.joint_names if j not in self.kp or j not in self.kd]
            if missing:
                raise ParameterError(f"gains: got none for joints {missing[:4]}; every joint of '{robot.name}' "
                                     "needs kp and kd")
            self._cache = (robot, np.array([self.kp[j] for j in robot.joint_names]),
                           np.array([self.kd[j] for j in robot.joint_names]))
        kp[:] = self._cache[1]
        kd[:] = self._cache[2]
