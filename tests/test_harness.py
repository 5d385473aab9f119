"""The MuJoCo harness and the state converter: conventions, sensors, truth.

- q/v round trips MuJoCo -> pinocchio -> MuJoCo are exact;
- the velocity convention is right: pinocchio's COG velocity from the converted v equals
  MuJoCo's subtree linear velocity (world), for a moving, rotating base;
- the ankle F/T sensors, in the Measurement convention, carry the robot's weight when it
  stands, and the ZMP the controller computes from them matches the centre of pressure of
  MuJoCo's contact forces (truth);
- the PD servo realized in the actuators applies kp (ref - q) + kd (ref_dot - qd) + tau_ff.
"""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from viip.interface import Command
from viip.model.posture import standing_posture
from viip.model.loading import load_robot
from viip.sim.harness import MujocoSim
from viip.state import RobotState


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap1")


@pytest.fixture(scope="module")
def q_stand(robot):
    return standing_posture(robot, 0.22)


def random_state(robot, rng):
    q = robot.neutral()
    q[:3] = rng.uniform(-0.3, 0.3, 3)
    quat = rng.normal(size=4)
    q[3:7] = quat / np.linalg.norm(quat)
    q[7:] = rng.uniform(robot.lower, robot.upper)
    v = rng.normal(size=robot.nv)
    return q, v


def test_state_round_trip_and_velocity_convention(robot):
    sim = MujocoSim(robot)
    rng = np.random.default_rng(0)
    data = robot.model.createData()
    for _ in range(20):
        q, v = random_state(robot, rng)
        sim.set_state(q, v)
        q2 = sim.conv.q_mj_to_pin(sim.data.qpos)
        v2 = sim.conv.v_mj_to_pin(sim.data.qpos, sim.data.qvel)
        assert np.allclose(q2, q, atol=1e-12)
        assert np.allclose(v2, v, atol=1e-12)
        mujoco.mj_subtreeVel(sim.model, sim.data)
        pin.centerOfMass(robot.model, data, q, v)
        assert np.allclose(data.vcom[0], sim.data.subtree_linvel[sim.base_body], atol=1e-9)
        assert np.allclose(data.com[0], sim.data.subtree_com[sim.base_body], atol=1e-9)


def settle(sim, robot, q, seconds=0.3, kp=60.0, kd=1.0, floor_z=0.0):
    """Hold q with the actuator PD (no controller) and let the contacts settle."""
    n = robot.n_joints
    cmd = Command(q[7:].copy(), np.zeros(n), np.zeros(n), np.full(n, kp), np.full(n, kd))
    sim.set_state(q, floor_z=floor_z)
    sim.apply(cmd)
    for _ in range(int(seconds / 0.001)):
        sim.step(0.001)
    return cmd


def test_ankle_sensors_and_measured_zmp_match_truth(robot, q_stand):
    sim = MujocoSim(robot)
    settle(sim, robot, q_stand)
    m = sim.measure()
    st = RobotState(robot).update(m)
    mg = robot.mass * robot.gravity
    # the feet (below the sensors) weigh a little: the sensors carry the rest
    foot_mass = sum(sim.model.body_subtreemass[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, f"{s}_foot")]
                    for s in "lr")
    assert st.fz.sum() == pytest.approx(mg - foot_mass * robot.gravity, rel=0.01)
    assert st.in_contact.all()
    # truth: centre of pressure of all floor contacts
    cop_num = np.zeros(2)
    fz = 0.0
    cf = np.zeros(6)
    for i in range(sim.data.ncon):
        c = sim.data.contact[i]
        mujoco.mj_contactForce(sim.model, sim.data, i, cf)
        f = c.frame.reshape(3, 3).T @ cf[:3]
        fz += abs(f[2])
        cop_num += abs(f[2]) * c.pos[:2]
    cop = cop_num / fz
    truth = {k: np.zeros(s) for k, s in (("com", 3), ("com_vel", 3), ("ang_mom", 3), ("grf", 3),
                                         ("sole_pos", (2, 3)), ("sole_yaw", 2), ("tau", robot.n_joints))}
    truth.update(contact=np.zeros(2, bool), torso_tilt=np.zeros(()), floor_z=np.zeros(()),
                 tau_clipped=np.zeros((), int))
    bad = sim.truth(truth)
    assert bad < 0
    assert truth["grf"][2] == pytest.approx(mg, rel=0.01)
    assert truth["contact"].all()
    # the measured ZMP ignores the feet's own weight: within 2 mm of the true COP
    assert np.linalg.norm(st.zmp - cop) < 2e-3, (st.zmp, cop)


def test_actuator_pd_law(robot, q_stand):
    sim = MujocoSim(robot)
    sim.set_state(q_stand)
    n = robot.n_joints
    rng = np.random.default_rng(1)
    cmd = Command(q_stand[7:] + rng.uniform(-0.02, 0.02, n), rng.uniform(-0.1, 0.1, n),
                  rng.uniform(-0.2, 0.2, n), np.full(n, 30.0), np.full(n, 0.5))
    sim.apply(cmd)
    mujoco.mj_forward(sim.model, sim.data)
    qj = sim.data.qpos[sim.conv.mj_q_idx]
    vj = sim.data.qvel[sim.conv.mj_v_idx]
    expected = cmd.kp * (cmd.theta_ref - qj) + cmd.kd * (cmd.theta_dot_ref - vj) + cmd.tau_ff
    expected = np.clip(expected, -sim.tau_limit, sim.tau_limit)
    assert np.allclose(sim.data.actuator_force[sim.act], expected, atol=1e-9)


def test_floor_moves_with_its_mocap_body(robot, q_stand):
    sim = MujocoSim(robot)
    q = q_stand.copy()
    q[2] += 0.01
    settle(sim, robot, q, seconds=0.3, floor_z=0.01)
    sole_z = sim.data.site_xpos[sim.sole_site[0], 2]
    assert sole_z == pytest.approx(0.01, abs=2e-3)


def _sole_contact_fz(sim, side):
    """Truth: the floor's vertical force on one sole box, summed over its contacts."""
    gid = sim.sole_geom[side]
    cf = np.zeros(6)
    fz = 0.0
    for i in range(sim.data.ncon):
        c = sim.data.contact[i]
        if gid not in (c.geom1, c.geom2):
            continue
        mujoco.mj_contactForce(sim.model, sim.data, i, cf)
        fz += abs((c.frame.reshape(3, 3).T @ cf[:3])[2])
    return fz


@pytest.mark.parametrize("shift", [0.02, -0.02])
def test_each_ankle_sensor_reads_its_own_sole_under_an_asymmetric_load(robot, shift):
    """The COG held 2 cm toward one sole: each side's sensor (in the controller's world
    frame) carries that sole's contact force less that foot's weight, and the measured
    ZMP sits on the loaded side -- left and right cannot be swapped unnoticed."""
    q = standing_posture(robot, 0.22, com_offset_xy=(0.0, shift))
    sim = MujocoSim(robot)
    settle(sim, robot, q)
    st = RobotState(robot).update(sim.measure())
    for k, side in enumerate(("left", "right")):
        body = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, f"{side[0]}_foot")
        foot_weight = sim.model.body_subtreemass[body] * robot.gravity
        assert st.fz[k] == pytest.approx(_sole_contact_fz(sim, side) - foot_weight, rel=0.02, abs=0.05), side
    truth = {k: np.zeros(s) for k, s in (("com", 3), ("com_vel", 3), ("ang_mom", 3), ("grf", 3), ("sole_fz", 2),
                                         ("sole_pos", (2, 3)), ("sole_yaw", 2), ("tau", robot.n_joints))}
    truth.update(contact=np.zeros(2, bool), torso_tilt=np.zeros(()), floor_z=np.zeros(()),
                 tau_clipped=np.zeros((), int))
    sim.truth(truth)  # the logged per-sole force is that sole's contact force
    np.testing.assert_allclose(truth["sole_fz"], [_sole_contact_fz(sim, s) for s in ("left", "right")], rtol=1e-12)
    assert truth["sole_fz"].sum() == pytest.approx(truth["grf"][2], rel=1e-12)
    loaded, light = (0, 1) if shift > 0 else (1, 0)
    assert st.fz[loaded] > 1.1 * st.fz[light]  # (stiff legs on two soles share it unevenly)
    mid = 0.5 * (st.foot_pos["left"][1] + st.foot_pos["right"][1])
    assert (st.zmp[1] - mid) * shift > 0.0
