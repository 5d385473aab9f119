"""PlaCo as a benchmark peer: a worker run with ``.venv-placo/bin/python`` (PlaCo 0.10.2 on pin
3.8.0), driven over JSON lines (protocol: worker_common.py). Never imports viip.

The problem (PlaCo's ``KinematicsSolver``, set up as PlaCo's humanoid example does): one QP over
the configuration displacement dq (nv variables) per step, every task soft (weighted least
squares, each task asking for its whole error to vanish in this step):

- COM position (weight 1),
- both soles, position and orientation (frame tasks, weights 1, 1),
- torso orientation (the floating-base body; weight 1),
- posture: every joint toward q0 (joints task, weight 1e-5, as PlaCo's example regularizes),

with PlaCo's joint-limit inequalities on (velocity limits off; PlaCo's default dq
regularization). One step = ``robot.update_kinematics()`` + ``solver.solve(True)`` (solve and
apply: PlaCo integrates q itself).

``python placo_worker.py --smoke HOAP1_MJCF`` checks the install (setup.sh runs it).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np

import worker_common as wc

#: task weights (PlaCo soft tasks)
W_COM = 1.0
W_FOOT = (1.0, 1.0)  # position, orientation
W_TORSO = 1.0
W_POSTURE = 1e-5


def _stripped_urdf(urdf: str) -> str:
    """The URDF text without its visual and collision elements (PlaCo would load their meshes;
    only kinematics and inertia matter here)."""
    return re.sub(r"<(visual|collision)\b.*?</\1>", "", Path(urdf).read_text(), flags=re.S)


def load_robot(robot: str, paths: dict):
    """PlaCo's RobotWrapper of hoap1 (viip's MJCF, PlaCo's MJCF flag) or Talos (URDF)."""
    import placo
    if robot == "hoap1":
        return placo.RobotWrapper(str(paths["mjcf"]), placo.Flags.mjcf | placo.Flags.ignore_collisions)
    urdf = str(paths["urdf"])
    return placo.RobotWrapper(urdf, placo.Flags.ignore_collisions, _stripped_urdf(urdf))


class PlacoPeer:
    """One robot's task stack in PlaCo's KinematicsSolver (see the module docstring)."""

    def __init__(self, msg: dict):
        import placo
        import pinocchio as pin
        self.placo, self.pin = placo, pin
        opt = wc.options(msg)
        self.opt = opt
        self.robot = robot = load_robot(msg["robot"], msg.get("paths", {}))
        model = robot.model
        feet = [opt["feet"][s] for s in wc.SIDES]
        wc.check_frames(model, feet + [opt["torso_frame"]])
        self.q0 = wc.map_configuration(model, msg["q0"], msg["joint_names"], opt["torso_frame"],
                                       opt.get("base_placement"))
        robot.state.q = self.q0.copy()
        robot.state.qd = np.zeros(model.nv)
        robot.update_kinematics()

        solver = placo.KinematicsSolver(robot)
        solver.dt = opt["dt"]
        solver.enable_joint_limits(True)
        solver.enable_velocity_limits(False)
        self.com0 = np.array(robot.com_world())
        self.com_task = solver.add_com_task(self.com0.copy())
        self.com_task.configure("com", "soft", W_COM)
        for side, frame in zip(wc.SIDES, feet):
            task = solver.add_frame_task(frame, robot.get_T_world_frame(frame))
            task.configure(f"{side}_sole", "soft", *W_FOOT)
        torso = solver.add_orientation_task(opt["torso_frame"], robot.get_T_world_frame(opt["torso_frame"])[:3, :3])
        torso.configure("torso", "soft", W_TORSO)
        posture = solver.add_joints_task()
        posture.set_joints({name: float(robot.get_joint(name)) for name in robot.joint_names()})
        posture.configure("posture", "soft", W_POSTURE)
        self.solver = solver
        self.feet = feet

    def setup(self) -> dict:
        import placo
        robot, solver = self.robot, self.solver
        self.step()  # one solve: the problem's sizes are known after it
        prob = solver.problem
        sizes = {"variables": int(prob.n_variables), "equalities": int(prob.n_equalities),
                 "inequalities": int(prob.n_inequalities)}
        self.reset()
        feet = {s: robot.get_T_world_frame(f)[:3, 3].tolist() for s, f in zip(wc.SIDES, self.feet)}
        version = getattr(placo, "__version__", None) or wc.dist_version("placo")
        return {"nv": int(robot.model.nv), **sizes, "com": self.com0.tolist(), "feet": feet,
                "versions": f"placo {version}, pinocchio {self.pin.__version__}",
                "tasks": (f"QP over dq; soft: COM {W_COM:g}, soles {W_FOOT[0]:g}/{W_FOOT[1]:g} (pos/ori), "
                          f"torso orientation {W_TORSO:g}, posture {W_POSTURE:g}; joint limits on")}

    def reset(self):
        """Back to the set-up configuration (not timed)."""
        self.robot.state.q = self.q0.copy()

    def step(self):
        self.robot.update_kinematics()
        self.solver.solve(True)

    def converge(self, offset, steps: int) -> float:
        self.reset()
        target = self.com0 + offset
        self.com_task.target_world = target
        try:
            for _ in range(steps):
                self.step()
            self.robot.update_kinematics()
            return float(np.linalg.norm(np.array(self.robot.com_world()) - target))
        finally:
            self.com_task.target_world = self.com0.copy()
            self.reset()


if __name__ == "__main__":
    sys.exit(wc.main(PlacoPeer))
