"""The peers: the same task stack as viip's standing tick, one differential-IK step of
pink and of mink (``PEERS``) on the same models and configurations, each with its
default QP set-up (daqp through qpsolvers).

A peer is a class in ``PEERS`` built from an :class:`IkProblem`, with ``step(q)``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .setups import CaseSetup, q_of_measurement

#: the posture task's cost (pink and mink): low enough that the COM reaches a target 1 cm
#: away within the convergence check's tolerance (a posture pulled back at 1e-2 leaves the
#: COM 0.3 mm short on hoap1); PlaCo's worker regularizes at 1e-5, TSID's at 1e-4
POSTURE_COST = 1e-3


@dataclass
class IkProblem:
    """What every solver is asked to do on one robot: from each configuration in turn, one
    differential-IK step toward COM = its standing position, both soles = their standing
    poses, torso (floating-base body) orientation = upright as standing, posture = standing.

    q : pinocchio configurations (the standing case's measurements)
    """

    robot: object
    qs: list
    base_frame: str
    dt: float = 0.001
    mj_model: object = None
    mj_feet: dict = field(default_factory=dict)
    mj_feet_type: str = "site"


def base_body_frame(model) -> str:
    import pinocchio as pin
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint == 1:
            return f.name
    raise ValueError("no body frame on the floating base")


def talos_mujoco_model(urdf: Path):
    """Talos in MuJoCo from the same URDF: meshes dropped (only kinematics and inertia
    matter for IK), static links kept as bodies (the soles), a free joint at the root."""
    import mujoco
    text = re.sub(r"<(visual|collision)\b.*?</\1>", "", Path(urdf).read_text(), flags=re.S)
    spec = mujoco.MjSpec.from_string(text)
    spec.compiler.fusestatic = False
    spec.worldbody.first_body().add_freejoint()
    return spec.compile()


def ik_problem(case: CaseSetup, mj_model=None, mj_feet=None, mj_feet_type="site") -> IkProblem:
    """The peers' problem on a standing case: its robot and its measured configurations."""
    robot = case.robot
    qs = [q_of_measurement(robot, m) for m in case.measurements]
    return IkProblem(robot=robot, qs=qs, base_frame=base_body_frame(robot.model), mj_model=mj_model,
                     mj_feet=mj_feet or {}, mj_feet_type=mj_feet_type)


class PinkStep:
    """pink: ``Configuration.update(q)`` (forward kinematics + frame placements), ``solve_ik``
    with solver="daqp" and pink's default limits (configuration + velocity), ``integrate``."""

    name = "pink"

    def __init__(self, prob: IkProblem):
        import pink
        from pink.tasks import ComTask, FrameTask, PostureTask
        robot = prob.robot
        model = robot.model
        q0 = prob.qs[0]
        self.dt = prob.dt
        self.conf = pink.Configuration(model, model.createData(), q0)
        feet = [FrameTask(robot.foot_frames[s], position_cost=1.0, orientation_cost=1.0) for s in ("left", "right")]
        torso = FrameTask(prob.base_frame, position_cost=0.0, orientation_cost=1.0)
        com = ComTask(cost=1.0)
        posture = PostureTask(cost=POSTURE_COST)
        for t in feet + [torso]:
            t.set_target_from_configuration(self.conf)
        com.set_target_from_configuration(self.conf)
        posture.set_target_from_configuration(self.conf)
        self.tasks = [com, *feet, torso, posture]
        self.com, self.q0, self.qs = com, q0.copy(), prob.qs
        self.com0 = np.array(com.target_com, dtype=float)
        self._solve = pink.solve_ik

    def step(self, q):
        conf = self.conf
        conf.update(q)
        v = self._solve(conf, self.tasks, self.dt, solver="daqp")
        return conf.integrate(v, self.dt)

    def converge(self, offset, steps: int) -> float:
        """|COM - target| (m) after ``steps`` steps from the set-up configuration toward
        its COM moved by ``offset`` (m), each step integrated."""
        import pinocchio as pin
        conf = self.conf
        target = self.com0 + np.asarray(offset, dtype=float)
        conf.update(self.q0)
        self.com.set_target(target)
        try:
            for _ in range(steps):
                conf.integrate_inplace(self._solve(conf, self.tasks, self.dt, solver="daqp"), self.dt)
            return float(np.linalg.norm(pin.centerOfMass(conf.model, conf.data, conf.q) - target))
        finally:
            self.com.set_target(self.com0)
            conf.update(self.q0)


class MinkStep:
    """mink: ``Configuration.update(q)`` (mj_kinematics + mj_comPos), ``solve_ik`` with
    solver="daqp" and mink's default limit (configuration), ``integrate``."""

    name = "mink"

    def __init__(self, prob: IkProblem):
        import mink
        import mujoco

        from ..model.conventions import StateConverter
        model = prob.mj_model
        robot = prob.robot
        conv = StateConverter(model, robot.model)
        self.qs_mj = []
        for q in prob.qs:
            qpos = np.zeros(model.nq)
            self.qs_mj.append(conv.q_pin_to_mj(q, qpos))
        self.dt = prob.dt
        self.conf = mink.Configuration(model, self.qs_mj[0])
        base = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.jnt_bodyid[0])
        feet = [mink.FrameTask(prob.mj_feet[s], prob.mj_feet_type, position_cost=1.0, orientation_cost=1.0)
                for s in ("left", "right")]
        torso = mink.FrameTask(base, "body", position_cost=0.0, orientation_cost=1.0)
        com = mink.ComTask(cost=1.0)
        posture = mink.PostureTask(model, cost=POSTURE_COST)
        for t in feet + [torso, posture]:
            t.set_target_from_configuration(self.conf)
        self.com0 = self.conf.data.subtree_com[1].copy()
        com.set_target(self.com0)
        self.tasks = [com, *feet, torso, posture]
        self.com, self.qs = com, self.qs_mj
        self._solve = mink.solve_ik

    def step(self, qpos):
        conf = self.conf
        conf.update(qpos)
        v = self._solve(conf, self.tasks, self.dt, solver="daqp")
        return conf.integrate(v, self.dt)

    def converge(self, offset, steps: int) -> float:
        """|COM - target| (m) after ``steps`` steps from the set-up configuration toward
        its COM moved by ``offset`` (m), each step integrated."""
        conf = self.conf
        target = self.com0 + np.asarray(offset, dtype=float)
        conf.update(self.qs_mj[0])
        self.com.set_target(target)
        try:
            for _ in range(steps):
                conf.integrate_inplace(self._solve(conf, self.tasks, self.dt, solver="daqp"), self.dt)
            return float(np.linalg.norm(conf.data.subtree_com[1] - target))
        finally:
            self.com.set_target(self.com0)
            conf.update(self.qs_mj[0])


#: peer name -> (step class, the PyPI package it needs)
PEERS = {"pink": (PinkStep, "pin-pink"), "mink": (MinkStep, "mink")}


def peer_available(name: str) -> bool:
    """pink or mink (by its name in ``PEERS``) and daqp can be imported."""
    import importlib.util
    mod = {"pink": "pink", "mink": "mink"}[name]
    return importlib.util.find_spec(mod) is not None and importlib.util.find_spec("daqp") is not None

