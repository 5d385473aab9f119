"""Robot: a pinocchio model of a floating-base biped, its feet, mass, COG and the COG
Jacobian with the support foot fixed (appendix of the paper, Eq. 35-42).

Nothing here assumes a particular robot: joint names and counts come from the model;
the feet are named by the caller (or by the bundled robot's defaults).

Frames and units: world frame z up, SI units. ``q`` is pinocchio's configuration
(base position, base quaternion x y z w, joints), ``v`` pinocchio's velocity (base
twist in the base frame, joints). The joints are the unknowns of the controller:
``n_joints = nv - 6``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ParameterError, RobotModelError
from .kinematics import cog_coefficients, cog_jacobian_support

ROBOTS_DIR = Path(__file__).resolve().parents[1] / "robots"

#: Bundled robots: name -> (MJCF file, foot frames {side: sole frame name}).
BUNDLED = {
    "hoap1": ("hoap1/hoap1.xml", {"left": "l_sole_site", "right": "r_sole_site"},
              {"left": "l_ankle_ft", "right": "r_ankle_ft"}),
}

SIDES = ("left", "right")


class Robot:
    """A floating-base biped described by a pinocchio model.

    Parameters
    ----------
    model : pinocchio.Model
        Free-flyer root (joint 1), then 1-DOF joints.
    foot_frames : dict
        ``{"left": frame_name, "right": frame_name}``: pinocchio frames at the sole
        centres (on the sole plane, z axis normal to the sole).
    name, source : str
        For messages and config files.
    velocity_limit : array, optional
        Joint speed limits (rad/s), overriding the model's.
    sole_half_extents : (2,) array, optional
        Half length (foot x) and half width (foot y) of the sole rectangle, m.

    Attributes
    ----------
    model, data : pinocchio Model / Data (``data`` is the controller's scratch data)
    n_joints : int — actuated joints (the unknowns of the resolver)
    joint_names : list[str] — in pinocchio order
    mass : float — total mass, kg
    lower, upper, torque_limit, velocity_limit : (n_joints,) arrays
    foot_frames, foot_frame_ids : dicts by side
    """

    def __init__(self, model, foot_frames, *, sensor_frames=None, name="robot", source="",
                 velocity_limit=None, sole_half_extents=None, scene=None, imu_frame="imu"):
        if model.njoints < 2 or model.joints[1].shortname() != "JointModelFreeFlyer":
            raise RobotModelError(
                f"robot model '{name}': joint 1 must be a free-flyer root (the floating base); "
                "declare a free joint in the MJCF or load a URDF with a free-flyer root")
        for jid in range(2, model.njoints):
            if model.nqs[jid] != 1 or model.nvs[jid] != 1:
                raise RobotModelError(
                    f"robot model '{name}': joint '{model.names[jid]}' is not a 1-DOF joint "
                    "(pinocchio merges several joints declared in one MJCF body; give each joint its own body)")
        if not isinstance(foot_frames, dict) or set(foot_frames) != set(SIDES):
            raise RobotModelError(f"foot_frames: got {foot_frames!r}; must map exactly 'left' and 'right' to frame names")
        self.model = model
        self.data = model.createData()
        self.name = name
        self.source = str(source)
        #: the MuJoCo scene of the robot (``viip.model.scene.Scene``), None for a model alone
        self.scene = scene
        self.seeds: dict = {}
        self.seed_name: str | None = None
        #: the robot's profile (``viip.model.profile``): scaled cases, gains; None until made
        self.profile = None
        self.foot_frames = dict(foot_frames)
        self.foot_frame_ids = {}
        for side, fname in self.foot_frames.items():
            if not model.existFrame(fname):
                raise RobotModelError(
                    f"foot_frames['{side}']: frame '{fname}' is not in model '{name}'; "
                    f"frames available include {[f.name for f in model.frames][:12]}...")
            self.foot_frame_ids[side] = model.getFrameId(fname)
        #: frames of the ankle force/torque sensors (default: the sole frames)
        self.sensor_frames = dict(sensor_frames or foot_frames)
        self.sensor_frame_ids = {}
        for side in SIDES:
            fname = self.sensor_frames.get(side)
            if fname is None or not model.existFrame(fname):
                raise RobotModelError(f"sensor_frames['{side}']: frame {fname!r} is not in model '{name}'")
            self.sensor_frame_ids[side] = model.getFrameId(fname)
        #: the trunk IMU's mount: ``imu_placement`` (pinocchio SE3, base <- IMU) of the frame
        #: ``imu_frame`` on the root body; the base frame itself when the model has no such frame
        self.imu_frame, self.imu_placement = None, pin.SE3.Identity()
        if imu_frame and model.existFrame(imu_frame):
            f = model.frames[model.getFrameId(imu_frame)]
            if f.parentJoint != 1:
                raise RobotModelError(f"imu_frame: frame '{imu_frame}' is on joint '{model.names[f.parentJoint]}'; "
                                      "the trunk IMU must be on the root body")
            self.imu_frame, self.imu_placement = imu_frame, pin.SE3(f.placement)
        self.nq, self.nv = model.nq, model.nv
        self.n_joints = model.nv - 6
        self.joint_names = [model.names[j] for j in range(2, model.njoints)]
        self.mass = float(sum(model.inertias[j].mass for j in range(model.njoints)))
        self.lower = np.array(model.lowerPositionLimit[7:], dtype=float)
        self.upper = np.array(model.upperPositionLimit[7:], dtype=float)
        self.torque_limit = np.array(model.effortLimit[6:], dtype=float)
        vl = np.array(model.velocityLimit[6:], dtype=float) if velocity_limit is None else np.asarray(velocity_limit, float)
        if vl.shape != (self.n_joints,):
            raise RobotModelError(f"velocity_limit: got shape {vl.shape}; must be ({self.n_joints},)")
        self.velocity_limit = vl
        self.sole_half_extents = None if sole_half_extents is None else np.asarray(sole_half_extents, float)
        self.gravity = float(np.linalg.norm(model.gravity.linear))
        # joint groups: the chain from the base to each sole, the rest (upper body)
        self.leg_joints = {side: self._chain(self.foot_frame_ids[side]) for side in SIDES}
        legs = np.union1d(self.leg_joints["left"], self.leg_joints["right"])
        self.upper_joints = np.setdiff1d(np.arange(self.n_joints), legs)
        #: the last two joints of each leg (ankle pitch and roll on a typical biped)
        self.ankle_joints = np.array([self.leg_joints[s][-2:] for s in SIDES]).ravel()
        self._C = cog_coefficients()  # scratch of cog_jacobian

    # -- construction ------------------------------------------------------------------
    @classmethod
    def from_urdf(cls, path, foot_frames, *, sensor_frames=None, name=None, sole_half_extents=None):
        """The pinocchio side alone, from a URDF (a free-flyer root is added); no scene: use
        ``viip.load_robot`` for a robot to simulate."""
        path = Path(path)
        if not path.is_file():
            raise RobotModelError(f"robot model: file '{path}' does not exist")
        try:
            model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
        except Exception as exc:
            raise RobotModelError(f"robot model: '{path}' does not parse as URDF ({str(exc).splitlines()[0][:200]})") from None
        return cls(model, foot_frames, sensor_frames=sensor_frames, name=name or path.stem, source=str(path),
                   sole_half_extents=sole_half_extents)

    # -- kinematics ----------------------------------------------------------------------
    def neutral(self) -> np.ndarray:
        """Neutral configuration (base at the origin, identity orientation, joints 0)."""
        return pin.neutral(self.model)

    def set_seeds(self, seeds: dict, chosen: str | None = None) -> None:
        """The named seed postures {name: (q, source)} (``viip.model.seeds``) and the one
        posture searches start from: ``chosen``, else the first (the preferred)."""
        if chosen is not None and chosen not in seeds:
            raise RobotModelError(f"seed posture: got {chosen!r}; '{self.name}' has {', '.join(seeds) or 'none'}")
        self.seeds = dict(seeds)
        self.seed_name = chosen if chosen is not None else next(iter(seeds), None)

    def default_seed(self) -> np.ndarray:
        """The configuration posture searches start from: the chosen seed posture
        (``set_seeds``), else neutral."""
        if self.seed_name is None:
            return self.neutral()
        return np.array(self.seeds[self.seed_name][0], dtype=float)

    @property
    def standing_height(self) -> float:
        """The COG height above the mean height of the soles at the seed posture (m)."""
        q = self.default_seed()
        pin.framesForwardKinematics(self.model, self.data, q)
        com = pin.centerOfMass(self.model, self.data, q)
        soles = np.mean([self.data.oMf[self.foot_frame_ids[s]].translation[2] for s in SIDES])
        return float(com[2] - soles)

    def com(self, q) -> np.ndarray:
        """Whole-body COG in the world frame, m."""
        return pin.centerOfMass(self.model, self.data, q).copy()

    def foot_pose(self, q, side) -> pin.SE3:
        """World pose of a sole frame."""
        self._check_side(side)
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.foot_frame_ids[side]].copy()

    def cog_jacobian(self, q, support, *, update=True) -> np.ndarray:
        """COG Jacobian with the support foot at rest (appendix, Eq. 42).

        Returns J_G (3 x n_joints, world frame) such that p_G_dot = J_G theta_dot while
        the sole frame of ``support`` does not move:

            J_G = R_0 { 0J_G - 0J_F + [(0p_G - 0p_F) x] 0J_wF }          (Eq. 42)

        The base-relative COG Jacobian 0J_G (Eq. 36-38) and the support foot's
        base-relative Jacobians 0J_F, 0J_wF are the joint columns of pinocchio's
        world-aligned jacobianCenterOfMass and frame Jacobian (they already carry R_0).

        With ``update=False`` the kinematics already computed in ``self.data`` for this
        q (computeJointJacobians, jacobianCenterOfMass, updateFramePlacements) are used.
        """
        self._check_side(support)
        model, data = self.model, self.data
        if update:
            q = self._check_q(q)
            pin.computeJointJacobians(model, data, q)
            pin.jacobianCenterOfMass(model, data, False)
            pin.updateFramePlacements(model, data)
        fid = self.foot_frame_ids[support]
        JF = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        out = np.empty((3, self.n_joints))
        return cog_jacobian_support(data.Jcom[:, 6:], JF[:, 6:], data.com[0], data.oMf[fid].translation, self._C, out)

    # -- helpers -------------------------------------------------------------------------
    def _chain(self, frame_id) -> np.ndarray:
        """Joint indices (0-based, in joint order) on the chain from the base to a frame."""
        model = self.model
        jid = model.frames[frame_id].parentJoint
        idx = []
        while jid > 1:
            idx.append(model.idx_vs[jid] - 6)
            jid = model.parents[jid]
        return np.array(sorted(idx), dtype=int)

    def _check_side(self, side):
        if side not in self.foot_frame_ids:
            raise ParameterError(f"support: got {side!r}; must be 'left' or 'right'")

    def _check_q(self, q):
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise ParameterError(f"q: got shape {q.shape}; must be ({self.nq},) (pinocchio configuration)")
        if not np.all(np.isfinite(q)):
            raise ParameterError("q: contains NaN or infinite values; must be finite")
        return q

    def __repr__(self):
        return f"Robot({self.name!r}, n_joints={self.n_joints}, mass={self.mass:.3f} kg)"
