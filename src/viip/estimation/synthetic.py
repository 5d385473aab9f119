"""A known base trajectory with exact IMU and kinematic measurements (tests, docs).

Phases: stand still, a sway (translation and rotation, feet fixed), a push (raised-cosine
vertical and forward acceleration, feet fixed), a ballistic flight (specific force zero, joints
frozen), a landing (raised-cosine deceleration on the new footholds), stand. The joint angles
come from an inverse kinematics that keeps the soles exactly where they are (Newton, to
1e-12); the IMU samples are the exact means over each control period (3-point Gauss-Legendre).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .lie import so3_exp

PHASES = ("stand", "sway", "push", "flight", "landing", "settle")
_GL = ((0.5 - math.sqrt(15) / 10, 5 / 18), (0.5, 8 / 18), (0.5 + math.sqrt(15) / 10, 5 / 18))


@dataclass
class SyntheticRun:
    t: np.ndarray            # (N,) s, tick k's measurements are at t[k]
    phase: np.ndarray        # (N,) index into PHASES
    q_joints: np.ndarray     # (N, n)
    v_joints: np.ndarray     # (N, n)
    gyro: np.ndarray         # (N, 3) mean over (t[k-1], t[k]], IMU = base frame
    acc: np.ndarray          # (N, 3) specific force, same
    contact: np.ndarray      # (N, 2) bool
    fz: np.ndarray           # (N, 2) N
    base_pos: np.ndarray     # (N, 3)
    base_R: np.ndarray       # (N, 3, 3)
    base_linvel: np.ndarray  # (N, 3) world
    base_angvel: np.ndarray  # (N, 3) base frame
    feet: np.ndarray         # (N, 2, 3) sole positions, world
    dt: float
    phase_names: tuple = PHASES


def _euler_R(r, p, y):
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _euler_omega_body(r, p, rd, pd, yd):
    """Body angular velocity of R = Rz(y) Ry(p) Rx(r)."""
    return np.array([rd - yd * math.sin(p), pd * math.cos(r) + yd * math.cos(p) * math.sin(r),
                     -pd * math.sin(r) + yd * math.cos(p) * math.cos(r)])


class _Profile:
    """The base motion: position / velocity / acceleration (world) and ZYX angles / rates."""

    def __init__(self, p0, g, t_stand=0.6, t_sway=1.0, push_depth=0.04, t_flight=0.2, t_land=0.1, t_settle=0.4,
                 vx=0.1, sway=(0.015, 0.01, 0.01), tilt=(0.05, 0.08, 0.05)):
        self.p0 = np.array(p0, dtype=float)  # a copy: the caller may reuse its array
        self.g = float(g)
        self.sway, self.tilt = np.asarray(sway), np.asarray(tilt)
        vz = self.g * t_flight / 2
        t_push = 2 * push_depth / vz
        self.vlo = np.array([vx, 0.0, vz])
        durs = (t_stand, t_sway, t_push, t_flight, t_land, t_settle)
        self.edges = np.cumsum((0.0,) + durs)
        self.durs = durs
        self.T = float(self.edges[-1])
        # state at the phase starts (position, velocity) of the translational part
        self.c_push = self.vlo / t_push                      # raised cosine: mean c, total c T
        self.p_lo = self.p0 + self.c_push * (t_push ** 2 / 2)
        self.p_td = self.p_lo + self.vlo * t_flight + 0.5 * np.array([0, 0, -self.g]) * t_flight ** 2
        self.v_td = self.vlo + np.array([0, 0, -self.g]) * t_flight
        self.c_land = -self.v_td / t_land
        self.p_end = self.p_td + self.v_td * t_land + self.c_land * (t_land ** 2 / 2)

    def phase(self, t):
        return int(min(np.searchsorted(self.edges, t, side="right") - 1, len(PHASES) - 1))

    @staticmethod
    def _rc(c, T, tau):
        """Raised-cosine acceleration c (1 - cos(2 pi tau / T)): (dx, v, a) from rest."""
        w = 2 * math.pi / T
        a = c * (1 - math.cos(w * tau))
        v = c * (tau - math.sin(w * tau) / w)
        x = c * (tau * tau / 2 + (math.cos(w * tau) - 1) / (w * w))
        return x, v, a

    def __call__(self, t):
        """(p, v, a, angles, angle rates)."""
        k = self.phase(t)
        tau = t - self.edges[k]
        T = self.durs[k]
        ang = np.zeros(3)
        angd = np.zeros(3)
        if k == 0:
            return self.p0.copy(), np.zeros(3), np.zeros(3), ang, angd
        if k == 1:  # bumps (1 - cos)/2 with 1 or 2 periods: zero velocity at both ends
            p, v, a = self.p0.copy(), np.zeros(3), np.zeros(3)
            for i, (amp, n) in enumerate(zip(self.sway * (1, 1, -1), (1, 2, 1))):
                w = 2 * math.pi * n / T
                p[i] += amp * (1 - math.cos(w * tau)) / 2
                v[i] = amp * w * math.sin(w * tau) / 2
                a[i] = amp * w * w * math.cos(w * tau) / 2
            for i, (amp, n) in enumerate(zip(self.tilt, (2, 1, 1))):
                w = 2 * math.pi * n / T
                ang[i] = amp * (1 - math.cos(w * tau)) / 2
                angd[i] = amp * w * math.sin(w * tau) / 2
            return p, v, a, ang, angd
        if k == 2:
            x, v, a = (np.array(z) for z in zip(*(self._rc(c, T, tau) for c in self.c_push)))
            return self.p0 + x, v, a, ang, angd
        if k == 3:
            gv = np.array([0, 0, -self.g])
            return self.p_lo + self.vlo * tau + 0.5 * gv * tau * tau, self.vlo + gv * tau, gv, ang, angd
        if k == 4:
            x, v, a = (np.array(z) for z in zip(*(self._rc(c, T, tau) for c in self.c_land)))
            return self.p_td + self.v_td * tau + x, self.v_td + v, a, ang, angd
        return self.p_end.copy(), np.zeros(3), np.zeros(3), ang, angd

    def imu(self, t):
        """True gyro and specific force (base frame) at t."""
        _, _, a, ang, angd = self(t)
        R = _euler_R(*ang)
        w = _euler_omega_body(ang[0], ang[1], *angd)
        return w, R.T @ (a - np.array([0, 0, -self.g]))


    def imu_mean(self, t0, t1):
        """Exact means of gyro and specific force over (t0, t1]: Gauss-Legendre on each piece
        between the phase edges (the specific force jumps at lift-off and touchdown)."""
        cuts = [t0] + [float(e) for e in self.edges if t0 < e < t1] + [t1]
        wm, fm = np.zeros(3), np.zeros(3)
        for a, b in zip(cuts[:-1], cuts[1:]):
            for x, wgt in _GL:
                w_, f_ = self.imu(a + x * (b - a))
                wm += (wgt * (b - a)) * w_
                fm += (wgt * (b - a)) * f_
        return wm / (t1 - t0), fm / (t1 - t0)


def _leg_columns(model, fid):
    jid = model.frames[fid].parentJoint
    chain = [j for j in model.supports[jid].tolist() if j >= 2]
    return [model.idx_vs[j] for j in chain], [model.idx_qs[j] for j in chain]


def make_run(model, foot_frame_ids: dict, q_start, dt: float = 1e-3, **profile_kw) -> SyntheticRun:
    """The synthetic run for a pinocchio ``model`` starting from configuration ``q_start``
    (both soles on the floor); ``profile_kw`` change the phase durations and amplitudes."""
    data = model.createData()
    fids = [foot_frame_ids[s] for s in ("left", "right")]
    q = np.array(q_start, float)
    pin.framesForwardKinematics(model, data, q)
    feet_pose = [data.oMf[f].copy() for f in fids]
    g = float(np.linalg.norm(model.gravity.linear))
    mass = float(sum(model.inertias[j].mass for j in range(model.njoints)))
    prof = _Profile(q[0:3], g, **profile_kw)
    legs = [_leg_columns(model, f) for f in fids]
    N = int(round(prof.T / dt)) + 1
    n = model.nv - 6
    out = {k: np.zeros(s) for k, s in dict(q_joints=(N, n), gyro=(N, 3), acc=(N, 3), fz=(N, 2), base_pos=(N, 3),
                                            base_R=(N, 3, 3), base_linvel=(N, 3), base_angvel=(N, 3),
                                            feet=(N, 2, 3)).items()}
    t = np.arange(N) * dt
    phase = np.zeros(N, dtype=int)
    contact = np.zeros((N, 2), dtype=bool)
    landed = False
    for i, ti in enumerate(t):
        k = prof.phase(ti)
        phase[i] = k
        p, v, a, ang, angd = prof(ti)
        R = _euler_R(*ang)
        q[0:3] = p
        q[3:7] = pin.Quaternion(R).coeffs()
        airborne = k == 3
        if k >= 4 and not landed:  # the new footholds: where the frozen legs put the soles
            pin.framesForwardKinematics(model, data, q)
            feet_pose = [data.oMf[f].copy() for f in fids]
            landed = True
        if not airborne:
            for (vcols, qcols), f, target in zip(legs, fids, feet_pose):
                for _ in range(30):
                    pin.framesForwardKinematics(model, data, q)
                    err = pin.log6(data.oMf[f].actInv(target)).vector
                    e = np.abs(err).max()
                    if e < 1e-14:
                        break
                    J = pin.computeFrameJacobian(model, data, q, f, pin.ReferenceFrame.LOCAL)[:, vcols]
                    q[qcols] += np.linalg.solve(J, err)
                if e > 1e-12:
                    raise RuntimeError(f"synthetic run: leg IK did not converge at t = {ti:.3f} s ({e:.1e})")
        pin.framesForwardKinematics(model, data, q)
        out["feet"][i] = [data.oMf[f].translation for f in fids]
        out["q_joints"][i] = q[7:]
        out["base_pos"][i] = p
        out["base_R"][i] = R
        out["base_linvel"][i] = v
        out["base_angvel"][i] = _euler_omega_body(ang[0], ang[1], *angd)
        contact[i] = not airborne
        out["fz"][i] = 0.0 if airborne else mass * (a[2] + g) / 2
        # the IMU: exact means over (t - dt, t]
        out["gyro"][i], out["acc"][i] = prof.imu_mean(ti - dt, ti)
    vj = np.gradient(out["q_joints"], dt, axis=0)
    return SyntheticRun(t=t, phase=phase, v_joints=vj, contact=contact, dt=dt, **out)


__all__ = ["SyntheticRun", "make_run", "PHASES", "so3_exp"]
