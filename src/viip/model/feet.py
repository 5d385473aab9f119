"""The feet: which frames they are, and the sole rectangle under each.

Feet detection (``feet=None``), on the robot's links (bodies) and sites:

1. The frames whose name contains ``sole`` (any case). When exactly one is on each side,
   they are the feet (Talos ``left_sole_link``, HOAP-1 ``l_sole_site``).
2. When no frame is named so: on each side, the end of a kinematic chain (a moving body with
   no moving descendant) that is lowest at q = 0: the ankle or foot link (G1
   ``left_ankle_roll_link``). The lowest, not the deepest: arms are often longer chains
   than legs (Talos: 9 joints to the wrist, 6 to the ankle).

A frame's side comes from its name (``left``/``right``, or an ``l``/``r`` token: ``l_sole``,
``leg_l_6``, ``LSole``), else from the sign of its y in the root frame at q = 0 (y > 0: left).
Two candidates on one side (rule 1), two chain ends within 1 cm of the lowest (rule 2), or a
side without a candidate is a ``SceneError`` listing the candidates. Detected or given, the
two feet must be at one height (within 2 cm) below the root at q = 0: the model is z-up and
stands (a y-up model, or a hand taken for a foot, is refused naming both frames).

Sole fitting: the points of the foot's collision geometry (mesh vertices, box corners, the
extreme points of spheres, capsules, ellipsoids, points on cylinder rims), expressed in the
sole frame; those within ``SOLE_TOL`` of the lowest one; their xy bounding rectangle.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import mujoco
import numpy as np

from .frames import Frame, Tree, inverse
from .inertia import compile_spec
from .source import SceneError, load_source

SIDES = ("left", "right")
#: Points within this height (m) above the lowest point of a foot form its sole.
SOLE_TOL = 0.003
#: Two chain ends closer than this in height (m) make rule 2 ambiguous.
LOWEST_TIE = 0.01
#: The two feet at q = 0 differ in height by at most this (m).
STANCE_TIE = 0.02
#: Number of points on each rim of a cylinder.
RIM_POINTS = 24


@dataclass
class Sole:
    """A sole rectangle in the sole frame (m): centre (x, y), half length and half width,
    the height of the sole plane, and the height of the foot's collision hull."""

    center: np.ndarray
    half: np.ndarray
    bottom: float
    hull_height: float


# -- sides and detection -------------------------------------------------------------------
def side_of(name: str) -> str | None:
    """'left' / 'right' when the name says so, else None."""
    low = name.lower()
    if ("left" in low) != ("right" in low):
        return "left" if "left" in low else "right"
    tokens = set(re.split(r"[^a-z0-9]+", low))
    if ("l" in tokens) != ("r" in tokens):
        return "left" if "l" in tokens else "right"
    camel = re.match(r"^([LR])[A-Z]", name)
    if camel:
        return "left" if camel.group(1) == "L" else "right"
    return None


def _side(tree: Tree, frame: Frame) -> str | None:
    side = side_of(frame.name)
    if side is None:
        y = (inverse(tree.world[tree.root]) @ tree.world_of(frame))[1, 3]
        side = "left" if y > 1e-6 else "right" if y < -1e-6 else None
    return side


def detect(tree: Tree, label: str) -> dict:
    """The two foot frames {side: Frame} by the rule of this module's docstring."""
    soles = [f for f in tree.frames.values() if "sole" in f.name.lower()]
    if soles:
        by_side = {s: [f for f in soles if _side(tree, f) == s] for s in SIDES}
        if all(len(by_side[s]) == 1 for s in SIDES) and len(soles) == 2:
            return {s: by_side[s][0] for s in SIDES}
        raise SceneError(f"feet: cannot tell the two feet of '{label}' among the frames named 'sole' "
                         f"{[f.name for f in soles][:8]}; pass feet={{'left': ..., 'right': ...}}")
    ends = {s: [] for s in SIDES}
    for b in tree.leaves():
        frame = tree.frames.get(tree.name(b))
        if frame is not None and _side(tree, frame) in ends:
            ends[_side(tree, frame)].append(frame)
    out = {}
    for s in SIDES:
        cands = sorted(ends[s], key=lambda f: tree.world_of(f)[2, 3])
        if not cands or (len(cands) > 1 and tree.world_of(cands[1])[2, 3] - tree.world_of(cands[0])[2, 3] < LOWEST_TIE):
            raise SceneError(f"feet: cannot tell the {s} foot of '{label}' (no frame named 'sole'; {s} chain ends "
                             f"{[f.name for f in cands][:8]}); pass feet={{'left': ..., 'right': ...}}")
        out[s] = cands[0]
    return out


def detect_feet(path_or_model) -> dict:
    """The feet of a robot by the rule of this module's docstring: ``{"left": frame name,
    "right": frame name}`` (link, body or site names). Give the URDF / MJCF path: a compiled
    model has lost the fixed links MuJoCo fuses (Talos ``left_sole_link``)."""
    if isinstance(path_or_model, mujoco.MjModel):
        tree, label = Tree(path_or_model), "model"
    else:
        source = load_source(path_or_model)
        source.spec.compiler.fusestatic = False
        tree, label = Tree(compile_spec(source.spec, source.path, [])), source.path.name
    return {s: f.name for s, f in detect(tree, label).items()}


def _candidates(tree: Tree) -> list[str]:
    words = ("sole", "foot", "feet", "ankle", "toe", "heel")
    named = [n for n in tree.frames if any(w in n.lower() for w in words)]
    return (named or [tree.name(b) for b in tree.leaves()])[:8]


def check_feet(tree: Tree, feet, label: str) -> dict:
    """The given feet ``{"left": name, "right": name}`` as {side: Frame}: existing frames on
    two different legs (different moving bodies, neither an ancestor of the other)."""
    if not isinstance(feet, dict) or set(feet) != set(SIDES) or not all(isinstance(v, str) for v in feet.values()):
        raise SceneError(f"feet: got {feet!r}; must be {{'left': frame name, 'right': frame name}} or None")
    out = {}
    for s in SIDES:
        if feet[s] not in tree.frames:
            raise SceneError(f"feet['{s}']: '{feet[s]}' is not a link, body or site of '{label}'; "
                             f"candidates include {_candidates(tree)}")
        out[s] = tree.frames[feet[s]]
    a, b = out["left"].moving, out["right"].moving
    for x, y in ((a, b), (b, a)):
        if tree.is_ancestor(x, y):
            rel = "the same body as" if x == y else "an ancestor of"
            raise SceneError(f"feet: got {feet!r}; they must be on two different legs, but '{tree.name(x)}' "
                             f"(carrying '{out['left' if x == a else 'right'].name}') is {rel} '{tree.name(y)}'")
    return out


def check_stance(tree: Tree, frames: dict, label: str, given: bool) -> None:
    """The feet of a robot standing upright at q = 0 in a z-up world: both at one height
    (within ``STANCE_TIE``) and below the root body. A y-up model, or a hand taken for a
    foot, is a SceneError naming both frames and their heights."""
    z = {s: float(tree.world_of(frames[s])[2, 3]) for s in SIDES}
    root = tree.name(tree.root)
    z_root = float(tree.world[tree.root][2, 3])
    how = "given" if given else "detected"
    names = f"'{frames['left'].name}' (z = {z['left']:+.3f} m) and '{frames['right'].name}' (z = {z['right']:+.3f} m)"
    fix = ("viip needs a z-up model that stands on both feet at q = 0; pass feet={'left': ..., 'right': ...} naming "
           f"the two soles (candidates include {_candidates(tree)})")
    if abs(z["left"] - z["right"]) > STANCE_TIE:
        raise SceneError(f"feet: the {how} feet of '{label}', {names}, are not at one height at q = 0; {fix}")
    if max(z.values()) >= z_root:
        raise SceneError(f"feet: the {how} feet of '{label}', {names}, are not below its root '{root}' "
                         f"(z = {z_root:+.3f} m) at q = 0; {fix}")


# -- sole fitting --------------------------------------------------------------------------
def _primitive_points(m: mujoco.MjModel, g: int, T: np.ndarray) -> np.ndarray:
    """Points of geom ``g`` whose lowest ones and xy extent (in the frame where the geom has
    pose ``T``) are those of the geom: (N, 3)."""
    typ, size = m.geom_type[g], m.geom_size[g]
    R, c = T[:3, :3], T[:3, 3]
    axes = np.vstack([np.eye(3), -np.eye(3)])
    G = mujoco.mjtGeom
    if typ == G.mjGEOM_MESH:
        adr, n = m.mesh_vertadr[m.geom_dataid[g]], m.mesh_vertnum[m.geom_dataid[g]]
        return m.mesh_vert[adr:adr + n].astype(float) @ R.T + c
    if typ == G.mjGEOM_BOX:
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * size
        return corners @ R.T + c
    if typ == G.mjGEOM_SPHERE:
        return c + size[0] * axes
    if typ == G.mjGEOM_CAPSULE:
        ends = [c + R[:, 2] * size[1], c - R[:, 2] * size[1]]
        return np.vstack([e + size[0] * axes for e in ends])
    if typ == G.mjGEOM_ELLIPSOID:
        A = np.diag(size)
        return np.array([c + R @ A @ A @ R.T @ d / np.linalg.norm(A @ R.T @ d) for d in axes])
    if typ == G.mjGEOM_CYLINDER:
        t = np.linspace(0, 2 * np.pi, RIM_POINTS, endpoint=False)
        rim = np.stack([size[0] * np.cos(t), size[0] * np.sin(t), np.zeros_like(t)], axis=1)
        return np.vstack([(rim + [0, 0, h]) @ R.T + c for h in (-size[1], size[1])])
    return np.zeros((0, 3))  # planes, height fields, SDFs: no foot shape


def foot_points(tree: Tree, moving: int, sole_in_moving: np.ndarray) -> np.ndarray:
    """Points of the collision geometry of a foot (moving body ``moving`` and its static
    descendants), in the sole frame: (N, 3), m."""
    to_sole = inverse(sole_in_moving)
    pts = [_primitive_points(tree.model, g, to_sole @ tree.geom_in_moving(g)) for g in tree.collision_geoms(moving)]
    return np.vstack(pts) if pts else np.zeros((0, 3))


def fit_sole(points: np.ndarray, tol: float = SOLE_TOL) -> Sole:
    """The sole rectangle of a foot from its points in the sole frame (see module docstring)."""
    z = points[:, 2]
    low = points[z <= z.min() + tol]
    lo, hi = low[:, :2].min(axis=0), low[:, :2].max(axis=0)
    return Sole(center=(lo + hi) / 2, half=(hi - lo) / 2, bottom=float(z.min()), hull_height=float(z.max() - z.min()))
