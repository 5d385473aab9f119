"""The world around the robot: simulation options, the movable floor, materials, light and
the ``side`` / ``front`` cameras, framed from the robot's size. Values as in the bundled
hoap1.xml (its ``floor`` body, ``sole`` material, cameras and offscreen buffer).
"""

from __future__ import annotations

import mujoco
import numpy as np

from .frames import Tree, quat_of

#: Contact parameters of the floor and of the sole boxes (hoap1.xml's ``sole`` class).
FRICTION = (1.0, 0.005, 0.0001)
SOLREF = (0.01, 1.0)
#: Offscreen buffer, pixels.
OFFSCREEN = (1280, 960)
#: Camera vertical field of view (degrees) and the height it frames, in robot heights.
FOVY = 40.0
FRAMED_HEIGHTS = 1.5
SOLE_MATERIAL = "viip_sole"


def set_options(spec: mujoco.MjSpec, timestep: float, changes: list):
    """Timestep (s), the implicitfast integrator and the offscreen buffer."""
    opt = spec.option
    if opt.timestep != timestep or opt.integrator != mujoco.mjtIntegrator.mjINT_IMPLICITFAST:
        changes.append(f"timestep {opt.timestep * 1e3:g} ms -> {timestep * 1e3:g} ms, integrator implicitfast")
    opt.timestep = timestep
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.visual.global_.offwidth, spec.visual.global_.offheight = OFFSCREEN


def add_materials(spec: mujoco.MjSpec):
    """The floor grid, the sole colour and a sky (when the model has none)."""
    names = {t.name for t in spec.textures}
    if "viip_grid" not in names:
        spec.add_texture(name="viip_grid", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                         width=512, height=512, rgb1=[0.32, 0.36, 0.40], rgb2=[0.22, 0.25, 0.28],
                         mark=mujoco.mjtMark.mjMARK_EDGE, markrgb=[0.6, 0.6, 0.6])
    if not any(t.type == mujoco.mjtTexture.mjTEXTURE_SKYBOX for t in spec.textures):
        spec.add_texture(name="viip_sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                         width=256, height=256, rgb1=[0.55, 0.65, 0.78], rgb2=[0.08, 0.09, 0.12])
    mats = {m.name for m in spec.materials}
    if "viip_grid" not in mats:
        grid = spec.add_material(name="viip_grid", texrepeat=[20, 20], texuniform=True, reflectance=0.05)
        grid.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "viip_grid"
    if SOLE_MATERIAL not in mats:
        spec.add_material(name=SOLE_MATERIAL, rgba=[0.95, 0.45, 0.10, 1.0])


def add_floor(spec: mujoco.MjSpec, changes: list):
    """A mocap body ``floor`` carrying the plane geom ``floor``, after the robot. The model's
    own ground (a body named ``floor``, plane geoms of the worldbody) is removed."""
    old = spec.body("floor")
    if old is not None:
        spec.delete(old)
        changes.append("the model's body 'floor' replaced")
    planes = [g for g in spec.worldbody.geoms if g.type == mujoco.mjtGeom.mjGEOM_PLANE or g.name == "floor"]
    names = [g.name or "unnamed" for g in planes]
    for g in planes:
        spec.delete(g)
    if planes:
        changes.append(f"{len(planes)} ground geoms of the worldbody removed ({', '.join(names[:3])})")
    body = spec.worldbody.add_body(name="floor", mocap=True)
    body.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], material="viip_grid",
                  contype=0, conaffinity=1, condim=3, friction=list(FRICTION), solref=list(SOLREF))
    changes.append("floor: mocap body 'floor' with the plane geom 'floor' (contype 0, conaffinity 1) after the robot")


def robot_extent(tree: Tree, lift: float) -> tuple[np.ndarray, float, float]:
    """(x, y centre, lowest z, highest z) of the robot's geoms at q = 0 after lifting it by
    ``lift`` (m): from each geom's bounding box."""
    m = tree.model
    robot = set(tree.bodies)
    corners = []
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    for g in range(m.ngeom):
        b = m.geom_bodyid[g]
        if b not in robot:
            continue
        T = tree.world[tree.moving[b]] @ tree.geom_in_moving(g)
        box = m.geom_aabb[g]
        local = box[:3] + signs * box[3:]
        corners.append(local @ T[:3, :3].T + T[:3, 3])
    if not corners:
        p = tree.world[tree.root][:3, 3]
        return p[:2], p[2] + lift, p[2] + lift
    pts = np.vstack(corners)
    return (pts[:, :2].min(axis=0) + pts[:, :2].max(axis=0)) / 2, pts[:, 2].min() + lift, pts[:, 2].max() + lift


def add_view(spec: mujoco.MjSpec, center_xy, z_floor: float, z_top: float, changes: list):
    """Light (when the model has none), headlight, and the ``side`` (from -y) and ``front``
    (from +x) cameras framing ``FRAMED_HEIGHTS`` robot heights."""
    height = max(z_top - z_floor, 0.05)
    for cam in [c for c in spec.worldbody.cameras if c.name in ("side", "front")]:
        spec.delete(cam)
    dist = FRAMED_HEIGHTS * height / (2 * np.tan(np.radians(FOVY / 2)))
    zc = z_floor + height / 2
    x, y = center_xy
    for name, pos, right in (("side", (x, y - dist, zc), (1, 0, 0)), ("front", (x + dist, y, zc), (0, 1, 0))):
        R = np.column_stack([right, (0, 0, 1), np.cross(right, (0, 0, 1))])
        spec.worldbody.add_camera(name=name, pos=list(pos), quat=list(quat_of(R)), fovy=FOVY)
    changes.append(f"cameras 'side' and 'front' {dist:.2f} m away at z = {zc:.2f} m (robot height {height:.2f} m)")
    head = spec.visual.headlight
    head.ambient, head.diffuse = [0.3, 0.3, 0.3], [0.5, 0.5, 0.5]
    if not any(True for _ in spec.worldbody.lights) and not any(len(b.lights) for b in spec.bodies):
        d = np.array([-0.25, 0.25, -1.0])
        spec.worldbody.add_light(name="viip_sun", pos=[x + height, y - height, z_floor + 4 * height],
                                 dir=list(d / np.linalg.norm(d)), type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                                 diffuse=[0.6, 0.6, 0.6], specular=[0.1, 0.1, 0.1], castshadow=True)

