"""Compiling a robot's spec when MuJoCo rejects inertias that pinocchio accepts.

MuJoCo refuses (pinocchio does not):

- principal inertias violating A + B >= C: the builder turns on ``balanceinertia`` (MuJoCo
  then rebalances them; masses and COMs unchanged);
- an inertia matrix that is not positive definite (a point mass, rounding: iCub): its
  eigenvalues are raised to ``TINY_INERTIA`` in its principal frame (mass, COM unchanged);
- a moving body (with joints) without mass or inertia, and no static child carrying some
  (massless URDF links between joints, Romeo's fingers): it gets ``TINY_MASS`` and
  ``TINY_INERTIA``, which changes the total mass by ``TINY_MASS`` per such body.

Each repair is applied only when MuJoCo's error asks for it, and listed in ``changes``.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from .source import SceneError, one_line

#: kg and kg m^2 given to what MuJoCo needs positive (above its mjMINVAL, 1e-15).
TINY_MASS = 1e-10
TINY_INERTIA = 1e-12
_MINVAL = 1e-15


def _full_matrix(body) -> np.ndarray | None:
    f = np.asarray(body.fullinertia, float)
    if not np.isfinite(f[0]):
        return None
    xx, yy, zz, xy, xz, yz = f
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def unbalanced_bodies(spec) -> list[str]:
    """Bodies whose explicit principal inertias violate A + B >= C."""
    out = []
    for body in spec.bodies:
        if not body.explicitinertial or body.mass <= 0:
            continue
        full = _full_matrix(body)
        eig = np.linalg.eigvalsh(full) if full is not None else np.sort(np.asarray(body.inertia, float))
        if eig[0] + eig[1] < eig[2]:
            out.append(body.name)
    return out


def _balance(spec, changes):
    bodies = unbalanced_bodies(spec)
    spec.compiler.balanceinertia = True
    changes.append(f"balanceinertia on: MuJoCo rebalances the inertia of {len(bodies)} bodies "
                   f"({', '.join(bodies[:4])}) that violate A + B >= C; masses and COMs unchanged")


def _positive(spec, changes):
    fixed = []
    for body in spec.bodies:
        full = _full_matrix(body)
        if full is None or np.linalg.eigvalsh(full)[0] > _MINVAL:
            continue
        eig, vec = np.linalg.eigh(full)
        if np.linalg.det(vec) < 0:
            vec[:, 0] = -vec[:, 0]
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, np.asarray(body.iquat, float))
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, (R.reshape(3, 3) @ vec).reshape(9))
        body.iquat, body.inertia = quat, np.maximum(eig, TINY_INERTIA)
        body.fullinertia = np.full(6, np.nan)
        fixed.append(body.name)
    changes.append(f"{len(fixed)} inertias not positive definite ({', '.join(fixed[:4])}): eigenvalues raised to "
                   f">= {TINY_INERTIA:g} kg m^2 (masses and COMs unchanged)")


def _children(body) -> list:
    # first_body / next_body: after a failed compile, ``body.bodies`` and ``body.joints`` of a
    # body without children / joints raise the compile error again (MuJoCo 4.0.1 bindings)
    out, child = [], body.first_body()
    while child is not None:
        out.append(child)
        child = body.next_body(child)
    return out


def _static(body) -> bool:
    return body.first_joint() is None


def _weld_mass(body) -> float:
    return body.mass + sum(_weld_mass(c) for c in _children(body) if _static(c))


def _light(spec, changes):
    fixed = []
    for body in spec.bodies:
        if body.name == "world" or _static(body):
            continue
        full = _full_matrix(body)
        inertia = np.asarray(body.inertia, float) if full is None else np.diag(full)
        if _weld_mass(body) < _MINVAL:
            body.mass, body.inertia, body.fullinertia = TINY_MASS, np.full(3, TINY_INERTIA), np.full(6, np.nan)
            body.explicitinertial = True
            fixed.append(body.name)
        elif np.all(inertia < _MINVAL) and _weld_mass(body) == body.mass:
            body.inertia, body.fullinertia = np.full(3, TINY_INERTIA), np.full(6, np.nan)
            fixed.append(body.name)
    changes.append(f"{len(fixed)} moving bodies without mass or inertia ({', '.join(fixed[:4])}...) given "
                   f"{TINY_MASS:g} kg / {TINY_INERTIA:g} kg m^2 (MuJoCo needs them positive): total mass "
                   f"+{TINY_MASS * len(fixed):.1e} kg")


#: MuJoCo error text -> repair
_REPAIRS = (("balanceinertia", _balance), ("positive eigenvalues", _positive), ("mjMINVAL", _light))


def compile_spec(spec, path: Path, changes: list) -> mujoco.MjModel:
    """Compile, applying each repair of this module's docstring at most once when MuJoCo's
    error calls for it; any other error is a SceneError naming the file."""
    done = set()
    while True:
        try:
            return spec.compile()
        except Exception as exc:
            msg = str(exc)
        key, repair = next(((k, r) for k, r in _REPAIRS if k in msg and k not in done), (None, None))
        if repair is None:
            raise SceneError(f"path: MuJoCo cannot compile '{path}' ({one_line(msg)})")
        done.add(key)
        repair(spec, changes)
