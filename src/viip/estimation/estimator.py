"""The base estimator: trunk IMU + joint encoders + ankle F/T -> base pose, twist, COG velocity.

``BaseEstimator`` wraps the invariant EKF (``viip.estimation.ekf``) with what a robot needs
around it: the leg kinematics (pinocchio), the start-up calibration, the contact logic
(debounced F/T force), touchdown anchoring, slip detection and the IMU fault handling.
No MuJoCo here. docs/estimation.md derives the filter and gives the measured errors.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from .contact import debounce
from .cop import SolePoints, sensor_in_sole
from .creep import calibrated_offset, creep_footholds
from .ekf import BA_, BG_, P_, R_, InvariantEKF
from .lie import cross3, quat_xyzw_from_matrix, skew, tilt_rotation
from .params import ANCHOR, CONTACT, SLIP, Estimate, EstimatorParams, Flag

SIDES = ("left", "right")
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class BaseEstimator:
    """IMU + leg-kinematics base estimator (contact-aided invariant EKF).

    Parameters
    ----------
    pin_model : pinocchio.Model with a free-flyer root (joint 1) and 1-DOF joints
    foot_frame_ids : {"left": frame id, "right": frame id} — the sole frames (contact points)
    imu_placement : pinocchio.SE3 — the IMU frame in the root joint's frame
    params : EstimatorParams
    sensor_frame_ids : {"left": frame id, "right": frame id}, optional — the ankle F/T frames
        (each rigidly on its sole's body); default: at the sole frames. For the foothold at the
        centre of pressure (``params.foothold_cop``)
    sole_half_extents : (2,) optional — the sole rectangle's half length and width (m) about
        the sole frame: the centre of pressure is clamped into it

    ``reset(...)`` then ``update(...)`` every control tick; joint arrays in pinocchio's joint
    order (joints 2 .. njoints-1).
    """

    def __init__(self, pin_model, foot_frame_ids: dict, imu_placement=None, params: EstimatorParams | None = None,
                 sensor_frame_ids: dict | None = None, sole_half_extents=None):
        self.model = pin_model
        self.data = pin_model.createData()
        self.params = p = params or EstimatorParams()
        self.fids = [int(foot_frame_ids[s]) for s in SIDES]
        pl = imu_placement if imu_placement is not None else pin.SE3.Identity()
        self.R_bi = np.array(pl.rotation, dtype=float)   # base <- IMU
        self.p_bi = np.array(pl.translation, dtype=float)
        self.R_ib = self.R_bi.T.copy()
        self.n = pin_model.nv - 6
        self.mass = float(sum(pin_model.inertias[j].mass for j in range(pin_model.njoints)))
        g = np.array(pin_model.gravity.linear, dtype=float)
        self.g = g
        self.g_norm = float(np.linalg.norm(g))
        mg = self.mass * self.g_norm
        self.fz_on = 0.15 * mg if p.fz_on is None else float(p.fz_on)
        self.fz_off = 0.05 * mg if p.fz_off is None else float(p.fz_off)
        self.sat_var = (p.acc_range if p.sat_acc_std is None else p.sat_acc_std) ** 2
        self.ekf = InvariantEKF(g, p.gyro_noise, p.acc_noise, p.gyro_bias_rw, p.acc_bias_rw, p.foothold_rw)
        self.est = Estimate()
        # kinematics buffers (base at the origin: pinocchio's world = the base frame)
        self._q = pin.neutral(pin_model)
        self._q[0:7] = (0, 0, 0, 0, 0, 0, 1)
        self._qj = self._q[7:]
        self._v = np.zeros(pin_model.nv)
        self.y = np.zeros((2, 3))              # foot positions, IMU frame
        self.Sigma_y = np.zeros((2, 3, 3))
        self.Jy = np.zeros((2, 3, self.n))     # foot position Jacobians, IMU frame, joint columns
        self.com_b = np.zeros(3)               # COG, base frame
        self.sole_up = np.zeros((2, 3))        # the soles' z axes, IMU frame
        self.sole_R = np.zeros((2, 3, 3))      # IMU <- sole
        self.ft_offset = np.zeros((2, 3))      # the ankle forces' tangential offsets (calibration)
        self.creep_v = np.zeros((2, 3))        # the footholds' creep velocities (world)
        self.Jw = np.zeros((2, 3, self.n))     # the soles' angular velocity Jacobians, IMU frame
        self.Jcom = self.data.Jcom
        self._gyro_good = np.zeros(3)
        self._acc_good = np.array([0.0, 0.0, self.g_norm])
        self._foot_v = np.zeros((2, 3))        # low-passed kinematic foot velocity, world
        # the foothold at the centre of pressure (viip.estimation.cop): the F/T placements in
        # the sole frames, the sole's rectangle, the sole points in use and their last change
        self.soles = SolePoints(*sensor_in_sole(pin_model, self.fids, sensor_frame_ids), sole_half_extents)
        self.cop, self._cop_step = self.soles.cop, self.soles.step  # (2, 3) each, sole frames
        self.y_sole = np.zeros((2, 3))         # the sole origins, IMU frame
        self._Jsole = np.zeros((3, self.n))
        self.reset_called = False

    # -- kinematics -------------------------------------------------------------------------
    def _kinematics(self, q_joints):
        """Foot positions and Jacobians in the IMU frame; COG and COG Jacobian in the base
        frame (one pinocchio pass with the base at the origin)."""
        m, d = self.model, self.data
        self._qj[:] = q_joints
        pin.computeJointJacobians(m, d, self._q)
        pin.updateFramePlacements(m, d)
        pin.jacobianCenterOfMass(m, d, False)
        self.com_b[:] = d.com[0]
        s2 = self.params.encoder_std ** 2
        f2 = self.params.fk_std ** 2
        for k, fid in enumerate(self.fids):
            pb = d.oMf[fid].translation
            self.y_sole[k] = self.R_ib @ (pb - self.p_bi)
            np.matmul(self.R_ib, d.oMf[fid].rotation, out=self.sole_R[k])
            self.sole_up[k] = self.sole_R[k][:, 2]
            J = pin.getFrameJacobian(m, d, fid, _LWA)
            np.matmul(self.R_ib, J[:3, 6:], out=self._Jsole)
            np.matmul(self.R_ib, J[3:, 6:], out=self.Jw[k])
            # the foothold: the sole point cop[k], y = y_sole + R_s c, J = J_sole - [R_s c x] J_w
            r = self.sole_R[k] @ self.cop[k]
            self.y[k] = self.y_sole[k] + r
            np.subtract(self._Jsole, skew(r) @ self.Jw[k], out=self.Jy[k])
            S = self.Sigma_y[k]
            np.matmul(self.Jy[k], self.Jy[k].T, out=S)
            S *= s2
            S[0, 0] += f2
            S[1, 1] += f2
            S[2, 2] += f2

    # -- start ---------------------------------------------------------------------------
    def reset(self, q_joints, acc, gyro, t, base_pos_guess=None, yaw: float = 0.0):
        """Start (or restart): the robot stands still with both soles on the floor.

        ``base_pos_guess`` (world, m) defines the world origin (default: x = y = 0 and the
        soles' mean height 0); ``yaw`` (rad) the base heading, unobservable. With
        ``params.calib_time > 0`` the next ``update`` calls average gyro and accelerometer
        (gyro bias, roll and pitch) before the filter starts."""
        p = self.params
        self.t = self.t0 = float(t)
        self.yaw0 = float(yaw)
        self.pos_guess = None if base_pos_guess is None else np.array(base_pos_guess, dtype=float)
        self.cop[:] = 0.0
        self._cop_step[:] = 0.0
        self._kinematics(q_joints)
        self._y_reset = self.y_sole.copy()   # the soles at reset define the world (with the guess)
        self._sum_g, self._sum_a = np.zeros(3), np.zeros(3)
        self._sum_f = np.zeros((2, 3))
        self.ft_offset[:] = 0.0
        self.creep_v[:] = 0.0
        self._n_cal = 0
        self._calib_motion = self._calib_motion_flag = False
        self._cal_ticks = 0
        self.ekf.active[:] = False
        self._stance = np.zeros(2, dtype=bool)   # debounced contact
        self._on_count, self._off_count, self._slip_count = (np.zeros(2, dtype=int) for _ in range(3))
        self.settle_end = np.full(2, -math.inf)  # when each foothold's touchdown window ends
        self._t_airborne = -math.inf             # the last tick with no foothold in use
        self._Sig_td = np.zeros((3, 3))
        self._foot_var = np.zeros((2, 3))
        self._foot_v[:] = 0.0
        self.reset_called = True
        self.d2 = np.zeros(2)
        ok = _finite3(acc) and _finite3(gyro)
        if ok:
            self._gyro_good[:] = gyro
            self._acc_good[:] = acc
        if p.calib_time > 0:
            self.calibrating = True
            if ok:
                self._accumulate(gyro, acc)
            self._stationary_output(q_joints)
        else:
            self.calibrating = False
            self._start_filter(self._acc_good, self._gyro_good, averaged_time=0.0)
            self._output(self._gyro_good, np.zeros(self.n), 0)

    def _accumulate(self, gyro, acc):
        """Average still samples; one far from the running mean (motion: the robot settling
        on its feet, a push) restarts the average."""
        p = self.params
        if self._n_cal >= 1:
            n = self._n_cal
            if (max(abs(float(gyro[i]) - float(self._sum_g[i]) / n) for i in range(3)) > p.calib_gyro_motion
                    or max(abs(float(acc[i]) - float(self._sum_a[i]) / n) for i in range(3)) > p.calib_acc_motion):
                self._calib_motion = True
                self._sum_g[:] = 0.0
                self._sum_a[:] = 0.0
                self._sum_f[:] = 0.0
                self._n_cal = 0
                self._cal_ticks = 0
        self._sum_g += gyro
        self._sum_a += acc
        self._n_cal += 1

    def _tilt_rotation(self, f):
        """IMU rotation (world <- IMU) along the specific force f at the given base heading."""
        return tilt_rotation(f, self.yaw0, self.R_ib)

    def _level_up(self):
        """World z in the IMU frame if both soles lie flat on a level floor: their z axes'
        mean (from the encoders)."""
        u = self.sole_up[0] + self.sole_up[1]
        return u / np.linalg.norm(u)

    def _start_filter(self, f, gyro_mean, averaged_time: float):
        """Initial mean and covariance from the (averaged) accelerometer and gyro: the gyro
        bias from the mean; with ``level_start`` the tilt from the soles flat on the floor and
        the whole accelerometer bias from f - R^T g, else the tilt from gravity and the bias
        along gravity from |f| - g (docs/estimation.md, "Calibration")."""
        p, ekf = self.params, self.ekf
        s, P = ekf.s, ekf.P
        P.fill(0.0)
        if p.level_start:
            self._start_level(f, gyro_mean, averaged_time)
            return
        R = self._tilt_rotation(f)
        fn = float(np.linalg.norm(f))
        u = np.asarray(f) / fn           # world z in the IMU frame
        s.R[:] = R
        s.v[:] = 0.0
        s.ba[:] = u * (fn - self.g_norm)
        T = averaged_time
        if T >= p.calib_min_time:
            s.bg[:] = gyro_mean
            var_g = p.gyro_noise ** 2 / T + p.gyro_bias_rw ** 2 * T + p.calib_gyro_floor ** 2
            var_n = p.acc_noise ** 2 / T + p.calib_acc_floor ** 2
        else:
            s.bg[:] = 0.0
            var_g = p.gyro_bias_spread ** 2
            var_n = p.acc_noise ** 2 / max(T, self._dt_nominal())
        var_b = p.acc_bias_bound ** 2 / 3.0
        # tilt error xi_R (world) = A w and bias error zeta_a = u u^T n - (I - u u^T) b_a,
        # w = b_a + n: the horizontal bias is read as tilt
        A = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]) @ R / self.g_norm
        Pu = np.outer(u, u)
        Ph = np.eye(3) - Pu
        P[R_, R_] = (var_b + var_n) * (A @ A.T)
        P[2, 2] += p.yaw0_std ** 2
        P[R_, BA_] = A @ (-var_b * Ph + var_n * Pu)
        P[BA_, R_] = P[R_, BA_].T
        P[BA_, BA_] = var_b * Ph + var_n * Pu + 1e-10 * np.eye(3)
        P[R_, R_] += 1e-10 * np.eye(3)
        P[BG_, BG_] = var_g * np.eye(3)
        P[3:6, 3:6] = p.v0_std ** 2 * np.eye(3)
        P[6:9, 6:9] = p.p0_std ** 2 * np.eye(3)
        self._start_position_and_feet(R)

    def _start_position_and_feet(self, R):
        """The start's position (and its covariance's tilt terms) and the footholds."""
        p, ekf = self.params, self.ekf
        s, P = ekf.s, ekf.P
        # position: the guess (base origin) -> the IMU's; default: soles' mean height 0
        Rb = R @ self.R_ib
        # the soles stayed where they were at reset: d_k = p(reset) + R y_k(reset); now
        # p = mean_k (d_k - R y_k) (the robot may have settled on its feet since)
        if self.pos_guess is not None:
            p_reset = self.pos_guess + Rb @ self.p_bi
        else:
            p_reset = np.zeros(3)
            p_reset[2] = -float(np.mean([(R @ self._y_reset[k])[2] for k in range(2)]))
        s.p[:] = p_reset + R @ (self._y_reset.mean(axis=0) - self.y_sole.mean(axis=0))
        # the invariant position error xi_p = (p_hat - p) + [p x] xi_R: it carries the tilt error
        Sp = skew(s.p)
        P[P_, :] += Sp @ P[R_, :]
        P[:, P_] = P[P_, :].T
        P[P_, P_] += Sp @ P[R_, R_] @ Sp.T
        ekf.active[:] = False
        none = not self._stance.any()  # no debounced contact yet: the robot stands on both soles
        for k in range(2):
            if self._stance[k] or none:
                ekf.anchor_foot(k, self.y[k], self.Sigma_y[k], p.foothold_init_std ** 2)
                self._cop_step[k] = 0.0
                self._stance[k] = True
        self.calibrating = False

    def _start_level(self, f, gyro_mean, T: float):
        """``_start_filter`` on a level floor. The tilt error xi_R (world, horizontal) is the
        soles' mean orientation error through the encoders, (1/4) sum_k J_w,k J_w,k^T
        encoder_std^2, and their flatness on the floor, std ``level_tilt_std``; the bias
        b_a = f - g u with u = R^T e_z, so its error zeta_a = n - g R^T [e_z x] xi_R (n: the
        averaged accelerometer noise)."""
        p, ekf = self.params, self.ekf
        s, P = ekf.s, ekf.P
        u = self._level_up()
        R = self._tilt_rotation(u)
        s.R[:] = R
        s.v[:] = 0.0
        s.ba[:] = np.asarray(f) - self.g_norm * (R.T @ np.array([0.0, 0.0, 1.0]))
        long_enough = T >= p.calib_min_time
        s.bg[:] = gyro_mean if long_enough else 0.0
        var_g = (p.gyro_noise ** 2 / T + p.gyro_bias_rw ** 2 * T + p.calib_gyro_floor ** 2) if long_enough \
            else p.gyro_bias_spread ** 2
        var_n = p.acc_noise ** 2 / max(T, self._dt_nominal()) + p.calib_acc_floor ** 2
        Jw = self.Jw
        S_enc = R @ (Jw[0] @ Jw[0].T + Jw[1] @ Jw[1].T) @ R.T * (0.25 * p.encoder_std ** 2)
        PRR = np.diag([p.level_tilt_std ** 2, p.level_tilt_std ** 2, p.yaw0_std ** 2])
        PRR[0:2, 0:2] += S_enc[0:2, 0:2]
        B = -self.g_norm * R.T @ skew(np.array([0.0, 0.0, 1.0]))   # d zeta_a / d xi_R
        P[R_, R_] = PRR
        P[BA_, R_] = B @ PRR
        P[R_, BA_] = P[BA_, R_].T
        P[BA_, BA_] = var_n * np.eye(3) + B @ PRR @ B.T
        P[BG_, BG_] = var_g * np.eye(3)
        P[3:6, 3:6] = p.v0_std ** 2 * np.eye(3)
        P[6:9, 6:9] = p.p0_std ** 2 * np.eye(3)
        self._start_position_and_feet(R)

    def _dt_nominal(self):
        return 1e-3

    # -- the tick ------------------------------------------------------------------------
    def update(self, t, q_joints, v_joints, gyro, acc, contact, ankle_fz, ankle_force=None,
               ankle_moment=None) -> Estimate:
        """One control tick. ``gyro`` (rad/s), ``acc`` (m/s^2, specific force) in the IMU frame,
        the mean over the period ending at t; ``contact`` (2,) bool: the caller's contact
        (ANDed with the estimator's debounced F/T test); ``ankle_fz`` (2,) N; ``ankle_force``
        (2, 3) N, optional: the ankle F/T forces in the sole frames, for the footholds' creep
        (``params.foothold_creep``; none without them); ``ankle_moment`` (2, 3) N m, optional:
        the F/T moments at the sensors' origins (sensor frames), with ``ankle_force`` for the
        foothold at the centre of pressure (``params.foothold_cop``; the sole centre without)."""
        if not self.reset_called:
            raise RuntimeError("BaseEstimator.update before reset")
        p, ekf = self.params, self.ekf
        flags = 0
        dt = float(t) - self.t
        self.t = float(t)
        # IMU sample: a non-finite one is replaced by the last good one
        imu_ok = _finite3(gyro) and _finite3(acc)
        if imu_ok:
            self._gyro_good[:] = gyro
            self._acc_good[:] = acc
        else:
            flags |= Flag.IMU_FAULT
        gyro, acc = self._gyro_good, self._acc_good
        force = None if ankle_force is None or not math.isfinite(float(np.sum(ankle_force))) else ankle_force
        if math.isfinite(sum(np.asarray(q_joints).tolist())) and math.isfinite(sum(np.asarray(ankle_fz).tolist())):
            self._centre_of_pressure(force, ankle_moment)
            self._kinematics(q_joints)
        else:
            flags |= Flag.BAD_INPUT
            ankle_fz = (0.0, 0.0) if not math.isfinite(sum(np.asarray(ankle_fz).tolist())) else ankle_fz
        if v_joints is None or not math.isfinite(sum(np.asarray(v_joints).tolist())):
            v_joints = self._v[6:]
            flags |= Flag.BAD_INPUT
        # contact: debounced on the F/T force (ANDed with the caller's flag)
        new_contact = [False, False]
        usable = [False, False]
        flags |= debounce(self._stance, self._on_count, self._off_count, contact, ankle_fz, self.fz_on, self.fz_off,
                          p.n_on, p.n_off, new_contact, usable)
        if self.calibrating:
            if imu_ok and self._stance.all():
                self._accumulate(gyro, acc)
                if force is not None:
                    self._sum_f += force
                self._cal_ticks += 1
            avg_time = self._cal_ticks * max(dt, 0.0)
            if avg_time >= p.calib_time - 1e-9 or self.t - self.t0 >= p.calib_timeout - 1e-9:
                n = max(self._n_cal, 1)
                for k in range(2):
                    calibrated_offset(self._sum_f[k], self._n_cal, self.ft_offset[k])
                self._calib_motion_flag = self._calib_motion
                self._start_filter(self._sum_a / n if self._n_cal else acc, self._sum_g / n if self._n_cal else gyro,
                                   averaged_time=avg_time if self._n_cal else 0.0)
            else:
                self._stationary_output(q_joints)
                self.est.flags = int(flags | Flag.CALIBRATING)
                return self.est
        # prediction
        acc_var = 0.0
        gyro_var = 0.0
        if not imu_ok:
            acc_var += p.imu_hold_acc_var
            gyro_var += p.imu_hold_gyro_var
        if float(np.abs(acc).max()) >= p.acc_range * (1.0 - 1e-9):
            flags |= Flag.ACC_SATURATED
            acc_var += self.sat_var
        foot_var = self._foot_var
        foot_var[:] = 0.0
        settling = [self.t < self.settle_end[k] for k in range(2)]
        for k in range(2):
            if self._slip_count[k] > 0:
                foot_var[k] = p.slip_speed ** 2 * max(dt, 1e-6)  # per tick: (speed dt)^2
            elif settling[k]:
                h, v = p.touchdown_foot_speed
                foot_var[k] = (h * h * max(dt, 1e-6), h * h * max(dt, 1e-6), v * v * max(dt, 1e-6))
        # the footholds' creep (viip.estimation.creep): creep_v and its variance on foot_var
        creep_footholds(ekf.s.R, self.sole_R, force, self.ft_offset, ekf.active, p.foothold_creep, p.creep_rel_std,
                        p.creep_support_time, p.ft_force_std, dt, self.creep_v, foot_var)
        ekf.propagate(gyro, acc, dt, acc_var, gyro_var, foot_var)
        ekf.s.d += self.creep_v * max(dt, 0.0)
        for k in range(2):  # a moved centre of pressure: the foothold is another sole point
            if ekf.active[k]:
                ekf.s.d[k] += ekf.s.R @ (self.sole_R[k] @ self._cop_step[k])
        self._cop_step[:] = 0.0
        # contacts: drop, anchor, correct
        s = ekf.s
        w_imu = gyro - s.bg
        a_lp = min(1.0, max(dt, 0.0) / p.slip_filter_tau)
        self._t_airborne = self._t_airborne if ekf.active.any() else self.t
        # a touchdown from a flight (no foothold within a window before it) settles longer:
        # the impact compresses the soles, which rebound
        window = p.touchdown_window_flight if self.t - self._t_airborne < p.touchdown_window else p.touchdown_window
        for k in range(2):
            if ekf.active[k] and not self._stance[k]:
                ekf.drop_foot(k)
            if new_contact[k]:
                ekf.anchor_foot(k, self.y[k], self.Sigma_y[k], p.foothold_init_std ** 2)
                self._cop_step[k] = 0.0
                flags |= ANCHOR[k]
                self.settle_end[k] = self.t + window
                self._foot_v[k] = 0.0
                self._slip_count[k] = 0
            if ekf.active[k]:
                # kinematic foot velocity (world): v + R (w x y + J qdot)
                vf = s.v + s.R @ (cross3(w_imu, self.y[k]) + self.Jy[k] @ v_joints)
                self._foot_v[k] += a_lp * (vf - self._foot_v[k])
                flags |= CONTACT[k]
        # slip: a foothold whose innovation fails the gate, or whose kinematic velocity is
        # large, while another foothold agrees with the filter. When every foothold disagrees
        # the filter is the one that is wrong: all are used at full weight.
        use = [k for k in range(2) if ekf.active[k] and usable[k]]
        d2 = [ekf.mahalanobis(k, self.y[k], self.Sigma_y[k]) for k in use]
        fast = [float(np.linalg.norm(self._foot_v[k])) > p.slip_foot_speed for k in use]
        bad = [a > p.gate or f for a, f in zip(d2, fast)]
        all_bad = len(use) > 0 and all(bad) and len(use) == int(ekf.active.sum())
        for k, b in zip(use, bad):
            slip = b and not all_bad
            Sig = self.Sigma_y[k]
            if settling[k]:  # world-axis (horizontal, vertical) error, into the IMU frame
                Sig = self._Sig_td
                h, v = p.touchdown_fk_std
                Rt = ekf.s.R.T
                np.matmul(Rt * (h * h, h * h, v * v), ekf.s.R, out=Sig)
                Sig += self.Sigma_y[k]
            self.d2[k] = ekf.update_foot(k, self.y[k], Sig, p.gate if slip else math.inf)
            if slip:
                flags |= SLIP[k]
                self._slip_count[k] = 3
            elif self._slip_count[k] > 0:
                self._slip_count[k] -= 1
        if self._calib_motion_flag:  # reported once, when the filter starts
            flags |= Flag.CALIB_MOTION
            self._calib_motion_flag = False
        self._output(gyro, v_joints, flags)
        return self.est

    def _centre_of_pressure(self, force, moment):
        """The footholds' sole points this tick (``cop``) and their change (``_cop_step``)."""
        if self.params.foothold_cop and force is not None and moment is not None:
            self.soles.update(force, moment, self.fz_off)

    def covariance(self) -> np.ndarray:
        """The filter's covariance (21, 21), ``viip.estimation.ekf`` error order (a view)."""
        return self.ekf.P

    def rv_covariance(self, out: np.ndarray) -> None:
        """The covariance of the rotation and velocity errors (6, 6) written into ``out``."""
        out[:] = self.ekf.P[0:6, 0:6]

    # -- outputs ---------------------------------------------------------------------------
    def _stationary_output(self, q_joints):
        """During the calibration: still, tilt from the running accelerometer mean."""
        e = self.est
        if self.params.level_start:
            R = self._tilt_rotation(self._level_up())
        else:
            R = self._tilt_rotation(self._sum_a / self._n_cal if self._n_cal else self._acc_good)
        Rb = R @ self.R_ib
        e.t = self.t
        e.base_rot[:] = Rb
        quat_xyzw_from_matrix(Rb, e.base_quat)
        if self.pos_guess is not None:
            e.base_pos[:] = self.pos_guess
        else:
            e.base_pos[:] = 0.0
            e.base_pos[2] = -float(np.mean([(R @ self.y_sole[k])[2] for k in range(2)])) - (Rb @ self.p_bi)[2]
        e.base_linvel[:] = 0.0
        e.base_angvel[:] = 0.0
        e.com_pos[:] = e.base_pos + Rb @ self.com_b
        e.com_vel[:] = 0.0
        e.cov_diag[:] = np.nan
        e.contact[:] = True

    def _output(self, gyro, v_joints, flags):
        e, s = self.est, self.ekf.s
        Rb = e.base_rot
        np.matmul(s.R, self.R_ib, out=Rb)
        quat_xyzw_from_matrix(Rb, e.base_quat)
        w_b = self.R_bi @ (gyro - s.bg)                 # base angular velocity, base frame
        w_w = Rb @ w_b
        r = Rb @ self.p_bi
        e.t = self.t
        e.base_pos[:] = s.p - r
        e.base_linvel[:] = s.v - cross3(w_w, r)
        e.base_angvel[:] = w_b
        v = self._v
        v[0:3] = Rb.T @ e.base_linvel
        v[3:6] = w_b
        v[6:] = v_joints
        e.com_pos[:] = e.base_pos + Rb @ self.com_b
        e.com_vel[:] = Rb @ (self.Jcom @ v)
        e.cov_diag[:] = np.diagonal(self.ekf.P)
        e.contact[:] = self.ekf.active
        e.flags = int(flags)


def _finite3(x) -> bool:
    try:
        a, b, c = float(x[0]), float(x[1]), float(x[2])
    except (TypeError, IndexError, ValueError):
        return False
    return math.isfinite(a + b + c)
