"""The feed-forward torque (Controller, both tick paths) against an independent J^T F.

A scheme asks for a ground force F at a ZMP off the soles' centres; the command's tau_ff
must equal g(q) - sum_i J_i^T w_i, with g(q) from pinocchio's generalized gravity and the
wrenches w_i built here: the soles' shares of F sum to F and their moment about the ZMP
vanishes (the ZMP is where the resultant acts), each share at its sole's place along the
line of the soles. Sides cannot be swapped: the two soles carry different shares.
"""

import numpy as np
import pinocchio as pin
import pytest

from viip import core as core_mod
from viip.model.posture import standing_posture
from viip.model.loading import load_robot
from viip.model.robot import SIDES
from viip.schemes.base import Scheme
from viip.wbc.controller import Controller

from test_blocks import measurement

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Wrench(Scheme):
    """Holds the posture and asks for a fixed ground wrench."""

    phase_names = ("hold",)

    def __init__(self, force, zmp_offset, soles):
        super().__init__()
        self.force, self.offset, self.soles = force, np.asarray(zmp_offset), soles

    def reset(self, st, plan, dt):
        self._reset_common(st, plan, dt)

    def step(self, st):
        centre = np.mean([st.foot_pos[s][:2] for s in SIDES], axis=0)
        self.plan_contact(st, np.zeros(3))
        self.plan.set_feedforward(self.force, centre + self.offset, self.soles)
        return self.plan


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


def expected_tau(robot, q, force, zmp, soles):
    model, data = robot.model, robot.model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    tau = pin.computeGeneralizedGravity(model, data, q)[6:].copy()
    pos = {s: data.oMf[robot.foot_frame_ids[s]].translation.copy() for s in SIDES}
    if len(soles) == 2:  # shares by where the ZMP projects on the segment between the soles
        d = (pos["right"] - pos["left"])[:2]
        share = {"right": float(np.clip((zmp - pos["left"][:2]) @ d / (d @ d), 0, 1))}
        share["left"] = 1.0 - share["right"]
    else:
        share = {soles[0]: 1.0}
    total_f, total_m = np.zeros(3), np.zeros(3)
    point = sum(share[s] * pos[s][:2] for s in share)  # where the shares' centres average
    for s, a in share.items():
        f = a * np.asarray(force)
        at = np.array([*(pos[s][:2] + (zmp - point)), pos[s][2]])  # the share acts at ZMP-relative place
        w = np.concatenate([f, np.cross(at - pos[s], f)])  # its wrench about the sole centre
        J = pin.getFrameJacobian(model, data, robot.foot_frame_ids[s], LWA)[:, 6:]
        tau -= J.T @ w
        total_f += f
        total_m += np.cross(at - np.array([*zmp, at[2]]), f)
    # the resultant: F, with no horizontal moment about the ZMP
    np.testing.assert_allclose(total_f, force, atol=1e-12)
    np.testing.assert_allclose(total_m[:2], 0.0, atol=1e-12)
    return tau


@pytest.mark.parametrize("core", [False, True])
@pytest.mark.parametrize("soles", [("left", "right"), ("left",), ("right",)])
def test_feedforward_is_gravity_minus_the_soles_wrench(robot, soles, core):
    if core and not core_mod.AVAILABLE:
        pytest.skip(core_mod.status())
    q = standing_posture(robot, 0.22)
    force, offset = np.array([3.0, -2.0, 70.0]), np.array([0.015, 0.012])
    ctrl = Controller(robot, Wrench(force, offset, soles), core=core)
    m = measurement(q)
    ctrl.reset(m)
    tau = ctrl.tick(m).tau_ff.copy()
    st = ctrl.state
    zmp = np.mean([st.foot_pos[s][:2] for s in SIDES], axis=0) + offset
    np.testing.assert_allclose(tau, expected_tau(robot, q, force, zmp, soles), rtol=0, atol=1e-10)
