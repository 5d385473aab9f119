"""The scene builder (viip.model.scene) on Talos and G1 (URDF, example-robot-data) and on
hoap1 (the bundled MJCF, already in viip's conventions) and a hoap1 stripped of them.

1. Conventions: free root; one general actuator per joint (gain 1, affine bias 0, force
   range = effort limit, velocity limits as custom numerics, armature / damping defaults);
   one sole box per foot with a site at its bottom centre; ankle F/T and IMU sensors;
   collision geoms touch only the floor; mocap floor, options, cameras.
2. Meshes: package:// resolution (upward, mesh_dirs, ROS_PACKAGE_PATH), missing meshes and
   meshes MuJoCo cannot read (warnings, twins), a missing foot mesh needs sole_size.
3. Inertias: MuJoCo's mass = pinocchio's, balanceinertia reported.
4. Feet detection; hoap1 through the builder = hoap1.
5. Pinocchio consistency (sole / F/T / IMU site poses, COG) at 20 random configurations.
6. Physics: Talos (SRDF half_sitting) and G1 (bent knees) stand 0.5 s on their soles.
7. Bad input: one-line SceneErrors. Build time of Talos.

The robots of example-robot-data are skipped when the package is not installed.
"""

import re
import sys
import time
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import viip
from viip.model.scene import SceneError, add_pinocchio_frames, build_scene, default_armature, default_damping, detect_feet

HOAP1 = Path(viip.__file__).parent / "robots/hoap1/hoap1.xml"
SIDES = ("left", "right")
G = 9.81


def _erd() -> Path | None:
    for base in [Path(p) for p in sys.path if p]:
        cand = base / "cmeel.prefix" / "share" / "example-robot-data"
        if (cand / "robots").is_dir():
            return cand
    return None


ERD = _erd()
needs_erd = pytest.mark.skipif(ERD is None, reason="example-robot-data not installed")
TALOS = ERD / "robots/talos_data/robots/talos_reduced.urdf" if ERD else None
TALOS_SRDF = ERD / "robots/talos_data/srdf/talos.srdf" if ERD else None
G1 = ERD / "robots/g1_description/urdf/g1_29dof_rev_1_0.urdf" if ERD else None


def _pin_model(path):
    path = str(path)
    return pin.buildModelFromMJCF(path) if path.endswith(".xml") else pin.buildModelFromUrdf(path, pin.JointModelFreeFlyer())


@pytest.fixture(scope="module")
def scenes():
    out = {"hoap1": build_scene(HOAP1)}
    if ERD is not None:
        out["talos"] = build_scene(TALOS)
        out["g1"] = build_scene(G1)
    return out


PATHS = {"hoap1": lambda: HOAP1, "talos": lambda: TALOS, "g1": lambda: G1}
ROBOTS = [pytest.param("talos", marks=needs_erd), pytest.param("g1", marks=needs_erd), "hoap1"]


def _q_pin_to_mj(m, pm, q):
    """MuJoCo qpos of pinocchio configuration q (joints by name)."""
    qpos = m.qpos0.copy()
    qpos[:3], qpos[3:7] = q[:3], [q[6], q[3], q[4], q[5]]
    for j in range(2, pm.njoints):
        qpos[m.jnt_qposadr[m.joint(pm.names[j]).id]] = q[pm.idx_qs[j]]
    return qpos


def _robot_geoms(m):
    return [g for g in range(m.ngeom) if m.geom_bodyid[g] != m.body("floor").id and m.geom_bodyid[g] != 0]


# -- 1. conventions --------------------------------------------------------------------------
@pytest.mark.parametrize("name", ROBOTS)
def test_free_root_first_body(scenes, name):
    m = scenes[name].model
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE and m.jnt_bodyid[0] == 1
    assert sum(m.jnt_type == mujoco.mjtJoint.mjJNT_FREE) == 1
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    z = [d.site(scenes[name].feet[s]).xpos[2] for s in SIDES]
    assert min(z) == pytest.approx(0.0, abs=1e-12)  # soles on the floor at q = 0
    if name == "hoap1":
        assert m.joint(0).name == "root" and "free root joint 'root' kept" in scenes[name].changes


@pytest.mark.parametrize("name", ROBOTS)
def test_one_actuator_per_joint(scenes, name):
    sc, pm = scenes[name], _pin_model(PATHS[name]())
    m = sc.model
    hinges = [j for j in range(m.njnt) if int(m.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))]
    assert m.nu == len(hinges) == pm.nv - 6
    assert sorted(m.actuator_trnid[:, 0]) == hinges
    assert np.all(m.actuator_gaintype == mujoco.mjtGain.mjGAIN_FIXED) and np.all(m.actuator_gainprm[:, 0] == 1)
    assert np.all(m.actuator_biastype == mujoco.mjtBias.mjBIAS_AFFINE) and np.all(m.actuator_biasprm[:, :3] == 0)
    assert np.all(m.actuator_forcelimited) and not np.any(m.actuator_ctrllimited)
    names = {m.actuator(a).name: m.joint(m.actuator_trnid[a, 0]).name for a in range(m.nu)}
    assert all(a == j for a, j in names.items())
    for a in range(m.nu):
        j = pm.getJointId(m.actuator(a).name)
        eff = pm.effortLimit[pm.idx_vs[j]]
        np.testing.assert_allclose(m.actuator_forcerange[a], [-eff, eff], rtol=1e-12)
        if name != "hoap1":  # URDF <limit velocity> -> custom numeric
            vel = m.numeric(f"velocity_limit:{m.actuator(a).name}").data[0]
            assert vel == pytest.approx(pm.velocityLimit[pm.idx_vs[j]])
    dofs = m.jnt_dofadr[hinges]
    mass = m.body_mass.sum()
    if name == "hoap1":  # the model's own values are kept
        assert np.all(m.dof_armature[dofs] == 0.002) and np.all(m.dof_damping[dofs] == 0.01)
    else:  # no armature in a URDF: the documented default everywhere; damping where the URDF has none
        assert np.allclose(m.dof_armature[dofs], default_armature(mass))
        assert np.all(m.dof_damping[dofs] > 0)
        assert np.any(np.isclose(m.dof_damping[dofs], default_damping(mass)))


@pytest.mark.parametrize("name", ROBOTS)
def test_sole_boxes_and_contacts(scenes, name):
    sc = scenes[name]
    m = sc.model
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    for s in SIDES:
        p = s[0]
        body = m.body(sc.foot_bodies[s]).id
        col = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body and (m.geom_contype[g] or m.geom_conaffinity[g])]
        box = m.geom(f"{p}_sole")
        assert col == [box.id] and box.type == mujoco.mjtGeom.mjGEOM_BOX
        assert tuple(box.size[:2]) == pytest.approx(sc.sole_half_extents[s], abs=1e-15)
        assert (box.contype, box.conaffinity, box.condim, box.priority) == (1, 0, 3, 1)
        np.testing.assert_allclose(box.friction, [1.0, 0.005, 0.0001])
        np.testing.assert_allclose(box.solref, [0.01, 1.0])
        # the sole site: bottom centre of the box, axes of the box (the foot frame)
        site = d.site(sc.feet[s])
        R = d.geom(f"{p}_sole").xmat.reshape(3, 3)
        np.testing.assert_allclose(site.xpos, d.geom(f"{p}_sole").xpos - R[:, 2] * box.size[2], atol=1e-12)
        np.testing.assert_allclose(site.xmat.reshape(3, 3), R, atol=1e-12)
        assert m.site_bodyid[m.site(sc.feet[s]).id] == body
    for g in _robot_geoms(m):
        if m.geom_contype[g] or m.geom_conaffinity[g]:
            assert (m.geom_contype[g], m.geom_conaffinity[g]) == (1, 0)
    floor = m.geom("floor")
    assert (floor.contype, floor.conaffinity) == (0, 1) and floor.type == mujoco.mjtGeom.mjGEOM_PLANE


@needs_erd
def test_sole_fits(scenes):
    # G1: four 5 mm spheres at x = -0.05, 0.12 and y = +-0.025, +-0.03: the rectangle of their bottoms
    g1 = scenes["g1"]
    assert g1.sole_half_extents["left"] == pytest.approx((0.085, 0.03), abs=1e-12)
    _, T = g1.frames["left_sole"]
    np.testing.assert_allclose(T[:3, 3], [0.035, 0.0, -0.035], atol=1e-12)
    # Talos: the flat bottom of the ankle mesh, about 21 x 12 cm, just under left_sole_link
    talos = scenes["talos"]
    hx, hy = talos.sole_half_extents["left"]
    assert 0.09 < hx < 0.12 and 0.05 < hy < 0.07
    assert talos.frames["left_sole"][1][2, 3] == pytest.approx(-0.107, abs=2e-3)
    assert talos.sole_half_extents["left"] == talos.sole_half_extents["right"]


@needs_erd
def test_sole_size_given():
    sc = build_scene(G1, sole_size=(0.2, 0.1))
    assert sc.model.geom("l_sole").size[:2] == pytest.approx((0.1, 0.05))
    assert sc.sole_half_extents["right"] == pytest.approx((0.1, 0.05))


@pytest.mark.parametrize("name", ROBOTS)
def test_sensors_and_imu(scenes, name):
    sc = scenes[name]
    m = sc.model
    for s in SIDES:
        p = s[0]
        site = m.site(sc.sensors[s])
        assert site.name == f"{p}_ankle_ft" and m.site_bodyid[site.id] == m.body(sc.foot_bodies[s]).id
        assert np.all(site.pos == 0)
        for kind, typ in (("force", mujoco.mjtSensor.mjSENS_FORCE), ("torque", mujoco.mjtSensor.mjSENS_TORQUE)):
            sen = m.sensor(f"{p}_ankle_{kind}")
            assert sen.type == typ and sen.objid == site.id
    imu = m.site("imu")
    assert m.site_bodyid[imu.id] == 1 and sc.imu_site == "imu"
    assert m.sensor("imu_gyro").type == mujoco.mjtSensor.mjSENS_GYRO and m.sensor("imu_gyro").objid == imu.id
    assert m.sensor("imu_acc").type == mujoco.mjtSensor.mjSENS_ACCELEROMETER and m.sensor("imu_acc").objid == imu.id


@pytest.mark.parametrize("name", ROBOTS)
def test_floor_options_view(scenes, name):
    m = scenes[name].model
    floor = m.body("floor")
    assert m.body_mocapid[floor.id] >= 0 and m.geom("floor").bodyid == floor.id
    assert floor.id == m.nbody - 1 and m.body_parentid[floor.id] == 0  # after the robot
    assert m.opt.timestep == 0.0005 and m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert (m.vis.global_.offwidth, m.vis.global_.offheight) == (1280, 960)
    side, front = m.camera("side"), m.camera("front")
    assert side.pos[1] < 0 and front.pos[0] > 0
    height = {"hoap1": 0.49, "talos": 1.8, "g1": 1.3}[name]
    assert side.pos[2] == pytest.approx(height / 2, rel=0.1)
    assert m.nlight >= 1


# -- 2. meshes -------------------------------------------------------------------------------
@needs_erd
def test_meshes_resolved(scenes):
    for name in ("talos", "g1"):
        sc = scenes[name]
        assert sc.warnings == []
        files = [Path(mesh.file) for mesh in sc.spec.meshes]
        assert files and all(f.is_absolute() and f.is_file() for f in files)
        m = sc.model
        vis = [g for g in range(m.ngeom) if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH and m.geom_group[g] == 1]
        assert vis and all(m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0 for g in vis)


@needs_erd
def test_package_search_paths(tmp_path, monkeypatch):
    urdf = tmp_path / "g1.urdf"  # no package folder upward from tmp_path
    urdf.write_text(G1.read_text())
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    lost = build_scene(urdf)
    n = len(lost.spec.meshes) + len(lost.warnings)
    assert len(lost.warnings) > 20 and all("not found" in w for w in lost.warnings)
    assert not any(lost.model.geom_type == mujoco.mjtGeom.mjGEOM_MESH)  # visual meshes dropped, feet are spheres
    assert build_scene(urdf, mesh_dirs=[ERD.parent]).warnings == []
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(ERD.parent))
    found = build_scene(urdf)
    assert found.warnings == [] and len(found.spec.meshes) == n


@needs_erd
def test_unreadable_meshes_and_twins(tmp_path):
    meshes = ERD / "robots/g1_description/meshes"
    (tmp_path / "pelvis.dae").write_text("<COLLADA/>")
    (tmp_path / "pelvis.STL").write_bytes((meshes / "pelvis.STL").read_bytes())  # twin of the .dae
    (tmp_path / "logo.dae").write_text("<COLLADA/>")  # no twin
    (tmp_path / "head.stl").write_text("solid head\nendsolid head\n")  # ASCII STL
    text = G1.read_text()
    text = text.replace("package://example-robot-data/robots/g1_description/meshes/pelvis.STL", str(tmp_path / "pelvis.dae"))
    text = text.replace("package://example-robot-data/robots/g1_description/meshes/logo_link.STL", str(tmp_path / "logo.dae"))
    text = text.replace("package://example-robot-data/robots/g1_description/meshes/head_link.STL", str(tmp_path / "head.stl"))
    urdf = tmp_path / "g1.urdf"
    urdf.write_text(text)
    sc = build_scene(urdf, mesh_dirs=[ERD.parent])
    assert any("pelvis.dae" in c and "twin 'pelvis.STL'" in c for c in sc.changes)
    assert len(sc.warnings) == 2
    assert any("logo.dae" in w and "cannot read .dae" in w for w in sc.warnings)
    assert any("head.stl" in w and "binary STL" in w for w in sc.warnings)


@needs_erd
def test_missing_foot_mesh_needs_sole_size(tmp_path):
    urdf = tmp_path / "talos.urdf"
    urdf.write_text(TALOS.read_text().replace("v2/ankle_X_collision.stl", "v2/ankle_X_collision_gone.stl"))
    with pytest.raises(SceneError, match=r"^sole_size: None, .*left foot 'leg_left_6_link'") as err:
        build_scene(urdf, mesh_dirs=[ERD.parent])
    assert "\n" not in str(err.value)
    sc = build_scene(urdf, sole_size=(0.2, 0.1), mesh_dirs=[ERD.parent])
    assert sc.warnings and all("ankle_X_collision_gone.stl" in w for w in sc.warnings)  # one per mesh asset
    assert sc.sole_half_extents["left"] == pytest.approx((0.1, 0.05))


# -- 3. inertias -----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ROBOTS)
def test_mass_equals_pinocchio(scenes, name):
    pm = _pin_model(PATHS[name]())
    mass = sum(i.mass for i in pm.inertias)
    assert scenes[name].model.body_mass.sum() == pytest.approx(mass, rel=1e-9)


@needs_erd
def test_balanceinertia_reported(tmp_path):
    text = G1.read_text()
    bad = '<inertia ixx="0.0002231" ixy="2E-07" ixz="8.91E-05" iyy="0.0016161" iyz="-1E-07" izz="0.0016667"/>'
    assert text.count(bad) == 1
    urdf = tmp_path / "g1.urdf"
    urdf.write_text(text.replace(bad, '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>'))
    sc = build_scene(urdf, mesh_dirs=[ERD.parent])
    assert any("balanceinertia" in c and "left_ankle_roll_link" in c for c in sc.changes)
    pm = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    assert sc.model.body_mass.sum() == pytest.approx(sum(i.mass for i in pm.inertias), rel=1e-9)


@needs_erd
def test_inertias_mujoco_rejects_are_repaired(tmp_path):
    # a massless link between two joints (left hip roll) and a singular inertia (left elbow):
    # pinocchio takes both, MuJoCo refuses both
    text = G1.read_text()
    hip = ('<mass value="1.52"/>\n      <inertia ixx="0.0023773" ixy="-3.8E-06" ixz="-0.0003908" iyy="0.0024123" '
           'iyz="1.84E-05" izz="0.0016595"/>')
    elbow = '<inertia ixx="0.0002891" ixy="6.53E-05" ixz="1.72E-05" iyy="0.0004152" iyz="-5.6E-06" izz="0.0004197"/>'
    assert text.count(hip) == 1 and text.count(elbow) == 1
    text = text.replace(hip, '<mass value="0"/>\n      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>')
    text = text.replace(elbow, '<inertia ixx="1e-4" ixy="1e-4" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>')
    urdf = tmp_path / "g1.urdf"
    urdf.write_text(text)
    sc = build_scene(urdf, mesh_dirs=[ERD.parent])
    assert any("without mass or inertia (left_hip_roll_link" in c for c in sc.changes)
    assert any("not positive definite (left_elbow_link" in c for c in sc.changes)
    pm = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    assert sc.model.body_mass.sum() == pytest.approx(sum(i.mass for i in pm.inertias), rel=1e-9)
    assert sc.model.body("left_elbow_link").mass == 0.6


# -- 4. feet detection, hoap1 ----------------------------------------------------------------
def test_detect_feet():
    assert detect_feet(HOAP1) == {"left": "l_sole_site", "right": "r_sole_site"}
    if ERD is not None:
        assert detect_feet(TALOS) == {"left": "left_sole_link", "right": "right_sole_link"}
        assert detect_feet(G1) == {"left": "left_ankle_roll_link", "right": "right_ankle_roll_link"}


def test_detect_feet_ambiguous(tmp_path):
    xml = tmp_path / "two_soles.xml"
    xml.write_text(HOAP1.read_text().replace('<site name="l_ankle_ft"', '<site name="l_sole_heel" pos="-0.03 0 -0.04"/>\n<site name="l_ankle_ft"'))
    with pytest.raises(SceneError, match=r"^feet: cannot tell .*'l_sole_heel'") as err:
        build_scene(xml)
    assert "\n" not in str(err.value)


@needs_erd
def test_a_y_up_model_is_refused_naming_its_feet():
    """Bug: example-robot-data's human.urdf is y-up (its feet at y = -0.98 m at q = 0): rule 2
    took the lowest chain end in z on the left, the hand, for a foot and went on to ask for a
    sole size for 'left_hand'. The stance check refuses it, naming both frames."""
    human = ERD / "robots/human_description/robots/human.urdf"
    with pytest.raises(SceneError, match=r"^feet: the detected feet of 'human.urdf', 'left_hand' \(z = -0.210 m\) "
                                         r"and 'right_foot' .* not at one height at q = 0; viip needs a z-up model") as err:
        build_scene(human)
    assert "\n" not in str(err.value)


def test_hoap1_through_the_builder_is_hoap1(scenes):
    new, old = scenes["hoap1"].model, mujoco.MjModel.from_xml_path(str(HOAP1))
    assert (new.nq, new.nv, new.nu) == (old.nq, old.nv, old.nu)
    for b in range(1, old.nbody):
        assert new.body(old.body(b).name).mass == old.body_mass[b]
    for p in "lr":
        np.testing.assert_array_equal(new.geom(f"{p}_sole").size, old.geom(f"{p}_sole").size)
    runs = []
    for m in (new, old):
        m.actuator_gainprm[:, 0], m.actuator_biasprm[:, :3] = 1.0, 0.0  # what the harness writes
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        poses = {f"{p}_sole_site": (d.site(f"{p}_sole_site").xpos.copy(), d.site(f"{p}_sole_site").xmat.copy()) for p in "lr"}
        d.mocap_pos[m.body("floor").mocapid[0], 2] = 0.0005  # soles 0.5 mm into the floor: standing contacts
        mujoco.mj_forward(m, d)
        runs.append((poses, {f"{p}_ankle_{k}": d.sensor(f"{p}_ankle_{k}").data.copy() for p in "lr" for k in ("force", "torque")}))
    for site in runs[0][0]:
        for a, b in zip(runs[0][0][site], runs[1][0][site]):
            np.testing.assert_allclose(a, b, atol=1e-9)
    for sensor, value in runs[0][1].items():
        assert abs(value[2] if "force" in sensor else 0) > 1 or "torque" in sensor
        np.testing.assert_allclose(value, runs[1][1][sensor], atol=1e-9)


def _stripped_hoap1(tmp_path) -> Path:
    """hoap1.xml without viip's conventions: no free joint, actuators, sensors, sites, sole
    boxes or floor body (a plain ground plane); collision foot boxes; the left hip link's
    inertia from its geom."""
    text = HOAP1.read_text()
    text = re.sub(r"<actuator>.*?</actuator>|<sensor>.*?</sensor>|<custom>.*?</custom>|<keyframe>.*?</keyframe>", "",
                  text, flags=re.S)
    text = re.sub(r'\s*<(site|freejoint|camera)[^>]*/>', "", text)
    text = re.sub(r'\s*<geom name="[lr]_sole"[^>]*/>', "", text)
    text = re.sub(r'<body name="floor".*?</body>', '<geom name="ground" type="plane" size="5 5 0.1"/>', text, flags=re.S)
    text = text.replace('name="l_foot_geom" class="vis"', 'name="l_foot_geom" class="col"')
    text = text.replace('name="r_foot_geom" class="vis"', 'name="r_foot_geom" class="col"')
    text = text.replace('inertiafromgeom="false"', 'inertiafromgeom="auto"')
    text = text.replace('<inertial mass="0.0335" pos="0 0 0.015" diaginertia="4.3969e-06 4.3969e-06 3.7688e-06"/>', "", 1)
    path = tmp_path / "plain.xml"
    path.write_text(text)
    return path


def test_mjcf_without_conventions(tmp_path):
    path = _stripped_hoap1(tmp_path)
    plain = mujoco.MjModel.from_xml_path(str(path))
    assert plain.nu == 0 and plain.nsensor == 0 and plain.njnt == 20
    sc = build_scene(path, feet={"left": "l_foot", "right": "r_foot"})
    m = sc.model
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE and m.nu == 20 and m.nsensor == 6
    assert m.body_mass.sum() == pytest.approx(plain.body_mass.sum(), rel=1e-12)
    assert m.body("l_hip_yaw_link").mass == pytest.approx(plain.body("l_hip_yaw_link").mass, rel=1e-12)
    assert any("inertias MuJoCo computed from their geoms made explicit" in c for c in sc.changes)
    assert any("ground geoms of the worldbody removed (ground)" in c for c in sc.changes)
    assert m.geom("floor").bodyid == m.body("floor").id and sum(m.geom_type == mujoco.mjtGeom.mjGEOM_PLANE) == 1
    assert sc.sole_half_extents["left"] == pytest.approx((0.040, 0.026))  # l_foot_geom's footprint
    assert sc.frames["left_sole"][1][:3, 3] == pytest.approx([0.01, 0.0, -0.032])
    names = {m.geom(g).name for g in range(m.ngeom)}
    assert "l_foot_geom" not in names and "l_sole" in names  # the foot's collision box became the sole box


# -- 5. pinocchio consistency ----------------------------------------------------------------
@pytest.mark.parametrize("name", ROBOTS)
def test_pinocchio_consistency(scenes, name):
    sc = scenes[name]
    pm = _pin_model(PATHS[name]())
    frames = add_pinocchio_frames(pm, sc)
    assert set(frames) == {*sc.feet.values(), *sc.sensors.values(), sc.imu_site}
    assert _worst_site_error(sc, pm, frames) < 1e-9


def test_a_foot_elsewhere_than_the_models_own_sole_site():
    """Bug: --feet naming other bodies than the ones holding hoap1's own sole sites (the
    shanks) raised "frame 'l_sole_site' exists elsewhere" from add_pinocchio_frames, a
    traceback out of viip stand --check-only. The scene replaces the model's site of that
    name, and the pinocchio frame follows it."""
    sc = build_scene(HOAP1, feet={"left": "l_shank", "right": "r_shank"}, sole_size=(0.1, 0.05))
    pm = _pin_model(HOAP1)
    before = {s: pm.frames[pm.getFrameId(s)].parentJoint for s in ("l_sole_site", "r_sole_site")}
    frames = add_pinocchio_frames(pm, sc)
    assert pm.nframes == len(pm.frames)
    assert all(pm.frames[frames[s]].parentJoint != before[s] for s in before)
    assert _worst_site_error(sc, pm, frames) < 1e-9


def _worst_site_error(sc, pm, frames) -> float:
    """The largest difference of the COG and of the scene's site poses between MuJoCo and
    pinocchio over 20 random configurations."""
    pd, m = pm.createData(), sc.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(1)
    lo, hi = np.clip(pm.lowerPositionLimit, -np.pi, np.pi), np.clip(pm.upperPositionLimit, -np.pi, np.pi)
    worst = 0.0
    for _ in range(20):
        q = rng.uniform(lo, hi)
        q[:3] = rng.normal(size=3)
        q[3:7] = rng.normal(size=4)
        q[3:7] /= np.linalg.norm(q[3:7])
        d.qpos[:] = _q_pin_to_mj(m, pm, q)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        pin.framesForwardKinematics(pm, pd, q)
        com = pin.centerOfMass(pm, pd, q)
        worst = max(worst, np.abs(d.subtree_com[1] - com).max())
        for site, fid in frames.items():
            worst = max(worst, np.abs(d.site(site).xpos - pd.oMf[fid].translation).max(),
                        np.abs(d.site(site).xmat.reshape(3, 3) - pd.oMf[fid].rotation).max())
    return worst


# -- 6. physics ------------------------------------------------------------------------------
def _stand(sc, joints: dict, seconds=0.5):
    """Stand the robot on its soles at ``joints`` (radians), held by joint PD for
    ``seconds``: (sum of the ankle force z in the world frame, sign flipped as viip does,
    the names of the geoms touching the floor)."""
    m, d = sc.model, mujoco.MjData(sc.model)
    for n, v in joints.items():
        d.qpos[m.joint(n).qposadr[0]] = v
    mujoco.mj_kinematics(m, d)
    d.qpos[2] -= min(d.site(sc.feet[s]).xpos[2] for s in SIDES) - 0.0005
    mujoco.mj_forward(m, d)
    kp = m.body_mass.sum() * G * d.subtree_com[1][2] / 0.05  # N m/rad: 0.05 rad under the whole weight at COG height
    m.actuator_gainprm[:, 0], m.actuator_biasprm[:, 1], m.actuator_biasprm[:, 2] = 1.0, -kp, -0.02 * kp
    d.ctrl[:] = kp * d.qpos[m.jnt_qposadr[m.actuator_trnid[:, 0]]]
    mujoco.mj_step(m, d, nstep=int(seconds / m.opt.timestep))
    fz = sum(-(d.site(sc.sensors[s]).xmat.reshape(3, 3) @ d.sensor(f"{s[0]}_ankle_force").data)[2] for s in SIDES)
    floor = m.geom("floor").id
    touching = {m.geom(c.geom2 if c.geom1 == floor else c.geom1).name for c in d.contact[:d.ncon]}
    return fz, touching


@needs_erd
@pytest.mark.parametrize("name", ["talos", "g1"])
def test_standing(scenes, name):
    sc = scenes[name]
    if name == "talos":
        pm = _pin_model(TALOS)
        pin.loadReferenceConfigurations(pm, str(TALOS_SRDF), False)
        q = pm.referenceConfigurations["half_sitting"]
        joints = {pm.names[j]: q[pm.idx_qs[j]] for j in range(2, pm.njoints)}
    else:
        joints = {f"{s}_{n}_joint": v for s in SIDES for n, v in (("hip_pitch", -0.3), ("knee", 0.6), ("ankle_pitch", -0.3))}
    fz, touching = _stand(sc, joints)
    m = sc.model
    mg = m.body_mass.sum() * G
    assert touching == {"l_sole", "r_sole"}
    assert fz == pytest.approx(mg, rel=0.05)
    # the sensors sit above the foot bodies: they carry all but the feet's own weight
    feet = sum(m.body_subtreemass[m.body(sc.foot_bodies[s]).id] for s in SIDES)
    assert fz == pytest.approx(mg - feet * G, rel=0.005)


# -- 7. bad input, outputs, speed ------------------------------------------------------------
def _world_welded(tmp_path):
    text = G1.read_text() if ERD else None
    text = text.replace("<link name=\"pelvis\">", '<link name="world"/><joint name="world_weld" type="fixed">'
                        '<parent link="world"/><child link="pelvis"/></joint><link name="pelvis">', 1)
    p = tmp_path / "welded.urdf"
    p.write_text(text)
    return p


BAD = [
    (lambda t: (t / "nope.urdf", {}), r"^path: '.*nope.urdf' does not exist"),
    (lambda t: ((t / "x.xml").write_text("<html><body/></html>") and t / "x.xml", {}), r"^path: .*<html>; must be a URDF"),
    (lambda t: ((t / "y.urdf").write_text("not xml at all") and t / "y.urdf", {}), r"^path: .* is not XML"),
    (lambda t: (HOAP1, {"feet": {"left": "l_foot", "right": "l_ankle_link"}}), r"^feet: .*two different legs.*'l_ankle_link'.*ancestor of 'l_foot'"),
    (lambda t: (HOAP1, {"feet": {"left": "l_foot", "right": "l_foot"}}), r"^feet: .*the same body as"),
    (lambda t: (HOAP1, {"feet": {"left": "l_toe", "right": "r_sole_site"}}), r"^feet\['left'\]: 'l_toe' is not a link.*candidates include \[.*'l_foot'"),
    (lambda t: (HOAP1, {"feet": ("l_foot", "r_foot")}), r"^feet: got \('l_foot', 'r_foot'\)"),
    (lambda t: (HOAP1, {"feet": {"left": "l_shank", "right": "r_sole_site"}}),
     r"^feet: the given feet of 'hoap1.xml', 'l_shank' \(z = .*\) and 'r_sole_site' .* are not at one height at q = 0; "
     r"viip needs a z-up model"),
    (lambda t: (HOAP1, {"sole_size": (0.1,)}), r"^sole_size: got \(0.1,\); must be \(length, width\)"),
    (lambda t: (HOAP1, {"sole_size": (0.1, -0.05)}), r"^sole_size: got \(0.1, -0.05\)"),
    (lambda t: (HOAP1, {"sole_size": (0.1, float("nan"))}), r"^sole_size: got \(0.1, nan\)"),
    (lambda t: (HOAP1, {"sole_size": "ab"}), r"^sole_size: got 'ab'"),
    (lambda t: (HOAP1, {"timestep": 0.01}), r"^timestep: got 0.01; must be in \(0, 0.001\]"),
    pytest.param(lambda t: (_world_welded(t), {}), r"^path: .*welds link 'pelvis' to 'world' by the fixed joint 'world_weld'",
                 marks=needs_erd),
]


@pytest.mark.parametrize("make, pattern", BAD)
def test_bad_input(tmp_path, make, pattern):
    path, kwargs = make(tmp_path)
    with pytest.raises(SceneError, match=pattern) as err:
        build_scene(path, **kwargs)
    assert "\n" not in str(err.value)


@needs_erd
def test_to_xml_round_trip(scenes, tmp_path):
    sc = scenes["talos"]
    m = mujoco.MjModel.from_xml_string(sc.to_xml())
    assert (m.nq, m.nu, m.nbody, m.nsensor) == (sc.model.nq, sc.model.nu, sc.model.nbody, sc.model.nsensor)
    # MuJoCo writes 6 significant digits; the inertials it drops (at the body origin) are back
    np.testing.assert_allclose(m.body_mass, sc.model.body_mass, rtol=1e-5)
    path = tmp_path / "talos_scene.xml"
    path.write_text(sc.to_xml())
    pm = pin.buildModelFromMJCF(str(path))
    assert pm.nv - 6 == sc.model.nu


def test_summary_is_one_line(scenes):
    s = scenes["hoap1"].summary()
    assert "\n" not in s and "20 actuators" in s and "l_sole 95x62 mm on 'l_foot'" in s


@needs_erd
def test_build_time_talos(scenes):
    t0 = time.perf_counter()
    sc = build_scene(TALOS)
    assert time.perf_counter() - t0 < 2.0
    assert sc.build_time < 2.0
