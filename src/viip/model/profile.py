"""A robot profile: everything viip uses of a robot beside its model file, derived from the
robot and written where a user can read and edit it (TOML).

``derive_profile(robot)`` makes one:

* the robot's *scale* ``s``: its standing COG height (``Robot.standing_height``) over
  hoap1's, the 0.22 m of the paper's Section 4 stance;
* the paper's cases scaled by ``s`` -- lengths by ``s``, times by ``sqrt(s)`` (a pendulum's
  time scale, ``sqrt(h / g)``), rates by ``1 / sqrt(s)``, stiffnesses per unit mass by
  ``1 / s``: the jump's heights, stoop time and standing / landing frequencies, the
  step's height and increment (its stance with how far apart the robot's feet stand);
* joint PD gains from each joint's reflected inertia ``I_j`` (the diagonal of the
  joint-space inertia at the seed posture, plus the rotor armature of the scene) and the
  servo bandwidth hoap1's tuned gains give its joints of the same group (legs, ankles,
  the rest), slowed by ``1 / sqrt(s)``: ``kp_j = I_j w^2``, ``kd_j = 2 zeta I_j w`` with hoap1's
  ``zeta``.

hoap1's own profile is its tuned numbers (the ones every measured result in docs/ was
made with). ``viip robot init FILE`` writes a profile, ``--robot PROFILE.toml`` reads one.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import RobotModelError
from .loading import load_robot

#: hoap1's standing COG height: the paper's Section 4 stance (m)
REFERENCE_HEIGHT = 0.22

#: hoap1's tuned numbers: joint gains by group in contact and in the air (kp N m/rad, kd N m s/rad)
HOAP1_GAINS = {"contact": {"leg": (60.0, 1.0), "ankle": (60.0, 1.0), "arm": (20.0, 0.4)},
               "aerial": {"leg": (30.0, 0.6), "ankle": (10.0, 0.2), "arm": (20.0, 0.4)},
               "step": {"leg": (60.0, 2.0), "ankle": (60.0, 2.0), "arm": (20.0, 0.4)}}
#: the paper's jump (Section 4) and viip's timing for hoap1; lengths m, times s, rates rad/s
HOAP1_JUMP = {"liftoff_height": 0.22, "stoop_depth": 0.05, "jump_height": 0.05, "landing_height": 0.22,
              "stoop_time": 0.6, "stand_omega": 12.0, "landing_omega": 20.0}
#: the paper's step (Section 5) on hoap1: heights m, increment m (docs/step.md)
HOAP1_STEP = {"height": 0.20, "stance": 0.10, "increment": 0.012}
#: how each entry scales with s: the power of s it goes with
JUMP_POWERS = {"liftoff_height": 1.0, "stoop_depth": 1.0, "jump_height": 1.0, "landing_height": 1.0,
               "stoop_time": 0.5, "stand_omega": -0.5, "landing_omega": -0.5}
STEP_POWERS = {"height": 1.0, "stance": 0.0, "increment": 1.0}
#: the step's stance scales with how far apart the robot's feet stand, not with its height


def feet_apart(robot) -> float:
    """Horizontal distance of the sole centres at the seed posture (m)."""
    q = robot.default_seed()
    return float(np.linalg.norm(robot.foot_pose(q, "left").translation[:2] - robot.foot_pose(q, "right").translation[:2]))


@dataclass
class Profile:
    """What viip uses of a robot (see the module docstring). Gains are per joint name."""

    robot: str
    feet: dict | None = None
    sole_size: tuple | None = None
    seed_posture: str | None = None
    srdf: str | None = None
    standing_height: float = REFERENCE_HEIGHT
    scale: float = 1.0
    gains: dict = field(default_factory=dict)     # {"contact"|"aerial"|"step": {"kp": {joint: v}, "kd": {...}}}
    jump: dict = field(default_factory=dict)
    step: dict = field(default_factory=dict)
    limits: dict = field(default_factory=dict)    # {joint: {"effort": N m, "velocity": rad/s}}, as read

    def joint_gains(self, phase: str):
        """The ``JointGains`` of ``phase`` ("contact", "aerial", "step")."""
        from ..wbc.gains import JointGains
        g = self.gains[phase]
        return JointGains(g["kp"], g["kd"])

    def as_dict(self) -> dict:
        return asdict(self)


def reflected_inertia(robot, q) -> np.ndarray:
    """Each joint's reflected inertia at q (kg m^2): the joint-space inertia's diagonal
    without pinocchio's armature, plus the scene's rotor armature."""
    import mujoco
    M = pin.crba(robot.model, robot.model.createData(), q)
    diag = np.diag(M)[6:] - np.asarray(robot.model.armature[6:], dtype=float)
    arm = np.zeros(robot.n_joints)
    if robot.scene is not None:
        mj = robot.scene.model
        for k, name in enumerate(robot.joint_names):
            jid = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid >= 0:
                arm[k] = mj.dof_armature[mj.jnt_dofadr[jid]]
    return diag + arm


def _groups(robot) -> dict:
    """{joint index: "leg" | "ankle" | "arm"} as Gains groups them."""
    out = {int(j): "arm" for j in robot.upper_joints}
    for side in ("left", "right"):
        for j in robot.leg_joints[side]:
            out[int(j)] = "leg"
    for j in robot.ankle_joints:
        out[int(j)] = "ankle"
    return out


def _gains_from(robot, reference) -> dict:
    """Per-joint gains by the rule of the module docstring, from hoap1's (``reference``)."""
    s = robot.standing_height / REFERENCE_HEIGHT
    I = reflected_inertia(robot, robot.default_seed())
    I_ref = reflected_inertia(reference, reference.default_seed())
    groups, groups_ref = _groups(robot), _groups(reference)
    out = {}
    for phase, table in HOAP1_GAINS.items():
        kp, kd = {}, {}
        for g, (kp0, kd0) in table.items():
            members = [j for j, gg in groups_ref.items() if gg == g]
            i0 = float(np.mean(I_ref[members]))
            w = math.sqrt(kp0 / i0) / math.sqrt(s)     # bandwidth, slowed with the robot's time scale
            zeta = kd0 / (2.0 * math.sqrt(kp0 * i0))
            for j, gg in groups.items():
                if gg == g:
                    name = robot.joint_names[j]
                    kp[name] = float(I[j] * w * w)
                    kd[name] = float(2.0 * zeta * I[j] * w)
        out[phase] = {"kp": kp, "kd": kd}
    return out


def _group_gains(robot) -> dict:
    """hoap1's tuned gains written per joint."""
    groups = _groups(robot)
    out = {}
    for phase, table in HOAP1_GAINS.items():
        out[phase] = {"kp": {robot.joint_names[j]: table[g][0] for j, g in groups.items()},
                      "kd": {robot.joint_names[j]: table[g][1] for j, g in groups.items()}}
    return out


def derive_profile(robot, *, feet=None, sole_size=None, seed_posture=None, srdf=None) -> Profile:
    """The profile of a loaded robot (see the module docstring)."""
    h = robot.standing_height
    s = h / REFERENCE_HEIGHT
    if robot.name == "hoap1":  # the reference itself: its tuned numbers, exactly
        h, s = REFERENCE_HEIGHT, 1.0
        gains, apart = _group_gains(robot), 1.0
    else:
        hoap1 = load_robot("hoap1")
        gains, apart = _gains_from(robot, hoap1), feet_apart(robot) / feet_apart(hoap1)
    jump = {k: float(v * s ** JUMP_POWERS[k]) for k, v in HOAP1_JUMP.items()}
    step = {k: float(v * s ** STEP_POWERS[k]) for k, v in HOAP1_STEP.items()}
    step["stance"] = float(HOAP1_STEP["stance"] * apart)
    limits = {n: {"effort": float(robot.torque_limit[k]), "velocity": float(robot.velocity_limit[k])}
              for k, n in enumerate(robot.joint_names)}
    return Profile(robot=robot.source if robot.name != "hoap1" else "hoap1", feet=feet or dict(robot.foot_frames),
                   sole_size=tuple(sole_size) if sole_size is not None else None, seed_posture=seed_posture or
                   robot.seed_name, srdf=None if srdf is None else str(srdf), standing_height=h, scale=s,
                   gains=gains, jump=jump, step=step, limits=limits)


# -- TOML ------------------------------------------------------------------------------------
def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"profile: cannot write {type(v).__name__} to TOML")


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() else _toml_value(k)


def to_toml(p: Profile) -> str:
    """The profile as TOML text (tables for feet, jump, step, gains.PHASE.kp/kd, limits)."""
    lines = ["# viip robot profile: edit and pass back with --robot PROFILE.toml (docs/robots.md)"]
    for k in ("robot", "seed_posture", "srdf", "sole_size", "standing_height", "scale"):
        v = getattr(p, k)
        if v is not None:
            lines.append(f"{k} = {_toml_value(v)}")
    for name, table in (("feet", p.feet or {}), ("jump", p.jump), ("step", p.step)):
        lines.append(f"\n[{name}]")
        lines += [f"{_key(k)} = {_toml_value(v)}" for k, v in table.items()]
    for phase, g in p.gains.items():
        for which in ("kp", "kd"):
            lines.append(f"\n[gains.{phase}.{which}]")
            lines += [f"{_key(j)} = {_toml_value(v)}" for j, v in g[which].items()]
    for j, lim in p.limits.items():
        lines.append(f"\n[limits.{_key(j)}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in lim.items()]
    return "\n".join(lines) + "\n"


_TOP = {"robot", "feet", "sole_size", "seed_posture", "srdf", "standing_height", "scale", "gains", "jump", "step",
        "limits"}


def load_profile(path) -> Profile:
    """Read a profile; every problem a RobotModelError naming the key."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotModelError(f"robot: cannot read the profile '{path}' ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise RobotModelError(f"robot: the profile '{path}' is not TOML ({exc})") from None
    unknown = set(data) - _TOP
    if unknown:
        raise RobotModelError(f"robot: profile '{path}': unknown key {sorted(unknown)[0]!r}; keys are {sorted(_TOP)}")
    if not isinstance(data.get("robot"), str):
        raise RobotModelError(f"robot: profile '{path}': 'robot' must be the robot's name or model file")
    robot = data["robot"]
    if robot not in ("hoap1",) and not Path(robot).is_absolute():
        robot = str((path.parent / robot).resolve())
    for table, keys in (("jump", HOAP1_JUMP), ("step", HOAP1_STEP)):
        for k, v in data.get(table, {}).items():
            if k not in keys:
                raise RobotModelError(f"robot: profile '{path}': unknown key {table}.{k}; keys are {sorted(keys)}")
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise RobotModelError(f"robot: profile '{path}': {table}.{k} = {v!r}; must be a number > 0")
    for phase, g in data.get("gains", {}).items():
        for which in ("kp", "kd"):
            for j, v in g.get(which, {}).items():
                if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                    raise RobotModelError(f"robot: profile '{path}': gains.{phase}.{which}.{j} = {v!r}; "
                                          "must be a number >= 0")
    return Profile(robot=robot, feet=data.get("feet"), sole_size=tuple(data["sole_size"]) if "sole_size" in data
                   else None, seed_posture=data.get("seed_posture"), srdf=data.get("srdf"),
                   standing_height=float(data.get("standing_height", REFERENCE_HEIGHT)),
                   scale=float(data.get("scale", 1.0)), gains=data.get("gains", {}), jump=data.get("jump", {}),
                   step=data.get("step", {}), limits=data.get("limits", {}))


def load_with_profile(name_or_path="hoap1", feet=None, sole_size=None, seed=None, srdf=None, *, timestep=0.0005):
    """``load_robot`` and the robot's profile (``robot.profile``): a ``PROFILE.toml`` path
    is read (its robot loaded with the profile's feet, sole size, seed and SRDF, each
    overridden by the argument when given); any other robot gets its derived profile."""
    if str(name_or_path).lower().endswith(".toml"):
        prof = load_profile(name_or_path)
        robot = load_robot(prof.robot, feet=feet or prof.feet, sole_size=sole_size or prof.sole_size,
                           seed=seed or prof.seed_posture, srdf=srdf or prof.srdf, timestep=timestep)
        derived = derive_profile(robot)
        for key in ("jump", "step"):
            getattr(derived, key).update(getattr(prof, key))
        for phase, g in prof.gains.items():
            for which in ("kp", "kd"):
                derived.gains.setdefault(phase, {"kp": {}, "kd": {}})[which].update(g.get(which, {}))
        robot.profile = derived
        return robot
    robot = load_robot(name_or_path, feet=feet, sole_size=sole_size, seed=seed, srdf=srdf, timestep=timestep)
    robot.profile = derive_profile(robot, feet=feet, sole_size=sole_size, seed_posture=seed, srdf=srdf)
    return robot
