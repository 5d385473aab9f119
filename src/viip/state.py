"""The controller's view of the robot for one tick: q, v, COG, feet, ZMP, contacts.

One kinematics pass per tick (``RobotState.update``): joint Jacobians (which include the
forward kinematics), the COG and its Jacobian, frame placements; the generalized gravity
follows from the COG Jacobian.
Everything downstream (laws, constraint blocks, feed-forward) reads from here.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from . import core as _core
from .errors import MeasurementError
from .interface import Measurement
from .model.robot import SIDES, Robot

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: what the compiled core's checked update raises for a measurement it refuses
REFUSED = (ValueError, TypeError, AttributeError)
_matmul = np.matmul


def quat_xyzw_to_matrix(qx, qy, qz, qw) -> np.ndarray:
    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    x, y, z, w = qx / n, qy / n, qz / n, qw / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


class RobotState:
    """Per-tick estimate built from a ``Measurement`` (no simulator access).

    Attributes (updated in place each tick)
    ----------
    q, v : pinocchio configuration and velocity
    R_base : (3,3) world <- base
    com, com_vel : (3,) COG position / velocity, world
    Jcom : (3, nv) world COM Jacobian (pinocchio's data.Jcom)
    J_foot : {side: (6, nv)} sole-frame Jacobians, LOCAL_WORLD_ALIGNED; the rows of
        ``J_feet`` (12, nv): left then right
    Jj_foot, Jj_foot_lin, Jj_foot_ang : {side: views} joint columns of J_foot (all 6 rows,
        linear rows, angular rows); Jj_feet, Jj_com : joint columns of J_feet, Jcom
    foot_pos : {side: (3,)}; foot_rot : {side: (3,3)} sole frames, world
    wrench_world : (2, 6) ground reaction on each foot, world axes, moment about the sole centre
    fz : (2,) vertical ground reaction per foot, N
    in_contact : (2,) bool — fz above ``contact_threshold``
    zmp : (2,) measured ZMP on the plane of the soles in contact (NaN without contact)
    floor_z : float — height of the floor under the robot (soles in contact; held in the air)
    gravity_torque : (n,) joint part of the generalized gravity vector
    base_pos : (3,) the base position (a view of q[0:3])

    Every array attribute is the same object from tick to tick, rewritten in place by
    :meth:`update`. With the compiled core (``core``, see ``viip.core``) the core writes
    them; on the Python path ``com``, ``Jcom``, ``R_base``, ``foot_pos`` and ``foot_rot``
    are views of pinocchio's own results in ``self.data`` (checked by
    tests/test_fast_paths.py), so reading them costs nothing. Copy what must outlive the
    tick. With the core, ``self.data`` (pinocchio's Python Data) is not updated: read the
    attributes, not ``data``. :meth:`centroidal_map` gives the centroidal momentum matrix.
    """

    def __init__(self, robot: Robot, contact_threshold: float | None = None, core: bool | None = None,
                 guard=None):
        self.robot = robot
        #: the checks of ``update(m, checked=True)`` (a ``viip.guard.MeasurementGuard``), or None
        self.guard = guard
        model = robot.model
        self.model, self.data = model, model.createData()  # its own scratch: never shared
        data = self.data
        nv = model.nv
        self.q = robot.neutral()
        self.v = np.zeros(nv)
        self.com_vel = np.zeros(3)
        self.J_feet = np.zeros((2 * 6, nv))
        self.J_foot = {s: self.J_feet[6 * k:6 * k + 6] for k, s in enumerate(SIDES)}
        # joint columns (the resolver's unknowns), as fixed views for the block writers
        self.Jj_foot = {s: J[:, 6:] for s, J in self.J_foot.items()}
        self.Jj_foot_lin = {s: J[:3] for s, J in self.Jj_foot.items()}
        self.Jj_foot_ang = {s: J[3:] for s, J in self.Jj_foot.items()}
        self.Jj_feet = self.J_feet[:, 6:]
        self.wrench_world = np.zeros((2, 6))
        self.fz = self.wrench_world[:, 2]  # a view: written with wrench_world
        self.in_contact = np.zeros(2, dtype=bool)
        self.zmp = np.full(2, np.nan)
        self.floor_z = 0.0
        self.t = 0.0
        self.contact_threshold = 0.03 * robot.mass * robot.gravity if contact_threshold is None else contact_threshold
        self._foot_ids = [robot.foot_frame_ids[s] for s in SIDES]
        self._sensor_ids = [robot.sensor_frame_ids[s] for s in SIDES]
        self.gravity_torque = np.zeros(robot.n_joints)
        self._neg_m_gvec = -robot.mass * np.array(model.gravity.linear, dtype=float)
        #: the compiled core (viip.core) when it serves this robot, else None (Python path)
        self.core = _core.make_core(robot, self.contact_threshold) if _core.wanted(core) else None
        if self.core is not None:  # the core writes into buffers of our own
            self.com = np.zeros(3)
            self.Jcom = np.zeros((3, nv))
            self.R_base = np.eye(3)
            self._foot_pos = np.zeros((2, 3))
            self._foot_rot = np.zeros((2, 3, 3))
            self.foot_pos = {s: self._foot_pos[k] for k, s in enumerate(SIDES)}
            self.foot_rot = {s: self._foot_rot[k] for k, s in enumerate(SIDES)}
            self.Ag = np.zeros((6, nv))
            self.core.bind_state({
                "q": self.q, "v": self.v, "com": self.com, "com_vel": self.com_vel, "Jcom": self.Jcom,
                "J_feet": self.J_feet, "foot_pos": self._foot_pos, "foot_rot": self._foot_rot,
                "R_base": self.R_base, "wrench_world": self.wrench_world, "in_contact": self.in_contact,
                "zmp": self.zmp, "gravity_torque": self.gravity_torque, "Ag": self.Ag})
            if guard is not None:
                self.core.bind_guard(guard.bounds())
        else:  # pinocchio's results as live views (pinocchio writes them in place every pass)
            self.com = data.com[0]
            self.Jcom = data.Jcom
            self.R_base = data.oMi[1].rotation
            self.foot_pos = {s: data.oMf[f].translation for s, f in zip(SIDES, self._foot_ids)}
            self.foot_rot = {s: data.oMf[f].rotation for s, f in zip(SIDES, self._foot_ids)}
            self.Ag = None
        self.Jj_com = self.Jcom[:, 6:]
        self._sensor_R = [data.oMf[f].rotation for f in self._sensor_ids]
        self._sensor_p = [data.oMf[f].translation for f in self._sensor_ids]
        self._sole_p = [self.foot_pos[s] for s in SIDES]
        # slices of q and v written from the measurement
        self.base_pos, self._q_quat, self._q_joints = self.q[0:3], self.q[3:7], self.q[7:]
        self._v_lin, self._v_ang, self._v_joints = self.v[0:3], self.v[3:6], self.v[6:]
        self._RT = self.R_base.T

    def refused(self, m: Measurement, exc: Exception):
        """The checked update's refusal of ``m`` on the compiled path (``exc``, one of
        ``REFUSED``): the Python guard names the field, as a MeasurementError."""
        self.guard.check(m, commit=False)
        raise MeasurementError(f"measurement: refused by the compiled core ({exc})") from None

    def update(self, m: Measurement, checked: bool = False) -> "RobotState":
        """Read ``m`` into the state. With ``checked`` (the controller's ticks), ``m`` must
        keep the guard's rules first: a bad one raises MeasurementError naming the field and
        leaves the state as it was (on the compiled path the core checks, the Python guard
        words the refusal)."""
        if self.core is not None:
            try:
                self.floor_z = self.core.update(m, self.floor_z, checked)
            except REFUSED as exc:
                if not checked:
                    raise
                self.refused(m, exc)
            self.t = m.t
            return self
        if checked:
            self.guard.check(m)
        self.t = m.t
        model, data, q = self.model, self.data, self.q
        self.base_pos[:] = m.base_pos
        qx, qy, qz, qw = m.base_quat.tolist() if isinstance(m.base_quat, np.ndarray) else map(float, m.base_quat)
        n2 = qx * qx + qy * qy + qz * qz + qw * qw
        if abs(n2 - 1.0) > 1e-12:  # an estimator's quaternion drifted off the unit sphere
            n = math.sqrt(n2)
            self._q_quat[:] = (qx / n, qy / n, qz / n, qw / n)
        else:
            self._q_quat[:] = m.base_quat
        self._q_joints[:] = m.q_joints
        # one kinematics pass
        pin.computeJointJacobians(model, data, q)
        pin.jacobianCenterOfMass(model, data, False)
        pin.updateFramePlacements(model, data)
        # generalized gravity, joint part: g(q) = -m J_com^T g_vec (the potential energy is
        # -m g_vec . p_G(q)), the same vector as pinocchio's computeGeneralizedGravity
        # without its second kinematics pass
        _matmul(self._neg_m_gvec, self.Jj_com, out=self.gravity_torque)
        # v: base twist in the base frame (R_base is pinocchio's, from the quaternion above)
        self._RT.dot(m.base_linvel, self._v_lin)
        self._v_ang[:] = m.base_angvel
        self._v_joints[:] = m.v_joints
        self.Jcom.dot(self.v, self.com_vel)
        J_foot = self.J_foot
        for k in range(2):
            J_foot[SIDES[k]][:] = pin.getFrameJacobian(model, data, self._foot_ids[k], LWA)
        self._contacts(m.ankle_wrench)
        return self

    def _contacts(self, ankle_wrench):
        """Ankle F/T wrenches -> world axes, moment about the sole centre; contacts; ZMP.

        Plain float arithmetic on 3-vectors (numpy's per-call cost exceeds the work here)."""
        w_all = ankle_wrench.tolist() if isinstance(ankle_wrench, np.ndarray) else np.asarray(ankle_wrench).tolist()
        rows = []
        for k in range(2):
            (a, b, c), (d, e, f), (g, h, i) = self._sensor_R[k].tolist()
            sx, sy, sz, tx, ty, tz = w_all[k]
            # sensor axes -> world axes
            f0 = a * sx + b * sy + c * sz
            f1 = d * sx + e * sy + f * sz
            f2 = g * sx + h * sy + i * sz
            n0 = a * tx + b * ty + c * tz
            n1 = d * tx + e * ty + f * tz
            n2 = g * tx + h * ty + i * tz
            # moment about the sole centre: n + r x f, r = sensor origin - sole centre
            px, py, pz = self._sole_p[k].tolist()
            rx, ry, rz = self._sensor_p[k].tolist()
            rx -= px
            ry -= py
            rz -= pz
            rows.append((f0, f1, f2, n0 + ry * f2 - rz * f1, n1 + rz * f0 - rx * f2, n2 + rx * f1 - ry * f0,
                         px, py, pz))
        (l0, l1, l2, l3, l4, l5, lx, ly, lz), (r0, r1, r2, r3, r4, r5, rx, ry, rz) = rows
        self.wrench_world[:] = ((l0, l1, l2, l3, l4, l5), (r0, r1, r2, r3, r4, r5))
        thr = self.contact_threshold
        cl, cr = l2 > thr, r2 > thr
        self.in_contact[:] = (cl, cr)
        zmp = self.zmp
        if not (cl or cr):
            zmp[0] = zmp[1] = math.nan
            return
        nz = 0
        fz_tot = fx = fy = mx = my = zsum = 0.0
        for c, (f0, f1, f2, n0, n1, _, px, py, pz) in ((cl, rows[0]), (cr, rows[1])):
            if c:
                nz += 1
                fz_tot += f2
                fx += f0
                fy += f1
                zsum += pz
                # moment about the world origin: n + p x f (x and y components)
                mx += n0 + py * f2 - pz * f1
                my += n1 + pz * f0 - px * f2
        zf = zsum / nz
        self.floor_z = zf
        # ZMP on the plane z = zf: the horizontal moment about it vanishes
        zmp[0] = (-my + zf * fx) / fz_tot
        zmp[1] = (mx + zf * fy) / fz_tot

    def centroidal_map(self) -> np.ndarray:
        """The centroidal momentum matrix A_g (6 x nv, world axes at the COG) at this tick's
        q: a second kinematics pass, so only the blocks that need it call it."""
        if self.core is not None:
            self.core.centroidal_map()
            return self.Ag
        return pin.computeCentroidalMap(self.model, self.data, self.q)
