"""The compiled tick core (``viip._core``, src/viip/_core.cpp) and when it is used.

The core computes what the Python reference path computes, on the same numpy buffers:
the state update (``RobotState``), the contact and aerial blocks (``Scheme``), the damped
resolution of one active set (``ConstraintStack``) and the end of the tick
(``Controller``). It is built at install time (setup.py) and optional: without it, or
with ``VIIP_NO_CORE=1`` in the environment, every object runs its Python path.
``tests/test_core.py`` checks the two paths against each other.

Pass ``core=False`` to ``Controller``, ``RobotState`` or ``ConstraintStack`` to force the
Python path for one object (``core=None``, the default, means "if available").
"""

from __future__ import annotations

import os

import numpy as np

try:
    from . import _core
    IMPORT_ERROR = ""
except ImportError as exc:  # not built (no compiler, or a source checkout without install)
    _core = None
    IMPORT_ERROR = str(exc)

DISABLED = os.environ.get("VIIP_NO_CORE", "") not in ("", "0")
AVAILABLE = _core is not None and not DISABLED

#: pinocchio joint types the core rebuilds, by shortname -> the core's joint kind
JOINT_KINDS = {
    "JointModelFreeFlyer": 0, "JointModelRX": 1, "JointModelRY": 2, "JointModelRZ": 3,
    "JointModelRevoluteUnaligned": 4, "JointModelPX": 5, "JointModelPY": 6, "JointModelPZ": 7,
}


def status() -> str:
    """One line for reports: which path the tick takes and why."""
    if AVAILABLE:
        return "compiled core (viip._core)"
    if DISABLED:
        return "Python path (VIIP_NO_CORE is set)"
    return f"Python path (viip._core not built: {IMPORT_ERROR})"


def wanted(core: bool | None) -> bool:
    """Resolve a ``core=`` argument: None -> if available; True -> required."""
    if core is None:
        return AVAILABLE
    if core and not AVAILABLE:
        raise RuntimeError(f"core=True: the compiled core is not available ({status()})")
    return bool(core)


def joint_spec(model) -> list | None:
    """The joints of a pinocchio model as the core rebuilds them, or None if a joint type
    is not supported (the object then takes the Python path)."""
    spec = []
    for j in range(1, model.njoints):
        jm = model.joints[j]
        kind = JOINT_KINDS.get(jm.shortname())
        if kind is None:
            return None
        axis = np.asarray(jm.extract().axis, dtype=float) if kind == 4 else np.zeros(3)
        inertia = model.inertias[j]
        spec.append((kind, int(model.parents[j]), np.asarray(model.jointPlacements[j].homogeneous, dtype=float),
                     axis, float(inertia.mass), np.asarray(inertia.lever, dtype=float),
                     np.asarray(inertia.inertia, dtype=float)))
    if not spec or spec[0][0] != 0:
        return None
    return spec


def make_core(robot, contact_threshold: float):
    """A ``_core.Core`` for ``robot``, or None if the model cannot be rebuilt."""
    model = robot.model
    spec = joint_spec(model)
    if spec is None:
        return None
    frames = []
    for fid in [robot.foot_frame_ids[s] for s in ("left", "right")] + [robot.sensor_frame_ids[s] for s in ("left", "right")]:
        f = model.frames[fid]
        frames.append((int(f.parentJoint), np.asarray(f.placement.homogeneous, dtype=float)))
    return _core.Core(spec, np.asarray(model.gravity.linear, dtype=float), frames, float(robot.mass),
                      float(contact_threshold))


def make_solver(M, rows, scale, Ah, y, inv_sqrt_w, inv_sqrt_e, block_ids, block_sizes, n: int, inv_k: float):
    """A ``_core.Solver`` of one active set of a ConstraintStack, on its buffers."""
    return _core.Solver(M, np.asarray(rows, dtype=np.intp), scale, Ah, y, inv_sqrt_w, inv_sqrt_e,
                        np.asarray(block_ids, dtype=np.intp), np.asarray(block_sizes, dtype=np.intp),
                        int(n), float(inv_k))
