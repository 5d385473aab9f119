"""Feasibility of a jump from the robot's own limits (viip/feasibility.py)."""

import numpy as np
import pytest

from viip.feasibility import InfeasibleMotion, check_jump, liftoff_joint_speeds, support_torques
from viip.model.posture import standing_posture
from viip.model.loading import load_robot
from viip.sim.harness import MujocoSim
from viip.interface import Command


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


def test_the_papers_jump_and_its_floor_offsets_are_feasible(robot):
    for offset in (-0.02, 0.0, 0.02):
        plan = check_jump(robot, 0.22, 0.05, 0.05, 0.05, 0.22, offset)
        assert plan["liftoff_peak_force_bw"] == pytest.approx(3.0)  # Eq. (11): 1 + 2 z_H / z_d
    assert plan["liftoff_velocity_mps"] == pytest.approx(np.sqrt(2 * 9.81 * 0.05), rel=1e-3)


@pytest.mark.parametrize("args, param, words", [
    ((0.22, 0.05, 0.12, 0.05, 0.22), "--jump-height", "N m at l_knee"),
    ((0.22, 0.08, 0.05, 0.08, 0.22), "--stoop-depth", "cannot reach"),
    ((0.22, 0.06, 0.08, 0.06, 0.22), "--jump-height", "rad/s"),
    ((0.40, 0.05, 0.05, 0.05, 0.22), "--liftoff-height", "cannot reach"),
])
def test_refusals_name_the_limit(robot, args, param, words):
    with pytest.raises(InfeasibleMotion) as exc:
        check_jump(robot, *args)
    assert exc.value.param == param
    assert words in str(exc.value)


def test_static_support_torques_match_the_simulated_servo(robot):
    """1 body weight through the COG: the model's J^T F + gravity torques equal what the
    MuJoCo servo applies to hold the posture (knees and hips, within 10 % or 0.05 N m)."""
    q = standing_posture(robot, 0.20)
    tau = support_torques(robot, q, 1.0)
    sim = MujocoSim(robot)
    sim.set_state(q)
    n = robot.n_joints
    cmd = Command(q[7:].copy(), np.zeros(n), tau.copy(), np.full(n, 60.0), np.full(n, 1.0))
    sim.apply(cmd)
    for _ in range(500):
        sim.step(0.001)
    applied = sim.data.actuator_force[sim.act]
    legs = [robot.joint_names.index(j) for j in ("l_hip_pitch", "l_knee", "l_ankle_pitch", "r_knee")]
    for k in legs:
        assert applied[k] == pytest.approx(tau[k], rel=0.10, abs=0.05), robot.joint_names[k]


def test_liftoff_speeds_scale_with_the_speed(robot):
    q = standing_posture(robot, 0.22)
    a = liftoff_joint_speeds(robot, q, 0.5)
    b = liftoff_joint_speeds(robot, q, 1.0)
    assert np.allclose(b, 2 * a, rtol=1e-3, atol=1e-6)
    assert np.abs(b).max() > 5.0  # the knee turns fast for a 1 m/s lift-off
