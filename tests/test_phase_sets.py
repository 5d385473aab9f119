"""One controller, phase-dependent constraint sets (Section 3): the active set is the phase.

In contact the stack carries the COG SRV block (Eq. 20) with the support sole eliminated
(Eq. 42); in the air it never does (the COG is uncontrollable) and posture blocks hold
each sole relative to the base instead.
"""

import numpy as np
import pinocchio as pin
import pytest

from viip.wbc.controller import Controller
from viip.model.posture import standing_posture
from viip.model.loading import load_robot
from viip.schemes.base import Scheme
from viip.schemes.stand import StandScheme
from viip.sim.harness import MujocoSim

#: a closed loop in MuJoCo: run on both tick paths (make test also runs it with VIIP_NO_CORE=1)
pytestmark = pytest.mark.closed_loop


class AerialHold(Scheme):
    """Test scheme: in the air, move the soles to targets relative to the base."""

    phase_names = ("aerial",)

    def reset(self, st, plan, dt):
        self._reset_common(st, plan, dt)
        self.hold_feet_under_com(st)
        # target: both soles 2 cm closer to the COG than at the start
        for side in ("left", "right"):
            plan.targets[f"foot_{side}_base"].d[2] += 0.02

    def step(self, st):
        self.plan_aerial()
        return self.plan


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


def test_aerial_set_has_no_cog_block_and_tracks_foot_posture(robot):
    q = standing_posture(robot, 0.22)
    q[2] += 0.5  # high in the air: a long free fall, no contact
    sim = MujocoSim(robot)
    sim.set_state(q)
    ctrl = Controller(robot, AerialHold())
    ctrl.reset(sim.measure())
    for _ in range(250):
        cmd = ctrl.tick(sim.measure())
        assert "cog" not in ctrl.stack.active()
        sim.apply(cmd)
        sim.step(ctrl.dt)
    st = ctrl.state.update(sim.measure())
    assert not st.in_contact.any()
    for side in ("left", "right"):
        target = ctrl.plan.targets[f"foot_{side}_base"]
        R_t, d_t = target.R, target.d
        d = st.foot_pos[side] - st.com
        assert np.linalg.norm(d - d_t) < 2e-3, (side, d, d_t)
        assert np.linalg.norm(pin.log3(R_t.T @ st.foot_rot[side])) < 0.02


def test_contact_set_carries_the_cog_block(robot):
    q = standing_posture(robot, 0.22)
    sim = MujocoSim(robot)
    sim.set_state(q)
    ctrl = Controller(robot, StandScheme(0.22))
    ctrl.reset(sim.measure())
    ctrl.tick(sim.measure())
    active = ctrl.stack.active()
    assert "cog" in active and "foot_rel" in active
    assert "foot_left_base" not in active
    # the COG block rows are Eq. (42) for the eliminated support sole
    J = ctrl.stack.J("cog")
    assert np.allclose(J, robot.cog_jacobian(ctrl.state.q, "left"), atol=1e-12)


def test_an_active_set_selected_outside_the_controller_is_selected_again(robot):
    """The tick skips selecting the plan's set when it is the last tick's; a set selected on
    the stack in between (a user's, a feasibility check's) must not be solved with."""
    sim = MujocoSim(robot)
    sim.set_state(standing_posture(robot, 0.22))
    a, b = Controller(robot, StandScheme(0.22)), Controller(robot, StandScheme(0.22))
    m = sim.measure()
    a.reset(m)
    b.reset(m)
    for k in range(40):
        m = sim.measure()
        if k % 3 == 1:
            a.stack.set_active(("cog",))
        ca, cb = a.tick(m), b.tick(m)
        assert a.stack.active() == b.stack.active()
        np.testing.assert_array_equal(ca.theta_dot_ref, cb.theta_dot_ref)
        np.testing.assert_array_equal(ca.tau_ff, cb.tau_ff)
        sim.apply(cb)
        sim.step(b.dt)
