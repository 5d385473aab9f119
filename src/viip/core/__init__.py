"""The compiled twin of the tick (``viip.core._core``, ``src/viip/core/_core.cpp``) and
when it is used.

The Python path is the reference: every law and block is written there first,
equation by equation. The core computes the same on the same numpy buffers -- the state
update (``RobotState``), the compiled blocks (``viip.wbc.blocks``: each names its twin's
writer, ``Block.twin``), the horizontal law's common case (``HorizontalLaw``), the contact
tick of a stand without steps (``Scheme.bind_contact_twin``: the vertical and horizontal
laws, the SRV, the plan's contact writes), the damped solve (``damped_solve``) and the end
of the tick (``Controller``) -- and is told at bind time, from Python, everything the two
must agree on: the joint types (pinocchio's own names), the block table (writer, rows,
target buffers), the plan's buffers, the laws' parameters and the constants.
``tests/test_core.py`` holds the two paths equal.

The core is built at install time (setup.py) and optional: without it, or with
``VIIP_NO_CORE=1`` in the environment, every object runs its Python path. Pass
``core=False`` to ``Controller`` or ``RobotState`` to force the Python path for one
object (``core=None``, the default, means "if available").
"""

from __future__ import annotations

import os

import numpy as np

from ..laws.constants import G, MIN_OMEGA_FORCE, MIN_PENDULUM_HEIGHT

try:
    from . import _core
    IMPORT_ERROR = ""
except ImportError as exc:  # not built (no compiler, or a source checkout without install)
    _core = None
    IMPORT_ERROR = str(exc)

DISABLED = os.environ.get("VIIP_NO_CORE", "") not in ("", "0")
AVAILABLE = _core is not None and not DISABLED

#: the pinocchio joint types the core rebuilds (its own list), and its block writers
JOINT_TYPES: tuple[str, ...] = tuple(_core.joint_types()) if _core is not None else ()
WRITERS: tuple[str, ...] = tuple(_core.writers()) if _core is not None else ()


def status() -> str:
    """One line for reports: which path the tick takes and why."""
    if AVAILABLE:
        return "compiled core (viip.core._core)"
    if DISABLED:
        return "Python path (VIIP_NO_CORE is set)"
    return f"Python path (viip.core._core not built: {IMPORT_ERROR})"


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
    from ..model.kinematics import joint_spec as spec_of

    return spec_of(model, JOINT_TYPES)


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
                      float(contact_threshold), {"g": G, "min_pendulum_height": MIN_PENDULUM_HEIGHT,
                       "min_omega_force": MIN_OMEGA_FORCE})


def make_solver(M, rows, scale, Ah, y, inv_sqrt_w, inv_sqrt_e, block_ids, block_sizes, n: int, inv_k: float):
    """A ``_core.Solver`` of one active set of a ConstraintStack, on its buffers."""
    return _core.Solver(M, np.asarray(rows, dtype=np.intp), scale, Ah, y, inv_sqrt_w, inv_sqrt_e,
                        np.asarray(block_ids, dtype=np.intp), np.asarray(block_sizes, dtype=np.intp),
                        int(n), float(inv_k))
