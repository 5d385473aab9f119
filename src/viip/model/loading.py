"""One way in: ``load_robot`` turns a bundled name, a URDF or an MJCF into a ``Robot``
whose MuJoCo scene (``viip.model.scene``) and pinocchio model describe the same robot.

The scene builder makes the MuJoCo scene viip simulates (free root, actuators, sole boxes,
F/T and IMU sensors, floor). The controller's pinocchio model is read from the same file
(a URDF with a free-flyer root; an MJCF as it is when its first joint is free, else the
scene), and the scene's sole, F/T and IMU sites are added to it as frames; the two are
checked to agree on the mass.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from ..errors import RobotModelError
from .robot import BUNDLED, ROBOTS_DIR, Robot
from .scene import add_pinocchio_frames, build_scene
from .seeds import find_srdf, seed_postures


def _feet(feet):
    """``feet`` as {"left": name, "right": name} (a dict, a pair, or "LEFT,RIGHT")."""
    if feet is None or isinstance(feet, dict):
        return feet
    if isinstance(feet, str):
        feet = [s.strip() for s in feet.split(",")]
    feet = list(feet)
    if len(feet) != 2 or not all(isinstance(f, str) and f for f in feet):
        raise RobotModelError(f"feet: got {feet!r}; must be two frame names (left, right)")
    return {"left": feet[0], "right": feet[1]}


def _pinocchio_model(path: Path, scene) -> pin.Model:
    """The controller's pinocchio model of the robot in ``path`` (see the module docstring)."""
    try:
        if path.suffix.lower() == ".urdf":
            return pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
        model = pin.buildModelFromMJCF(str(path))
        if model.njoints >= 2 and model.joints[1].shortname() == "JointModelFreeFlyer":
            return model
        with tempfile.NamedTemporaryFile("w", suffix=".xml", dir=path.parent, delete=True) as f:
            f.write(scene.to_xml())  # the scene has the free root the file lacks
            f.flush()
            return pin.buildModelFromMJCF(f.name)
    except RobotModelError:
        raise
    except Exception as exc:  # pinocchio raises plain RuntimeError / ValueError
        raise RobotModelError(f"robot: '{path}' does not parse for pinocchio ({str(exc).splitlines()[0][:200]})") from None


def _velocity_limits(mj: mujoco.MjModel, joint_names) -> np.ndarray | None:
    """``velocity_limit:JOINT`` custom numerics of the scene (rad/s), inf where absent."""
    vel = {}
    for i in range(mj.nnumeric):
        name = mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_NUMERIC, i) or ""
        if name.startswith("velocity_limit:"):
            vel[name.split(":", 1)[1]] = float(mj.numeric_data[mj.numeric_adr[i]])
    if not vel:
        return None
    return np.array([vel.get(j, np.inf) for j in joint_names], dtype=float)


def load_robot(name_or_path="hoap1", feet=None, sole_size=None, seed=None, srdf=None, *, timestep=0.0005,
               mesh_dirs=()) -> Robot:
    """A robot by bundled name ("hoap1") or from a URDF / MJCF file.

    Parameters
    ----------
    name_or_path : str or Path
        A bundled robot's name, or a path to a ``.urdf`` or ``.xml`` (MJCF) file.
    feet : {"left": frame, "right": frame}, a pair, or "LEFT,RIGHT", optional
        The sole frames; detected when the model makes it unambiguous
        (``viip.model.feet``: one frame per leg named like ``*sole*``, else the lowest end
        of each leg).
    sole_size : (length, width), optional
        Full sole box size (m); default: fitted to the bottom of each foot's collision
        geometry.
    seed : str, optional
        A named posture to start posture searches from: an SRDF group state or an MJCF
        keyframe (see ``viip.model.seeds``).
    srdf : path, optional
        An SRDF with named postures (``half_sitting``); default: one found beside the URDF
        or in a sibling ``srdf/`` folder.
    timestep : float
        The MuJoCo timestep of the scene (s).
    """
    key = str(name_or_path)
    if key in BUNDLED:
        rel, default_feet, _ = BUNDLED[key]
        path, name = ROBOTS_DIR / rel, key
        feet = _feet(feet) or default_feet
    else:
        path = Path(key)
        if path.suffix.lower() not in (".xml", ".urdf"):
            raise RobotModelError(f"robot: got {key!r}; must be one of {sorted(BUNDLED)} or a path to an .xml (MJCF) "
                                  "or .urdf file")
        if not path.is_file():
            raise RobotModelError(f"robot: file '{path}' does not exist")
        name, feet = path.stem, _feet(feet)
    scene = build_scene(path, feet=feet, sole_size=sole_size, timestep=timestep, mesh_dirs=mesh_dirs)
    model = _pinocchio_model(path, scene)
    add_pinocchio_frames(model, scene)
    joint_names = [model.names[j] for j in range(2, model.njoints)]
    half = np.asarray(scene.sole_half_extents["left"], dtype=float)
    robot = Robot(model, dict(scene.feet), sensor_frames=dict(scene.sensors), name=name, source=str(path),
                  velocity_limit=_velocity_limits(scene.model, joint_names), sole_half_extents=half, scene=scene,
                  imu_frame=scene.imu_site)
    mj_mass = float(np.sum(scene.model.body_mass))
    if abs(mj_mass - robot.mass) > 1e-6 * max(robot.mass, 1.0):
        raise RobotModelError(f"robot: '{path}': the simulated mass {mj_mass:.6g} kg differs from the controller's "
                              f"{robot.mass:.6g} kg (pinocchio); the file describes links the two read differently")
    srdf_path = Path(srdf) if srdf is not None else find_srdf(path)
    if srdf is not None and not srdf_path.is_file():
        raise RobotModelError(f"srdf: file '{srdf_path}' does not exist")
    robot.set_seeds(seed_postures(robot, srdf_path), seed)
    return robot



