"""Reading a robot description into a MuJoCo spec: the file kind (URDF or MJCF), the URDF
checks MuJoCo does not make, the URDF data MuJoCo does not keep (velocity limits, mimic
joints) and the mesh files (``package://`` URIs, formats MuJoCo cannot read).

Everything the reader changed or assumed goes to ``Source.changes``; a mesh it could not
use goes to ``Source.warnings`` and is dropped with the geoms that use it.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from ..errors import RobotModelError

#: Mesh formats MuJoCo reads (MuJoCo's STL reader takes binary STL only, at most 200000 faces).
READABLE_MESHES = (".stl", ".obj", ".msh")
STL_MAX_FACES = 200_000
#: Twins looked for, in this order, beside a mesh MuJoCo cannot read (e.g. a Collada .dae).
TWIN_SUFFIXES = (".stl", ".STL", ".obj", ".OBJ")


class SceneError(RobotModelError):
    """Bad input to the scene builder. The message is one line naming the parameter, its
    value and what is allowed."""


@dataclass
class Source:
    """A robot description parsed into a MuJoCo spec (meshes resolved, nothing else edited).

    Attributes
    ----------
    path : Path — the file
    kind : "urdf" or "mjcf"
    spec : mujoco.MjSpec
    fusestatic : bool — the compiler's ``fusestatic`` as the file sets it (URDF: True)
    velocity_limits : dict — joint name -> URDF ``<limit velocity>`` (rad/s or m/s)
    lost_collision : dict — body name -> collision geoms dropped with a missing mesh
    changes, warnings : list[str]
    """

    path: Path
    kind: str
    spec: mujoco.MjSpec
    fusestatic: bool
    velocity_limits: dict = field(default_factory=dict)
    lost_collision: dict = field(default_factory=dict)
    changes: list = field(default_factory=list)
    warnings: list = field(default_factory=list)


def one_line(text: str, limit: int = 200) -> str:
    """The first line of a (MuJoCo) error message, shortened."""
    first = str(text).strip().splitlines()[0] if str(text).strip() else ""
    return first[:limit]


def load_source(path, mesh_dirs=()) -> Source:
    """Parse a URDF (root tag ``<robot>``) or an MJCF (``<mujoco>``) into a spec and resolve
    its meshes against the file's folder, ``mesh_dirs`` and ``ROS_PACKAGE_PATH``."""
    path = Path(path)
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "does not exist"
        raise SceneError(f"path: '{path}' {what}; must be a URDF or MJCF file")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise SceneError(f"path: '{path}' is not XML ({one_line(exc)}); must be a URDF <robot> or MJCF <mujoco> file") from None
    if root.tag == "robot":
        source = _load_urdf(path, root)
    elif root.tag == "mujoco":
        try:
            spec = mujoco.MjSpec.from_file(str(path))
        except Exception as exc:
            raise SceneError(f"path: MuJoCo cannot parse '{path}' ({one_line(exc)})") from None
        source = Source(path, "mjcf", spec, bool(spec.compiler.fusestatic))
    else:
        raise SceneError(f"path: '{path}' has root element <{root.tag}>; must be a URDF <robot> or MJCF <mujoco> file")
    _resolve_meshes(source, [Path(d) for d in mesh_dirs])
    return source


# -- URDF ----------------------------------------------------------------------------------
def _load_urdf(path: Path, root: ET.Element) -> Source:
    _check_urdf_tree(path, root)
    # MuJoCo's URDF reader drops <visual> unless discardvisual is off when it parses (the
    # compiler block is read first); static links are kept as bodies until compile time.
    block = root.find("mujoco")
    if block is None:
        block = ET.Element("mujoco")
        root.insert(0, block)
    compiler = block.find("compiler")
    if compiler is None:
        compiler = ET.SubElement(block, "compiler")
    compiler.set("discardvisual", "false")
    try:
        spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
    except Exception as exc:
        raise SceneError(f"path: MuJoCo cannot parse the URDF '{path}' ({one_line(exc)})") from None
    source = Source(path, "urdf", spec, bool(spec.compiler.fusestatic))
    source.changes.append("URDF read with discardvisual off (visual meshes kept, group 1, no contact)")
    # a link without <inertial> is massless (pinocchio reads it so), whatever its geoms
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    bare = [b.name for b in spec.bodies if b.name != "world" and not b.explicitinertial and len(b.geoms)]
    if bare:
        source.changes.append(f"{len(bare)} links without <inertial> ({', '.join(bare[:3])}) kept massless (inertiafromgeom off)")
    for joint in root.findall("joint"):
        limit = joint.find("limit")
        if joint.get("type") in ("revolute", "continuous", "prismatic") and limit is not None:
            v = float(limit.get("velocity", "0") or 0)
            if v > 0 and math.isfinite(v):
                source.velocity_limits[joint.get("name")] = v
    mimic = [j.get("name") for j in root.findall("joint") if j.find("mimic") is not None]
    if mimic:
        source.changes.append(f"{len(mimic)} URDF mimic joints ({', '.join(mimic[:3])}...) simulated as "
                              "independent actuated joints (pinocchio's default reading too)")
    return source


def _check_urdf_tree(path: Path, root: ET.Element):
    """One root link, not welded to a 'world' link; no floating or planar joints."""
    links = [link.get("name") for link in root.findall("link")]
    joints = root.findall("joint")
    children = set()
    for j in joints:
        jtype = j.get("type")
        if jtype in ("floating", "planar"):
            raise SceneError(f"path: joint '{j.get('name')}' of '{path.name}' has type '{jtype}'; "
                             "must be revolute, continuous, prismatic or fixed (viip adds the free root itself)")
        child = j.find("child")
        if child is not None:
            children.add(child.get("link"))
    roots = [name for name in links if name not in children]
    if len(roots) != 1:
        raise SceneError(f"path: '{path.name}' has {len(roots)} root links {roots[:4]}; must have exactly one")
    if roots[0].lower() == "world":
        welds = [j for j in joints if j.find("parent") is not None and j.find("parent").get("link") == roots[0]]
        j = welds[0] if welds else None
        name = j.get("name") if j is not None else "?"
        child = j.find("child").get("link") if j is not None else "?"
        raise SceneError(f"path: '{path.name}' welds link '{child}' to 'world' by the {j.get('type') if j is not None else ''} "
                         f"joint '{name}'; remove the 'world' link and joint '{name}' (viip adds a free root joint)")


# -- meshes --------------------------------------------------------------------------------
def _package_candidates(uri: str, base: Path, mesh_dirs: list[Path]):
    """Where ``package://PKG/rest`` may be: a folder named PKG upward from ``base``, then
    under each of ``mesh_dirs``, then under each ``ROS_PACKAGE_PATH`` entry."""
    pkg, _, rest = uri[len("package://"):].partition("/")
    for folder in (base, *base.parents):
        if folder.name == pkg:
            yield folder / rest
        yield folder / pkg / rest
    roots = list(mesh_dirs) + [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    for folder in roots:
        yield folder / pkg / rest
        if folder.name == pkg:
            yield folder / rest


def find_mesh(file: str, base: Path, mesh_dirs: list[Path]) -> Path | None:
    """The mesh file a URDF/MJCF names (``package://``, ``file://``, absolute or relative to
    ``base``, the model's mesh folder), else the same relative path or file name under
    ``mesh_dirs``; None when none exists."""
    if file.startswith("package://"):
        cands = list(_package_candidates(file, base, mesh_dirs))
    else:
        rel = Path(file[len("file://"):] if file.startswith("file://") else file)
        cands = [rel] if rel.is_absolute() else [base / rel]
        cands += [d / rel for d in mesh_dirs if not rel.is_absolute()] + [d / rel.name for d in mesh_dirs]
    return next((c.resolve() for c in cands if c.is_file()), None)


def unreadable(path: Path) -> str | None:
    """Why MuJoCo cannot read this mesh file, or None when it can."""
    suffix = path.suffix.lower()
    if suffix not in READABLE_MESHES:
        return f"MuJoCo cannot read {suffix or 'extension-less'} meshes"
    if suffix == ".stl":
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(84)
        n = int(np.frombuffer(head[80:84], dtype="<u4")[0]) if len(head) == 84 else -1
        if n < 1 or size != 84 + 50 * n:
            return "not a binary STL (MuJoCo reads binary STL only)"
        if n > STL_MAX_FACES:
            return f"{n} faces (MuJoCo's STL limit is {STL_MAX_FACES})"
    return None


def _twin(path: Path) -> Path | None:
    return next((t for t in (path.with_suffix(s) for s in TWIN_SUFFIXES)
                 if t != path and t.is_file() and unreadable(t) is None), None)


def _mesh_base(source: Source) -> Path:
    spec = source.spec
    base = source.path.parent if source.kind == "urdf" else Path(spec.modelfiledir or source.path.parent)
    return base / spec.meshdir if spec.meshdir else base


def _resolve_meshes(source: Source, mesh_dirs: list[Path]):
    """Point every mesh at an absolute, readable file; drop the others (warning) with their
    geoms, counting the collision geoms lost per body."""
    spec = source.spec
    base = _mesh_base(source)
    for mesh in list(spec.meshes):
        if not mesh.file:
            continue
        found = find_mesh(mesh.file, base, mesh_dirs)
        why = "not found (package folder upward from the file, mesh_dirs, ROS_PACKAGE_PATH)" if found is None else unreadable(found)
        if found is not None and why is not None:
            twin = _twin(found)
            if twin is not None:
                source.changes.append(f"mesh '{found.name}': {why}; used its twin '{twin.name}'")
                found, why = twin, None
        if why is None:
            mesh.file = str(found)
            continue
        _drop_mesh(source, mesh, why)
    spec.strippath = False


def _drop_mesh(source: Source, mesh, why: str):
    spec = source.spec
    users = [g for g in spec.geoms if g.type == mujoco.mjtGeom.mjGEOM_MESH and g.meshname == mesh.name]
    n_col = 0
    for g in users:
        if g.contype or g.conaffinity:
            n_col += 1
            body = g.parent.name
            source.lost_collision[body] = source.lost_collision.get(body, 0) + 1
        spec.delete(g)
    source.warnings.append(f"mesh '{mesh.file}': {why}; dropped with {len(users) - n_col} visual and {n_col} collision geoms")
    spec.delete(mesh)
