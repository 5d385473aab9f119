"""Named postures to start posture searches from (the "seed"), and where they come from.

In order of preference: an SRDF's group states (``half_sitting`` first; the SRDF given,
else one beside the URDF or in a sibling ``srdf/`` folder), the MJCF's keyframes
(``crouch`` first, else in file order), and ``bent_knees``, computed here for any biped:
each knee bent into the direction its joint range allows, hip and ankle pitch
counter-rotated so that the sole stays parallel to the pelvis. Straight legs are a
singular start (the knee's Jacobian column is parallel to the others'), which is why the
posture search is seeded at all.

The robot's *standing COG height* (``Robot.standing_height``) is the COG height above the
soles at its seed posture; the scaled paper cases use it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from .robot import SIDES

#: the knee bend of the computed seed (rad), at most half the knee's room to its limit
KNEE_BEND = 0.6


def find_srdf(path: Path) -> Path | None:
    """An SRDF for the URDF ``path``: same folder and stem, else in a sibling ``srdf/``
    folder the one of the same stem, of a stem the URDF's begins with, or the only one."""
    path = Path(path)
    if path.suffix.lower() != ".urdf":
        return None
    same = path.with_suffix(".srdf")
    if same.is_file():
        return same
    folder = path.parent.parent / "srdf"
    if not folder.is_dir():
        return None
    files = sorted(folder.glob("*.srdf"))
    for f in files:
        if f.stem == path.stem:
            return f
    prefixed = [f for f in files if path.stem.startswith(f.stem)]
    if prefixed:
        return max(prefixed, key=lambda f: len(f.stem))
    return files[0] if len(files) == 1 else None


def _srdf_states(model: pin.Model, srdf: Path | None) -> dict:
    if srdf is None:
        return {}
    m = model.copy()
    try:
        pin.loadReferenceConfigurations(m, str(srdf), False)
    except Exception:  # a malformed or foreign SRDF: no named postures from it
        return {}
    refs = m.referenceConfigurations
    states = {e.key(): np.array(e.data(), dtype=float) for e in refs}  # a std::map of (key, data) entries
    order = sorted(states, key=lambda n: (n != "half_sitting", list(states).index(n)))
    return {n: (states[n], f"SRDF {srdf.name}") for n in order}


def _keyframes(robot) -> dict:
    scene = robot.scene
    if scene is None or scene.model.nkey == 0:
        return {}
    import mujoco

    from .conventions import StateConverter

    mj = scene.model
    conv = StateConverter(mj, robot.model)
    names = [mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_KEY, k) or f"key{k}" for k in range(mj.nkey)]
    order = sorted(range(mj.nkey), key=lambda k: (names[k] != "crouch", k))
    return {names[k]: (conv.q_mj_to_pin(mj.key_qpos[k]), "MJCF keyframe") for k in order}


def _axis_world(model, data, jid) -> np.ndarray | None:
    """The world axis of a revolute joint at the configuration in ``data``, else None."""
    jm = model.joints[jid]
    kind = jm.shortname()
    local = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}.get(kind)
    if local is None and kind == "JointModelRevoluteUnaligned":
        local = jm.extract().axis
    if local is None:
        return None
    return data.oMi[jid].rotation @ np.asarray(local, dtype=float)


def bent_knees(robot) -> np.ndarray:
    """The computed seed: knees bent, hip and ankle pitch counter-rotated (see above)."""
    model = robot.model
    q = pin.neutral(model)
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    lo, hi = robot.lower, robot.upper
    for side in SIDES:
        pitch = []  # (joint index in q[7:], sign of its axis along the lateral y axis)
        for j in robot.leg_joints[side]:
            jid = int(j) + 2  # pinocchio joint ids: 0 universe, 1 the free flyer
            a = _axis_world(model, data, jid)
            if a is not None and abs(a[1]) > 0.9:
                pitch.append((int(j), math.copysign(1.0, a[1])))
        if len(pitch) < 3:
            continue  # no hip-knee-ankle pitch chain to bend
        (jh, sh), (jk, sk), (ja, sa) = pitch[0], pitch[len(pitch) // 2], pitch[-1]
        room_up, room_down = hi[jk], -lo[jk]
        direction = 1.0 if room_up >= room_down else -1.0
        bend = direction * min(KNEE_BEND, 0.5 * max(room_up, room_down))
        q[7 + jk] = bend
        # parallel pitch axes: the sole stays level when the signed angles sum to zero
        q[7 + jh] = float(np.clip(-0.5 * sk * bend / sh, lo[jh], hi[jh]))
        q[7 + ja] = float(np.clip(-0.5 * sk * bend / sa, lo[ja], hi[ja]))
    return q


def seed_postures(robot, srdf: Path | None) -> dict:
    """{name: (q, where it comes from)} in order of preference (see the module docstring)."""
    out = {}
    out.update(_srdf_states(robot.model, srdf))
    out.update(_keyframes(robot))
    out["bent_knees"] = (bent_knees(robot), "computed")
    return out
