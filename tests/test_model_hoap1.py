"""The bundled HOAP-1 model (src/viip/robots/hoap1/hoap1.xml), read by MuJoCo and pinocchio.

1. Both parsers agree on total mass, whole-body COG and the sole-site poses at random
   configurations (random base position, random unit quaternion, joints within limits).
2. pinocchio's COG velocity equals MuJoCo's (mj_subtreeVel and a finite difference
   under mj_integratePos) for random q, v.
3. Structure: joint names / order / axes / limits (radians), torque limits
   (pinocchio effortLimit = actuatorfrcrange = actuator forcerange), actuators, sensors,
   velocity limits, no floor in the pinocchio model, q = 0 stands on z = 0.
4. Physics: the robot held in a crouch (COG 0.22 m) by the PD servos at a 1 ms step
   for 1 s: sole penetration <= 2 mm, sole slip <= 0.5 mm, only the soles touch the
   floor; the mocap floor moves the contact surface.

Offline and fast (a few seconds).
"""

from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import viip
from viip.model.conventions import StateConverter

MODEL_PATH = Path(viip.__file__).parent / "robots/hoap1/hoap1.xml"

SIDES = ("l", "r")
LEG = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
ARM = ("shoulder_pitch", "shoulder_roll", "elbow_yaw", "elbow_pitch")
JOINTS = [f"{s}_{j}" for s in SIDES for j in LEG] + [f"{s}_{j}" for s in SIDES for j in ARM]
AXES = {"hip_yaw": (0, 0, 1), "hip_roll": (1, 0, 0), "hip_pitch": (0, 1, 0), "knee": (0, 1, 0),
        "ankle_pitch": (0, 1, 0), "ankle_roll": (1, 0, 0), "shoulder_pitch": (0, 1, 0),
        "shoulder_roll": (1, 0, 0), "elbow_yaw": (0, 0, 1), "elbow_pitch": (0, 1, 0)}
TORQUE = {"hip_yaw": 4.0, "hip_roll": 6.0, "hip_pitch": 10.0, "knee": 10.0, "ankle_pitch": 10.0,
          "ankle_roll": 6.0, "shoulder_pitch": 3.0, "shoulder_roll": 3.0, "elbow_yaw": 3.0, "elbow_pitch": 3.0}

# Crouch with the COG 0.22 m above the floor, over the sole centres, trunk upright, feet
# flat (measured with this model; docs/robot-hoap1.md): ankle + knee + hip pitch = 0.
CROUCH = {"hip_pitch": -0.8101, "knee": 1.6823, "ankle_pitch": -0.8722}


@pytest.fixture(scope="module")
def models():
    mj_model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    pin_model = pin.buildModelFromMJCF(str(MODEL_PATH))
    return mj_model, pin_model, StateConverter(mj_model, pin_model)


def mj_id(m, kind, name):
    i = mujoco.mj_name2id(m, kind, name)
    assert i >= 0, f"{name} not in the MuJoCo model"
    return i


def random_qpos(mj_model, rng):
    qpos = np.zeros(mj_model.nq)
    qpos[:3] = rng.uniform(-1.0, 1.0, 3)
    quat = rng.normal(size=4)
    qpos[3:7] = quat / np.linalg.norm(quat)
    for j in range(1, mj_model.njnt):
        lo, hi = mj_model.jnt_range[j]
        qpos[mj_model.jnt_qposadr[j]] = rng.uniform(lo, hi)
    return qpos


# --------------------------------------------------------------------- 1. MuJoCo = pinocchio
def test_mass_cog_and_sole_poses_agree(models):
    mj_model, pin_model, conv = models
    mj_data, pin_data = mujoco.MjData(mj_model), pin_model.createData()
    waist = mj_id(mj_model, mujoco.mjtObj.mjOBJ_BODY, "waist")
    assert waist == 1
    assert abs(mj_model.body_subtreemass[waist] - pin.computeTotalMass(pin_model)) <= 1e-9
    assert abs(pin.computeTotalMass(pin_model) - 6.0) <= 1e-6
    sites = {s: mj_id(mj_model, mujoco.mjtObj.mjOBJ_SITE, f"{s}_sole_site") for s in SIDES}
    frames = {s: pin_model.getFrameId(f"{s}_sole_site") for s in SIDES}
    rng = np.random.default_rng(20240601)
    for _ in range(25):
        mj_data.qpos[:] = random_qpos(mj_model, rng)
        mujoco.mj_forward(mj_model, mj_data)
        q = conv.q_mj_to_pin(mj_data.qpos)
        c_pin = pin.centerOfMass(pin_model, pin_data, q)
        np.testing.assert_allclose(c_pin, mj_data.subtree_com[waist], rtol=0, atol=1e-9)
        pin.framesForwardKinematics(pin_model, pin_data, q)
        for s in SIDES:
            oMf = pin_data.oMf[frames[s]]
            np.testing.assert_allclose(oMf.translation, mj_data.site_xpos[sites[s]], rtol=0, atol=1e-9)
            np.testing.assert_allclose(oMf.rotation, mj_data.site_xmat[sites[s]].reshape(3, 3), rtol=0, atol=1e-9)
        # and back: the converter round-trips this configuration
        qpos2 = conv.q_pin_to_mj(q, np.zeros(mj_model.nq))
        np.testing.assert_allclose(qpos2, mj_data.qpos, rtol=0, atol=1e-15)


# --------------------------------------------------------------------- 2. COG velocity
def test_cog_velocity_agrees(models):
    mj_model, pin_model, conv = models
    mj_data, pin_data = mujoco.MjData(mj_model), pin_model.createData()
    rng = np.random.default_rng(7)
    eps = 1e-6
    for _ in range(20):
        qpos = random_qpos(mj_model, rng)
        q = conv.q_mj_to_pin(qpos)
        v = rng.normal(size=pin_model.nv)
        qvel = conv.v_pin_to_mj(q, v, np.zeros(mj_model.nv))
        np.testing.assert_allclose(conv.v_mj_to_pin(qpos, qvel), v, rtol=0, atol=1e-12)
        pin.centerOfMass(pin_model, pin_data, q, v)
        vcom_pin = pin_data.vcom[0].copy()
        # (a) MuJoCo's own COM velocity of the whole tree
        mj_data.qpos[:], mj_data.qvel[:] = qpos, qvel
        mujoco.mj_forward(mj_model, mj_data)
        mujoco.mj_subtreeVel(mj_model, mj_data)
        np.testing.assert_allclose(vcom_pin, mj_data.subtree_linvel[1], rtol=0, atol=1e-6)
        # (b) central finite difference of subtree_com along qvel (mj_integratePos)
        coms = []
        for h in (eps, -eps):
            qp = qpos.copy()
            mujoco.mj_integratePos(mj_model, qp, qvel, h)
            mj_data.qpos[:] = qp
            mujoco.mj_kinematics(mj_model, mj_data)
            mujoco.mj_comPos(mj_model, mj_data)
            coms.append(mj_data.subtree_com[1].copy())
        np.testing.assert_allclose(vcom_pin, (coms[0] - coms[1]) / (2 * eps), rtol=0, atol=1e-6)


# --------------------------------------------------------------------- 3. structure
def test_pinocchio_structure(models):
    mj_model, pin_model, _ = models
    assert (pin_model.nq, pin_model.nv, pin_model.njoints) == (27, 26, 22)
    assert list(pin_model.names) == ["universe", "root"] + JOINTS
    assert pin_model.joints[1].shortname() == "JointModelFreeFlyer"
    for s in SIDES:
        for name in (f"{s}_sole_site", f"{s}_ankle_ft"):
            assert pin_model.existFrame(name)
            assert pin_model.frames[pin_model.getFrameId(name)].type == pin.FrameType.OP_FRAME
    # the floor (a mocap body after the robot) is not part of the pinocchio model
    assert not any("floor" in f.name for f in pin_model.frames)
    assert (mj_model.nq, mj_model.nv, mj_model.nu) == (27, 26, 20)


def test_joints_limits_actuators(models):
    mj_model, pin_model, _ = models
    assert mj_model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_JOINT, 0) == "root"
    assert [mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(1, mj_model.njnt)] == JOINTS
    assert [mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in range(mj_model.nu)] == JOINTS
    for k, name in enumerate(JOINTS):
        kind = name[2:]
        j = k + 1
        assert mj_model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        np.testing.assert_array_equal(mj_model.jnt_axis[j], AXES[kind])
        assert mj_model.jnt_limited[j]
        lo, hi = mj_model.jnt_range[j]
        assert -3.2 < lo < hi < 3.2  # radians, not degrees
        # position limits: pinocchio = MuJoCo
        assert pin_model.lowerPositionLimit[7 + k] == pytest.approx(lo, abs=1e-12)
        assert pin_model.upperPositionLimit[7 + k] == pytest.approx(hi, abs=1e-12)
        # torque limits: actuatorfrcrange -> pinocchio effortLimit = actuator forcerange
        t = TORQUE[kind]
        np.testing.assert_allclose(mj_model.jnt_actfrcrange[j], [-t, t])
        assert pin_model.effortLimit[6 + k] == pytest.approx(t)
        a = k
        assert mj_model.actuator_trnid[a, 0] == j
        assert mj_model.actuator_forcelimited[a] and not mj_model.actuator_ctrllimited[a]
        np.testing.assert_allclose(mj_model.actuator_forcerange[a], [-t, t])
        assert mj_model.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
        assert mj_model.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE
        np.testing.assert_allclose(mj_model.actuator_gainprm[a, :3], [100, 0, 0])
        np.testing.assert_allclose(mj_model.actuator_biasprm[a, :3], [0, -100, -2])
        assert mj_model.dof_armature[6 + k] == pytest.approx(0.002)
        assert mj_model.dof_damping[6 + k] == pytest.approx(0.01)
        assert mj_model.dof_frictionloss[6 + k] == 0.0
        # velocity limit in <custom>
        nid = mj_id(mj_model, mujoco.mjtObj.mjOBJ_NUMERIC, f"velocity_limit:{name}")
        assert 1.0 < mj_model.numeric_data[mj_model.numeric_adr[nid]] < 50.0
    for s in SIDES:
        knee = mj_id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, f"{s}_knee")
        np.testing.assert_allclose(mj_model.jnt_range[knee], [0.0, 2.53073], atol=1e-4)
    # left/right mirror symmetry of the ranges: pitch equal, roll/yaw mirrored
    for kind in LEG + ARM:
        lo_l, hi_l = mj_model.jnt_range[mj_id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, f"l_{kind}")]
        lo_r, hi_r = mj_model.jnt_range[mj_id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, f"r_{kind}")]
        if kind.endswith(("roll", "yaw")):
            assert (lo_r, hi_r) == pytest.approx((-hi_l, -lo_l))
        else:
            assert (lo_r, hi_r) == pytest.approx((lo_l, hi_l))


def test_feet_sensors_and_standing_pose(models):
    mj_model, _, _ = models
    d = mujoco.MjData(mj_model)
    mujoco.mj_forward(mj_model, d)
    # q = 0 (straight legs, arms down): the soles are exactly at z = 0
    for s in SIDES:
        foot = mj_id(mj_model, mujoco.mjtObj.mjOBJ_BODY, f"{s}_foot")
        roll = mj_id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, f"{s}_ankle_roll")
        assert mj_model.jnt_bodyid[roll] == foot
        site = mj_id(mj_model, mujoco.mjtObj.mjOBJ_SITE, f"{s}_sole_site")
        ft = mj_id(mj_model, mujoco.mjtObj.mjOBJ_SITE, f"{s}_ankle_ft")
        sole = mj_id(mj_model, mujoco.mjtObj.mjOBJ_GEOM, f"{s}_sole")
        assert mj_model.site_bodyid[site] == foot and mj_model.site_bodyid[ft] == foot
        assert abs(d.site_xpos[site][2]) < 1e-12
        np.testing.assert_allclose(d.site_xpos[ft], d.xanchor[roll], atol=1e-12)
        assert mj_model.geom_type[sole] == mujoco.mjtGeom.mjGEOM_BOX
        np.testing.assert_allclose(mj_model.geom_size[sole][:2], [0.0475, 0.031])
        # sole bottom face on the sole plane, site at the centre of that face
        bottom = d.geom_xpos[sole][2] - mj_model.geom_size[sole][2]
        assert abs(bottom) < 1e-12
        np.testing.assert_allclose(d.geom_xpos[sole][:2], d.site_xpos[site][:2], atol=1e-12)
        np.testing.assert_allclose(mj_model.geom_friction[sole], [1.0, 0.005, 0.0001])
        np.testing.assert_allclose(mj_model.geom_solref[sole], [0.01, 1.0])
        for kind, typ in (("force", mujoco.mjtSensor.mjSENS_FORCE), ("torque", mujoco.mjtSensor.mjSENS_TORQUE)):
            sn = mj_id(mj_model, mujoco.mjtObj.mjOBJ_SENSOR, f"{s}_ankle_{kind}")
            assert mj_model.sensor_type[sn] == typ and mj_model.sensor_objid[sn] == ft
    # sole centre 10 mm in front of the ankle, hips +-0.039 m
    la = d.xanchor[mj_id(mj_model, mujoco.mjtObj.mjOBJ_JOINT, "l_ankle_roll")]
    ls = d.site_xpos[mj_id(mj_model, mujoco.mjtObj.mjOBJ_SITE, "l_sole_site")]
    np.testing.assert_allclose(ls - la, [0.010, 0.0, -0.040], atol=1e-12)
    # straight-leg COG height
    assert 0.27 <= d.subtree_com[1][2] <= 0.28
    # robot geoms never collide with each other; every one collides with the floor
    floor = mj_id(mj_model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    robot = [g for g in range(mj_model.ngeom) if mj_model.geom_bodyid[g] != mj_model.geom_bodyid[floor]
             and (mj_model.geom_contype[g] or mj_model.geom_conaffinity[g])]
    assert len(robot) >= 20
    for g in robot:
        assert mj_model.geom_contype[g] & mj_model.geom_conaffinity[floor]
        for h in robot:
            assert not (mj_model.geom_contype[g] & mj_model.geom_conaffinity[h])
    fb = mj_model.geom_bodyid[floor]
    assert mj_model.body_mocapid[fb] >= 0 and fb > max(mj_model.geom_bodyid[g] for g in robot)


# --------------------------------------------------------------------- 4. physics
def crouch_state(m, d):
    """Crouch joint angles, base upright, height such that the sole sites are at z = 0."""
    d.qpos[:] = 0.0
    d.qpos[3] = 1.0
    for s in SIDES:
        for kind, val in CROUCH.items():
            d.qpos[m.jnt_qposadr[mj_id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{s}_{kind}")]] = val
    mujoco.mj_kinematics(m, d)
    d.qpos[2] = -d.site_xpos[mj_id(m, mujoco.mjtObj.mjOBJ_SITE, "l_sole_site")][2]
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)


def pd_servo(m, kp=100.0, kd=2.0):
    m.actuator_gainprm[:, 0] = kp
    m.actuator_biasprm[:, 1] = -kp
    m.actuator_biasprm[:, 2] = -kd


def test_crouch_contact(models):
    m = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    m.opt.timestep = 0.001
    pd_servo(m)
    d = mujoco.MjData(m)
    crouch_state(m, d)
    sites = [mj_id(m, mujoco.mjtObj.mjOBJ_SITE, f"{s}_sole_site") for s in SIDES]
    soles = {mj_id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{s}_sole") for s in SIDES}
    floor = mj_id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    com0 = d.subtree_com[1].copy()
    assert com0[2] == pytest.approx(0.22, abs=0.003)
    assert abs(com0[0] - d.site_xpos[sites[0]][0]) < 0.002  # COG over the sole centres
    assert np.all(d.site_xpos[sites][:, 2] == pytest.approx(0.0, abs=1e-12))
    d.ctrl[:] = d.qpos[7:]
    p0 = d.site_xpos[sites].copy()
    pen = slip = 0.0
    for _ in range(1000):
        mujoco.mj_step(m, d)
        for k in range(d.ncon):
            c = d.contact[k]
            pair = {int(c.geom1), int(c.geom2)}
            if floor in pair and c.dist < 0:
                other = (pair - {floor}).pop()
                assert other in soles, f"{mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, other)} touches the floor"
                pen = max(pen, -c.dist)
        slip = max(slip, np.linalg.norm(d.site_xpos[sites][:, :2] - p0[:, :2], axis=1).max())
    assert np.all(np.isfinite(d.qpos))
    assert pen <= 2e-3, f"sole penetration {pen * 1e3:.3f} mm"
    assert slip <= 0.5e-3, f"sole slip {slip * 1e3:.3f} mm"
    # still standing in the crouch: COG within a few mm, trunk upright, both feet loaded
    np.testing.assert_allclose(d.subtree_com[1], com0, atol=5e-3)
    assert d.xmat[1].reshape(3, 3)[2, 2] > 0.999
    fz = [d.sensordata[m.sensor_adr[mj_id(m, mujoco.mjtObj.mjOBJ_SENSOR, f"{s}_ankle_force")] + 2] for s in SIDES]
    # MuJoCo's force sensor gives the force of the ankle link on the foot: -z when standing
    np.testing.assert_allclose(fz, -(6.0 - 2 * m.body_mass[m.site_bodyid[sites[0]]]) * 9.81 / 2, rtol=0.02)


def test_mocap_floor_moves_contact_surface():
    m = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    m.opt.timestep = 0.001
    pd_servo(m)
    d = mujoco.MjData(m)
    crouch_state(m, d)
    d.ctrl[:] = d.qpos[7:]
    mocap = m.body_mocapid[mj_id(m, mujoco.mjtObj.mjOBJ_BODY, "floor")]
    site = mj_id(m, mujoco.mjtObj.mjOBJ_SITE, "l_sole_site")
    for _ in range(200):
        mujoco.mj_step(m, d)
    z0 = d.site_xpos[site][2]
    for _ in range(500):  # raise the floor 1 cm at 2 cm/s, then hold
        d.mocap_pos[mocap, 2] = min(0.01, 0.02 * (d.time - 0.2))
        mujoco.mj_step(m, d)
    assert d.site_xpos[site][2] - z0 == pytest.approx(0.01, abs=5e-4)
    assert np.all(np.isfinite(d.qpos))
