"""Scene builder: from a URDF or an MJCF and the two feet, the MuJoCo scene viip simulates.

The scene follows the conventions of viip's MuJoCo harness (those of the bundled hoap1.xml):

- the robot is the first body of the worldbody and has a free root joint;
- one ``general`` actuator per hinge/slide joint, named after it: gain 1, affine bias
  0 0 0 (the harness writes kp, kd into ``biasprm``; ctrl = kp q_ref + kd qd_ref + tau_ff),
  force-limited to the joint's effort limit, no ctrl limits;
- velocity limits as ``<custom><numeric name="velocity_limit:JOINT">`` (rad/s or m/s);
- per foot ONE collision box ``l_sole`` / ``r_sole`` fitted to the bottom of the foot, a
  site ``l_sole_site`` / ``r_sole_site`` at its bottom centre (axes of the foot frame), a
  site ``l_ankle_ft`` / ``r_ankle_ft`` at the foot body's origin with the ``force`` and
  ``torque`` sensors ``l_ankle_force``, ``l_ankle_torque``, ``r_ankle_force``, ``r_ankle_torque``;
- a site ``imu`` at the root body's origin with the sensors ``imu_gyro``, ``imu_acc``;
- robot collision geoms collide only with the floor (contype 1, conaffinity 0);
- a mocap body ``floor`` with the plane geom ``floor`` (contype 0, conaffinity 1) after the robot;
- timestep 0.5 ms, implicitfast; cameras ``side`` and ``front``; 1280x960 offscreen buffer.

Units: SI (m, kg, s, N, N m); angles in radians. Step by step: docs/robots.md.
"""

from __future__ import annotations

import math
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from . import world
from .feet import SIDES, check_feet, check_stance, detect, detect_feet, fit_sole, foot_points
from .frames import Tree, pose, quat_of
from .inertia import compile_spec
from .joints import actuate, default_armature, default_damping
from .source import SceneError, load_source

__all__ = ["Scene", "SceneError", "build_scene", "detect_feet", "add_pinocchio_frames",
           "default_armature", "default_damping"]

#: Half height of a fitted sole box (m); thinner when the foot's collision hull is thinner.
SOLE_HALF_THICKNESS = 0.005
#: A fitted sole shorter or narrower than this (m) is refused (pass ``sole_size``).
MIN_SOLE = 0.005
PREFIX = {"left": "l", "right": "r"}
SG = mujoco.mjtGeom


@dataclass
class Scene:
    """The MuJoCo scene of a robot (see the module docstring for its conventions).

    Attributes
    ----------
    spec, model : the edited mujoco.MjSpec and its compiled MjModel
    source : Path — the URDF / MJCF it came from
    feet : {"left": site, "right": site} — sole sites (bottom centre of each sole box)
    sensors : {"left": site, "right": site} — ankle force/torque sites (on the foot bodies)
    imu_site : str — the IMU site on the root body
    sole_half_extents : {side: (half length, half width)}, m
    foot_bodies : {side: body name} — the body each sole box is attached to
    frames : {"left_sole", "right_sole", "left_ft", "right_ft", "imu": (parent body name,
        4x4 placement in that body)} — for the pinocchio model (``add_pinocchio_frames``)
    changes, warnings : list[str]
    build_time : float — seconds ``build_scene`` took
    source_feet : {side: name} — the foot frames as the source file names them (given or
        detected), e.g. Talos' ``left_sole_link``: what to pass back as ``feet``
    """

    spec: mujoco.MjSpec
    model: mujoco.MjModel
    source: Path
    feet: dict
    sensors: dict
    imu_site: str
    sole_half_extents: dict
    foot_bodies: dict
    frames: dict
    changes: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    build_time: float = 0.0
    source_feet: dict = field(default_factory=dict)

    def summary(self) -> str:
        """One line: what the builder changed."""
        m = self.model
        soles = ", ".join(f"{PREFIX[s]}_sole {2e3 * h[0]:.0f}x{2e3 * h[1]:.0f} mm on '{self.foot_bodies[s]}'"
                          for s, h in self.sole_half_extents.items())
        return (f"{self.source.name}: {m.nu} actuators, {soles}, {m.nsensor} sensors, floor; "
                f"{len(self.changes)} changes, {len(self.warnings)} warnings; {m.nq} q, {m.body_mass.sum():.3f} kg")

    def to_xml(self) -> str:
        """The scene as MJCF text (MuJoCo's writer: 6 significant digits; the inertials it
        leaves out, those at the body origin, are put back)."""
        return _xml_with_inertials(self.spec)


@dataclass
class _SoleBox:
    """Where the builder puts one foot's sole box and site (poses in the moving body, m)."""

    moving: int  # the foot body
    box: np.ndarray  # 4x4 pose of the box centre
    site: np.ndarray  # 4x4 pose of the sole site (bottom centre, foot-frame axes)
    half: np.ndarray  # half length, half width
    thick: float  # half height
    frame: str  # the foot frame it was fitted under
    how: str  # "fitted" or "given"


def _check_sole_size(sole_size):
    if sole_size is None:
        return None
    try:
        vals = [float(v) for v in sole_size]
    except (TypeError, ValueError):
        vals = []
    if len(vals) != 2 or not all(math.isfinite(v) and v > 0 for v in vals):
        raise SceneError(f"sole_size: got {sole_size!r}; must be (length, width) in m, two finite positive numbers")
    return np.array(vals)


def build_scene(path, feet=None, sole_size=None, *, timestep=0.0005, mesh_dirs=()) -> Scene:
    """Build the MuJoCo scene of a robot.

    Parameters
    ----------
    path : str or Path — a URDF or an MJCF file
    feet : {"left": name, "right": name}, optional — the foot frames (URDF links, MJCF
        bodies or sites), z axis normal to the sole; None: detected (``detect_feet``)
    sole_size : (length, width), optional — full sole size, m; None: fitted to the bottom
        of each foot's collision geometry
    timestep : float — physics timestep, s, in (0, 0.001]
    mesh_dirs : folders searched for meshes after the file's own package folders

    Raises ``SceneError`` (one line) on bad input.
    """
    t0 = time.perf_counter()
    sole_size = _check_sole_size(sole_size)
    if not (isinstance(timestep, (int, float)) and math.isfinite(timestep) and 0 < timestep <= 0.001):
        raise SceneError(f"timestep: got {timestep!r}; must be in (0, 0.001] s")
    src = load_source(path, mesh_dirs)
    spec, changes = src.spec, src.changes
    spec.compiler.fusestatic = False  # every link keeps its body (and its frame)
    raw = compile_spec(spec, src.path, changes)
    tree = Tree(raw)
    elems = _elements(spec)
    label = src.path.name
    frames = detect(tree, label) if feet is None else check_feet(tree, feet, label)
    check_stance(tree, frames, label, given=feet is not None)
    if feet is None:
        changes.append(f"feet detected: left '{frames['left'].name}', right '{frames['right'].name}'")
    soles = {s: _sole(tree, frames[s], sole_size, src, s) for s in SIDES}
    _freeze_inertias(spec, raw, tree, elems, changes)
    lift = _free_root(spec, raw, tree, elems, soles, changes)
    actuate(spec, raw, tree, src, changes)
    _contacts(spec, raw, tree, elems, soles, changes)
    _add_feet(spec, tree, elems, soles, changes)
    world.set_options(spec, float(timestep), changes)
    world.add_materials(spec)
    world.add_floor(spec, changes)
    xy, _, z_top = world.robot_extent(tree, lift)
    z_floor = min((tree.world[soles[s].moving] @ soles[s].site)[2, 3] for s in SIDES) + lift
    world.add_view(spec, xy, z_floor, z_top, changes)
    if src.fusestatic:  # compiling with it would turn the static bodies of the spec into frames
        changes.append("fusestatic off: fixed links stay bodies (pinocchio reads the scene's MJCF the same way)")
    model = compile_spec(spec, src.path, changes)
    robot_mass = raw.body_mass[tree.bodies].sum()
    if abs(model.body_mass.sum() - robot_mass) > 1e-12 * robot_mass:
        raise RuntimeError(f"scene of '{label}': mass {model.body_mass.sum()} kg != {robot_mass} kg (builder bug)")
    root = tree.name(tree.root)
    return Scene(
        spec=spec, model=model, source=src.path,
        feet={s: f"{PREFIX[s]}_sole_site" for s in SIDES},
        sensors={s: f"{PREFIX[s]}_ankle_ft" for s in SIDES}, imu_site="imu",
        sole_half_extents={s: tuple(float(h) for h in soles[s].half) for s in SIDES},
        foot_bodies={s: tree.name(soles[s].moving) for s in SIDES},
        frames={**{f"{s}_sole": (tree.name(soles[s].moving), soles[s].site) for s in SIDES},
                **{f"{s}_ft": (tree.name(soles[s].moving), np.eye(4)) for s in SIDES},
                "imu": (root, np.eye(4))},
        changes=changes, warnings=src.warnings, build_time=time.perf_counter() - t0,
        source_feet={s: frames[s].name for s in SIDES})


def _elements(spec) -> dict:
    """Spec elements by their id in the model just compiled."""
    return {"body": {b.id: b for b in spec.bodies}, "geom": {g.id: g for g in spec.geoms},
            "joint": {j.id: j for j in spec.joints}}


# -- feet ----------------------------------------------------------------------------------
def _sole(tree: Tree, frame, sole_size, src, side) -> _SoleBox:
    """The sole box and site of one foot, as poses in its moving body (m)."""
    moving = frame.moving
    lost = [b for b, n in src.lost_collision.items() if b in tree.frames and tree.frames[b].moving == moving]
    foot = tree.name(moving)
    if lost and sole_size is None:
        raise SceneError(f"sole_size: None, but a collision mesh of the {side} foot '{foot}' could not be used "
                         "(see the warnings); pass sole_size=(length, width) in m")
    pts = foot_points(tree, moving, frame.placement)
    if len(pts) == 0 and sole_size is None:
        raise SceneError(f"sole_size: None, but the {side} foot '{foot}' has no collision geometry to fit a sole to; "
                         "pass sole_size=(length, width) in m")
    fit = fit_sole(pts) if len(pts) else None
    if sole_size is None:
        half = fit.half
        if np.any(2 * half < MIN_SOLE):
            raise SceneError(f"sole_size: None, but the sole fitted under the {side} foot '{foot}' is "
                             f"{2e3 * half[0]:.1f} x {2e3 * half[1]:.1f} mm; pass sole_size=(length, width) in m")
    else:
        half = sole_size / 2
    center = fit.center if fit else np.zeros(2)
    bottom = fit.bottom if fit else 0.0
    thick = SOLE_HALF_THICKNESS if fit is None or fit.hull_height < 2e-3 else min(SOLE_HALF_THICKNESS, fit.hull_height / 2)
    box = frame.placement @ pose([center[0], center[1], bottom + thick], [1, 0, 0, 0])
    site = frame.placement @ pose([center[0], center[1], bottom], [1, 0, 0, 0])
    how = "fitted" if sole_size is None else "given"
    return _SoleBox(moving, box, site, half, thick, frame.name, how)


def _add_feet(spec, tree: Tree, elems, soles, changes):
    """Sole boxes and sites, ankle F/T sites and sensors, the IMU site and sensors."""
    ours = {f"{p}_{n}" for p in PREFIX.values() for n in ("sole_site", "ankle_ft")} | {"imu"}
    gone = [s for s in spec.sites if s.name in ours]
    for s in gone:
        spec.delete(s)
    names = {f"{p}_ankle_{k}" for p in PREFIX.values() for k in ("force", "torque")} | {"imu_gyro", "imu_acc"}
    old = [s for s in spec.sensors if s.name in names or s.objname in ours]
    for s in old:
        spec.delete(s)
    if gone or old:
        changes.append(f"the model's {len(gone)} sites and {len(old)} sensors of the same names replaced")
    for side in SIDES:
        sole, p = soles[side], PREFIX[side]
        body = elems["body"][sole.moving]
        hx, hy = sole.half
        body.add_geom(name=f"{p}_sole", type=SG.mjGEOM_BOX, size=[hx, hy, sole.thick],
                      pos=list(sole.box[:3, 3]), quat=list(quat_of(sole.box[:3, :3])),
                      contype=1, conaffinity=0, condim=3, friction=list(world.FRICTION),
                      solref=list(world.SOLREF), priority=1, group=0, material=world.SOLE_MATERIAL)
        body.add_site(name=f"{p}_sole_site", pos=list(sole.site[:3, 3]), quat=list(quat_of(sole.site[:3, :3])),
                      size=[0.005, 0, 0], rgba=[1, 0, 0, 1])
        body.add_site(name=f"{p}_ankle_ft", size=[0.004, 0, 0], rgba=[0, 0, 1, 1])
        for kind, typ in (("force", mujoco.mjtSensor.mjSENS_FORCE), ("torque", mujoco.mjtSensor.mjSENS_TORQUE)):
            spec.add_sensor(name=f"{p}_ankle_{kind}", type=typ, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"{p}_ankle_ft")
        changes.append(f"{side} sole: box '{p}_sole' {2e3 * hx:.1f} x {2e3 * hy:.1f} x {2e3 * sole.thick:.1f} mm "
                       f"({sole.how}) under frame '{sole.frame}' on body '{body.name}'; "
                       f"sites '{p}_sole_site', '{p}_ankle_ft'; sensors '{p}_ankle_force', '{p}_ankle_torque'")
    root = elems["body"][tree.root]
    root.add_site(name="imu", size=[0.005, 0, 0], rgba=[0, 1, 0, 1])
    spec.add_sensor(name="imu_gyro", type=mujoco.mjtSensor.mjSENS_GYRO, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu")
    spec.add_sensor(name="imu_acc", type=mujoco.mjtSensor.mjSENS_ACCELEROMETER, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="imu")
    changes.append(f"IMU: site 'imu' at the origin of the root body '{root.name}', sensors 'imu_gyro', 'imu_acc'")


def _contacts(spec, raw, tree: Tree, elems, soles, changes):
    """Foot collision geoms removed; every other robot collision geom touches only the floor."""
    feet = {soles[s].moving for s in SIDES}
    robot = set(tree.bodies)
    removed, recast = 0, 0
    for g in range(raw.ngeom):
        if raw.geom_bodyid[g] not in robot or not (raw.geom_contype[g] or raw.geom_conaffinity[g]):
            continue
        geom = elems["geom"][g]
        if tree.moving[raw.geom_bodyid[g]] in feet:
            spec.delete(geom)
            removed += 1
        elif geom.contype != 1 or geom.conaffinity != 0:
            geom.contype, geom.conaffinity = 1, 0
            recast += 1
    for geom in spec.geoms:
        if geom.name in ("l_sole", "r_sole"):
            geom.name += "_model"
            changes.append(f"the model's geom '{geom.name[:-6]}' renamed '{geom.name}'")
    changes.append(f"{removed} foot collision geoms replaced by the sole boxes; {recast} robot collision geoms "
                   "set to contype 1 conaffinity 0 (they touch only the floor)")


# -- root, joints, inertias ----------------------------------------------------------------
def _free_root(spec, raw, tree: Tree, elems, soles, changes) -> float:
    """Keep the root's free joint, or add one and lift the robot so that its lower sole
    touches z = 0 at q = 0. Returns the lift, m."""
    root = tree.root
    types = [raw.jnt_type[j] for j in range(raw.njnt) if raw.jnt_bodyid[j] == root]
    free = [j for j in range(raw.njnt) if raw.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
    if types == [mujoco.mjtJoint.mjJNT_FREE] and len(free) == 1:
        changes.append(f"free root joint '{raw.joint(free[0]).name}' kept")
        return 0.0
    if types:
        raise SceneError(f"path: the root body '{tree.name(root)}' has {len(types)} joints that are not one free joint; "
                         "must have none (viip adds a free joint) or exactly one free joint")
    if free:
        raise SceneError(f"path: joint '{raw.joint(free[0]).name}' is a free joint below the root; must be hinge or slide")
    names = {j.name for j in spec.joints}
    name = next(n for n in ("root", "root_free", "viip_root") if n not in names)
    body = elems["body"][root]
    body.add_freejoint(name=name)
    lift = -min((tree.world[soles[s].moving] @ soles[s].site)[2, 3] for s in SIDES)
    body.pos = np.asarray(body.pos) + [0.0, 0.0, lift]
    changes.append(f"free joint '{name}' added to the root body '{body.name}', lifted {lift:+.4f} m: soles on z = 0 at q = 0")
    keys = list(spec.keys)
    for k in keys:
        spec.delete(k)
    if keys:
        changes.append(f"{len(keys)} keyframes removed (the configuration size changed)")
    return lift


def _freeze_inertias(spec, raw, tree: Tree, elems, changes):
    """Inertias MuJoCo derives from geoms become explicit (the builder replaces geoms)."""
    mode = spec.compiler.inertiafromgeom
    if mode == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE:
        return
    n = 0
    for b in tree.bodies:
        body = elems["body"][b]
        if raw.body_geomnum[b] and (mode == mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_TRUE or not body.explicitinertial):
            body.explicitinertial = True
            body.mass, body.ipos, body.iquat = raw.body_mass[b], raw.body_ipos[b], raw.body_iquat[b]
            body.inertia, body.fullinertia = raw.body_inertia[b], np.full(6, np.nan)
            n += 1
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    if n:
        changes.append(f"{n} bodies: inertias MuJoCo computed from their geoms made explicit (inertiafromgeom off)")


# -- outputs -------------------------------------------------------------------------------
def _xml_with_inertials(spec) -> str:
    """``spec.to_xml()`` with the ``<inertial>`` elements MuJoCo's writer drops (an explicit
    inertial whose position is the body origin) put back."""
    xml = spec.to_xml()
    lost = [b for b in spec.bodies if b.name and b.explicitinertial and b.mass > 0 and not np.any(b.ipos)]
    if not lost:
        return xml
    root = ET.fromstring(xml)
    elements = {e.get("name"): e for e in root.iter("body")}
    fmt = lambda v: " ".join(repr(float(x)) for x in v)  # noqa: E731
    for b in lost:
        e = elements.get(b.name)
        if e is None or e.find("inertial") is not None:
            continue
        attrs = {"pos": "0 0 0", "mass": repr(float(b.mass))}
        if np.isfinite(b.fullinertia[0]):
            attrs["fullinertia"] = fmt(b.fullinertia)
        else:
            attrs.update(quat=fmt(b.iquat), diaginertia=fmt(b.inertia))
        e.insert(0, ET.Element("inertial", attrs))
    return ET.tostring(root, encoding="unicode")


def add_pinocchio_frames(pin_model, scene: Scene) -> dict:
    """Add the scene's sole, F/T and IMU sites as frames of a pinocchio model of the same
    robot (built from the same file, free-flyer root), named as the sites. A frame of that
    name already there (pinocchio reads MJCF sites) is kept when it is at the same place and
    replaced, as the scene replaced the site, when it is not. Returns {site name: frame id}."""
    import pinocchio as pin

    names = {"left_sole": scene.feet["left"], "right_sole": scene.feet["right"],
             "left_ft": scene.sensors["left"], "right_ft": scene.sensors["right"], "imu": scene.imu_site}
    out = {}
    for key, (body, M) in scene.frames.items():
        if not pin_model.existFrame(body, pin.FrameType.BODY):
            raise ValueError(f"pin_model: no body frame '{body}' (scene frame '{key}'); build it from '{scene.source}'")
        parent = pin_model.getFrameId(body, pin.FrameType.BODY)
        pf = pin_model.frames[parent]
        placement = pf.placement * pin.SE3(np.asarray(M[:3, :3]), np.asarray(M[:3, 3]))
        name = names[key]
        frame = pin.Frame(name, pf.parentJoint, parent, placement, pin.FrameType.OP_FRAME)
        if pin_model.existFrame(name):
            fid = pin_model.getFrameId(name)
            f = pin_model.frames[fid]
            if f.parentJoint != pf.parentJoint or not f.placement.isApprox(placement, 1e-9):
                # the model's own site of that name, elsewhere (e.g. --feet names another
                # body): the scene replaced it (_add_feet), and so does this frame
                pin_model.frames[fid] = frame
            out[name] = fid
            continue
        out[name] = pin_model.addFrame(frame)
    return out
