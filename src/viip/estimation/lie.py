"""SO(3) helpers for the filter: hat, Exp, Log and the left/right Jacobians (Sola et al. 2018,
"A micro Lie theory for state estimation in robotics", arXiv:1812.01537, Eq. 143-146, 174-175)."""

from __future__ import annotations

import math

import numpy as np


def skew(a, out=None) -> np.ndarray:
    """[a x]: skew(a) @ b = a x b."""
    S = np.zeros((3, 3)) if out is None else out
    x, y, z = float(a[0]), float(a[1]), float(a[2])
    S[0, 0] = S[1, 1] = S[2, 2] = 0.0
    S[0, 1], S[0, 2] = -z, y
    S[1, 0], S[1, 2] = z, -x
    S[2, 0], S[2, 1] = -y, x
    return S


def _coeffs(phi):
    """(theta, a, b, c) with a = sin/theta, b = (1-cos)/theta^2, c = (theta-sin)/theta^3."""
    x, y, z = float(phi[0]), float(phi[1]), float(phi[2])
    t2 = x * x + y * y + z * z
    if t2 < 1e-12:  # series (errors below 1e-13 for theta < 1e-6)
        return math.sqrt(t2), 1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
    t = math.sqrt(t2)
    s, c = math.sin(t), math.cos(t)
    return t, s / t, (1.0 - c) / t2, (t - s) / (t2 * t)


def so3_exp(phi, out=None) -> np.ndarray:
    """Exp: R = I + a [phi x] + b [phi x]^2 (Rodrigues)."""
    _, a, b, _ = _coeffs(phi)
    x, y, z = float(phi[0]), float(phi[1]), float(phi[2])
    R = np.empty((3, 3)) if out is None else out
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    R[0, 0] = 1.0 - b * (yy + zz)
    R[1, 1] = 1.0 - b * (xx + zz)
    R[2, 2] = 1.0 - b * (xx + yy)
    R[0, 1], R[1, 0] = b * xy - a * z, b * xy + a * z
    R[0, 2], R[2, 0] = b * xz + a * y, b * xz - a * y
    R[1, 2], R[2, 1] = b * yz - a * x, b * yz + a * x
    return R


def so3_log(R) -> np.ndarray:
    """Log: the rotation vector of R (|phi| <= pi)."""
    tr = float(R[0, 0] + R[1, 1] + R[2, 2])
    c = min(max(0.5 * (tr - 1.0), -1.0), 1.0)
    t = math.acos(c)
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if t < 1e-6:
        return 0.5 * w
    if math.pi - t < 1e-4:  # near pi: from the symmetric part
        B = 0.5 * (np.asarray(R) + np.eye(3))
        k = int(np.argmax(np.diag(B)))
        axis = B[:, k] / math.sqrt(max(B[k, k], 1e-300))
        if axis @ w < 0:
            axis = -axis
        return t * axis
    return (0.5 * t / math.sin(t)) * w


def left_jacobian(phi, out=None) -> np.ndarray:
    """J_l(phi) = I + b [phi x] + c [phi x]^2; Exp(phi + d) ~ Exp(J_l d) Exp(phi)."""
    _, _, b, c = _coeffs(phi)
    x, y, z = float(phi[0]), float(phi[1]), float(phi[2])
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    J = np.empty((3, 3)) if out is None else out
    # I + b [phi x] + c [phi x]^2, [phi x]^2 = phi phi^T - |phi|^2 I
    J[0, 0] = 1.0 - c * (yy + zz)
    J[1, 1] = 1.0 - c * (xx + zz)
    J[2, 2] = 1.0 - c * (xx + yy)
    J[0, 1], J[1, 0] = c * xy - b * z, c * xy + b * z
    J[0, 2], J[2, 0] = c * xz + b * y, c * xz - b * y
    J[1, 2], J[2, 1] = c * yz - b * x, c * yz + b * x
    return J


def right_jacobian(phi, out=None) -> np.ndarray:
    """J_r(phi) = J_l(-phi); Exp(phi + d) ~ Exp(phi) Exp(J_r d)."""
    return left_jacobian((-float(phi[0]), -float(phi[1]), -float(phi[2])), out)


def left_jacobian_inv(phi) -> np.ndarray:
    """J_l(phi)^-1 = I - [phi x]/2 + (1/t^2 - (1 + cos t)/(2 t sin t)) [phi x]^2."""
    t = float(np.linalg.norm(phi))
    S = skew(phi)
    k = 1.0 / 12.0 if t < 1e-5 else 1.0 / (t * t) - (1.0 + math.cos(t)) / (2.0 * t * math.sin(t))
    return np.eye(3) - 0.5 * S + k * (S @ S)


def quat_xyzw_from_matrix(R, out=None) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (Shepperd's method)."""
    q = np.empty(4) if out is None else out
    m00, m01, m02 = float(R[0, 0]), float(R[0, 1]), float(R[0, 2])
    m10, m11, m12 = float(R[1, 0]), float(R[1, 1]), float(R[1, 2])
    m20, m21, m22 = float(R[2, 0]), float(R[2, 1]), float(R[2, 2])
    tr = m00 + m11 + m22
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        x, y, z, w = (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        x, y, z, w = 0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        x, y, z, w = (m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        x, y, z, w = (m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s
    if w < 0:
        x, y, z, w = -x, -y, -z, -w
    q[0], q[1], q[2], q[3] = x, y, z, w
    return q


def yaw_of(R) -> float:
    """Heading of the body x axis in the world xy plane, rad."""
    return math.atan2(float(R[1, 0]), float(R[0, 0]))


def rot_z(a) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def cross3(a, b, out=None) -> np.ndarray:
    """a x b for 3-vectors in Python floats (numpy.cross costs ~20 us a call)."""
    ax, ay, az = float(a[0]), float(a[1]), float(a[2])
    bx, by, bz = float(b[0]), float(b[1]), float(b[2])
    c = np.empty(3) if out is None else out
    c[0], c[1], c[2] = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    return c


def inv3(S, out=None) -> np.ndarray:
    """Inverse of a 3x3 matrix by cofactors (numpy.linalg.inv costs ~10 us a call)."""
    (a, b, c), (d, e, f), (g, h, i) = S.tolist()
    A, B, C = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * A + b * B + c * C
    if det == 0.0 or not math.isfinite(det):
        raise np.linalg.LinAlgError("inv3: singular matrix")
    r = 1.0 / det
    o = np.empty((3, 3)) if out is None else out
    o[0, 0], o[0, 1], o[0, 2] = A * r, (c * h - b * i) * r, (b * f - c * e) * r
    o[1, 0], o[1, 1], o[1, 2] = B * r, (a * i - c * g) * r, (c * d - a * f) * r
    o[2, 0], o[2, 1], o[2, 2] = C * r, (b * g - a * h) * r, (a * e - b * d) * r
    return o


def tilt_rotation(f, yaw: float, R_ib) -> np.ndarray:
    """The IMU's rotation (world <- IMU) whose z axis is along the specific force ``f`` (IMU
    frame; roll and pitch) and whose base (``R_ib``: IMU <- base) has the heading ``yaw``."""
    fx, fy, fz = (np.asarray(f) / np.linalg.norm(f)).tolist()
    roll = math.atan2(fy, fz)
    pitch = math.atan2(-fx, math.hypot(fy, fz))
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    R = np.array([[cp, sp * sr, sp * cr], [0.0, cr, -sr], [-sp, cp * sr, cp * cr]])  # Ry(pitch) Rx(roll)
    return rot_z(yaw - yaw_of(R @ R_ib)) @ R
