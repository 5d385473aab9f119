// viip.estimation._estimator — the compiled twin of viip.estimation.BaseEstimator.
//
// The Python side is the reference (estimator.py, ekf.py, lie.py; docs/estimation.md
// derives every matrix); this file computes the same, step by step and in the same order,
// so that tests/test_estimation_compiled.py can hold both equal on every tick:
//
//   Estimator.reset / update   = BaseEstimator.reset / update (calibration, debounced contacts,
//                                anchoring, touchdown windows, slips, IMU faults, outputs)
//   kinematics()               = BaseEstimator._kinematics (base at the origin; written out for
//                                1-DOF chains, checked against pinocchio's algorithms)
//   propagate()                = InvariantEKF.propagate  (P <- Phi P Phi^T + Q, by 3-row blocks)
//   anchor_foot / drop_foot / mahalanobis / update_foot / apply_correction = InvariantEKF's
//
// The pinocchio model is rebuilt here from what Python passes (the joint spec of
// viip.core.joint_spec's layout: pinocchio type name, parent, placement, axis, inertia), as
// the tick core does. Every derived constant that Python computes with numpy (|g|, the
// contact thresholds, the saturation variance, the mass) is passed in, not recomputed, so
// the thresholds are bit-identical. Outputs go straight into the numpy buffers of the
// Python Estimate (bound once); per tick nothing is allocated on the heap (the per-tick entry
// point, the module function update(), bypasses pybind11's dispatcher, which allocates).
//
// Error state (21): xi = [xi_R, xi_v, xi_p, xi_dL, xi_dR, zeta_g, zeta_a] (ekf.R_, V_, P_,
// D_[k], BG_, BA_ at 0, 3, 6, 9 / 12, 15, 18; here kR, kV, kP, kD[k], kBG, kBA).

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/spatial.hpp>

#include <pybind11/pybind11.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include "../core/fastcall.hpp"
#include "../core/joints.hpp"

#include <chrono>
#include <cstdint>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <algorithm>
#include <string>
#include <vector>

namespace py = pybind11;
namespace pin = pinocchio;

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using RMat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
// the covariance is row-major: every block operation below works on 3 contiguous rows of 21
using Mat21 = Eigen::Matrix<double, 21, 21, Eigen::RowMajor>;
using Mat3x21 = Eigen::Matrix<double, 3, 21, Eigen::RowMajor>;
using Vec21 = Eigen::Matrix<double, 21, 1>;
using Mat3X = Eigen::Matrix<double, 3, Eigen::Dynamic>;
using MapVec3 = Eigen::Map<Vec3>;
using MapRMat3 = Eigen::Map<RMat3>;
using Arr = py::array_t<double, py::array::c_style | py::array::forcecast>;

namespace {

// error-state offsets (ekf.py)
constexpr int kR = 0, kV = 3, kP = 6, kBG = 15, kBA = 18;
constexpr int kD[2] = {9, 12};
constexpr double kInf = std::numeric_limits<double>::infinity();

// Flag bits (viip.estimation.params.Flag)
enum : long {
  CALIBRATING = 1, CALIB_MOTION = 2, IMU_FAULT = 4, ACC_SATURATED = 8, SLIP_LEFT = 16, SLIP_RIGHT = 32,
  CONTACT_LEFT = 64, CONTACT_RIGHT = 128, ANCHOR_LEFT = 256, ANCHOR_RIGHT = 512, CONTACT_GLITCH = 1024,
  BAD_INPUT = 2048
};
constexpr long SLIP[2] = {SLIP_LEFT, SLIP_RIGHT};
constexpr long CONTACT[2] = {CONTACT_LEFT, CONTACT_RIGHT};
constexpr long ANCHOR[2] = {ANCHOR_LEFT, ANCHOR_RIGHT};

// ekf.inv3 raises numpy.linalg.LinAlgError on a singular S; so does this twin
struct Singular : std::runtime_error {
  Singular() : std::runtime_error("inv3: singular matrix") {}
};

// -- lie.py ----------------------------------------------------------------------------------
inline Mat3 skew(const Vec3& a) {
  Mat3 S;
  S << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return S;
}

// lie._coeffs: a = sin/theta, b = (1-cos)/theta^2, c = (theta-sin)/theta^3 (series below 1e-6)
inline void coeffs(const Vec3& phi, double& a, double& b, double& c) {
  const double x = phi.x(), y = phi.y(), z = phi.z();
  const double t2 = x * x + y * y + z * z;
  if (t2 < 1e-12) {
    a = 1.0 - t2 / 6.0;
    b = 0.5 - t2 / 24.0;
    c = 1.0 / 6.0 - t2 / 120.0;
    return;
  }
  const double t = std::sqrt(t2), s = std::sin(t), co = std::cos(t);
  a = s / t;
  b = (1.0 - co) / t2;
  c = (t - s) / (t2 * t);
}

// lie.so3_exp: R = I + a [phi x] + b [phi x]^2 (Rodrigues)
inline Mat3 so3_exp(const Vec3& phi) {
  double a, b, c;
  coeffs(phi, a, b, c);
  const double x = phi.x(), y = phi.y(), z = phi.z();
  const double xx = x * x, yy = y * y, zz = z * z, xy = x * y, xz = x * z, yz = y * z;
  Mat3 R;
  R(0, 0) = 1.0 - b * (yy + zz);
  R(1, 1) = 1.0 - b * (xx + zz);
  R(2, 2) = 1.0 - b * (xx + yy);
  R(0, 1) = b * xy - a * z; R(1, 0) = b * xy + a * z;
  R(0, 2) = b * xz + a * y; R(2, 0) = b * xz - a * y;
  R(1, 2) = b * yz - a * x; R(2, 1) = b * yz + a * x;
  return R;
}

// lie.left_jacobian: J_l(phi) = I + b [phi x] + c [phi x]^2
inline Mat3 left_jacobian(const Vec3& phi) {
  double a, b, c;
  coeffs(phi, a, b, c);
  const double x = phi.x(), y = phi.y(), z = phi.z();
  const double xx = x * x, yy = y * y, zz = z * z, xy = x * y, xz = x * z, yz = y * z;
  Mat3 J;
  J(0, 0) = 1.0 - c * (yy + zz);
  J(1, 1) = 1.0 - c * (xx + zz);
  J(2, 2) = 1.0 - c * (xx + yy);
  J(0, 1) = c * xy - b * z; J(1, 0) = c * xy + b * z;
  J(0, 2) = c * xz + b * y; J(2, 0) = c * xz - b * y;
  J(1, 2) = c * yz - b * x; J(2, 1) = c * yz + b * x;
  return J;
}

// lie.right_jacobian: J_r(phi) = J_l(-phi)
inline Mat3 right_jacobian(const Vec3& phi) { return left_jacobian(-phi); }

// lie.inv3: the inverse by cofactors (raises on a singular or non-finite determinant)
inline Mat3 inv3(const Mat3& S) {
  const double a = S(0, 0), b = S(0, 1), c = S(0, 2), d = S(1, 0), e = S(1, 1), f = S(1, 2), g = S(2, 0),
               h = S(2, 1), i = S(2, 2);
  const double A = e * i - f * h, B = f * g - d * i, C = d * h - e * g;
  const double det = a * A + b * B + c * C;
  if (det == 0.0 || !std::isfinite(det)) throw Singular();
  const double r = 1.0 / det;
  Mat3 o;
  o << A * r, (c * h - b * i) * r, (b * f - c * e) * r, B * r, (a * i - c * g) * r, (c * d - a * f) * r, C * r,
      (b * g - a * h) * r, (a * e - b * d) * r;
  return o;
}

// lie.quat_xyzw_from_matrix (Shepperd's method, w >= 0)
inline void quat_xyzw(const Mat3& R, double* q) {
  const double m00 = R(0, 0), m01 = R(0, 1), m02 = R(0, 2), m10 = R(1, 0), m11 = R(1, 1), m12 = R(1, 2),
               m20 = R(2, 0), m21 = R(2, 1), m22 = R(2, 2);
  const double tr = m00 + m11 + m22;
  double x, y, z, w, s;
  if (tr > 0) {
    s = 2.0 * std::sqrt(tr + 1.0);
    x = (m21 - m12) / s; y = (m02 - m20) / s; z = (m10 - m01) / s; w = 0.25 * s;
  } else if (m00 > m11 && m00 > m22) {
    s = 2.0 * std::sqrt(1.0 + m00 - m11 - m22);
    x = 0.25 * s; y = (m01 + m10) / s; z = (m02 + m20) / s; w = (m21 - m12) / s;
  } else if (m11 > m22) {
    s = 2.0 * std::sqrt(1.0 + m11 - m00 - m22);
    x = (m01 + m10) / s; y = 0.25 * s; z = (m12 + m21) / s; w = (m02 - m20) / s;
  } else {
    s = 2.0 * std::sqrt(1.0 + m22 - m00 - m11);
    x = (m02 + m20) / s; y = (m12 + m21) / s; z = 0.25 * s; w = (m10 - m01) / s;
  }
  if (w < 0) { x = -x; y = -y; z = -z; w = -w; }
  q[0] = x; q[1] = y; q[2] = z; q[3] = w;
}

inline Mat3 rot_z(double a) {
  const double c = std::cos(a), s = std::sin(a);
  Mat3 R;
  R << c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0;
  return R;
}

inline double yaw_of(const Mat3& R) { return std::atan2(R(1, 0), R(0, 0)); }

// sin and cos of one angle (glibc's sincos: one call)
inline void sin_cos(double x, double& s, double& c) {
#if defined(__GLIBC__)
  ::sincos(x, &s, &c);
#else
  s = std::sin(x);
  c = std::cos(x);
#endif
}

// -- inputs ----------------------------------------------------------------------------------
// n doubles from a 1-D array-like: a float64 numpy array of any stride is read in place
// (the fast path: no conversion, no allocation); anything else is converted once. Wrong
// shapes are refused with the argument's name.
void read_doubles(py::handle h, py::ssize_t n, double* out, const char* name) {
  if (py::array_t<double>::check_(h)) {
    auto* a = py::detail::array_proxy(h.ptr());
    if (a->nd == 1 && a->dimensions[0] == n) {
      const char* p = a->data;
      const py::ssize_t st = a->strides[0];
      for (py::ssize_t i = 0; i < n; ++i) out[i] = *reinterpret_cast<const double*>(p + i * st);
      return;
    }
  }
  Arr a = Arr::ensure(h);
  if (!a) {
    PyErr_Clear();
    throw py::type_error(std::string(name) + ": must be an array of " + std::to_string(n) + " floats");
  }
  if (a.ndim() != 1 || a.shape(0) != n) {
    std::string shape;
    for (py::ssize_t i = 0; i < a.ndim(); ++i) shape += (i ? ", " : "") + std::to_string(a.shape(i));
    if (a.ndim() == 1) shape += ",";
    throw py::value_error(std::string(name) + ": got shape (" + shape + "); must be (" + std::to_string(n) + ",)");
  }
  std::copy(a.data(), a.data() + n, out);
}

// a (2, C) array-like of doubles (rows left, right; columns `cols`) into out[2 C], row-major:
// a float64 numpy array of any strides is read in place, anything else converted once
template <int C>
void read_rows(py::handle h, double* out, const char* name, const char* cols) {
  if (py::array_t<double>::check_(h)) {
    auto* a = py::detail::array_proxy(h.ptr());
    if (a->nd == 2 && a->dimensions[0] == 2 && a->dimensions[1] == C) {
      for (int k = 0; k < 2; ++k)
        for (int i = 0; i < C; ++i)
          out[C * k + i] = *reinterpret_cast<const double*>(a->data + k * a->strides[0] + i * a->strides[1]);
      return;
    }
  }
  const std::string shape = "(2, " + std::to_string(C) + ")";
  Arr a = Arr::ensure(h);
  if (!a) {
    PyErr_Clear();
    throw py::type_error(std::string(name) + ": must be a " + shape + " array of floats");
  }
  if (a.ndim() != 2 || a.shape(0) != 2 || a.shape(1) != C)
    throw py::value_error(std::string(name) + ": must have shape " + shape + " (left, right) x " + cols);
  std::copy(a.data(), a.data() + 2 * C, out);
}

// the ankle forces (2, 3)
void read_forces(py::handle h, double out[6], const char* name = "ankle_force") {
  read_rows<3>(h, out, name, "(x, y, z)");
}

// two truth values: bool(contact[k]) as the Python side reads them
void read_contact(py::handle h, bool out[2]) {
  PyObject* o = h.ptr();
  if (py::isinstance<py::array>(h)) {
    auto* a = py::detail::array_proxy(o);
    if (a->nd != 1 || a->dimensions[0] != 2)
      throw py::value_error("contact: must have shape (2,) (left, right)");
    if (py::array_t<bool>::check_(h)) {
      out[0] = *reinterpret_cast<const bool*>(a->data);
      out[1] = *reinterpret_cast<const bool*>(a->data + a->strides[0]);
      return;
    }
  } else if (PyTuple_Check(o) || PyList_Check(o)) {
    if (PySequence_Fast_GET_SIZE(o) != 2) throw py::value_error("contact: must hold 2 values (left, right)");
    for (int k = 0; k < 2; ++k) {
      const int r = PyObject_IsTrue(PySequence_Fast_GET_ITEM(o, k));
      if (r < 0) throw py::error_already_set();
      out[k] = r != 0;
    }
    return;
  } else if (!PySequence_Check(o) || PySequence_Size(o) != 2) {
    PyErr_Clear();
    throw py::type_error("contact: must be a sequence of 2 truth values (left, right)");
  }
  for (int k = 0; k < 2; ++k) {
    py::object it = py::reinterpret_steal<py::object>(PySequence_GetItem(o, k));
    if (!it) throw py::error_already_set();
    const int r = PyObject_IsTrue(it.ptr());
    if (r < 0) throw py::error_already_set();
    out[k] = r != 0;
  }
}

// Python's `math.isfinite(sum(values))` (3.11: left to right)
inline bool finite_sum(const double* x, int n) {
  double s = 0.0;
  for (int i = 0; i < n; ++i) s += x[i];
  return std::isfinite(s);
}

// a bound numpy buffer of the Python Estimate: the reference keeps it alive
struct Buf {
  py::object ref;
  double* p = nullptr;
};

Buf bind(py::handle obj, const char* name, py::ssize_t size) {
  if (!py::isinstance<py::array>(obj)) throw std::invalid_argument(std::string(name) + ": must be a numpy array");
  py::array a = py::reinterpret_borrow<py::array>(obj);
  if (!a.dtype().is(py::dtype::of<double>()) || !(a.flags() & py::array::c_style) || !a.writeable() ||
      a.size() != size)
    throw std::invalid_argument(std::string(name) + ": must be a writable C-contiguous float64 array of " +
                                std::to_string(size));
  return Buf{a, static_cast<double*>(a.mutable_data())};
}

// the (2, 6) ankle wrenches (rows left, right: force, moment)
void read_wrench(py::handle h, double out[12]) { read_rows<6>(h, out, "ankle_wrench", "(force, moment)"); }

// StateEstimator.call_reference's split of the wrenches w (2 x 6), operation by operation and
// without floating-point contraction (this file is otherwise built with it): the forces in
// the sole frames, force[k] = R[k] w[k, 0:3] summed over j = 0, 1, 2 in that order (R null:
// the F/T frames are the soles'), fz[k] = force[k, 2], moment[k] = w[k, 3:6].
#pragma GCC push_options
#pragma GCC optimize("fp-contract=off")
__attribute__((noinline)) void split_wrench(const double w[12], const double (*R)[3][3], double fz[2],
                                            double force[6], double moment[6]) {
  for (int k = 0; k < 2; ++k) {
    const double* f = w + 6 * k;
    for (int i = 0; i < 3; ++i) {
      if (R) {
        const double* r = R[k][i];
        double s = r[0] * f[0];
        s = s + r[1] * f[1];
        s = s + r[2] * f[2];
        force[3 * k + i] = s;
      } else {
        force[3 * k + i] = f[i];
      }
      moment[3 * k + i] = f[3 + i];
    }
    fz[k] = force[3 * k + 2];
  }
}
#pragma GCC pop_options

// the run log's fields StateEstimator.log writes (viip.log.ESTIMATE_FIELDS but the truth's
// base_vel): name, the row's size (doubles; est_flags one int64)
struct LogField {
  const char* name;
  int size;
};
constexpr LogField kLogFields[] = {{"base_pos_est", 3}, {"base_quat_est", 4}, {"base_vel_est", 3},
                                   {"com_vel_est", 3},  {"est_cov", 21},      {"est_cov_rv", 36},
                                   {"est_flags", 1}};
constexpr int kNLog = 7;
constexpr int kFlagsField = 6;

inline py::str interned(const char* s) { return py::reinterpret_steal<py::str>(PyUnicode_InternFromString(s)); }

inline pin::SE3 se3_from(py::handle h) {
  Arr a = Arr::ensure(h);
  if (!a || a.size() != 16) throw std::invalid_argument("placement: must be a 4x4 array");
  Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>> T(a.data());
  return pin::SE3(Mat3(T.block<3, 3>(0, 0)), Vec3(T.block<3, 1>(0, 3)));
}

inline Mat3 mat3_from(py::handle h, const char* name) {
  Arr a = Arr::ensure(h);
  if (!a || a.size() != 9) throw std::invalid_argument(std::string(name) + ": must be a 3x3 array");
  return Mat3(Eigen::Map<const RMat3>(a.data()));
}

inline Vec3 vec3_from(py::handle h, const char* name) {
  Arr a = Arr::ensure(h);
  if (!a || a.size() != 3) throw std::invalid_argument(std::string(name) + ": must be 3 floats");
  return Vec3(a.data()[0], a.data()[1], a.data()[2]);
}

// how the hand-written kinematics moves a joint: the free flyer (held at the identity: the
// base is the origin), a revolute about x, y, z or any axis, a prismatic along an axis
enum class JKind { Free, RX, RY, RZ, RAxis, Prismatic };

JKind kind_of(const std::string& t) {
  if (t == "JointModelFreeFlyer") return JKind::Free;
  if (t == "JointModelRX") return JKind::RX;
  if (t == "JointModelRY") return JKind::RY;
  if (t == "JointModelRZ") return JKind::RZ;
  if (t == "JointModelRevoluteUnaligned") return JKind::RAxis;
  return JKind::Prismatic;  // PX, PY, PZ (others are refused when the model is built)
}

Vec3 unit_axis(const std::string& t) {
  const char c = t.empty() ? ' ' : t.back();
  if (c == 'X') return Vec3::UnitX();
  if (c == 'Y') return Vec3::UnitY();
  if (c == 'Z') return Vec3::UnitZ();
  return Vec3::Zero();
}

using viip::kJointTypes;  // core/joints.hpp

// EstimatorParams, and the constants the Python side derives from them and the model
struct Params {
  double gyro_noise, gyro_bias_rw, gyro_bias_spread, acc_noise, acc_bias_rw, acc_bias_bound, acc_range;
  double encoder_std, fk_std, foothold_rw, foothold_init_std, touchdown_window, touchdown_window_flight;
  double foothold_creep, creep_rel_std, creep_support_time, ft_force_std;
  bool foothold_cop;
  double td_fk_h, td_fk_v, td_speed_h, td_speed_v;
  double slip_speed, slip_foot_speed, slip_filter_tau, gate;
  long n_on, n_off;
  double calib_time, calib_timeout, calib_min_time, calib_gyro_motion, calib_acc_motion, calib_acc_floor,
      calib_gyro_floor, v0_std, p0_std, yaw0_std, imu_hold_acc_var, imu_hold_gyro_var;
  bool level_start;
  double level_tilt_std;
  // derived (BaseEstimator.__init__)
  double fz_on, fz_off, sat_var, mass, g_norm;
};

double num(py::dict d, const char* key) {
  if (!d.contains(key)) throw std::invalid_argument(std::string("params: '") + key + "' missing");
  return d[key].cast<double>();
}

Params params_from(py::dict d) {
  Params p;
  p.gyro_noise = num(d, "gyro_noise"); p.gyro_bias_rw = num(d, "gyro_bias_rw");
  p.gyro_bias_spread = num(d, "gyro_bias_spread"); p.acc_noise = num(d, "acc_noise");
  p.acc_bias_rw = num(d, "acc_bias_rw"); p.acc_bias_bound = num(d, "acc_bias_bound");
  p.acc_range = num(d, "acc_range"); p.encoder_std = num(d, "encoder_std"); p.fk_std = num(d, "fk_std");
  p.foothold_rw = num(d, "foothold_rw"); p.foothold_init_std = num(d, "foothold_init_std");
  p.touchdown_window = num(d, "touchdown_window");
  p.touchdown_window_flight = num(d, "touchdown_window_flight");
  p.foothold_creep = num(d, "foothold_creep"); p.creep_rel_std = num(d, "creep_rel_std");
  p.creep_support_time = num(d, "creep_support_time"); p.ft_force_std = num(d, "ft_force_std");
  p.foothold_cop = num(d, "foothold_cop") != 0.0;
  p.td_fk_h = num(d, "touchdown_fk_std_h"); p.td_fk_v = num(d, "touchdown_fk_std_v");
  p.td_speed_h = num(d, "touchdown_foot_speed_h"); p.td_speed_v = num(d, "touchdown_foot_speed_v");
  p.slip_speed = num(d, "slip_speed"); p.slip_foot_speed = num(d, "slip_foot_speed");
  p.slip_filter_tau = num(d, "slip_filter_tau"); p.gate = num(d, "gate");
  if (!d.contains("n_on") || !d.contains("n_off")) throw std::invalid_argument("params: n_on / n_off missing");
  p.n_on = d["n_on"].cast<long>(); p.n_off = d["n_off"].cast<long>();
  p.calib_time = num(d, "calib_time"); p.calib_timeout = num(d, "calib_timeout");
  p.calib_min_time = num(d, "calib_min_time"); p.calib_gyro_motion = num(d, "calib_gyro_motion");
  p.calib_acc_motion = num(d, "calib_acc_motion"); p.calib_acc_floor = num(d, "calib_acc_floor");
  p.calib_gyro_floor = num(d, "calib_gyro_floor"); p.v0_std = num(d, "v0_std"); p.p0_std = num(d, "p0_std");
  p.yaw0_std = num(d, "yaw0_std"); p.imu_hold_acc_var = num(d, "imu_hold_acc_var");
  p.imu_hold_gyro_var = num(d, "imu_hold_gyro_var");
  p.level_start = num(d, "level_start") != 0.0; p.level_tilt_std = num(d, "level_tilt_std");
  p.fz_on = num(d, "fz_on"); p.fz_off = num(d, "fz_off"); p.sat_var = num(d, "sat_var");
  p.mass = num(d, "mass"); p.g_norm = num(d, "g_norm");
  return p;
}

}  // namespace

// ------------------------------------------------------------------------------------------
class Estimator {
 public:
  EIGEN_MAKE_ALIGNED_OPERATOR_NEW

  // joints: viip.core.joint_spec's layout, [(pinocchio type name, parent, placement 4x4,
  // axis 3, mass, lever 3, inertia 3x3)] for joints 1..njoints-1; feet: [(parent joint,
  // placement 4x4[, the F/T frame in the sole frame 4x4, the sole's half extents (2) or None])]
  // x 2 (left, right sole frames); R_bi, p_bi: the IMU in the root joint's
  // frame; params: EstimatorParams' fields plus the derived constants; out: the Estimate's
  // buffers; d2: the (2,) array of the last innovations' Mahalanobis distances.
  Estimator(py::list joints, py::handle gravity, py::list feet, py::handle R_bi, py::handle p_bi, py::dict params,
            py::dict out, py::handle d2, py::object est)
      : p_(params_from(params)) {
    g_ = vec3_from(gravity, "gravity");
    model_.gravity.linear(g_);
    for (py::handle j : joints) {
      py::tuple t = py::reinterpret_borrow<py::tuple>(j);
      if (t.size() != 7) throw std::invalid_argument("joints: entries must be (type, parent, placement, axis, mass, lever, inertia)");
      const std::string type = t[0].cast<std::string>();
      const auto parent = static_cast<pin::JointIndex>(t[1].cast<long>());
      if (parent >= static_cast<pin::JointIndex>(model_.njoints))
        throw std::invalid_argument("joints: a parent must come before its child");
      const pin::SE3 M = se3_from(t[2]);
      const Vec3 axis = vec3_from(t[3], "axis");
      const std::string name = "j" + std::to_string(model_.njoints);
      jkind_.push_back(kind_of(type));
      jaxis_.push_back(type == "JointModelRevoluteUnaligned" ? axis : unit_axis(type));
      const pin::JointIndex id = viip::add_joint(model_, parent, type, axis, M, name, "estimator");
      const Vec3 lever = vec3_from(t[5], "lever");
      model_.inertias[id] = pin::Inertia(t[4].cast<double>(), lever, pin::Symmetric3(mat3_from(t[6], "inertia")));
    }
    if (model_.njoints < 2 || model_.joints[1].nq() != 7 || model_.parents[1] != 0)
      throw std::invalid_argument("joints: the first joint must be the free flyer at the root");
    if (model_.nq != model_.nv + 1)
      throw std::invalid_argument("joints: only 1-DOF joints after the free flyer");
    if (py::len(feet) != 2) throw std::invalid_argument("feet: must list 2 (joint, placement): left, right");
    for (int k = 0; k < 2; ++k) {
      py::tuple f = feet[k].cast<py::tuple>();
      foot_joint_[k] = static_cast<pin::JointIndex>(f[0].cast<long>());
      if (foot_joint_[k] < 1 || foot_joint_[k] >= static_cast<pin::JointIndex>(model_.njoints))
        throw std::invalid_argument("feet: joint index out of range");
      foot_place_[k] = se3_from(f[1]);
      if (f.size() != 2 && f.size() != 4)
        throw std::invalid_argument("feet: entries must be (joint, placement[, sensor placement, half extents])");
      if (f.size() == 4) {
        const pin::SE3 M = se3_from(f[2]);
        ft_R_[k] = M.rotation();
        ft_r_[k] = M.translation();
        if (!f[3].is_none()) {
          double h[2];
          read_doubles(f[3], 2, h, "half extents");
          has_half_[k] = true;
          half_[k][0] = h[0];
          half_[k][1] = h[1];
        }
      }
    }
    R_bi_ = mat3_from(R_bi, "R_bi");
    R_ib_ = R_bi_.transpose();
    p_bi_ = vec3_from(p_bi, "p_bi");
    data_ = pin::Data(model_);
    nv_ = model_.nv;
    n_ = nv_ - 6;
    setup_kinematics();
    // kinematics buffers: the base at the origin (pinocchio's world = the base frame)
    q_ = Eigen::VectorXd::Zero(model_.nq);
    q_[6] = 1.0;
    v_ = Eigen::VectorXd::Zero(nv_);
    vj_in_.setZero(n_);
    J6_.setZero(6, nv_);
    for (int k = 0; k < 2; ++k) {
      Jy_[k].setZero(3, n_);
      Js_[k].setZero(3, n_);
      Jw_[k].setZero(3, n_);
    }
    Jcom_.setZero(3, nv_);
    // the Estimate's buffers
    o_pos_ = bind(out["base_pos"], "base_pos", 3);
    o_quat_ = bind(out["base_quat"], "base_quat", 4);
    o_linvel_ = bind(out["base_linvel"], "base_linvel", 3);
    o_angvel_ = bind(out["base_angvel"], "base_angvel", 3);
    o_rot_ = bind(out["base_rot"], "base_rot", 9);
    o_com_ = bind(out["com_pos"], "com_pos", 3);
    o_comvel_ = bind(out["com_vel"], "com_vel", 3);
    o_cov_ = bind(out["cov_diag"], "cov_diag", 21);
    {
      py::handle c = out["contact"];
      py::array a = py::reinterpret_borrow<py::array>(c);
      if (!py::isinstance<py::array>(c) || !a.dtype().is(py::dtype::of<bool>()) || a.size() != 2 ||
          !(a.flags() & py::array::c_style) || !a.writeable())
        throw std::invalid_argument("contact: must be a writable C-contiguous bool array of 2");
      o_contact_ref_ = a;
      o_contact_ = static_cast<bool*>(a.mutable_data());
    }
    d2_ = bind(d2, "d2", 2);
    est_ = est;
    name_t_ = py::str("t");
    name_flags_ = py::str("flags");
    gyro_good_.setZero();
    acc_good_ = Vec3(0.0, 0.0, p_.g_norm);
    Gx_ = skew(g_);
  }

  int n_joints() const { return n_; }
  bool calibrating() const { return calibrating_; }
  bool reset_called() const { return reset_called_; }
  double t() const { return t_; }

  // -- start (BaseEstimator.reset) ---------------------------------------------------------
  void reset(py::handle q_joints, py::handle acc, py::handle gyro, double t, py::handle base_pos_guess, double yaw) {
    Eigen::VectorXd& qj = qj_in_;
    qj.resize(n_);
    read_doubles(q_joints, n_, qj.data(), "q_joints");
    Vec3 a_in, g_in;
    bool ok = !acc.is_none() && !gyro.is_none();
    if (!acc.is_none()) read_doubles(acc, 3, a_in.data(), "acc");
    if (!gyro.is_none()) read_doubles(gyro, 3, g_in.data(), "gyro");
    Vec3 guess = Vec3::Zero();
    const bool has_guess = !base_pos_guess.is_none();
    if (has_guess) read_doubles(base_pos_guess, 3, guess.data(), "base_pos_guess");
    t_ = t;
    t0_ = t;
    yaw0_ = yaw;
    has_guess_ = has_guess;
    pos_guess_ = guess;
    for (int k = 0; k < 2; ++k) {
      cop_[k].setZero();
      cop_step_[k].setZero();
    }
    kinematics(qj.data());
    y_reset_[0] = ys_[0];
    y_reset_[1] = ys_[1];
    sum_g_.setZero();
    sum_a_.setZero();
    n_cal_ = 0;
    for (int k = 0; k < 2; ++k) {
      sum_f_[k].setZero();
      ft_offset_[k].setZero();
      creep_v_[k].setZero();
    }
    calib_motion_ = false;
    calib_motion_flag_ = false;
    cal_ticks_ = 0;
    active_[0] = active_[1] = false;
    t_airborne_ = -kInf;
    for (int k = 0; k < 2; ++k) {
      stance_[k] = false;
      on_count_[k] = off_count_[k] = slip_count_[k] = 0;
      settle_end_[k] = -kInf;
      foot_v_[k].setZero();
      d2_.p[k] = 0.0;
    }
    reset_called_ = true;
    ok = ok && finite_sum(a_in.data(), 3) && finite_sum(g_in.data(), 3);
    if (ok) {
      gyro_good_ = g_in;
      acc_good_ = a_in;
    }
    if (p_.calib_time > 0) {
      calibrating_ = true;
      if (ok) accumulate(gyro_good_, acc_good_);
      stationary_output();
    } else {
      calibrating_ = false;
      start_filter(acc_good_, gyro_good_, 0.0);
      vj_in_.setZero();
      output(gyro_good_, vj_in_.data(), 0);
    }
  }

  // -- the tick (BaseEstimator.update) -----------------------------------------------------
  py::object update(double t, py::handle q_joints, py::handle v_joints, py::handle gyro, py::handle acc,
                    py::handle contact, py::handle ankle_fz, py::handle ankle_force = py::none(),
                    py::handle ankle_moment = py::none()) {
    if (!reset_called_) throw std::runtime_error("BaseEstimator.update before reset");
    // read (and check the shapes of) every input before any state changes
    double* qj = qj_in_.data();
    read_doubles(q_joints, n_, qj, "q_joints");
    const bool v_given = !v_joints.is_none();
    if (v_given) read_doubles(v_joints, n_, vj_in_.data(), "v_joints");
    Vec3 g_in, a_in;
    const bool g_given = !gyro.is_none(), a_given = !acc.is_none();
    if (g_given) read_doubles(gyro, 3, g_in.data(), "gyro");
    if (a_given) read_doubles(acc, 3, a_in.data(), "acc");
    bool cin[2];
    read_contact(contact, cin);
    double fz[2];
    read_doubles(ankle_fz, 2, fz, "ankle_fz");
    double fvec[6];
    const bool f_given = !ankle_force.is_none();
    if (f_given) read_forces(ankle_force, fvec);
    const bool force_ok = f_given && finite_sum(fvec, 6);
    double mvec[6];
    const bool m_given = !ankle_moment.is_none();
    if (m_given) read_forces(ankle_moment, mvec, "ankle_moment");
    const bool moment_ok = m_given && finite_sum(mvec, 6);

    const Params& p = p_;
    long flags = 0;
    const double dt = t - t_;
    t_ = t;
    // IMU sample: a non-finite one is replaced by the last good one
    const bool imu_ok = g_given && a_given && finite_sum(g_in.data(), 3) && finite_sum(a_in.data(), 3);
    if (imu_ok) {
      gyro_good_ = g_in;
      acc_good_ = a_in;
    } else {
      flags |= IMU_FAULT;
    }
    const Vec3 gyro_s = gyro_good_, acc_s = acc_good_;
    const bool fz_ok = finite_sum(fz, 2);
    if (finite_sum(qj, n_) && fz_ok) {
      if (p.foothold_cop && force_ok && moment_ok) centre_of_pressure(fvec, mvec);
      kinematics(qj);
    } else {
      flags |= BAD_INPUT;
      if (!fz_ok) fz[0] = fz[1] = 0.0;
    }
    const double* vj;
    if (!v_given || !finite_sum(vj_in_.data(), n_)) {
      vj = v_.data() + 6;  // the last tick's joint velocities
      flags |= BAD_INPUT;
    } else {
      vj = vj_in_.data();
    }
    // contact: debounced on the F/T force (ANDed with the caller's flag)
    bool new_contact[2] = {false, false}, usable[2] = {false, false};
    for (int k = 0; k < 2; ++k) {
      const bool want = cin[k] && fz[k] > p.fz_on;
      const bool below = !cin[k] || fz[k] < p.fz_off;
      if (stance_[k]) {
        if (below) {
          off_count_[k] += 1;
          if (off_count_[k] >= p.n_off) {
            stance_[k] = false;
            on_count_[k] = 0;
          } else {
            flags |= CONTACT_GLITCH;
          }
        } else {
          off_count_[k] = 0;
          usable[k] = true;
        }
      } else {
        if (want) {
          on_count_[k] += 1;
          if (on_count_[k] >= p.n_on) {
            stance_[k] = true;
            off_count_[k] = 0;
            new_contact[k] = true;
          } else {
            flags |= CONTACT_GLITCH;
          }
        } else {
          on_count_[k] = 0;
        }
      }
    }
    if (calibrating_) {
      if (imu_ok && stance_[0] && stance_[1]) {
        accumulate(gyro_s, acc_s);
        if (force_ok)
          for (int k = 0; k < 2; ++k) sum_f_[k] += Vec3(fvec[3 * k], fvec[3 * k + 1], fvec[3 * k + 2]);
        cal_ticks_ += 1;
      }
      const double avg_time = cal_ticks_ * std::max(dt, 0.0);
      if (avg_time >= p.calib_time - 1e-9 || t_ - t0_ >= p.calib_timeout - 1e-9) {
        const double n = static_cast<double>(std::max(n_cal_, 1L));
        for (int k = 0; k < 2; ++k) {  // creep.calibrated_offset: the tangential mean
          ft_offset_[k].setZero();
          if (n_cal_ > 0) {
            ft_offset_[k][0] = sum_f_[k][0] / static_cast<double>(n_cal_);
            ft_offset_[k][1] = sum_f_[k][1] / static_cast<double>(n_cal_);
          }
        }
        calib_motion_flag_ = calib_motion_;
        if (n_cal_) start_filter(sum_a_ / n, sum_g_ / n, avg_time);
        else start_filter(acc_s, gyro_s, 0.0);
      } else {
        stationary_output();
        set_flags(flags | CALIBRATING);
        return est_;
      }
    }
    // prediction
    double acc_var = 0.0, gyro_var = 0.0;
    if (!imu_ok) {
      acc_var += p.imu_hold_acc_var;
      gyro_var += p.imu_hold_gyro_var;
    }
    if (acc_s.cwiseAbs().maxCoeff() >= p.acc_range * (1.0 - 1e-9)) {
      flags |= ACC_SATURATED;
      acc_var += p.sat_var;
    }
    Vec3 foot_var[2];
    bool settling[2];
    for (int k = 0; k < 2; ++k) {
      settling[k] = t_ < settle_end_[k];
      const double dtp = std::max(dt, 1e-6);
      if (slip_count_[k] > 0) {
        foot_var[k].setConstant(p.slip_speed * p.slip_speed * dtp);  // per tick: (speed dt)^2
      } else if (settling[k]) {
        const double h = p.td_speed_h, v = p.td_speed_v;
        foot_var[k] = Vec3(h * h * dtp, h * h * dtp, v * v * dtp);
      } else {
        foot_var[k].setZero();
      }
    }
    creep(force_ok ? fvec : nullptr, dt, foot_var);
    propagate(gyro_s, acc_s, dt, acc_var, gyro_var, foot_var);
    for (int k = 0; k < 2; ++k) d_[k] += creep_v_[k] * std::max(dt, 0.0);
    for (int k = 0; k < 2; ++k) {  // a moved centre of pressure: the foothold is another sole point
      if (active_[k]) d_[k] += R_ * (sole_R_[k] * cop_step_[k]);
      cop_step_[k].setZero();
    }
    // contacts: drop, anchor, correct
    const Vec3 w_imu = gyro_s - bg_;
    const double a_lp = std::min(1.0, std::max(dt, 0.0) / p.slip_filter_tau);
    if (!active_[0] && !active_[1]) t_airborne_ = t_;
    // a touchdown from a flight (no foothold within a window before it) settles longer
    const double window = t_ - t_airborne_ < p.touchdown_window ? p.touchdown_window_flight : p.touchdown_window;
    for (int k = 0; k < 2; ++k) {
      if (active_[k] && !stance_[k]) drop_foot(k);
      if (new_contact[k]) {
        anchor_foot(k, y_[k], Sigma_y_[k], p.foothold_init_std * p.foothold_init_std);
        cop_step_[k].setZero();
        flags |= ANCHOR[k];
        settle_end_[k] = t_ + window;
        foot_v_[k].setZero();
        slip_count_[k] = 0;
      }
      if (active_[k]) {
        // kinematic foot velocity (world): v + R (w x y + J qdot)
        Vec3 jq = Jy_[k] * Eigen::Map<const Eigen::VectorXd>(vj, n_);
        const Vec3 vf = v_s_ + R_ * (w_imu.cross(y_[k]) + jq);
        foot_v_[k] += a_lp * (vf - foot_v_[k]);
        flags |= CONTACT[k];
      }
    }
    // slip: a foothold whose innovation fails the gate, or whose kinematic velocity is
    // large, while another foothold agrees with the filter. When every foothold disagrees
    // the filter is the one that is wrong: all are used at full weight.
    int use[2], n_use = 0;
    for (int k = 0; k < 2; ++k)
      if (active_[k] && usable[k]) use[n_use++] = k;
    bool bad[2] = {false, false};
    bool all_bad = n_use > 0;
    for (int i = 0; i < n_use; ++i) {
      const int k = use[i];
      const double d2 = mahalanobis(k, y_[k], Sigma_y_[k]);
      const bool fast = foot_v_[k].norm() > p.slip_foot_speed;
      bad[i] = d2 > p.gate || fast;
      all_bad = all_bad && bad[i];
    }
    all_bad = all_bad && n_use == static_cast<int>(active_[0]) + static_cast<int>(active_[1]);
    for (int i = 0; i < n_use; ++i) {
      const int k = use[i];
      const bool slip = bad[i] && !all_bad;
      Mat3 Sig = Sigma_y_[k];
      if (settling[k]) {  // world-axis (horizontal, vertical) error, into the IMU frame
        const double h = p.td_fk_h, v = p.td_fk_v;
        const Vec3 dg(h * h, h * h, v * v);
        Sig = R_.transpose() * dg.asDiagonal() * R_ + Sigma_y_[k];
      }
      d2_.p[k] = update_foot(k, y_[k], Sig, slip ? p.gate : kInf);
      if (slip) {
        flags |= SLIP[k];
        slip_count_[k] = 3;
      } else if (slip_count_[k] > 0) {
        slip_count_[k] -= 1;
      }
    }
    if (calib_motion_flag_) {  // reported once, when the filter starts
      flags |= CALIB_MOTION;
      calib_motion_flag_ = false;
    }
    output(gyro_s, vj, flags);
    return est_;
  }

  // Where the time goes (docs, tools/bench_estimator.py): median ns of each stage over
  // `repeats` runs on a copy of this estimator (left untouched), with the inputs of one tick:
  // kinematics (and, for comparison, the same with pinocchio's generic algorithms), propagate,
  // the foot corrections (both feet: gate + update), the outputs, and the whole update called
  // from C++ (no Python call overhead).
  py::dict profile(py::handle q_joints, py::handle v_joints, py::handle gyro, py::handle acc, py::handle contact,
                   py::handle ankle_fz, double dt, int repeats) {
    if (!reset_called_ || calibrating_) throw std::runtime_error("profile: reset, and past the calibration, first");
    Estimator w(*this);
    std::vector<double> q(n_);
    read_doubles(q_joints, n_, q.data(), "q_joints");
    Vec3 gy, ac;
    read_doubles(gyro, 3, gy.data(), "gyro");
    read_doubles(acc, 3, ac.data(), "acc");
    const Vec3 zero3[2] = {Vec3::Zero(), Vec3::Zero()};
    std::vector<double> tk, tkp, tp, tu, to, tall;
    Vec3 yb[2], cb;
    Mat3X Jb[2], Jcb;
    using clk = std::chrono::steady_clock;
    auto ns = [](clk::time_point a, clk::time_point b) {
      return static_cast<double>(std::chrono::duration_cast<std::chrono::nanoseconds>(b - a).count());
    };
    // every repetition starts from this tick's filter (mean, covariance, clock)
    const Mat3 R0 = w.R_;
    const Vec3 v0 = w.v_s_, p0 = w.p_s_, d00 = w.d_[0], d01 = w.d_[1], bg0 = w.bg_, ba0 = w.ba_;
    const Mat21 P0 = w.P_;
    const double t00 = w.t_;
    auto restore = [&]() {
      w.R_ = R0; w.v_s_ = v0; w.p_s_ = p0; w.d_[0] = d00; w.d_[1] = d01; w.bg_ = bg0; w.ba_ = ba0;
      w.P_ = P0; w.t_ = t00;
    };
    for (int r = 0; r < repeats; ++r) {
      auto t0 = clk::now();
      w.kinematics(q.data());
      auto t1 = clk::now();
      w.propagate(gy, ac, dt, 0.0, 0.0, zero3);
      auto t2 = clk::now();
      for (int k = 0; k < 2; ++k)
        if (w.active_[k]) {
          volatile double d = w.mahalanobis(k, w.y_[k], w.Sigma_y_[k]);
          (void)d;
          w.update_foot(k, w.y_[k], w.Sigma_y_[k], kInf);
        }
      auto t3 = clk::now();
      w.output(gy, w.v_.data() + 6, 0);
      auto t4 = clk::now();
      restore();
      auto t5 = clk::now();
      w.kinematics_pinocchio(q.data(), yb, Jb, cb, Jcb);
      tkp.push_back(ns(t5, clk::now()));
      tk.push_back(ns(t0, t1));
      tp.push_back(ns(t1, t2));
      tu.push_back(ns(t2, t3));
      to.push_back(ns(t3, t4));
    }
    for (int r = 0; r < repeats; ++r) {
      auto t0 = clk::now();
      w.update(t00 + dt, q_joints, v_joints, gyro, acc, contact, ankle_fz);
      tall.push_back(ns(t0, clk::now()));
      restore();
    }
    auto med = [](std::vector<double>& x) {
      std::nth_element(x.begin(), x.begin() + x.size() / 2, x.end());
      return x[x.size() / 2];
    };
    py::dict d;
    d["kinematics"] = med(tk);
    d["kinematics_pinocchio"] = med(tkp);
    d["propagate"] = med(tp);
    d["feet"] = med(tu);
    d["output"] = med(to);
    d["update_in_cpp"] = med(tall);
    return d;
  }

  // the covariance of the rotation and velocity errors (6 x 6) into ``out`` (a run log's row)
  void rv_covariance(py::array_t<double, py::array::c_style> out) const {
    if (out.ndim() != 2 || out.shape(0) != 6 || out.shape(1) != 6)
      throw std::invalid_argument("rv_covariance: out must be a (6, 6) C-contiguous float64 array");
    auto o = out.mutable_unchecked<2>();
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) o(i, j) = P_(i, j);
  }

  // the filter's mean and covariance (tests, diagnostics)
  py::dict state() const {
    py::dict d;
    auto mat = [](const Mat3& M) {
      py::array_t<double> a({3, 3});
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) a.mutable_at(i, j) = M(i, j);
      return a;
    };
    auto vec = [](const Vec3& v) {
      py::array_t<double> a(3);
      for (int i = 0; i < 3; ++i) a.mutable_at(i) = v[i];
      return a;
    };
    py::array_t<double> P({21, 21}), dd({2, 3});
    for (int i = 0; i < 21; ++i)
      for (int j = 0; j < 21; ++j) P.mutable_at(i, j) = P_(i, j);
    for (int k = 0; k < 2; ++k)
      for (int i = 0; i < 3; ++i) dd.mutable_at(k, i) = d_[k][i];
    d["R"] = mat(R_);
    d["v"] = vec(v_s_);
    d["p"] = vec(p_s_);
    d["d"] = dd;
    d["bg"] = vec(bg_);
    d["ba"] = vec(ba_);
    d["P"] = P;
    d["active"] = py::make_tuple(active_[0], active_[1]);
    d["stance"] = py::make_tuple(stance_[0], stance_[1]);
    return d;
  }

  // -- StateEstimator's tick and log row (viip.estimation.base_state) ----------------------
  // bind_wrapper: its split's rotations (None: the F/T frames are the soles'), the (2,) fz
  // and (2, 3) force and moment buffers the split writes (its own, read back by update), and
  // the Measurement it hands the controller (whose base arrays are this Estimate's).
  void bind_wrapper(py::handle R_fs, py::handle fz, py::handle force, py::handle moment, py::object out) {
    w_rot_ = !R_fs.is_none();
    if (w_rot_) {
      Arr a = Arr::ensure(R_fs);
      if (!a || a.ndim() != 3 || a.shape(0) != 2 || a.shape(1) != 3 || a.shape(2) != 3) {
        PyErr_Clear();
        throw std::invalid_argument("R_fs: must be None or a (2, 3, 3) array (sole <- sensor, left, right)");
      }
      std::copy(a.data(), a.data() + 18, &w_R_[0][0][0]);
    }
    w_fz_ = bind(fz, "fz", 2);
    w_force_ = bind(force, "force", 6);
    w_moment_ = bind(moment, "moment", 6);
    w_out_ = std::move(out);
    w_contact_ = py::make_tuple(true, true);
    for (int f = 0; f < 6; ++f) w_name_[f] = interned(kWrapperNames[f]);
    for (int f = 0; f < kNLog; ++f) l_name_[f] = interned(kLogFields[f].name);
    w_bound_ = true;
  }

  // StateEstimator.__call__ (its call_reference): m's wrenches split, update with both
  // contact flags up (a dropped IMU sample, gyro or acc None, is passed as both None), then
  // out's sensor fields set to m's objects. Returns out.
  py::object tick(py::handle m) {
    if (!w_bound_) throw std::runtime_error("tick: the estimator has no bound wrapper (bind_wrapper)");
    py::object a[6];  // t, q_joints, v_joints, ankle_wrench, imu_gyro, imu_acc
    for (int f = 0; f < 6; ++f) {
      PyObject* o = PyObject_GetAttr(m.ptr(), w_name_[f].ptr());
      if (!o) throw py::error_already_set();
      a[f] = py::reinterpret_steal<py::object>(o);
    }
    const bool drop = a[4].is_none() || a[5].is_none();
    double w[12];
    read_wrench(a[3], w);
    split_wrench(w, w_rot_ ? w_R_ : nullptr, w_fz_.p, w_force_.p, w_moment_.p);
    const double t = PyFloat_AsDouble(a[0].ptr());
    if (t == -1.0 && PyErr_Occurred()) throw py::error_already_set();
    const py::handle none = Py_None;
    update(t, a[1], a[2], drop ? none : a[4], drop ? none : a[5], w_contact_, w_fz_.ref, w_force_.ref,
           w_moment_.ref);
    for (int f = 0; f < 6; ++f)
      if (PyObject_SetAttr(w_out_.ptr(), w_name_[f].ptr(), a[f].ptr()) < 0) throw py::error_already_set();
    return w_out_;
  }

  // StateEstimator.log (its log_reference): the estimate into row i of a run log's buffers B
  // (viip.log.RunLog.buf). The 7 arrays are bound by identity and rebound when any is not the
  // bound one (a growth replaces them); i is checked against their rows (negative: from the
  // end, as numpy indexes).
  void log_row(py::handle B, py::handle i_obj) {
    if (!w_bound_) throw std::runtime_error("log_row: the estimator has no bound wrapper (bind_wrapper)");
    if (!PyDict_Check(B.ptr())) throw py::type_error("B: must be a dict of the run log's arrays (RunLog.buf)");
    PyObject* now[kNLog];
    bool same = true;
    for (int f = 0; f < kNLog; ++f) {
      now[f] = PyDict_GetItemWithError(B.ptr(), l_name_[f].ptr());
      if (!now[f]) {
        if (PyErr_Occurred()) throw py::error_already_set();
        throw py::value_error(std::string("B: has no '") + kLogFields[f].name + "' array (viip.log.ESTIMATE_FIELDS)");
      }
      same = same && now[f] == l_arr_[f].ptr();
    }
    if (!same) bind_log(now);
    const Py_ssize_t i0 = PyNumber_AsSsize_t(i_obj.ptr(), PyExc_IndexError);
    if (i0 == -1 && PyErr_Occurred()) throw py::error_already_set();
    const Py_ssize_t i = i0 < 0 ? i0 + l_rows_ : i0;
    if (i < 0 || i >= l_rows_)
      throw py::index_error("i: row " + std::to_string(i0) + " is outside the log's " + std::to_string(l_rows_) +
                            " rows");
    PyObject* fl = PyObject_GetAttr(est_.ptr(), name_flags_.ptr());
    if (!fl) throw py::error_already_set();
    const long long flags = PyLong_AsLongLong(fl);
    Py_DECREF(fl);
    if (flags == -1 && PyErr_Occurred()) throw py::error_already_set();
    const double* src[6] = {o_pos_.p, o_quat_.p, o_linvel_.p, o_comvel_.p, o_cov_.p, nullptr};
    for (int f = 0; f < 5; ++f) {
      const int n = kLogFields[f].size;
      std::copy(src[f], src[f] + n, static_cast<double*>(l_p_[f]) + i * n);
    }
    double* rv = static_cast<double*>(l_p_[5]) + i * 36;
    for (int r = 0; r < 6; ++r)
      for (int c = 0; c < 6; ++c) rv[6 * r + c] = P_(r, c);
    static_cast<int64_t*>(l_p_[kFlagsField])[i] = static_cast<int64_t>(flags);
  }

 private:
  // the log's arrays now[f] (kLogFields' order) checked and bound; nothing is bound on a refusal
  void bind_log(PyObject* const now[kNLog]) {
    py::object arr[kNLog];
    void* ptr[kNLog];
    Py_ssize_t rows = -1;
    for (int f = 0; f < kNLog; ++f) {
      const LogField& F = kLogFields[f];
      py::handle h = now[f];
      const bool flags = f == kFlagsField;
      const std::string what = std::string("B['") + F.name + "']: ";
      const std::string want = std::string("a writable C-contiguous ") +
                               (flags    ? "int64 array of (N,)"
                                : f == 5 ? "float64 array of (N, 6, 6)"
                                         : "float64 array of (N, " + std::to_string(F.size) + ")");
      if (!py::isinstance<py::array>(h)) throw py::value_error(what + "must be " + want);
      py::array a = py::reinterpret_borrow<py::array>(h);
      const bool dt = a.dtype().equal(flags ? py::dtype::of<int64_t>() : py::dtype::of<double>());
      bool shape = a.ndim() >= 1;
      if (shape && flags) shape = a.ndim() == 1;
      else if (shape && f == 5) shape = a.ndim() == 3 && a.shape(1) == 6 && a.shape(2) == 6;
      else if (shape) shape = a.ndim() == 2 && a.shape(1) == F.size;
      if (!dt || !shape || !(a.flags() & py::array::c_style) || !a.writeable())
        throw py::value_error(what + "must be " + want);
      if (rows >= 0 && a.shape(0) != rows)
        throw py::value_error(what + "has " + std::to_string(a.shape(0)) + " rows, the others " +
                              std::to_string(rows) + ": B's arrays must have the same rows");
      rows = a.shape(0);
      ptr[f] = a.mutable_data();
      arr[f] = std::move(a);
    }
    for (int f = 0; f < kNLog; ++f) {
      l_arr_[f] = std::move(arr[f]);
      l_p_[f] = ptr[f];
    }
    l_rows_ = rows;
  }

  // -- kinematics (BaseEstimator._kinematics) ----------------------------------------------
  // Foot positions and Jacobians in the IMU frame; COG and COG Jacobian in the base frame,
  // with the base at the origin. The Python side runs pinocchio's computeJointJacobians,
  // updateFramePlacements, jacobianCenterOfMass and getFrameJacobian (LOCAL_WORLD_ALIGNED);
  // here the same quantities are written out for this model's joints (1-DOF chains under a
  // free flyer held at the identity), which is 3x faster than the generic algorithms (their
  // joint-variant dispatch and full 6 x nv Jacobians). kinematics_pinocchio() is the
  // generic version; check_kinematics() compares the two (tests/test_estimation_compiled.py).
  //
  //   oM_i = oM_parent (placement_i M_joint(q_i))                    (forward kinematics)
  //   a_i  = oR_i axis_i,  o_i = op_i                                  (joint axis, origin; world)
  //   J_foot[:, j] = a_j x (p_foot - o_j)   (revolute; a_j prismatic), j in the foot's chain
  //   s_i = sum_{subtree(i)} m c,  m_i = sum_{subtree(i)} m           (backward pass)
  //   com = s_0 / M,  J_com[:, i] = a_i x (s_i - m_i o_i) / M  (revolute; m_i a_i / M prismatic)
  //   J_com[:, base] = [m_1 oR_1, -[(s_1 - m_1 o_1) x] oR_1] / M  (the free flyer's 6 columns)
  void setup_kinematics() {
    const int nj = model_.njoints;
    oR_.assign(nj, Mat3::Identity());
    op_.assign(nj, Vec3::Zero());
    ms_.assign(nj, 0.0);
    ss_.assign(nj, Vec3::Zero());
    for (int k = 0; k < 2; ++k) {
      chain_[k].clear();
      for (pin::JointIndex j : model_.supports[foot_joint_[k]])
        if (j >= 2) chain_[k].push_back(static_cast<int>(j));
    }
  }

  void kinematics(const double* qj) {
    const int nj = model_.njoints;
    // forward kinematics (joint 1, the free flyer, at the identity)
    for (int i = 1; i < nj; ++i) {
      const pin::SE3& pl = model_.jointPlacements[i];
      const Mat3& Rp = pl.rotation();
      Mat3 liR;
      Vec3 lip = pl.translation();
      const JKind kind = jkind_[i - 1];
      const double qi = kind == JKind::Free ? 0.0 : qj[model_.idx_qs[i] - 7];
      switch (kind) {
        case JKind::Free:
          liR = Rp;
          break;
        case JKind::RX: {
          double c, sn;
          sin_cos(qi, sn, c);
          liR.col(0) = Rp.col(0);
          liR.col(1) = c * Rp.col(1) + sn * Rp.col(2);
          liR.col(2) = c * Rp.col(2) - sn * Rp.col(1);
          break;
        }
        case JKind::RY: {
          double c, sn;
          sin_cos(qi, sn, c);
          liR.col(0) = c * Rp.col(0) - sn * Rp.col(2);
          liR.col(1) = Rp.col(1);
          liR.col(2) = sn * Rp.col(0) + c * Rp.col(2);
          break;
        }
        case JKind::RZ: {
          double c, sn;
          sin_cos(qi, sn, c);
          liR.col(0) = c * Rp.col(0) + sn * Rp.col(1);
          liR.col(1) = c * Rp.col(1) - sn * Rp.col(0);
          liR.col(2) = Rp.col(2);
          break;
        }
        case JKind::RAxis:
          liR = Rp * Eigen::AngleAxisd(qi, jaxis_[i - 1]).toRotationMatrix();
          break;
        case JKind::Prismatic:
          liR = Rp;
          lip += Rp * (jaxis_[i - 1] * qi);
          break;
      }
      const int par = static_cast<int>(model_.parents[i]);
      oR_[i].noalias() = oR_[par] * liR;
      op_[i] = op_[par];
      op_[i].noalias() += oR_[par] * lip;
    }
    // COG: the subtree sums, leaves first
    for (int i = 0; i < nj; ++i) {
      ms_[i] = 0.0;
      ss_[i].setZero();
    }
    for (int i = nj - 1; i >= 1; --i) {
      const pin::Inertia& I = model_.inertias[i];
      ms_[i] += I.mass();
      ss_[i] += I.mass() * (oR_[i] * I.lever() + op_[i]);
      const int par = static_cast<int>(model_.parents[i]);
      ms_[par] += ms_[i];
      ss_[par] += ss_[i];
    }
    const double M = ms_[0], iM = 1.0 / M;
    com_b_ = ss_[0] * iM;
    {
      const Vec3 s1 = ss_[1] - ms_[1] * op_[1];
      Jcom_.leftCols<3>() = (ms_[1] * iM) * oR_[1];
      Jcom_.middleCols<3>(3).noalias() = -iM * (skew(s1) * oR_[1]);
    }
    for (int i = 2; i < nj; ++i) {
      const Vec3 a = oR_[i] * jaxis_[i - 1];
      const int c = model_.idx_vs[i];
      if (jkind_[i - 1] == JKind::Prismatic) Jcom_.col(c) = (ms_[i] * iM) * a;
      else Jcom_.col(c) = iM * a.cross(ss_[i] - ms_[i] * op_[i]);
    }
    // the soles: position and Jacobian (IMU frame), Sigma_y = J Sigma_q J^T + sigma_fk^2 I
    const double s2 = p_.encoder_std * p_.encoder_std, f2 = p_.fk_std * p_.fk_std;
    for (int k = 0; k < 2; ++k) {
      const int jf = static_cast<int>(foot_joint_[k]);
      const Vec3 pf = op_[jf] + oR_[jf] * foot_place_[k].translation();
      ys_[k].noalias() = R_ib_ * (pf - p_bi_);
      // the sole's z axis and its angular velocity Jacobian (IMU frame): the level start's tilt
      sole_R_[k].noalias() = R_ib_ * (oR_[jf] * foot_place_[k].rotation());
      sole_up_[k] = sole_R_[k].col(2);
      // the foothold: the sole point cop_[k], y = y_sole + R_s c, J = J_sole - [R_s c x] J_w
      const Vec3 r = sole_R_[k] * cop_[k];
      y_[k] = ys_[k] + r;
      Mat3 S = Mat3::Zero();
      for (int j : chain_[k]) {
        const Vec3 a = oR_[j] * jaxis_[j - 1];
        const bool prismatic = jkind_[j - 1] == JKind::Prismatic;
        const Vec3 col = prismatic ? a : Vec3(a.cross(pf - op_[j]));
        const Vec3 cs = R_ib_ * col;
        const int c = model_.idx_vs[j] - 6;
        Js_[k].col(c) = cs;
        if (prismatic) Jw_[k].col(c).setZero();
        else Jw_[k].col(c).noalias() = R_ib_ * a;
        const Vec3 cy = cs - r.cross(Vec3(Jw_[k].col(c)));
        Jy_[k].col(c) = cy;
        S.noalias() += cy * cy.transpose();
      }
      S *= s2;
      S.diagonal().array() += f2;
      Sigma_y_[k] = S;
    }
  }

  // The same with pinocchio's algorithms (what BaseEstimator._kinematics calls), into the
  // given outputs: y (2 x 3), Jy (2 x 3 x n), com (3), Jcom (3 x nv).
  void kinematics_pinocchio(const double* qj, Vec3 y[2], Mat3X Jy[2], Vec3& com, Mat3X& Jcom) {
    std::copy(qj, qj + n_, q_.data() + 7);
    pin::computeJointJacobians(model_, data_, q_);
    pin::jacobianCenterOfMass(model_, data_, false);
    com = data_.com[0];
    Jcom = data_.Jcom;
    for (int k = 0; k < 2; ++k) {
      const pin::SE3 oMf = data_.oMi[foot_joint_[k]] * foot_place_[k];
      y[k] = R_ib_ * (oMf.translation() - p_bi_);
      J6_.setZero();
      pin::getFrameJacobian(model_, data_, foot_joint_[k], foot_place_[k], pin::LOCAL_WORLD_ALIGNED, J6_);
      Jy[k] = R_ib_ * J6_.topRightCorner(3, n_);
    }
  }

 public:
  // max |hand-written - pinocchio| of (y, Jy, com, Jcom) at q_joints (the estimator's own
  // kinematics buffers are left as they were)
  py::dict check_kinematics(py::handle q_joints) {
    std::vector<double> q(n_);
    read_doubles(q_joints, n_, q.data(), "q_joints");
    const Vec3 y0[2] = {y_[0], y_[1]}, ys0[2] = {ys_[0], ys_[1]}, c0 = com_b_;
    const Mat3 S0[2] = {Sigma_y_[0], Sigma_y_[1]};
    const Mat3X J0[2] = {Jy_[0], Jy_[1]}, Js0[2] = {Js_[0], Js_[1]}, Jc0 = Jcom_;
    kinematics(q.data());
    Vec3 y[2], com;
    Mat3X Jy[2], Jcom;
    kinematics_pinocchio(q.data(), y, Jy, com, Jcom);
    py::dict d;
    d["y"] = std::max((y[0] - ys_[0]).cwiseAbs().maxCoeff(), (y[1] - ys_[1]).cwiseAbs().maxCoeff());
    d["Jy"] = std::max((Jy[0] - Js_[0]).cwiseAbs().maxCoeff(), (Jy[1] - Js_[1]).cwiseAbs().maxCoeff());
    d["com"] = (com - com_b_).cwiseAbs().maxCoeff();
    d["Jcom"] = (Jcom - Jcom_).cwiseAbs().maxCoeff();
    y_[0] = y0[0]; y_[1] = y0[1]; ys_[0] = ys0[0]; ys_[1] = ys0[1]; com_b_ = c0;
    Sigma_y_[0] = S0[0]; Sigma_y_[1] = S0[1];
    Jy_[0] = J0[0]; Jy_[1] = J0[1]; Js_[0] = Js0[0]; Js_[1] = Js0[1]; Jcom_ = Jc0;
    return d;
  }

 private:
  // -- calibration ------------------------------------------------------------------------
  // Average still samples; one far from the running mean restarts the average.
  void accumulate(const Vec3& gyro, const Vec3& acc) {
    if (n_cal_ >= 1) {
      const double n = static_cast<double>(n_cal_);
      double mg = 0.0, ma = 0.0;
      for (int i = 0; i < 3; ++i) {
        mg = std::max(mg, std::abs(gyro[i] - sum_g_[i] / n));
        ma = std::max(ma, std::abs(acc[i] - sum_a_[i] / n));
      }
      if (mg > p_.calib_gyro_motion || ma > p_.calib_acc_motion) {
        calib_motion_ = true;
        sum_g_.setZero();
        sum_a_.setZero();
        sum_f_[0].setZero();
        sum_f_[1].setZero();
        n_cal_ = 0;
        cal_ticks_ = 0;
      }
    }
    sum_g_ += gyro;
    sum_a_ += acc;
    n_cal_ += 1;
  }

  // The footholds' sole points this tick and their change (BaseEstimator._centre_of_pressure,
  // viip.estimation.cop.sole_cop): the centre of pressure of each sole carrying more than
  // fz_off, from the F/T wrench (sensor frame, at its origin), clamped into the sole's
  // rectangle; a sole at or below fz_off keeps its point.
  void centre_of_pressure(const double* f, const double* m) {
    for (int k = 0; k < 2; ++k) {
      if (!(f[3 * k + 2] > p_.fz_off)) continue;
      const Vec3 fk(f[3 * k], f[3 * k + 1], f[3 * k + 2]), mk(m[3 * k], m[3 * k + 1], m[3 * k + 2]);
      const Vec3 fs = ft_R_[k] * fk, ns = ft_R_[k] * mk;
      if (!(fs[2] > 0.0)) continue;
      const Vec3& r = ft_r_[k];
      const double mx = ns[0] + r[1] * fs[2] - r[2] * fs[1];
      const double my = ns[1] + r[2] * fs[0] - r[0] * fs[2];
      double cx = -my / fs[2], cy = mx / fs[2];
      if (has_half_[k]) {
        cx = std::min(std::max(cx, -half_[k][0]), half_[k][0]);
        cy = std::min(std::max(cy, -half_[k][1]), half_[k][1]);
      }
      const Vec3 c(cx, cy, 0.0);
      cop_step_[k] += c - cop_[k];
      cop_[k] = c;
    }
  }

  // The active footholds' creep velocities (BaseEstimator._creep, viip.estimation.creep):
  // u = -c_t (I - e_z e_z^T) R R_s (f - f_0), and their uncertainty on the horizontal axes of
  // foot_var, (rel |u|)^2 T_s + (c_t sigma_f)^2 dt.
  void creep(const double* f, double dt, Vec3 foot_var[2]) {
    creep_v_[0].setZero();
    creep_v_[1].setZero();
    if (f == nullptr || !(p_.foothold_creep > 0.0) || !(dt > 0)) return;
    for (int k = 0; k < 2; ++k) {
      if (!active_[k]) continue;
      const Mat3& Rs = sole_R_[k];
      const double fx = f[3 * k] - ft_offset_[k][0], fy = f[3 * k + 1] - ft_offset_[k][1],
                   fz = f[3 * k + 2] - ft_offset_[k][2];
      Vec3& out = creep_v_[k];
      for (int i = 0; i < 2; ++i) {
        const double a = R_(i, 0) * Rs(0, 0) + R_(i, 1) * Rs(1, 0) + R_(i, 2) * Rs(2, 0);
        const double b = R_(i, 0) * Rs(0, 1) + R_(i, 1) * Rs(1, 1) + R_(i, 2) * Rs(2, 1);
        const double c = R_(i, 0) * Rs(0, 2) + R_(i, 1) * Rs(1, 2) + R_(i, 2) * Rs(2, 2);
        out[i] = -p_.foothold_creep * (a * fx + b * fy + c * fz);
      }
      out[2] = 0.0;
      const double u = std::sqrt(out[0] * out[0] + out[1] * out[1]);
      const double sr = p_.creep_rel_std * u, w = p_.foothold_creep * p_.ft_force_std;
      const double q = sr * sr * p_.creep_support_time + w * w * dt;
      foot_var[k][0] += q;
      foot_var[k][1] += q;
    }
  }

  // IMU rotation (world <- IMU) with its z axis along f and the given base heading
  Mat3 tilt_rotation(const Vec3& f) const {
    const Vec3 u = f / f.norm();
    const double fx = u.x(), fy = u.y(), fz = u.z();
    const double roll = std::atan2(fy, fz);
    const double pitch = std::atan2(-fx, std::hypot(fy, fz));
    const double cr = std::cos(roll), sr = std::sin(roll), cp = std::cos(pitch), sp = std::sin(pitch);
    Mat3 R;
    R << cp, sp * sr, sp * cr, 0.0, cr, -sr, -sp, cp * sr, cp * cr;  // Ry(pitch) Rx(roll)
    const Mat3 Rb = R * R_ib_;
    return rot_z(yaw0_ - yaw_of(Rb)) * R;
  }

  // World z in the IMU frame if both soles lie flat on a level floor (BaseEstimator._level_up)
  Vec3 level_up() const {
    const Vec3 u = sole_up_[0] + sole_up_[1];
    return u / u.norm();
  }

  // Initial mean and covariance (docs/estimation.md, "Calibration")
  void start_filter(const Vec3& f, const Vec3& gyro_mean, double T) {
    const Params& p = p_;
    P_.setZero();
    if (p.level_start) {
      start_level(f, gyro_mean, T);
      return;
    }
    const Mat3 R = tilt_rotation(f);
    const double fn = f.norm();
    const Vec3 u = f / fn;  // world z in the IMU frame
    R_ = R;
    v_s_.setZero();
    ba_ = u * (fn - p.g_norm);
    double var_g, var_n;
    if (T >= p.calib_min_time) {
      bg_ = gyro_mean;
      var_g = p.gyro_noise * p.gyro_noise / T + p.gyro_bias_rw * p.gyro_bias_rw * T +
              p.calib_gyro_floor * p.calib_gyro_floor;
      var_n = p.acc_noise * p.acc_noise / T + p.calib_acc_floor * p.calib_acc_floor;
    } else {
      bg_.setZero();
      var_g = p.gyro_bias_spread * p.gyro_bias_spread;
      var_n = p.acc_noise * p.acc_noise / std::max(T, 1e-3);  // BaseEstimator._dt_nominal
    }
    const double var_b = p.acc_bias_bound * p.acc_bias_bound / 3.0;
    // tilt error xi_R = A w, bias error zeta_a = u u^T n - (I - u u^T) b_a, w = b_a + n
    Mat3 A0;
    A0 << 0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0;
    const Mat3 A = A0 * R / p.g_norm;
    const Mat3 Pu = u * u.transpose();
    const Mat3 Ph = Mat3::Identity() - Pu;
    const Mat3 I3 = Mat3::Identity();
    P_.block<3, 3>(kR, kR) = (var_b + var_n) * (A * A.transpose());
    P_(2, 2) += p.yaw0_std * p.yaw0_std;
    P_.block<3, 3>(kR, kBA) = A * (-var_b * Ph + var_n * Pu);
    P_.block<3, 3>(kBA, kR) = P_.block<3, 3>(kR, kBA).transpose();
    P_.block<3, 3>(kBA, kBA) = var_b * Ph + var_n * Pu + 1e-10 * I3;
    P_.block<3, 3>(kR, kR) += 1e-10 * I3;
    P_.block<3, 3>(kBG, kBG) = var_g * I3;
    P_.block<3, 3>(kV, kV) = p.v0_std * p.v0_std * I3;
    P_.block<3, 3>(kP, kP) = p.p0_std * p.p0_std * I3;
    start_position_and_feet(R);
  }

  // start_filter on a level floor (BaseEstimator._start_level): the tilt from the soles, its
  // error the encoders' through the soles' angular Jacobians plus level_tilt_std; the whole
  // accelerometer bias b_a = f - g R^T e_z, its error zeta_a = n - g R^T [e_z x] xi_R
  void start_level(const Vec3& f, const Vec3& gyro_mean, double T) {
    const Params& p = p_;
    const Mat3 R = tilt_rotation(level_up());
    R_ = R;
    v_s_.setZero();
    ba_ = f - p.g_norm * R.row(2).transpose();
    const bool long_enough = T >= p.calib_min_time;
    double var_g;
    if (long_enough) {
      bg_ = gyro_mean;
      var_g = p.gyro_noise * p.gyro_noise / T + p.gyro_bias_rw * p.gyro_bias_rw * T +
              p.calib_gyro_floor * p.calib_gyro_floor;
    } else {
      bg_.setZero();
      var_g = p.gyro_bias_spread * p.gyro_bias_spread;
    }
    const double var_n = p.acc_noise * p.acc_noise / std::max(T, 1e-3) + p.calib_acc_floor * p.calib_acc_floor;
    const Mat3 S_enc = R * (Jw_[0] * Jw_[0].transpose() + Jw_[1] * Jw_[1].transpose()) * R.transpose() *
                       (0.25 * p.encoder_std * p.encoder_std);
    Mat3 PRR = Mat3::Zero();
    PRR(0, 0) = PRR(1, 1) = p.level_tilt_std * p.level_tilt_std;
    PRR(2, 2) = p.yaw0_std * p.yaw0_std;
    PRR.topLeftCorner<2, 2>() += S_enc.topLeftCorner<2, 2>();
    const Mat3 B = -p.g_norm * R.transpose() * skew(Vec3(0.0, 0.0, 1.0));  // d zeta_a / d xi_R
    const Mat3 I3 = Mat3::Identity();
    P_.block<3, 3>(kR, kR) = PRR;
    P_.block<3, 3>(kBA, kR) = B * PRR;
    P_.block<3, 3>(kR, kBA) = P_.block<3, 3>(kBA, kR).transpose();
    P_.block<3, 3>(kBA, kBA) = var_n * I3 + B * PRR * B.transpose();
    P_.block<3, 3>(kBG, kBG) = var_g * I3;
    P_.block<3, 3>(kV, kV) = p.v0_std * p.v0_std * I3;
    P_.block<3, 3>(kP, kP) = p.p0_std * p.p0_std * I3;
    start_position_and_feet(R);
  }

  // The start's position (and its covariance's tilt terms) and the footholds
  void start_position_and_feet(const Mat3& R) {
    const Params& p = p_;
    // position: the soles stayed where they were at reset: p = p(reset) + R (mean y(reset) - mean y)
    const Mat3 Rb = R * R_ib_;
    Vec3 p_reset = Vec3::Zero();
    if (has_guess_) {
      p_reset = pos_guess_ + Rb * p_bi_;
    } else {
      p_reset[2] = -((R.row(2).dot(y_reset_[0]) + R.row(2).dot(y_reset_[1])) / 2.0);
    }
    p_s_ = p_reset + R * ((y_reset_[0] + y_reset_[1]) / 2.0 - (ys_[0] + ys_[1]) / 2.0);
    // the invariant position error xi_p = (p_hat - p) + [p x] xi_R carries the tilt error
    const Mat3 Sp = skew(p_s_);
    const Mat3x21 rowR = P_.middleRows<3>(kR);
    P_.middleRows<3>(kP) += Sp * rowR;
    P_.middleCols<3>(kP) = P_.middleRows<3>(kP).transpose();
    P_.block<3, 3>(kP, kP) += Sp * P_.block<3, 3>(kR, kR) * Sp.transpose();
    active_[0] = active_[1] = false;
    const bool none = !(stance_[0] || stance_[1]);  // no debounced contact yet: both soles are down
    for (int k = 0; k < 2; ++k) {
      if (stance_[k] || none) {
        anchor_foot(k, y_[k], Sigma_y_[k], p.foothold_init_std * p.foothold_init_std);
        cop_step_[k].setZero();
        stance_[k] = true;
      }
    }
    calibrating_ = false;
  }

  // -- the filter (InvariantEKF) -----------------------------------------------------------
  // One IMU step over dt with the sample held: the mean (ekf.propagate_mean), then
  // P <- Phi P Phi^T + Q with Phi = I + F (ekf.transition_matrix), F's nonzero 3x3 blocks
  //   F[v,R] = [g x] dt,  F[p,R] = [g x] dt^2/2,  F[p,v] = dt I,
  //   F[x,bg] = -Gg_x (x = R, v, p, active d_k; Gg_R = M, Gg_x = [x+ x] M, M = R+ J_r(w dt) dt),
  //   F[v,ba] = -R- dt,  F[p,ba] = -R- dt^2/2,
  // applied as block-row operations (below).
  void propagate(const Vec3& gyro, const Vec3& acc, double dt, double acc_extra, double gyro_extra,
                 const Vec3 foot_extra[2]) {
    if (!(dt > 0)) return;
    const Vec3 w = gyro - bg_, a = acc - ba_;
    const Mat3 Rm = R_;
    const Vec3 acc_w = Rm * a + g_;
    p_s_ += v_s_ * dt;
    p_s_ += (0.5 * dt * dt) * acc_w;
    v_s_ += acc_w * dt;
    const Vec3 wdt = w * dt;
    R_ = Rm * so3_exp(wdt);
    // Gg: the bias-gyro columns (negated) and the gyro noise's input matrix
    const Mat3 M = R_ * right_jacobian(wdt) * dt;
    Mat3 Gg[5];
    Gg[0] = M;
    Gg[1] = skew(v_s_) * M;
    Gg[2] = skew(p_s_) * M;
    const bool act[5] = {true, true, true, active_[0], active_[1]};
    for (int k = 0; k < 2; ++k) Gg[3 + k] = active_[k] ? Mat3(skew(d_[k]) * M) : Mat3::Zero();
    const Mat3 Gdt = Gx_ * dt, Gdt2 = Gx_ * (0.5 * dt * dt);
    const Mat3 Ra = Rm * -dt, Ra2 = Rm * (-0.5 * dt * dt);
    // Phi P by rows, then the same row operations on its transpose: Phi (Phi P)^T = Phi P Phi^T
    // (P symmetric). Each pass updates p first (it reads R, v, bg, ba), then v (R, bg, ba),
    // R (bg), the active d_k (bg); the bias rows do not change. Inactive footholds' rows and
    // columns are zero and stay zero.
    for (int pass = 0; pass < 2; ++pass) {
      const Mat3x21 rR = P_.middleRows<3>(kR), rv = P_.middleRows<3>(kV), rg = P_.middleRows<3>(kBG),
                    ra = P_.middleRows<3>(kBA);
      P_.middleRows<3>(kP).noalias() += Gdt2.lazyProduct(rR) + dt * rv - Gg[2].lazyProduct(rg) + Ra2.lazyProduct(ra);
      P_.middleRows<3>(kV).noalias() += Gdt.lazyProduct(rR) - Gg[1].lazyProduct(rg) + Ra.lazyProduct(ra);
      P_.middleRows<3>(kR).noalias() -= Gg[0].lazyProduct(rg);
      for (int k = 0; k < 2; ++k)
        if (active_[k]) P_.middleRows<3>(kD[k]).noalias() -= Gg[3 + k].lazyProduct(rg);
      if (pass == 0) P_.transposeInPlace();
    }
    // + Q: the gyro white noise enters as -zeta_g: Gg (sg^2 / dt) Gg^T (rows R..d_R)
    const double qg = (p_.gyro_noise * p_.gyro_noise + gyro_extra) / dt;
    for (int i = 0; i < 5; ++i) {
      if (!act[i]) continue;
      for (int j = 0; j <= i; ++j) {
        if (!act[j]) continue;
        const Mat3 B = qg * (Gg[i] * Gg[j].transpose());
        P_.block<3, 3>(3 * i, 3 * j) += B;
        if (j != i) P_.block<3, 3>(3 * j, 3 * i) += B.transpose();
      }
    }
    // the accelerometer's: qa [dt I, dt^2/2 I; dt^2/2 I, dt^3/4 I] on (v, p); the random walks
    const double qa = p_.acc_noise * p_.acc_noise + acc_extra;
    const double qbg = p_.gyro_bias_rw * p_.gyro_bias_rw * dt, qba = p_.acc_bias_rw * p_.acc_bias_rw * dt;
    for (int i = 0; i < 3; ++i) {
      P_(3 + i, 3 + i) += qa * dt;
      P_(3 + i, 6 + i) += 0.5 * qa * dt * dt;
      P_(6 + i, 3 + i) += 0.5 * qa * dt * dt;
      P_(6 + i, 6 + i) += 0.25 * qa * dt * dt * dt;
      P_(15 + i, 15 + i) += qbg;
      P_(18 + i, 18 + i) += qba;
    }
    const double sd2 = p_.foothold_rw * p_.foothold_rw;
    for (int k = 0; k < 2; ++k)
      if (active_[k])
        for (int i = 0; i < 3; ++i) P_(kD[k] + i, kD[k] + i) += (sd2 + foot_extra[k][i]) * dt;
  }

  // A new foothold at d_k = p + R y: xi_dk = xi_p + R nu, so its rows copy those of p plus
  // R Sigma_y R^T + extra_var I on the diagonal block.
  void anchor_foot(int k, const Vec3& y, const Mat3& Sigma_y, double extra_var) {
    const int dk = kD[k];
    d_[k] = p_s_ + R_ * y;
    P_.middleRows<3>(dk) = P_.middleRows<3>(kP);
    P_.middleCols<3>(dk) = P_.middleCols<3>(kP);
    P_.block<3, 3>(dk, dk) = P_.block<3, 3>(kP, kP) + R_ * Sigma_y * R_.transpose() + extra_var * Mat3::Identity();
    active_[k] = true;
  }

  // Marginalize a foothold out: its rows and columns vanish.
  void drop_foot(int k) {
    P_.middleRows<3>(kD[k]).setZero();
    P_.middleCols<3>(kD[k]).setZero();
    active_[k] = false;
  }

  // Squared Mahalanobis distance of foot k's innovation z = R y - d_k + p (no update)
  double mahalanobis(int k, const Vec3& y, const Mat3& Sigma_y) const {
    const int dk = kD[k];
    const Vec3 z = R_ * y - d_[k] + p_s_;
    const Mat3 S = P_.block<3, 3>(kP, kP) - P_.block<3, 3>(kP, dk) - P_.block<3, 3>(dk, kP) +
                   P_.block<3, 3>(dk, dk) + R_ * Sigma_y * R_.transpose();
    return z.dot(inv3(S) * z);
  }

  // Correct with foot k (H = [0, 0, I, -I at d_k, 0, 0, 0]): S = H P H^T + N, K = P H^T S^-1,
  // delta = K z, P <- P - K (P H^T)^T (symmetrized); beyond the gate N is scaled by d2 / gate.
  double update_foot(int k, const Vec3& y, const Mat3& Sigma_y, double gate) {
    const int dk = kD[k];
    Vec3 z = R_ * y;
    z -= d_[k];
    z += p_s_;
    const Mat3 N = R_ * Sigma_y * R_.transpose();
    // (P H^T)^T = H P: rows p minus rows d_k (P symmetric; ekf.py takes the columns)
    const Mat3x21 HP = P_.middleRows<3>(kP) - P_.middleRows<3>(dk);
    Mat3 S = HP.middleCols<3>(kP) - HP.middleCols<3>(dk);
    S += N;
    Mat3 Si = inv3(S);
    const double d2 = z.dot(Si * z);
    if (d2 > gate) {
      S -= N;
      S += N * (d2 / gate);
      Si = inv3(S);
    }
    // K = P H^T S^-1, stored transposed: K^T = S^-T H P
    const Mat3x21 Kt = Si.transpose().lazyProduct(HP);
    const Vec21 delta = Kt.transpose() * z;
    P_.noalias() -= Kt.transpose().lazyProduct(HP);
    // symmetrize (rounding): (P + P^T) / 2
    for (int i = 0; i < 21; ++i)
      for (int j = i + 1; j < 21; ++j) P_(i, j) = P_(j, i) = (P_(i, j) + P_(j, i)) * 0.5;
    apply_correction(delta);
    return d2;
  }

  // X <- exp(-delta) X, theta <- theta - delta_theta (delta estimates xi)
  void apply_correction(const Vec21& delta) {
    const Vec3 phi = -delta.segment<3>(kR);
    const Mat3 E = so3_exp(phi);
    const Mat3 Jl = left_jacobian(phi);
    R_ = E * R_;
    v_s_ = E * v_s_ - Jl * delta.segment<3>(kV);
    p_s_ = E * p_s_ - Jl * delta.segment<3>(kP);
    for (int k = 0; k < 2; ++k)
      if (active_[k]) d_[k] = E * d_[k] - Jl * delta.segment<3>(kD[k]);
    bg_ -= delta.segment<3>(kBG);
    ba_ -= delta.segment<3>(kBA);
  }

  // -- outputs ----------------------------------------------------------------------------
  // During the calibration: still, tilt from the running accelerometer mean.
  void stationary_output() {
    const Vec3 f = n_cal_ ? Vec3(sum_a_ / static_cast<double>(n_cal_)) : acc_good_;
    const Mat3 R = tilt_rotation(p_.level_start ? level_up() : f);
    const Mat3 Rb = R * R_ib_;
    MapRMat3(o_rot_.p) = Rb;
    quat_xyzw(Rb, o_quat_.p);
    MapVec3 pos(o_pos_.p);
    if (has_guess_) {
      pos = pos_guess_;
    } else {
      pos.setZero();
      pos[2] = -((R.row(2).dot(ys_[0]) + R.row(2).dot(ys_[1])) / 2.0) - Rb.row(2).dot(p_bi_);
    }
    MapVec3(o_linvel_.p).setZero();
    MapVec3(o_angvel_.p).setZero();
    MapVec3(o_com_.p) = pos + Rb * com_b_;
    MapVec3(o_comvel_.p).setZero();
    for (int i = 0; i < 21; ++i) o_cov_.p[i] = std::numeric_limits<double>::quiet_NaN();
    o_contact_[0] = o_contact_[1] = true;
    set_t();
  }

  void output(const Vec3& gyro, const double* vj, long flags) {
    const Mat3 Rb = R_ * R_ib_;
    MapRMat3(o_rot_.p) = Rb;
    quat_xyzw(Rb, o_quat_.p);
    const Vec3 w_b = R_bi_ * (gyro - bg_);  // base angular velocity, base frame
    const Vec3 w_w = Rb * w_b;
    const Vec3 r = Rb * p_bi_;
    const Vec3 pos = p_s_ - r;
    const Vec3 lin = v_s_ - w_w.cross(r);
    MapVec3(o_pos_.p) = pos;
    MapVec3(o_linvel_.p) = lin;
    MapVec3(o_angvel_.p) = w_b;
    v_.head<3>().noalias() = Rb.transpose() * lin;
    v_.segment<3>(3) = w_b;
    if (vj != v_.data() + 6) std::copy(vj, vj + n_, v_.data() + 6);
    MapVec3(o_com_.p) = pos + Rb * com_b_;
    const Vec3 cv = Jcom_ * v_;
    MapVec3(o_comvel_.p) = Rb * cv;
    for (int i = 0; i < 21; ++i) o_cov_.p[i] = P_(i, i);
    o_contact_[0] = active_[0];
    o_contact_[1] = active_[1];
    set_t();
    set_flags(flags);
  }

  void set_t() {
    py::object v = py::float_(t_);
    if (PyObject_SetAttr(est_.ptr(), name_t_.ptr(), v.ptr()) < 0) throw py::error_already_set();
  }
  void set_flags(long flags) {
    py::object v = py::int_(flags);
    if (PyObject_SetAttr(est_.ptr(), name_flags_.ptr(), v.ptr()) < 0) throw py::error_already_set();
  }

  Params p_;
  pin::Model model_;
  pin::Data data_;
  int nv_ = 0, n_ = 0;
  pin::JointIndex foot_joint_[2] = {0, 0};
  pin::SE3 foot_place_[2];
  Vec3 g_ = Vec3::Zero();
  Mat3 Gx_ = Mat3::Zero();
  Mat3 R_bi_ = Mat3::Identity(), R_ib_ = Mat3::Identity();
  Vec3 p_bi_ = Vec3::Zero();
  // kinematics
  Eigen::VectorXd q_, v_, qj_in_, vj_in_;
  Eigen::Matrix<double, 6, Eigen::Dynamic> J6_;
  Vec3 y_[2], ys_[2], y_reset_[2];  // the footholds' points, the sole origins (IMU frame)
  Mat3 Sigma_y_[2];
  Mat3X Jy_[2];
  Mat3X Js_[2];   // the sole origins' position Jacobians (IMU frame, joint columns)
  // the foothold at the centre of pressure: the F/T frames in the sole frames (sole <- sensor),
  // the soles' half extents, the sole points in use (sole frame) and their change this tick
  Mat3 ft_R_[2] = {Mat3::Identity(), Mat3::Identity()};
  Vec3 ft_r_[2] = {Vec3::Zero(), Vec3::Zero()};
  bool has_half_[2] = {false, false};
  double half_[2][2] = {{0.0, 0.0}, {0.0, 0.0}};
  Vec3 cop_[2] = {Vec3::Zero(), Vec3::Zero()}, cop_step_[2] = {Vec3::Zero(), Vec3::Zero()};
  Mat3X Jw_[2];   // the soles' angular velocity Jacobians (IMU frame, joint columns)
  Vec3 sole_up_[2];
  Mat3 sole_R_[2];  // IMU <- sole
  Vec3 com_b_ = Vec3::Zero();
  Mat3X Jcom_;
  std::vector<JKind> jkind_;        // joints 1..njoints-1
  std::vector<Vec3> jaxis_;         // their axes in the joint frame
  std::vector<int> chain_[2];       // the joints moving each sole (after the free flyer)
  std::vector<Mat3> oR_;            // forward kinematics, per joint (world = base frame)
  std::vector<Vec3> op_;
  std::vector<double> ms_;          // subtree masses
  std::vector<Vec3> ss_;            // subtree first mass moments, sum m c
  // the filter: mean (R, v, p, d, bg, ba), covariance, footholds in use
  Mat3 R_ = Mat3::Identity();
  Vec3 v_s_ = Vec3::Zero(), p_s_ = Vec3::Zero(), bg_ = Vec3::Zero(), ba_ = Vec3::Zero();
  Vec3 d_[2] = {Vec3::Zero(), Vec3::Zero()};
  Mat21 P_ = Mat21::Zero();
  bool active_[2] = {false, false};
  // the estimator's logic
  double t_ = 0.0, t0_ = 0.0, yaw0_ = 0.0;
  bool has_guess_ = false;
  Vec3 pos_guess_ = Vec3::Zero();
  Vec3 sum_g_ = Vec3::Zero(), sum_a_ = Vec3::Zero();
  Vec3 sum_f_[2] = {Vec3::Zero(), Vec3::Zero()};      // the ankle forces summed in the calibration
  Vec3 ft_offset_[2] = {Vec3::Zero(), Vec3::Zero()};  // their tangential offsets
  Vec3 creep_v_[2] = {Vec3::Zero(), Vec3::Zero()};    // the footholds' creep velocities (world)
  long n_cal_ = 0, cal_ticks_ = 0;
  bool calib_motion_ = false, calib_motion_flag_ = false, calibrating_ = false, reset_called_ = false;
  bool stance_[2] = {false, false};
  long on_count_[2] = {0, 0}, off_count_[2] = {0, 0}, slip_count_[2] = {0, 0};
  double settle_end_[2] = {-kInf, -kInf};  // when each foothold's touchdown window ends
  double t_airborne_ = -kInf;               // the last tick with no foothold in use
  Vec3 foot_v_[2] = {Vec3::Zero(), Vec3::Zero()};
  Vec3 gyro_good_ = Vec3::Zero(), acc_good_ = Vec3::Zero();
  // the Estimate
  Buf o_pos_, o_quat_, o_linvel_, o_angvel_, o_rot_, o_com_, o_comvel_, o_cov_, d2_;
  py::object o_contact_ref_;
  bool* o_contact_ = nullptr;
  py::object est_;
  py::str name_t_, name_flags_;
  // StateEstimator's (bind_wrapper): the split's rotations and buffers, its Measurement, the
  // attribute names tick reads and sets; the log's bound arrays (log_row)
  static constexpr const char* kWrapperNames[6] = {"t", "q_joints", "v_joints", "ankle_wrench", "imu_gyro",
                                                   "imu_acc"};
  bool w_bound_ = false, w_rot_ = false;
  double w_R_[2][3][3] = {};
  Buf w_fz_, w_force_, w_moment_;
  py::object w_out_, w_contact_;
  py::str w_name_[6];
  py::str l_name_[kNLog];
  py::object l_arr_[kNLog];
  void* l_p_[kNLog] = {};
  Py_ssize_t l_rows_ = 0;
};

namespace {

PyObject* g_linalg_error = nullptr;  // numpy.linalg.LinAlgError (a reference kept for the process)

// the per-tick entry points' errors, raised as pybind11 would
template <class F>
PyObject* guarded(F&& f) {
  try {
    return f();
  } catch (py::error_already_set& x) {
    x.restore();
  } catch (const py::builtin_exception& x) {
    x.set_error();
  } catch (const Singular& x) {
    PyErr_SetString(g_linalg_error, x.what());
  } catch (const std::invalid_argument& x) {
    PyErr_SetString(PyExc_ValueError, x.what());
  } catch (const std::exception& x) {
    PyErr_SetString(PyExc_RuntimeError, x.what());
  }
  return nullptr;
}

// update(estimator, t, q_joints, v_joints, gyro, acc, contact, ankle_fz): Estimator.update
// as a plain METH_FASTCALL function. pybind11's dispatcher allocates two small vectors on
// every call; this entry point allocates nothing (and saves ~0.3 us), which is what the
// per-tick path (CompiledEstimator.update) calls. Errors are raised as pybind11 would.
PyObject* fast_update(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs < 8 || nargs > 10) {
    PyErr_SetString(PyExc_TypeError,
                    "update(estimator, t, q_joints, v_joints, gyro, acc, contact, ankle_fz[, ankle_force[, "
                    "ankle_moment]]): 8 to 10 arguments");
    return nullptr;
  }
  return guarded([&]() -> PyObject* {
    Estimator* e = py::cast<Estimator*>(py::handle(args[0]));
    const double t = PyFloat_AsDouble(args[1]);
    if (t == -1.0 && PyErr_Occurred()) return nullptr;
    return e->update(t, args[2], args[3], args[4], args[5], args[6], args[7],
                     nargs >= 9 ? py::handle(args[8]) : py::handle(Py_None),
                     nargs == 10 ? py::handle(args[9]) : py::handle(Py_None))
        .release()
        .ptr();
  });
}

// tick(estimator, m) -> out: StateEstimator.__call__ on this filter (Estimator.tick), in the
// same style: one C call per control tick, nothing allocated
PyObject* fast_tick(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 2) {
    PyErr_SetString(PyExc_TypeError, "tick(estimator, measurement): 2 arguments");
    return nullptr;
  }
  return guarded([&]() -> PyObject* {
    return py::cast<Estimator*>(py::handle(args[0]))->tick(args[1]).release().ptr();
  });
}

// log_row(estimator, B, i): StateEstimator.log on this filter (Estimator.log_row)
PyObject* fast_log_row(PyObject*, PyObject* const* args, Py_ssize_t nargs) {
  if (nargs != 3) {
    PyErr_SetString(PyExc_TypeError, "log_row(estimator, B, i): 3 arguments");
    return nullptr;
  }
  return guarded([&]() -> PyObject* {
    py::cast<Estimator*>(py::handle(args[0]))->log_row(args[1], args[2]);
    Py_RETURN_NONE;
  });
}

PyMethodDef fast_update_def = {"update", viip::fastcall::method(fast_update),
                               METH_FASTCALL,
                               "update(estimator, t, q_joints, v_joints, gyro, acc, contact, ankle_fz) -> Estimate"};
PyMethodDef fast_tick_def = {"tick", viip::fastcall::method(fast_tick),
                             METH_FASTCALL, "tick(estimator, measurement) -> the bound Measurement"};
PyMethodDef fast_log_row_def = {"log_row",
                                viip::fastcall::method(fast_log_row),
                                METH_FASTCALL, "log_row(estimator, B, i): the estimate into row i of B"};

}  // namespace

PYBIND11_MODULE(_estimator, mod) {
  mod.doc() = "viip's compiled base estimator (see src/viip/estimation/_estimator.cpp and docs/estimation.md)";
  mod.def("joint_types", []() { return kJointTypes; }, "pinocchio joint type names the estimator rebuilds");
  g_linalg_error = py::object(py::module_::import("numpy.linalg").attr("LinAlgError")).release().ptr();
  py::register_exception_translator([](std::exception_ptr e) {
    try {
      if (e) std::rethrow_exception(e);
    } catch (const Singular& s) {
      PyErr_SetString(g_linalg_error, s.what());
    }
  });
  mod.attr("update") = py::reinterpret_steal<py::object>(PyCFunction_NewEx(&fast_update_def, nullptr, nullptr));
  mod.attr("tick") = py::reinterpret_steal<py::object>(PyCFunction_NewEx(&fast_tick_def, nullptr, nullptr));
  mod.attr("log_row") = py::reinterpret_steal<py::object>(PyCFunction_NewEx(&fast_log_row_def, nullptr, nullptr));
  py::class_<Estimator>(mod, "Estimator")
      .def(py::init<py::list, py::handle, py::list, py::handle, py::handle, py::dict, py::dict, py::handle,
                    py::object>(),
           py::arg("joints"), py::arg("gravity"), py::arg("feet"), py::arg("R_bi"), py::arg("p_bi"),
           py::arg("params"), py::arg("out"), py::arg("d2"), py::arg("est"))
      .def_property_readonly("n_joints", &Estimator::n_joints)
      .def_property_readonly("calibrating", &Estimator::calibrating)
      .def_property_readonly("reset_called", &Estimator::reset_called)
      .def_property_readonly("t", &Estimator::t)
      .def("reset", &Estimator::reset, py::arg("q_joints"), py::arg("acc"), py::arg("gyro"), py::arg("t"),
           py::arg("base_pos_guess"), py::arg("yaw"))
      .def("update", &Estimator::update, py::arg("t"), py::arg("q_joints"), py::arg("v_joints"), py::arg("gyro"),
           py::arg("acc"), py::arg("contact"), py::arg("ankle_fz"), py::arg("ankle_force") = py::none(),
           py::arg("ankle_moment") = py::none())
      .def("state", &Estimator::state)
      .def("rv_covariance", &Estimator::rv_covariance, py::arg("out"))
      .def("bind_wrapper", &Estimator::bind_wrapper, py::arg("R_fs"), py::arg("fz"), py::arg("force"),
           py::arg("moment"), py::arg("out"))
      .def("check_kinematics", &Estimator::check_kinematics, py::arg("q_joints"))
      .def("profile", &Estimator::profile, py::arg("q_joints"), py::arg("v_joints"), py::arg("gyro"), py::arg("acc"),
           py::arg("contact"), py::arg("ankle_fz"), py::arg("dt"), py::arg("repeats"));
}
