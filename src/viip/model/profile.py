"""A robot profile: everything viip uses of a robot beside its model file, derived from the
robot and written where a user can read and edit it (TOML).

``derive_profile(robot)`` makes one:

* the robot's *scale* ``s``: its standing COG height (``Robot.standing_height``, lowered to
  the highest the posture search reaches with the COG between the soles and the pelvis
  upright when the seed posture's is not: ``reachable_height``) over hoap1's, the 0.22 m
  of the paper's Section 4 stance;
* the paper's cases scaled by ``s`` -- lengths by ``s``, times by ``sqrt(s)`` (a pendulum's
  time scale, ``sqrt(h / g)``), rates by ``1 / sqrt(s)``, stiffnesses per unit mass by
  ``1 / s``: the jump's heights, stoop time and standing / landing frequencies, the
  step's height and increment (its stance with how far apart the robot's feet stand);
* joint PD gains from each joint's reflected inertia ``I_j`` (the diagonal of the
  joint-space inertia at the seed posture, plus the rotor armature of the scene) and the
  servo bandwidth hoap1's tuned gains give its joints of the same group (legs, ankles,
  the rest), slowed by ``1 / sqrt(s)``: ``kp_j = I_j w^2``, ``kd_j = 2 zeta I_j w`` with hoap1's
  ``zeta``;
* the task gains and row weights of the kinematic blocks (``TaskGains``), made
  dimensionless with the robot's own scales (``scaled_tasks``);
* the step's MVIIP design (``StepDesign`` fields) with its lengths, times, rates and
  stiffnesses scaled, the increment and the standing stiffness from the robot's own
  stance geometry (``scaled_step_design``).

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
#: hoap1's mass (kg)
HOAP1_MASS = 6.0

#: hoap1's tuned numbers: joint gains by group in contact and in the air (kp N m/rad, kd N m s/rad)
HOAP1_GAINS = {"contact": {"leg": (60.0, 1.0), "ankle": (60.0, 1.0), "arm": (20.0, 0.4)},
               "aerial": {"leg": (30.0, 0.6), "ankle": (10.0, 0.2), "arm": (20.0, 0.4)},
               "step": {"leg": (60.0, 2.0), "ankle": (60.0, 2.0), "arm": (20.0, 0.4)}}
#: the paper's jump (Section 4) and viip's timing for hoap1; lengths m, times s, rates rad/s
HOAP1_JUMP = {"liftoff_height": 0.22, "stoop_depth": 0.05, "jump_height": 0.05, "landing_height": 0.22,
              "stoop_time": 0.6, "stand_omega": 12.0, "landing_omega": 20.0}
#: the paper's step (Section 5) on hoap1: heights m, increment m, the SRV blend's time
#: constant s (docs/step.md: the paper's 0.02 m kick keeps its energy with a 50 ms blend)
HOAP1_STEP = {"height": 0.20, "stance": 0.10, "increment": 0.02, "srv_tau": 0.05}
#: the other robots' steps keep the share of the longest kick that hoap1's 0.012 m had (of
#: its 0.0230 m) and the 20 ms blend, with which they were tuned (docs/robots.md, step 8)
SCALED_INCREMENT = 0.012
SCALED_SRV_TAU = 0.02
#: how each entry scales with s: the power of s it goes with
JUMP_POWERS = {"liftoff_height": 1.0, "stoop_depth": 1.0, "jump_height": 1.0, "landing_height": 1.0,
               "stoop_time": 0.5, "stand_omega": -0.5, "landing_omega": -0.5}
STEP_POWERS = {"height": 1.0, "stance": 0.0, "increment": 1.0, "srv_tau": 0.5}
#: the step's stance scales with how far apart the robot's feet stand, not with its height;
#: its increment with the stance geometry (``step_increment``)

#: hoap1's task gains (1/s) and row weights: ``TaskGains``' defaults
HOAP1_TASKS = {"k_foot": 20.0, "k_attitude": 10.0, "k_posture": 5.0, "k_ang_mom": 2.0, "w_ang_mom": 0.05,
               "w_attitude": 1.0, "w_posture": 1.0}
#: hoap1's MVIIP step design: ``StepDesign``'s defaults with the support law ``run_step`` uses
#: (docs/step.md, "hoap1"); lengths m, times s, speeds m/s, rates rad/s, s_ki 1/s^3, k N/m
HOAP1_STEP_DESIGN = {"support_law": "centripetal+pid", "increment_time": 0.1, "h_fraction": 0.5,
                     "s_omega": 20.0, "s_zeta": 1.0, "s_ki": 2000.0, "clearance": 0.01,
                     "swing_rise_time": 0.06, "swing_descent_time": 0.08, "touchdown_speed": 0.05,
                     "landing_stroke": 0.015, "min_landing_stroke": 0.002, "k_stand": 4000.0,
                     "zeta_stand": 1.5, "f_min_ratio": 0.05}
#: how each step-design entry scales with s (k_stand: ``stand_stiffness``; the rest as given)
STEP_DESIGN_POWERS = {"increment_time": 0.5, "h_fraction": 0.0, "s_omega": -0.5, "s_zeta": 0.0, "s_ki": -1.5,
                      "clearance": 1.0, "swing_rise_time": 0.5, "swing_descent_time": 0.5,
                      "touchdown_speed": 0.5, "landing_stroke": 1.0, "min_landing_stroke": 1.0,
                      "zeta_stand": 0.0, "f_min_ratio": 0.0}


def scaled_tasks(s: float, mu: float) -> dict:
    """The ``TaskGains`` of a robot ``s`` times hoap1's COG height and ``mu`` times its mass.

    The gains (1/s) are rates: hoap1's times ``s^-1/2``. A row weight trades its block's
    squared residual against the COG block's (Eq. (22): one weighted least squares), so
    each is made dimensionless with the robot's own scales -- COG velocity ``sqrt(g h)``,
    angular rate ``sqrt(g / h)``, angular momentum ``M h sqrt(g h)``: the attitude and
    posture weights (rad/s rows) are hoap1's times ``s^2``, the angular-momentum weight
    (kg m^2/s rows) hoap1's times ``1 / (mu s)^2``. hoap1 (s = mu = 1) keeps its own.
    (Unscaled, Talos' momentum rows outweighed its COG rows 3600-fold: with the torso
    upright the squat's momentum pulled the COG off the soles and it fell in the stoop.)"""
    t = dict(HOAP1_TASKS)
    for k in ("k_foot", "k_attitude", "k_posture", "k_ang_mom"):
        t[k] = float(t[k] / math.sqrt(s))
    t["w_attitude"] = float(t["w_attitude"] * s * s)
    t["w_posture"] = float(t["w_posture"] * s * s)
    t["w_ang_mom"] = float(t["w_ang_mom"] / (mu * s) ** 2)
    return t


def _stance(height: float, stance: float):
    """The feet (S right, K left, ``stance`` m apart on the floor) and the COG centred
    ``height`` m above them, as the step starts (3-vectors, m)."""
    p_S = np.array([0.0, -0.5 * stance, 0.0])
    p_K = np.array([0.0, 0.5 * stance, 0.0])
    return np.array([0.0, 0.0, height]), p_S, p_K


def step_increment(height: float, stance: float, fraction: float) -> float:
    """The kick increment (m) as ``fraction`` of the longest one that still ends in a step
    in place: leg K reaching ``l_K + increment`` at the top of leg S (``kick_rise_window``),
    ``hypot(D, l_S) - l_K``. hoap1's 0.012 m is 0.522 of its 0.0230 m (the paper's 0.02 m, 0.87)."""
    p_G, p_S, p_K = _stance(height, stance)
    l_S, l_K = float(np.linalg.norm(p_G - p_S)), float(np.linalg.norm(p_G - p_K))
    return float(fraction * (math.hypot(stance, l_S) - l_K))


def stand_stiffness(m: float, g: float, height: float, stance: float, omega: float) -> float:
    """Design III's leg-K stiffness k (N/m) whose stance mode (``stance_linearization``:
    the COG turning about the S foot, leg K acting through its lever J, gravity's negative
    stiffness) has the natural frequency ``omega`` (rad/s): ``k J^2 - G = M omega^2``."""
    from ..laws.mviip.stance import stance_linearization, static_leg_forces
    p_G, p_S, p_K = _stance(height, stance)
    d_K = (p_G - p_K) / np.linalg.norm(p_G - p_K)
    d_S = (p_G - p_S) / np.linalg.norm(p_G - p_S)
    f_K = static_leg_forces(m, g, d_K, d_S)[0]
    mode = stance_linearization(m, g, 1.0, 0.0, f_K, p_G, p_S, p_K)
    G = mode.lever ** 2 - mode.stiffness  # K_eff = k J^2 - G
    return float((mode.inertia * omega ** 2 + G) / mode.lever ** 2)


def stance_omega(m: float, g: float, k: float, height: float, stance: float) -> float:
    """The stance mode's natural frequency (rad/s) with leg-K stiffness k (N/m)."""
    from ..laws.mviip.stance import stance_linearization, static_leg_forces
    p_G, p_S, p_K = _stance(height, stance)
    d_K = (p_G - p_K) / np.linalg.norm(p_G - p_K)
    d_S = (p_G - p_S) / np.linalg.norm(p_G - p_S)
    f_K = static_leg_forces(m, g, d_K, d_S)[0]
    return float(stance_linearization(m, g, k, 0.0, f_K, p_G, p_S, p_K).omega)


def scaled_step_design(m: float, g: float, s: float, height: float, stance: float) -> dict:
    """hoap1's step design for a robot of mass m (kg), scale s, stepping at ``height`` with
    the feet ``stance`` apart: lengths times s, times and speeds times sqrt(s), rates over
    sqrt(s), s_ki over s^3/2 (STEP_DESIGN_POWERS); k_stand such that the stance mode runs
    at hoap1's frequency over sqrt(s) (for a geometrically similar robot that is k x mu / s,
    as a stiffness m omega^2). hoap1 itself keeps HOAP1_STEP_DESIGN."""
    out = {k: (v if isinstance(v, str) else float(v * s ** STEP_DESIGN_POWERS[k]))
           for k, v in HOAP1_STEP_DESIGN.items() if k != "k_stand"}
    H = HOAP1_STEP
    w_ref = stance_omega(HOAP1_MASS, g, HOAP1_STEP_DESIGN["k_stand"], H["height"], H["stance"])
    out["k_stand"] = stand_stiffness(m, g, height, stance, w_ref / math.sqrt(s))
    return out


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
    tasks: dict = field(default_factory=dict)        # TaskGains keywords
    step_design: dict = field(default_factory=dict)  # StepDesign keywords
    limits: dict = field(default_factory=dict)    # {joint: {"effort": N m, "velocity": rad/s}}, as read

    def joint_gains(self, phase: str):
        """The ``JointGains`` of ``phase`` ("contact", "aerial", "step")."""
        from ..wbc.gains import JointGains
        g = self.gains[phase]
        return JointGains(g["kp"], g["kd"])

    def task_gains(self):
        """The ``TaskGains`` of the profile (hoap1's defaults for the keys it lacks)."""
        from ..schemes.base import TaskGains
        return TaskGains(**{**HOAP1_TASKS, **self.tasks})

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


def reachable_height(robot, h: float, tol: float = 1e-3) -> float:
    """``h`` when the robot stands there (``standing_posture``: the soles flat, the pelvis
    upright, the COG centred between the soles), else the highest height within 10 % below
    it that it reaches (the range of reachable heights may end above 0.9 h as well), to ``tol`` m and ``tol`` under it (a seed posture whose COG is off
    the soles' midpoint stands a little lower once it is centred: romeo_laas_small 0.7484
    to 0.747 m); ``h`` itself when none is, for the height check to explain."""
    from ..errors import PostureError
    from .posture import standing_posture

    def ok(z):
        try:
            standing_posture(robot, z)
            return True
        except PostureError:
            return False

    if ok(h):
        return h
    hi = h
    for f in (0.995, 0.98, 0.95, 0.9):  # the reachable heights may end above 0.9 h too
        if ok(f * h):
            lo = f * h
            break
        hi = f * h
    else:
        return h
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return max(lo - tol, 0.9 * h)


def derive_profile(robot, *, feet=None, sole_size=None, seed_posture=None, srdf=None) -> Profile:
    """The profile of a loaded robot (see the module docstring)."""
    h = robot.standing_height if robot.name == "hoap1" else reachable_height(robot, robot.standing_height)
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
    if robot.name == "hoap1":
        tasks, design = dict(HOAP1_TASKS), dict(HOAP1_STEP_DESIGN)
    else:
        tasks = scaled_tasks(s, robot.mass / HOAP1_MASS)
        # the increment keeps hoap1's share of the longest kick that ends in a step in place
        fraction = SCALED_INCREMENT / step_increment(HOAP1_STEP["height"], HOAP1_STEP["stance"], 1.0)
        step["increment"] = step_increment(step["height"], step["stance"], fraction)
        step["srv_tau"] = SCALED_SRV_TAU
        design = scaled_step_design(robot.mass, robot.gravity, s, step["height"], step["stance"])
    limits = {n: {"effort": float(robot.torque_limit[k]), "velocity": float(robot.velocity_limit[k])}
              for k, n in enumerate(robot.joint_names)}
    if feet is None:  # as the model file names them (the scene's sole sites exist only in the scene)
        feet = dict(robot.scene.source_feet) if robot.scene is not None and robot.scene.source_feet \
            else dict(robot.foot_frames)
    return Profile(robot=robot.source if robot.name != "hoap1" else "hoap1", feet=feet,
                   sole_size=tuple(sole_size) if sole_size is not None else None, seed_posture=seed_posture or
                   robot.seed_name, srdf=None if srdf is None else str(srdf), standing_height=h, scale=s,
                   gains=gains, jump=jump, step=step, tasks=tasks, step_design=design, limits=limits)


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
    for name, table in (("feet", p.feet or {}), ("jump", p.jump), ("step", p.step), ("tasks", p.tasks),
                        ("step_design", p.step_design)):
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
        "tasks", "step_design", "limits"}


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
    for table, keys in (("jump", HOAP1_JUMP), ("step", HOAP1_STEP), ("tasks", HOAP1_TASKS),
                        ("step_design", HOAP1_STEP_DESIGN)):
        for k, v in data.get(table, {}).items():
            if k not in keys:
                raise RobotModelError(f"robot: profile '{path}': unknown key {table}.{k}; keys are {sorted(keys)}")
            if isinstance(keys[k], str):
                if not isinstance(v, str):
                    raise RobotModelError(f"robot: profile '{path}': {table}.{k} = {v!r}; must be a string")
                continue
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0):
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
                   step=data.get("step", {}), tasks=data.get("tasks", {}), step_design=data.get("step_design", {}),
                   limits=data.get("limits", {}))


def load_with_profile(name_or_path="hoap1", feet=None, sole_size=None, seed=None, srdf=None, *, timestep=0.0005):
    """``load_robot`` and the robot's profile (``robot.profile``): a ``PROFILE.toml`` path
    is read (its robot loaded with the profile's feet, sole size, seed and SRDF, each
    overridden by the argument when given); any other robot gets its derived profile."""
    if str(name_or_path).lower().endswith(".toml"):
        prof = load_profile(name_or_path)
        robot = load_robot(prof.robot, feet=feet or prof.feet, sole_size=sole_size or prof.sole_size,
                           seed=seed or prof.seed_posture, srdf=srdf or prof.srdf, timestep=timestep)
        derived = derive_profile(robot)
        for key in ("jump", "step", "tasks", "step_design"):
            getattr(derived, key).update(getattr(prof, key))
        for phase, g in prof.gains.items():
            for which in ("kp", "kd"):
                derived.gains.setdefault(phase, {"kp": {}, "kd": {}})[which].update(g.get(which, {}))
        robot.profile = derived
        return robot
    robot = load_robot(name_or_path, feet=feet, sole_size=sole_size, seed=seed, srdf=srdf, timestep=timestep)
    robot.profile = derive_profile(robot, feet=feet, sole_size=sole_size, seed_posture=seed, srdf=srdf)
    return robot
