"""Contact-aided invariant EKF on SE_4(3) with IMU biases (Hartley et al. 2020, IJRR 39(4),
"Contact-aided invariant extended Kalman filtering for robot state estimation"), right-invariant
error, the two footholds always in the state (inactive ones decoupled, covariance zero).

State (the IMU frame's, world = z up):

    X = (R, v, p, d_left, d_right) in SE_4(3),  theta = (b_g, b_a)

error (21): xi = [xi_R, xi_v, xi_p, xi_dl, xi_dr, zeta_g, zeta_a] with
``X_hat = exp(xi) X`` (right-invariant: eta = X_hat X^-1) and ``zeta = b_hat - b``.
Index slices are the module constants R_, V_, P_, D_[k], BG_, BA_. The derivation of every
matrix here is in docs/estimation.md; tests/test_estimation.py checks the transition and the
measurement Jacobians against finite differences.
"""

from __future__ import annotations

import math

import numpy as np

from .lie import inv3, left_jacobian, left_jacobian_inv, right_jacobian, skew, so3_exp, so3_log

N_STATE = 21
R_, V_, P_ = slice(0, 3), slice(3, 6), slice(6, 9)
D_ = (slice(9, 12), slice(12, 15))
BG_, BA_ = slice(15, 18), slice(18, 21)
#: chi-square 99.9 % quantile, 3 degrees of freedom (the default innovation gate)
CHI2_3_999 = 16.266


class FilterState:
    """The mean: R (3,3), v, p (3,), d (2, 3), bg, ba (3,). Arrays are rewritten in place."""

    __slots__ = ("R", "v", "p", "d", "bg", "ba")

    def __init__(self):
        self.R = np.eye(3)
        self.v = np.zeros(3)
        self.p = np.zeros(3)
        self.d = np.zeros((2, 3))
        self.bg = np.zeros(3)
        self.ba = np.zeros(3)

    def copy(self) -> "FilterState":
        s = FilterState()
        s.set(self)
        return s

    def set(self, o: "FilterState"):
        self.R[:] = o.R
        self.v[:] = o.v
        self.p[:] = o.p
        self.d[:] = o.d
        self.bg[:] = o.bg
        self.ba[:] = o.ba


# -- the models as functions (the filter below inlines them; the tests differentiate them) ----
def propagate_mean(s: FilterState, gyro, acc, dt: float, g) -> None:
    """Discrete IMU model over dt with the sample (gyro, acc) held (in place):

        R+ = R Exp(w dt),  v+ = v + (R a + g) dt,  p+ = p + v dt + (R a + g) dt^2 / 2,  d+ = d

    with w = gyro - bg, a = acc - ba; the biases are constant (random walks in the noise)."""
    w = np.asarray(gyro) - s.bg
    a = np.asarray(acc) - s.ba
    acc_w = s.R @ a + g
    s.p += s.v * dt + 0.5 * dt * dt * acc_w
    s.v += acc_w * dt
    s.R[:] = s.R @ so3_exp(w * dt)


def transition_matrix(s_plus: FilterState, R_minus, gyro, dt: float, g, active=(True, True), out=None):
    """Phi = d xi+ / d xi of ``propagate_mean`` (exact to first order in xi), evaluated at the
    propagated mean ``s_plus`` and the rotation before the step ``R_minus``:

        xi_R+  = xi_R                                   - M zeta_g
        xi_v+  = xi_v + [g x] dt xi_R                   - [v+ x] M zeta_g - R- dt zeta_a
        xi_p+  = xi_p + dt xi_v + [g x] dt^2/2 xi_R     - [p+ x] M zeta_g - R- dt^2/2 zeta_a
        xi_dk+ = xi_dk                                  - [dk x] M zeta_g

    with M = R+ J_r(w dt) dt. Inactive footholds are decoupled (their rows stay identity)."""
    Phi = np.eye(N_STATE) if out is None else out
    if out is not None:
        Phi[:] = 0.0
        np.fill_diagonal(Phi, 1.0)
    w = np.asarray(gyro) - s_plus.bg
    M = s_plus.R @ right_jacobian(w * dt) * dt
    G = skew(g)
    Phi[V_, R_] = G * dt
    Phi[P_, R_] = G * (0.5 * dt * dt)
    Phi[P_, V_] = np.eye(3) * dt
    Phi[R_, BG_] = -M
    Phi[V_, BG_] = -skew(s_plus.v) @ M
    Phi[P_, BG_] = -skew(s_plus.p) @ M
    for k in range(2):
        if active[k]:
            Phi[D_[k], BG_] = -skew(s_plus.d[k]) @ M
    Phi[V_, BA_] = -np.asarray(R_minus) * dt
    Phi[P_, BA_] = -np.asarray(R_minus) * (0.5 * dt * dt)
    return Phi


def foot_innovation(s: FilterState, k: int, y) -> np.ndarray:
    """z = R y - (d_k - p): the measured foot position (IMU frame, from the leg kinematics)
    against the state's. z = H xi + R nu with H = [0, 0, I, -I (at d_k), 0, 0, 0]."""
    return s.R @ np.asarray(y) - (s.d[k] - s.p)


def measurement_matrix(k: int) -> np.ndarray:
    H = np.zeros((3, N_STATE))
    H[:, P_] = np.eye(3)
    H[:, D_[k]] = -np.eye(3)
    return H


def retract(s: FilterState, xi, out: FilterState | None = None) -> FilterState:
    """X <- exp(xi) X (left), theta <- theta + zeta: the state whose error from ``s`` is ``xi``."""
    o = s.copy() if out is None else out
    if out is not None and out is not s:
        o.set(s)
    xi = np.asarray(xi, float)
    E = so3_exp(xi[R_])
    Jl = left_jacobian(xi[R_])
    o.R[:] = E @ o.R
    o.v[:] = E @ o.v + Jl @ xi[V_]
    o.p[:] = E @ o.p + Jl @ xi[P_]
    for k in range(2):
        o.d[k] = E @ o.d[k] + Jl @ xi[D_[k]]
    o.bg += xi[BG_]
    o.ba += xi[BA_]
    return o


def error(est: FilterState, true: FilterState) -> np.ndarray:
    """xi = log(X_est X_true^-1) (exact, not linearized) and zeta = theta_est - theta_true."""
    xi = np.zeros(N_STATE)
    Rr = est.R @ true.R.T
    phi = so3_log(Rr)
    Ji = left_jacobian_inv(phi)
    xi[R_] = phi
    xi[V_] = Ji @ (est.v - Rr @ true.v)
    xi[P_] = Ji @ (est.p - Rr @ true.p)
    for k in range(2):
        xi[D_[k]] = Ji @ (est.d[k] - Rr @ true.d[k])
    xi[BG_] = est.bg - true.bg
    xi[BA_] = est.ba - true.ba
    return xi


class InvariantEKF:
    """The filter: mean ``s`` (FilterState), covariance ``P`` (21, 21), the footholds in use
    ``active`` (2,). Preallocated; ``propagate`` and ``update_foot`` write in place.

    Noise densities (continuous time): ``sg``, ``sa`` white gyro / accelerometer noise,
    ``sbg``, ``sba`` bias random walks, ``sd`` the foothold random walk (m/s/sqrt(Hz))."""

    def __init__(self, g, sg, sa, sbg, sba, sd):
        self.g = np.asarray(g, float).copy()
        self.sg, self.sa, self.sbg, self.sba, self.sd = map(float, (sg, sa, sbg, sba, sd))
        self.s = FilterState()
        self.P = np.zeros((N_STATE, N_STATE))
        self.active = np.zeros(2, dtype=bool)
        self._Phi = np.eye(N_STATE)
        self._Q = np.zeros((N_STATE, N_STATE))
        self._T = np.zeros((N_STATE, N_STATE))
        self._Gg = np.zeros((15, 3))
        self._PHt = np.zeros((N_STATE, 3))
        self._K = np.zeros((N_STATE, 3))
        self._delta = np.zeros(N_STATE)
        self._Rm = np.eye(3)
        self._w = np.zeros(3)
        self._a = np.zeros(3)
        self._S3 = np.zeros((3, 3))
        self._Si = np.zeros((3, 3))
        self._E = np.zeros((3, 3))
        self._Jl = np.zeros((3, 3))
        self._Jr = np.zeros((3, 3))
        self._M = np.zeros((3, 3))
        self._S = np.zeros((3, 3))
        self._x3 = np.zeros(3)
        G = skew(self.g)
        self._Gx = G

    # -- prediction ----------------------------------------------------------------------
    def propagate(self, gyro, acc, dt: float, acc_extra_var: float = 0.0, gyro_extra_var: float = 0.0,
                  foot_extra_var=(0.0, 0.0)):
        """One IMU step over dt (s) with the sample held; ``*_extra_var`` add white noise
        (variance density) to the accelerometer / gyro for this step (saturation, a held
        sample), ``foot_extra_var`` (m^2/s, per foothold a number or a (3,) of world axes) to
        each active foothold (a slip, a settling sole)."""
        if not dt > 0:
            return
        s = self.s
        np.subtract(gyro, s.bg, out=self._w)
        np.subtract(acc, s.ba, out=self._a)
        Rm = self._Rm
        Rm[:] = s.R
        acc_w = Rm @ self._a
        acc_w += self.g
        s.p += s.v * dt
        s.p += (0.5 * dt * dt) * acc_w
        s.v += acc_w * dt
        wdt = self._w * dt
        np.matmul(Rm, so3_exp(wdt, self._E), out=s.R)
        # transition matrix (see transition_matrix)
        Phi = self._Phi
        M = self._M
        np.matmul(s.R, right_jacobian(wdt, self._Jr), out=M)
        M *= dt
        Phi[V_, R_] = self._Gx * dt
        Phi[P_, R_] = self._Gx * (0.5 * dt * dt)
        Phi[6, 3] = Phi[7, 4] = Phi[8, 5] = dt
        Gg = self._Gg
        Gg[R_] = M
        Sk = self._S
        np.matmul(skew(s.v, Sk), M, out=Gg[V_])
        np.matmul(skew(s.p, Sk), M, out=Gg[P_])
        for k in range(2):
            if self.active[k]:
                np.matmul(skew(s.d[k], Sk), M, out=Gg[D_[k]])
            else:
                Gg[D_[k]] = 0.0
        Phi[0:15, BG_] = Gg
        Phi[0:15, BG_] *= -1.0
        np.multiply(Rm, -dt, out=Phi[V_, BA_])
        np.multiply(Rm, -0.5 * dt * dt, out=Phi[P_, BA_])
        # P <- Phi P Phi^T + Q
        P, T = self.P, self._T
        np.matmul(Phi, P, out=T)
        np.matmul(T, Phi.T, out=P)
        Q = self._Q
        Q.fill(0.0)
        # gyro white noise enters as -zeta_g: Gg (sg^2 / dt) Gg^T
        qg = (self.sg * self.sg + gyro_extra_var) / dt
        np.matmul(Gg, Gg.T, out=Q[0:15, 0:15])
        Q[0:15, 0:15] *= qg
        qa = self.sa * self.sa + acc_extra_var
        for i in range(3):
            Q[3 + i, 3 + i] += qa * dt
            Q[3 + i, 6 + i] += 0.5 * qa * dt * dt
            Q[6 + i, 3 + i] += 0.5 * qa * dt * dt
            Q[6 + i, 6 + i] += 0.25 * qa * dt ** 3
            Q[15 + i, 15 + i] = self.sbg * self.sbg * dt
            Q[18 + i, 18 + i] = self.sba * self.sba * dt
        sd2 = self.sd * self.sd
        for k in range(2):
            if self.active[k]:
                ex = foot_extra_var[k]
                j = 9 + 3 * k
                for i in range(3):
                    Q[j + i, j + i] += (sd2 + float(ex if np.ndim(ex) == 0 else ex[i])) * dt
        P += Q

    # -- contacts --------------------------------------------------------------------------
    def anchor_foot(self, k: int, y, Sigma_y, extra_var: float = 0.0):
        """A new foothold at its kinematic position d_k = p + R y. In the right-invariant error
        xi_dk = xi_p + R nu, so the new rows copy those of p (the velocity it reports does not
        jump) plus R Sigma_y R^T + extra_var I on the diagonal block."""
        s, P = self.s, self.P
        dk = D_[k]
        s.d[k] = s.p + s.R @ np.asarray(y)
        P[dk, :] = P[P_, :]
        P[:, dk] = P[:, P_]
        P[dk, dk] = P[P_, P_] + s.R @ Sigma_y @ s.R.T + extra_var * np.eye(3)
        self.active[k] = True

    def drop_foot(self, k: int):
        """Marginalize a foothold out (the foot left the floor): its rows and columns vanish."""
        dk = D_[k]
        self.P[dk, :] = 0.0
        self.P[:, dk] = 0.0
        self.active[k] = False

    def mahalanobis(self, k: int, y, Sigma_y) -> float:
        """Squared Mahalanobis distance of foot k's innovation (no update)."""
        s, P = self.s, self.P
        dk = D_[k]
        z = s.R @ y - s.d[k] + s.p
        S = P[P_, P_] - P[P_, dk] - P[dk, P_] + P[dk, dk] + s.R @ Sigma_y @ s.R.T
        return float(z @ inv3(S, self._Si) @ z)

    def update_foot(self, k: int, y, Sigma_y, gate: float = CHI2_3_999, inflate_beyond_gate: bool = True):
        """Correct with foot k's position from the leg kinematics, y (IMU frame), its
        covariance Sigma_y. Returns the squared Mahalanobis distance of the innovation; beyond
        ``gate`` the measurement is down-weighted (its covariance scaled by d2 / gate) or,
        with ``inflate_beyond_gate`` False, skipped."""
        s, P = self.s, self.P
        dk = D_[k]
        R = s.R
        z = R @ y
        z -= s.d[k]
        z += s.p
        N = R @ Sigma_y @ R.T
        PHt = self._PHt
        np.subtract(P[:, P_], P[:, dk], out=PHt)
        S = self._S3
        np.subtract(PHt[P_], PHt[dk], out=S)
        S += N
        Si = inv3(S, self._Si)
        d2 = float(z @ Si @ z)
        if d2 > gate:
            if not inflate_beyond_gate:
                return d2
            S -= N
            S += N * (d2 / gate)
            Si = inv3(S, self._Si)
        K = self._K
        np.matmul(PHt, Si, out=K)
        delta = self._delta
        np.matmul(K, z, out=delta)
        P -= K @ PHt.T
        # symmetrize (rounding)
        np.add(P, P.T, out=self._T)
        np.multiply(self._T, 0.5, out=P)
        self._apply_correction(delta)
        return d2

    def _apply_correction(self, delta):
        """X <- exp(-delta) X, theta <- theta - delta_theta (delta estimates xi)."""
        s = self.s
        phi = -delta[R_]
        E = so3_exp(phi, self._E)
        Jl = left_jacobian(phi, self._Jl)
        x = self._x3
        s.R[:] = E @ s.R
        np.matmul(Jl, delta[V_], out=x)
        s.v[:] = E @ s.v - x
        np.matmul(Jl, delta[P_], out=x)
        s.p[:] = E @ s.p - x
        for k in range(2):
            if self.active[k]:
                np.matmul(Jl, delta[D_[k]], out=x)
                s.d[k] = E @ s.d[k] - x
        s.bg -= delta[BG_]
        s.ba -= delta[BA_]


def chi2_quantile(p: float, dof: float) -> float:
    """Chi-square quantile by the Wilson-Hilferty approximation (relative error < 3e-3 at
    3 dof, < 1e-3 from 15 dof, in the 2.5-97.5 % range; the NEES bounds)."""
    z = _norm_ppf(p)
    h = 2.0 / (9.0 * dof)
    return dof * (1.0 - h + z * math.sqrt(h)) ** 3


def _norm_ppf(p: float) -> float:
    """Standard normal quantile (Acklam's rational approximation, |error| < 1.2e-9)."""
    a = (-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02, 1.383577518672690e+02,
         -3.066479806614716e+01, 2.506628277459239e+00)
    b = (-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02, 6.680131188771972e+01,
         -1.328068155288572e+01)
    c = (-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00, -2.549732539343734e+00,
         4.374664141464968e+00, 2.938163982698783e+00)
    d = (7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00, 3.754408661907416e+00)
    if p < 0.02425:
        q = math.sqrt(-2 * math.log(p))
        return (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) / \
            ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1)
    if p > 1 - 0.02425:
        return -_norm_ppf(1 - p)
    q = p - 0.5
    r = q * q
    return (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q / \
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1)
