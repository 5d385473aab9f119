"""Pieces every motion scheme shares: the contact-phase blocks and the horizontal law.

A scheme is a phase machine. Each tick it (1) reads the ``RobotState``, (2) runs the VIIP
vertical law and the ZMP manipulation, (3) writes the blocks of its active set into the
controller's constraint stack and (4) sets the desired ground force for the feed-forward.
"""

from __future__ import annotations

import math

import numpy as np

from ..constraints import rotation_error, yaw_only
from ..pendulum import G, SrvIntegrator, ZmpManipulator, cog_accel_ref
from ..robot import SIDES
from ..support import clamp_to_polygon, polygon_edges, support_polygon


#: the active sets, as constant tuples (set_active compares them by identity first)
_CONTACT_SETS = {
    (has_posture, ang_mom): ("foot_rel", "cog", "attitude") + (("upper_posture",) if has_posture else ())
    + (("ang_mom",) if ang_mom else ())
    for has_posture in (False, True) for ang_mom in (False, True)
}
_AERIAL_SETS = {False: ("foot_left_base", "foot_right_base"),
                True: ("foot_left_base", "foot_right_base", "upper_posture")}


class SolePoses:
    """{side: (R, p)} over two fixed buffers (2, 3, 3) and (2, 3): reading gives views,
    assigning copies into the buffers, so the compiled core, which reads the buffers,
    always sees what the scheme set."""

    def __init__(self, R: np.ndarray, p: np.ndarray):
        self._R, self._p = R, p

    def __getitem__(self, side):
        k = SIDES.index(side)
        return self._R[k], self._p[k]

    def __setitem__(self, side, pose):
        k = SIDES.index(side)
        self._R[k], self._p[k] = pose

    def __iter__(self):
        return iter(SIDES)

    def __len__(self):
        return 2


class ContactTasks:
    """Feedback gains of the kinematic blocks used in contact (1/s)."""

    def __init__(self, k_foot=20.0, k_attitude=10.0, k_posture=5.0, k_ang_mom=2.0,
                 w_ang_mom=0.05, w_attitude=1.0, w_posture=1.0, zmp_margin=0.004, q1=1.0, q2=1.5, srv_mode="blend", srv_tau=0.02):
        self.k_foot = float(k_foot)
        self.k_attitude = float(k_attitude)
        self.k_posture = float(k_posture)
        self.k_ang_mom = float(k_ang_mom)
        self.w_ang_mom = float(w_ang_mom)
        self.w_attitude = float(w_attitude)
        self.w_posture = float(w_posture)
        self.zmp_margin = float(zmp_margin)
        self.q1, self.q2 = float(q1), float(q2)
        self.srv_mode = srv_mode
        self.srv_tau = float(srv_tau)

    def as_dict(self):
        return dict(vars(self))


class Scheme:
    """Base class: common state and the contact-phase writers."""

    phase_names: tuple[str, ...] = ()

    def __init__(self, tasks: ContactTasks | None = None):
        self.tasks = tasks or ContactTasks()
        self.phase = 0
        self.zmp_law = ZmpManipulator(self.tasks.q1, self.tasks.q2)
        self.srv = None
        self.polygon = None
        self.xy_ref = np.zeros(2)
        self.zmp_ref = np.full(2, np.nan)
        self.accel_ref = np.zeros(3)
        # what the blocks hold between ticks, in fixed buffers (the compiled core reads them)
        self.rel_R = np.zeros((2, 3, 3))     # the other sole's pose in each support sole's frame
        self.rel_p = np.zeros((2, 3))
        self.R_attitude = np.eye(3)          # torso attitude reference
        self.air_R = np.zeros((2, 3, 3))     # in the air: each sole's orientation ...
        self.air_d = np.zeros((2, 3))        # ... and offset from the COG, world axes
        self._rel_ref = {s: (self.rel_R[k], self.rel_p[k]) for k, s in enumerate(SIDES)}
        self.foot_from_com = SolePoses(self.air_R, self.air_d)
        self._vcog = np.zeros(3)
        self._zmp_buf, self._accel_buf = np.zeros(2), np.zeros(3)  # the core's horizontal law

    def config(self) -> dict:
        """Every parameter in effect (for config.json)."""
        return {"scheme": type(self).__name__, "tasks": self.tasks.as_dict(), **self.params()}

    def params(self) -> dict:
        return {}

    # -- shared set-up -----------------------------------------------------------------------
    def _reset_common(self, ctrl):
        st = ctrl.state
        self.srv = SrvIntegrator(ctrl.dt, mode=self.tasks.srv_mode, tau=self.tasks.srv_tau)
        self.srv.reset(st.com_vel)
        self.R_attitude[:] = yaw_only(st.R_base)
        self.upper_nominal = ctrl.theta_ref[ctrl.upper_body].copy()
        if ctrl.core is not None:
            ctrl.core.bind_targets({
                "rel_R": self.rel_R, "rel_p": self.rel_p, "R_attitude": self.R_attitude,
                "air_R": self.air_R, "air_d": self.air_d, "theta_ref": ctrl.theta_ref,
                "upper_idx": ctrl.upper_body, "upper_nominal": self.upper_nominal})
        ctrl.stack.set_task_weight("attitude", self.tasks.w_attitude)
        if "upper_posture" in ctrl.stack.block_names:  # a constant selection matrix
            ctrl.stack.set_task_weight("upper_posture", self.tasks.w_posture)
            J = ctrl.stack.J("upper_posture")
            J[:] = 0.0
            J[np.arange(len(ctrl.upper_body)), ctrl.upper_body] = 1.0
        self._hold_feet(st)

    def _hold_feet(self, st):
        """Remember the relative pose of the two soles (to keep both planted)."""
        Rl, Rr = st.foot_rot["left"], st.foot_rot["right"]
        # pose of the other sole in the support sole's frame: (R, p), read by _rel_ref
        self.rel_R[0] = Rl.T @ Rr
        self.rel_p[0] = Rl.T @ (st.foot_pos["right"] - st.foot_pos["left"])
        self.rel_R[1] = Rr.T @ Rl
        self.rel_p[1] = Rr.T @ (st.foot_pos["left"] - st.foot_pos["right"])

    def support_polygon(self, st, feet=SIDES):
        half = st.robot.sole_half_extents
        soles = []
        for side in feet:
            R = st.foot_rot[side]
            soles.append((st.foot_pos[side][:2], math.atan2(R[1, 0], R[0, 0])))
        return support_polygon(soles, half)

    # -- laws --------------------------------------------------------------------------------
    def horizontal_accel(self, ctrl, fz_ref, polygon, xy_ref):
        """ZMP manipulation -> ref ZMP clamped to the support polygon -> ref COG accel (Eq. 16-19)."""
        st = ctrl.state
        if ctrl.core is not None:  # the common case (ZMP inside the polygon), compiled
            edges, nv = polygon_edges(polygon)
            law = self.zmp_law
            xr, yr = xy_ref.tolist()
            zmp, acc = self._zmp_buf, self._accel_buf
            if ctrl.core.horizontal(fz_ref, st.floor_z, xr, yr, law.k1, law.qsum, self.tasks.zmp_margin,
                                    edges, nv, G, zmp, acc):
                self.zmp_ref, self.accel_ref = zmp, acc
                return acc
        m = st.robot.mass
        zf = st.floor_z
        h = st.com[2] - zf
        omega = math.sqrt(max(fz_ref, 1e-9) / (m * h))  # Eq. (19) with the ref force
        zmp = self.zmp_law.zmp_ref(st.com[:2], st.com_vel[:2], xy_ref, omega)
        zmp = clamp_to_polygon(zmp, polygon, self.tasks.zmp_margin, out=zmp)
        self.zmp_ref = zmp
        # n_x, n_y: taken as zero (the angular-momentum block keeps dL/dt small), Eq. (16)-(17)
        self.accel_ref = cog_accel_ref(st.com, zmp, zf, fz_ref, m)
        return self.accel_ref

    # -- blocks ------------------------------------------------------------------------------
    def write_double_support(self, ctrl, support="left", use_ang_mom=False, w_ang_mom=None):
        """Both soles planted: support sole eliminated (Eq. 42), other sole held relative to it,
        COG SRV (Eq. 20), torso attitude, upper-body posture, optional angular momentum."""
        st, S, B, tk = ctrl.state, ctrl.stack, ctrl.blocks, self.tasks
        B.eliminate(st, support)
        if ctrl.core is not None:  # the same blocks, compiled
            vx, vy, vz = self.srv.step(self.accel_ref, st.com_vel, out=self._vcog).tolist()
            ctrl.core.double_support(0 if support == "left" else 1, vx, vy, vz, tk.k_foot, tk.k_attitude,
                                     tk.k_posture, bool(use_ang_mom), tk.k_ang_mom)
            if use_ang_mom:
                ctrl.Ag = st.Ag
                S.set_task_weight("ang_mom", tk.w_ang_mom if w_ang_mom is None else w_ang_mom)
            S.set_active(_CONTACT_SETS["upper_posture" in S.block_names, bool(use_ang_mom)])
            return
        other = "right" if support == "left" else "left"
        # COG SRV, Eq. (20)
        B.cog(st, support, S.J("cog"))
        S.v("cog")[:] = self.srv.step(self.accel_ref, st.com_vel)
        # second sole relative to the support sole: hold the stored relative pose
        B.foot_relative(st, support, other, S.J("foot_rel"))
        Rs = st.foot_rot[support]
        R_rel, p_rel = self._rel_ref[support]
        v = S.v("foot_rel")
        k = tk.k_foot
        (a, b, c), (d, e, f), (g, h, i) = Rs.tolist()
        x, y, z = p_rel.tolist()
        sx, sy, sz = st.foot_pos[support].tolist()
        ox, oy, oz = st.foot_pos[other].tolist()
        v[:3] = (k * (sx + (a * x + b * y + c * z) - ox), k * (sy + (d * x + e * y + f * z) - oy),
                 k * (sz + (g * x + h * y + i * z) - oz))
        np.multiply(rotation_error(Rs.dot(R_rel), st.foot_rot[other]), k, out=v[3:])
        self._write_attitude_posture(ctrl)
        has_posture = "upper_posture" in S.block_names
        if use_ang_mom:
            Ag = ctrl.compute_centroidal_map()
            B.angular_momentum(Ag, S.J("ang_mom"))
            np.matmul(Ag[3:], st.v, out=S.v("ang_mom"))
            S.v("ang_mom")[:] *= -tk.k_ang_mom
            S.set_task_weight("ang_mom", tk.w_ang_mom if w_ang_mom is None else w_ang_mom)
        S.set_active(_CONTACT_SETS[has_posture, bool(use_ang_mom)])

    def _write_attitude_posture(self, ctrl):
        st, S, B, tk = ctrl.state, ctrl.stack, ctrl.blocks, self.tasks
        B.base_attitude(S.J("attitude"))
        np.multiply(rotation_error(self.R_attitude, st.R_base), tk.k_attitude, out=S.v("attitude"))
        if "upper_posture" in S.block_names:
            self._write_posture(ctrl)

    def _write_posture(self, ctrl):
        v = ctrl.stack.v("upper_posture")
        np.subtract(self.upper_nominal, ctrl.theta_ref.take(ctrl.upper_body), out=v)
        v *= self.tasks.k_posture

    # -- in the air ------------------------------------------------------------------------
    def hold_feet_under_com(self, st):
        """Remember each sole's offset from the COG and its orientation, world axes (the
        aerial posture: feet kept under the COG, soles level as at take-off)."""
        for k, s in enumerate(SIDES):  # (read through self.foot_from_com)
            self.air_R[k] = st.foot_rot[s]
            self.air_d[k] = st.foot_pos[s] - st.com

    def write_aerial(self, ctrl):
        """In the air the COG is uncontrollable (Section 3): no COG block. Posture blocks
        move each sole relative to the base so that it stays at its take-off offset from
        the COG with its take-off orientation (world axes); the upper body keeps its posture.

        The rows are the soles' motion relative to the base, so the measured base twist is
        subtracted from the wanted world motion (feed-forward); the base's reaction to the
        legs' own motion (conservation of momentum) is left to the feedback."""
        st, S, B, tk = ctrl.state, ctrl.stack, ctrl.blocks, self.tasks
        if ctrl.core is not None:  # the same blocks, compiled
            ctrl.core.aerial(tk.k_foot, tk.k_posture)
            S.set_active(_AERIAL_SETS["upper_posture" in S.block_names])
            return
        # the base's own motion (measured): the soles must move against it relative to the base
        wx, wy, wz = st.R_base.dot(st.v[3:6]).tolist()
        vbx, vby, vbz = st.R_base.dot(st.v[0:3]).tolist()
        bx, by, bz = st.q[0:3].tolist()
        cx, cy, cz = st.com.tolist()
        cvx, cvy, cvz = st.com_vel.tolist()
        k = tk.k_foot
        for side in SIDES:
            name = f"foot_{side}_base"
            B.foot_relative_to_base(st, side, S.J(name))
            R_t, d_t = self.foot_from_com[side]
            v = S.v(name)
            px, py, pz = st.foot_pos[side].tolist()
            dx, dy, dz = d_t.tolist()
            rx, ry, rz = px - bx, py - by, pz - bz
            # sole velocity wanted in the world: the COG's, plus feedback on the offset,
            # less the base's own motion (v_base + w_base x r)
            v[:3] = (cvx + k * (cx + dx - px) - vbx - (wy * rz - wz * ry),
                     cvy + k * (cy + dy - py) - vby - (wz * rx - wx * rz),
                     cvz + k * (cz + dz - pz) - vbz - (wx * ry - wy * rx))
            ex, ey, ez = rotation_error(R_t, st.foot_rot[side]).tolist()
            v[3:] = (k * ex - wx, k * ey - wy, k * ez - wz)
        has_posture = "upper_posture" in S.block_names
        if has_posture:
            self._write_posture(ctrl)
        S.set_active(_AERIAL_SETS[has_posture])
