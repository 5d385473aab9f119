"""Small kinematic formulas shared by the robot model and the controller's blocks.

The COG Jacobian with a support sole at rest (the paper's appendix, Eq. (42)) has one
implementation here: ``Robot.cog_jacobian`` and the controller's COG block both call
:func:`cog_jacobian_support`.
"""

from __future__ import annotations

import numpy as np


def skew_diff_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> np.ndarray:
    """The cross-product matrix [(a - b) x] of two 3-vectors, written into ``out`` (3x3
    or a 3x3 view; its diagonal is left as it is, zero)."""
    ax, ay, az = a.tolist()
    bx, by, bz = b.tolist()
    x, y, z = ax - bx, ay - by, az - bz
    out[0, 1] = -z
    out[0, 2] = y
    out[1, 0] = z
    out[1, 2] = -x
    out[2, 0] = -y
    out[2, 1] = x
    return out


def cog_coefficients() -> np.ndarray:
    """The (3, 6) scratch of :func:`cog_jacobian_support`: ``[-I | [r x]]`` with the skew
    part rewritten per call."""
    C = np.zeros((3, 6))
    C[:, :3] = -np.eye(3)
    return C


def cog_jacobian_support(Jj_com: np.ndarray, Jj_sole: np.ndarray, com: np.ndarray, p_sole: np.ndarray,
                         C: np.ndarray, out: np.ndarray) -> np.ndarray:
    """COG Jacobian with the support sole at rest, Eq. (42), joint columns, world axes:

        J_G = J_com - J_F + [(p_G - p_F) x] J_wF

    ``Jj_com`` (3, n): the COM Jacobian's joint columns (world-aligned, which carries the
    paper's R_0); ``Jj_sole`` (6, n): the sole frame's LOCAL_WORLD_ALIGNED Jacobian, joint
    columns (linear rows J_F, angular rows J_wF); ``com``, ``p_sole``: p_G, p_F (world, m);
    ``C``: the scratch of :func:`cog_coefficients`; written into ``out`` (3, n)."""
    skew_diff_into(com, p_sole, C[:, 3:])
    np.matmul(C, Jj_sole, out=out)
    out += Jj_com
    return out


def joint_spec(model, supported) -> list | None:
    """The joints of a pinocchio model as a compiled twin rebuilds them (the tick core, the
    base estimator): per joint (type name, parent, placement 4x4, axis of an unaligned
    revolute, mass, lever, inertia 3x3); None when a joint's type is not in ``supported``
    or the root is not a free flyer (the object then takes its Python path)."""
    spec = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        kind = jm.shortname()
        if kind not in supported:
            return None
        axis = np.asarray(jm.extract().axis, dtype=float) if kind == "JointModelRevoluteUnaligned" else np.zeros(3)
        inertia = model.inertias[j]
        spec.append((kind, int(model.parents[j]), np.asarray(model.jointPlacements[j].homogeneous, dtype=float),
                     axis, float(inertia.mass), np.asarray(inertia.lever, dtype=float),
                     np.asarray(inertia.inertia, dtype=float)))
    if not spec or spec[0][0] != "JointModelFreeFlyer":
        return None
    return spec
