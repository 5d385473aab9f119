"""Joints and actuators of a scene: one ``general`` actuator per hinge/slide joint (gain 1,
affine bias 0 0 0, force-limited to the joint's effort limit, no ctrl limits), armature and
damping defaults for joints that have none, velocity limits as custom numerics.

Defaults (docs/robots.md): hoap1.xml's values (a 6 kg robot: armature 0.002 kg m^2, damping
0.01 N m s/rad) scaled to the robot's mass M. Armature is a reflected rotor inertia: an
inertia, m L^2 with L ~ m^(1/3), so (M / 6 kg)^(5/3); damping is inertia / time with the
pendulum time sqrt(L / g), so (M / 6 kg)^(3/2). Slide joints get the same numbers (kg, N s/m).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .frames import Tree
from .source import SceneError

#: Reference robot for the armature / damping defaults: hoap1.xml (6 kg, 0.002 kg m^2, 0.01 N m s/rad).
REF_MASS, REF_ARMATURE, REF_DAMPING = 6.0, 0.002, 0.01
HINGE_SLIDE = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))


def default_armature(mass: float) -> float:
    """Armature (reflected rotor inertia, kg m^2) given to joints that have none: hoap1's
    0.002 kg m^2 scaled as an inertia, m L^2 with L ~ m^(1/3), i.e. (mass / 6 kg)^(5/3)."""
    return REF_ARMATURE * (mass / REF_MASS) ** (5.0 / 3.0)


def default_damping(mass: float) -> float:
    """Joint damping (N m s/rad) given to joints that have none: hoap1's 0.01 scaled as
    inertia / time, with time ~ sqrt(L / g), i.e. (mass / 6 kg)^(3/2)."""
    return REF_DAMPING * (mass / REF_MASS) ** 1.5


def actuate(spec, raw, tree: Tree, src, changes):
    """One general actuator per hinge/slide joint; default armature / damping where the
    model has none; velocity limits as custom numerics."""
    robot = set(tree.bodies)
    jids = [j for j in range(raw.njnt) if raw.jnt_bodyid[j] in robot and raw.jnt_type[j] != mujoco.mjtJoint.mjJNT_FREE]
    bad = [raw.joint(j).name or f"#{j}" for j in jids if raw.jnt_type[j] not in HINGE_SLIDE or not raw.joint(j).name]
    if bad:
        raise SceneError(f"path: joints {bad[:4]} of '{src.path.name}' are unnamed or ball joints; must be named hinge or slide joints")
    limit = {}
    for a in range(raw.nu):
        if raw.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and raw.actuator_forcelimited[a]:
            limit.setdefault(int(raw.actuator_trnid[a, 0]), raw.actuator_forcerange[a] * raw.actuator_gear[a, 0])
    for j in jids:
        if raw.jnt_actfrclimited[j]:
            limit[j] = raw.jnt_actfrcrange[j]
    missing = [raw.joint(j).name for j in jids if j not in limit or not np.any(limit[j])]
    if missing:
        raise SceneError(f"path: joints {missing[:4]} of '{src.path.name}' have no effort limit; each needs one "
                         "(URDF <limit effort>, MJCF actuatorfrcrange or an actuator forcerange)")
    mass = raw.body_mass[tree.bodies].sum()
    arm, damp = default_armature(mass), default_damping(mass)
    n_arm = n_damp = 0
    for j in jids:
        joint = spec.joint(raw.joint(j).name)
        dof = raw.jnt_dofadr[j]
        if raw.dof_armature[dof] == 0:
            joint.armature, n_arm = arm, n_arm + 1
        if raw.dof_damping[dof] == 0:
            joint.damping = np.r_[damp, np.asarray(joint.damping)[1:]]
            n_damp += 1
    parts = ([f"armature {arm:.4g} kg m^2 on {n_arm} joints"] if n_arm else []) + \
        ([f"damping {damp:.4g} N m s/rad on {n_damp} joints"] if n_damp else [])
    if parts:
        changes.append(f"defaults for a {mass:.1f} kg robot where the model has none: {', '.join(parts)} "
                       "(hoap1's, scaled; docs/robots.md)")
    old = list(spec.actuators)
    for a in old:
        spec.delete(a)
    for j in jids:
        name = raw.joint(j).name
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.gaintype, act.biastype = mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_AFFINE
        act.gainprm = np.r_[1.0, np.zeros(len(act.gainprm) - 1)]
        act.biasprm = np.zeros(len(act.biasprm))
        act.gear = np.r_[1.0, np.zeros(5)]
        act.dyntype = mujoco.mjtDyn.mjDYN_NONE
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = list(limit[j])
    changes.append(f"{len(jids)} general actuators (gain 1, affine bias 0, force range = effort limit)"
                   + (f" replace the model's {len(old)}" if old else ""))
    have = {n.name for n in spec.numerics}
    added = [n for n in src.velocity_limits if f"velocity_limit:{n}" not in have and spec.joint(n) is not None]
    for n in added:
        spec.add_numeric(name=f"velocity_limit:{n}", data=[src.velocity_limits[n]], size=1)
    if added:
        changes.append(f"{len(added)} velocity limits written as custom numerics 'velocity_limit:JOINT' (URDF <limit velocity>)")
