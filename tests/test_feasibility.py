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


def test_the_landing_height_keeps_the_force_continuous():
    """Eq. (12)'s spring at its bottom and the standing impedance (III) at rest there push
    the same: m g (1 + v^2 / (g d)) = m (g + omega^2 (h_l - bottom)); capped at the top."""
    from viip.feasibility import landing_height_for
    g, v, d, w, bottom = 9.81, 1.45, 0.2, 14.8, 0.51
    h = landing_height_for(bottom, v, d, w, top=0.71)
    assert g * (1 + v * v / (g * d)) == pytest.approx(g + w * w * (h - bottom), rel=1e-12)
    assert landing_height_for(bottom, v, d, 2.0, top=0.71) == 0.71
    # the paper's case: z_d = z_H = 0.05 m, omega 20 rad/s -> the touchdown height within 1 mm
    assert landing_height_for(0.17, np.sqrt(2 * 9.81 * 0.05), 0.05, 20.0, top=0.22) == pytest.approx(0.22, abs=1e-3)


@pytest.mark.parametrize("rise, omega, zeta", [(0.1, 10.0, 1.1), (0.05, 15.0, 1.2), (0.02, 20.0, 1.05)])
def test_settle_time_matches_the_integrated_impedance(rise, omega, zeta):
    """x'' = -omega^2 x - 2 zeta omega x' from x = -rise at rest: the first time after which
    |x| stays < 2 mm, integrated (semi-implicit Euler, 10 us) against ``settle_time``."""
    from viip.feasibility import settle_time
    dt, x, v, t, last = 1e-5, -rise, 0.0, 0.0, 0.0
    while t < 3.0:
        v += dt * (-omega * omega * x - 2 * zeta * omega * v)
        x += dt * v
        t += dt
        if abs(x) >= 2e-3:
            last = t
    assert settle_time(rise, omega, zeta, 2e-3) == pytest.approx(last, rel=0.03, abs=2e-3)


def test_the_landing_frequency_is_the_lowest_that_settles_in_the_budget():
    from viip.feasibility import landing_omega_for, settle_time
    v, d, zeta, budget = 1.45, 0.2, 1.1, 0.39
    w = landing_omega_for(v, d, 10.0, zeta, budget, 2e-3)
    assert settle_time(v * v / (w * w * d), w, zeta, 2e-3) <= budget
    assert settle_time(v * v / ((w - 0.1) ** 2 * d), w - 0.1, zeta, 2e-3) > budget
    assert landing_omega_for(v, d, 40.0, zeta, budget, 2e-3) == 40.0  # already fast enough: kept
    assert landing_omega_for(0.1, d, 10.0, zeta, -0.5, 2e-3) == 10.0  # no budget: no stiffness helps, kept


def test_lowest_height_is_the_edge_of_the_posture_search(robot):
    from viip.errors import PostureError
    from viip.feasibility import lowest_height
    z = lowest_height(robot, 0.22)
    standing_posture(robot, z)
    with pytest.raises(PostureError):
        standing_posture(robot, z - 3e-3)


def test_the_papers_jump_is_the_default_design_on_hoap1():
    """hoap1's scaled design is the paper's and allowed: no search, no refusal."""
    from viip.feasibility import default_jump_design, searched_jump_design
    from viip.model.profile import load_with_profile
    r = load_with_profile("hoap1")
    assert searched_jump_design(r, r.profile.jump) == (None, None)
    D = default_jump_design(r)
    assert D["refused"] is None
    assert (D["liftoff_height"], D["stoop_depth"], D["jump_height"], D["landing_depth"], D["landing_height"],
            D["landing_omega"]) == (0.22, 0.05, 0.05, 0.05, 0.22, 20.0)


def test_the_searched_design_is_the_largest_the_limits_allow(robot):
    """hoap1 asked for a 0.12 m jump (its knees' torque refuses it at the paper's heights):
    the search returns an allowed design, and 2 mm more at that design is refused."""
    from viip.feasibility import largest_design_at, searched_jump_design
    design = {"liftoff_height": 0.22, "stoop_depth": 0.05, "jump_height": 0.12, "landing_height": 0.22,
              "landing_omega": 20.0}
    D, refused = searched_jump_design(robot, design)
    assert refused is not None and D is not None
    assert 0.0 < D["jump_height"] < 0.12 and D["liftoff_height"] <= 0.22
    check_jump(robot, D["liftoff_height"], D["stoop_depth"], D["jump_height"], D["landing_depth"],
               D["landing_height"])
    more = largest_design_at(robot, D["liftoff_height"], D["stoop_depth"], D["jump_height"] + 2e-3, D["landing_omega"],
                       9.81, 0.0, 1e-3)
    assert more["refusal"] is not None
