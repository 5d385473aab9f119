"""The convergence check every solver of the bench passes in the run: from a robot's
standing configuration, the COM target moved by ``OFFSET`` (m), ``STEPS`` steps of 1 ms;
the COM must end within ``TOL`` of the target.

The peers move their COM task's target (pink, mink: :mod:`.peers`; PlaCo, TSID: in their
workers, viip.bench_peers). viip has no COM-target task of its own -- its COG follows the
VIIP and ZMP laws -- so its check runs viip's whole-body resolution as the peers run
theirs, kinematically: :class:`ComTargetPlan` asks the COG block (Eq. 20, 42) for
``K_COG (target - p_G)`` with the other blocks of standing (the other sole held, the torso
attitude, the upper-body posture), a ``viip.Controller`` ticks it (state update, blocks,
damped solve, integration of theta_ref: the tick that is timed), and :class:`FixedSole`
makes each next measurement from theta_ref with the support sole where it was (the base
placed by Eq. 39-40's premise: the support sole at rest).
"""

from __future__ import annotations

import math

import numpy as np

#: the check: COM target moved by OFFSET (m), STEPS steps of DT (s), error <= TOL (m)
OFFSET = (0.01, 0.0, 0.0)
STEPS = 200
DT = 0.001
TOL = 1e-4
#: viip's COG feedback toward the target (1/s): a tenth of the error per 1 ms step
K_COG = 100.0
#: the standing blocks of the check (viip.wbc.blocks.default_blocks' names)
BLOCKS = ("foot_rel", "cog", "attitude", "upper_posture")


class ComTargetPlan:
    """A scheme that drives the COG toward ``target`` (m, world) at ``k_cog`` (1/s), both
    soles planted (the left one the support), the torso and the arms held where ``reset``
    found them. It fills the plan's block targets only (no law, no feed-forward)."""

    phase_names = ("com_target",)
    log_fields: dict = {}

    def __init__(self, k_cog: float = K_COG):
        from ..schemes.base import TaskGains
        self.k_cog = float(k_cog)
        self.tasks = TaskGains()
        self.target = np.zeros(3)
        self.phase = 0
        self.plan = None

    def reset(self, st, plan, dt):
        tk, T = self.tasks, plan.targets
        self.plan = plan
        plan.phase = 0
        plan.support[0] = 0
        plan.active = tuple(b for b in BLOCKS if b in T)
        plan.ff_soles[:] = False
        Rs, Ro = st.foot_rot["left"], st.foot_rot["right"]
        T["foot_rel"].R[:] = Rs.T @ Ro
        T["foot_rel"].p[:] = Rs.T @ (st.foot_pos["right"] - st.foot_pos["left"])
        T["foot_rel"].v_ff[:] = 0.0
        T["foot_rel"].gain[0] = tk.k_foot
        T["attitude"].R[:] = st.R_base
        T["attitude"].gain[0] = tk.k_attitude
        plan.set_weight("attitude", tk.w_attitude)
        if "upper_posture" in T:
            post = T["upper_posture"]
            post.nominal[:] = st.q[7:][post.joints]
            post.gain[0] = tk.k_posture
            plan.set_weight("upper_posture", tk.w_posture)
        self.target[:] = st.com

    def step(self, st):
        v = self.plan.targets["cog"].velocity
        np.subtract(self.target, st.com, out=v)
        v *= self.k_cog
        return self.plan


class FixedSole:
    """Measurements of ``robot`` at rest with its left sole fixed where it is at ``q0``:
    the base placed so that the sole keeps its pose whatever the joints, each sole carrying
    half the weight (sensor axes = sole axes, as on a flat floor)."""

    def __init__(self, robot, q0):
        import pinocchio as pin
        self.pin, self.robot = pin, robot
        self.model = robot.model
        self.data = self.model.createData()
        self.fid = robot.foot_frame_ids["left"]
        pin.framesForwardKinematics(self.model, self.data, q0)
        self.sole0 = self.data.oMf[self.fid].copy()
        self.wrench = np.zeros((2, 6))
        self.wrench[:, 2] = 0.5 * robot.mass * robot.gravity

    def configuration(self, joints) -> np.ndarray:
        pin = self.pin
        q = pin.neutral(self.model)
        q[7:] = joints
        pin.framesForwardKinematics(self.model, self.data, q)
        base = self.sole0 * self.data.oMf[self.fid].inverse()  # world <- base, base at the origin above
        q[:7] = pin.SE3ToXYZQUAT(base)
        return q

    def measure(self, joints, t: float):
        from ..interface import Measurement
        q = self.configuration(joints)
        n = self.robot.n_joints
        return Measurement(t=t, q_joints=q[7:].copy(), v_joints=np.zeros(n), base_pos=q[0:3].copy(),
                           base_quat=q[3:7].copy(), base_linvel=np.zeros(3), base_angvel=np.zeros(3),
                           ankle_wrench=self.wrench.copy())

    def com(self, joints) -> np.ndarray:
        return self.pin.centerOfMass(self.model, self.data, self.configuration(joints))


def viip_com_error(robot, q0, offset=OFFSET, steps: int = STEPS) -> float:
    """|COM - target| (m) after ``steps`` ticks of viip's controller toward the COM of
    ``q0`` moved by ``offset`` (see the module docstring)."""
    from ..wbc.controller import Controller
    world = FixedSole(robot, q0)
    scheme = ComTargetPlan()
    ctrl = Controller(robot, scheme, dt=DT)
    ctrl.reset(world.measure(q0[7:], 0.0))
    target = scheme.target
    target += np.asarray(offset, dtype=float)
    for k in range(steps):
        ctrl.tick(world.measure(ctrl.theta_ref, (k + 1) * DT))
    err = float(np.linalg.norm(world.com(ctrl.theta_ref) - target))
    return err if math.isfinite(err) else math.inf
