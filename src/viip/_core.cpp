// viip._core — the compiled tick core (issue #5).
//
// The same computations as the Python reference path, on the same buffers:
//   Core.update          = RobotState.update   (one kinematics pass, contacts, ZMP)
//   Core.centroidal_map  = pin.computeCentroidalMap (A_g for the angular-momentum block)
//   Core.double_support  = Scheme.write_double_support (blocks of Eq. 20, 39-42)
//   Core.aerial          = Scheme.write_aerial
//   Core.finish          = the end of Controller.tick (clip, integrate, feed-forward)
//   Solver.solve         = ConstraintStack.solve for one active set (Eq. 22-23, damped)
//
// Every array is owned by Python (numpy, C order) and bound once; the core keeps a
// reference and writes into it in place, so Python code that reads RobotState, the
// constraint stack or the command sees the same objects as on the Python path.
// Kinematics are pinocchio's C++ algorithms (header-only use) on a pinocchio Model
// rebuilt here from the Python model's joints and inertias.
// tests/test_core.py checks every output against the Python path.

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/centroidal.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/spatial.hpp>

#include <pybind11/pybind11.h>
#include <pybind11/numpy.h>

#include <Eigen/Cholesky>

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace py = pybind11;
namespace pin = pinocchio;

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using RMat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
using RMatX = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using MapRMatX = Eigen::Map<RMatX>;
using MapRMat3 = Eigen::Map<RMat3>;
using MapVecX = Eigen::Map<Eigen::VectorXd>;
using MapVec3 = Eigen::Map<Vec3>;
using Arr = py::array_t<double, py::array::c_style>;

namespace {

// A bound numpy array: the reference keeps it alive, the pointer is written in place.
struct Buf {
  py::object ref;
  double* p = nullptr;
  py::ssize_t size = 0;
};

Buf bind(py::handle obj, const char* name, py::ssize_t size) {
  if (!py::isinstance<py::array>(obj))
    throw std::invalid_argument(std::string(name) + ": must be a numpy array");
  py::array a = py::reinterpret_borrow<py::array>(obj);
  if (!a.dtype().is(py::dtype::of<double>()) || !(a.flags() & py::array::c_style) || !a.writeable())
    throw std::invalid_argument(std::string(name) + ": must be a writable C-contiguous float64 array");
  if (a.size() != size)
    throw std::invalid_argument(std::string(name) + ": got " + std::to_string(a.size()) +
                                " entries; must have " + std::to_string(size));
  Buf b;
  b.ref = a;
  b.p = static_cast<double*>(a.mutable_data());
  b.size = size;
  return b;
}

// The same for a bool array (the contact flags).
bool* bind_bool(py::handle obj, const char* name, py::ssize_t size, py::object& keep) {
  if (!py::isinstance<py::array>(obj)) throw std::invalid_argument(std::string(name) + ": must be a numpy array");
  py::array a = py::reinterpret_borrow<py::array>(obj);
  if (!a.dtype().is(py::dtype::of<bool>()) || !(a.flags() & py::array::c_style) || !a.writeable() || a.size() != size)
    throw std::invalid_argument(std::string(name) + ": must be a writable C-contiguous bool array of " +
                                std::to_string(size));
  keep = a;
  return static_cast<bool*>(a.mutable_data());
}

// A measurement field as contiguous doubles (converted only if it is not already).
Arr field(py::handle m, const char* name, py::ssize_t size) {
  Arr a = Arr::ensure(m.attr(name));
  if (!a) {
    PyErr_Clear();
    throw std::invalid_argument(std::string("measurement ") + name + ": not convertible to a float array");
  }
  if (a.size() != size)
    throw std::invalid_argument(std::string("measurement ") + name + ": got " + std::to_string(a.size()) +
                                " values; must have " + std::to_string(size));
  return a;
}

inline Mat3 skew(const Vec3& a) {
  Mat3 S;
  S << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return S;
}

inline pin::SE3 se3_from(py::handle h) {
  Arr a = Arr::ensure(h);
  if (!a || a.size() != 16) throw std::invalid_argument("placement: must be a 4x4 array");
  Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>> T(a.data());
  return pin::SE3(Mat3(T.block<3, 3>(0, 0)), Vec3(T.block<3, 1>(0, 3)));
}

}  // namespace

// ------------------------------------------------------------------------------------------
class Core {
 public:
  // joints: list of (kind, parent, placement 4x4, axis 3, mass, lever 3, inertia 3x3) for
  // pinocchio joints 1..njoints-1; kind 0 free flyer, 1-3 revolute x/y/z, 4 revolute about
  // `axis`, 5-7 prismatic x/y/z. frames: [(joint, placement 4x4)] x 4: left sole, right
  // sole, left sensor, right sensor.
  Core(py::list joints, Arr gravity, py::list frames, double mass, double contact_threshold) {
    model_.gravity.linear(Vec3(gravity.at(0), gravity.at(1), gravity.at(2)));
    for (py::handle j : joints) {
      py::tuple t = py::reinterpret_borrow<py::tuple>(j);
      const int kind = t[0].cast<int>();
      const auto parent = static_cast<pin::JointIndex>(t[1].cast<long>());
      const pin::SE3 M = se3_from(t[2]);
      Arr ax = Arr::ensure(t[3]);
      const Vec3 axis(ax.at(0), ax.at(1), ax.at(2));
      const std::string name = "j" + std::to_string(model_.njoints);
      pin::JointIndex id;
      switch (kind) {
        case 0: id = model_.addJoint(parent, pin::JointModelFreeFlyer(), M, name); break;
        case 1: id = model_.addJoint(parent, pin::JointModelRX(), M, name); break;
        case 2: id = model_.addJoint(parent, pin::JointModelRY(), M, name); break;
        case 3: id = model_.addJoint(parent, pin::JointModelRZ(), M, name); break;
        case 4: id = model_.addJoint(parent, pin::JointModelRevoluteUnaligned(axis), M, name); break;
        case 5: id = model_.addJoint(parent, pin::JointModelPX(), M, name); break;
        case 6: id = model_.addJoint(parent, pin::JointModelPY(), M, name); break;
        case 7: id = model_.addJoint(parent, pin::JointModelPZ(), M, name); break;
        default: throw std::invalid_argument("joint kind " + std::to_string(kind) + " is not supported");
      }
      Arr lever = Arr::ensure(t[5]);
      Arr I = Arr::ensure(t[6]);
      Eigen::Map<const RMat3> Im(I.data());
      model_.inertias[id] = pin::Inertia(t[4].cast<double>(), Vec3(lever.at(0), lever.at(1), lever.at(2)),
                                         pin::Symmetric3(Mat3(Im)));
    }
    if (model_.njoints < 2 || model_.joints[1].nq() != 7)
      throw std::invalid_argument("joints: the first joint must be the free flyer");
    if (py::len(frames) != 4) throw std::invalid_argument("frames: must list 4 (joint, placement)");
    for (int k = 0; k < 4; ++k) {
      py::tuple f = frames[k].cast<py::tuple>();
      frame_joint_[k] = static_cast<pin::JointIndex>(f[0].cast<long>());
      frame_place_[k] = se3_from(f[1]);
    }
    data_ = pin::Data(model_);
    nq_ = model_.nq;
    nv_ = model_.nv;
    n_ = nv_ - 6;
    mass_ = mass;
    threshold_ = contact_threshold;
    neg_m_g_ = -mass * model_.gravity.linear();
    J6_.setZero(6, nv_);
  }

  int nq() const { return nq_; }
  int nv() const { return nv_; }

  // -- binding -----------------------------------------------------------------------------
  void bind_state(py::dict b) {
    q_ = bind(b["q"], "q", nq_);
    v_ = bind(b["v"], "v", nv_);
    com_ = bind(b["com"], "com", 3);
    com_vel_ = bind(b["com_vel"], "com_vel", 3);
    Jcom_ = bind(b["Jcom"], "Jcom", 3 * nv_);
    J_feet_ = bind(b["J_feet"], "J_feet", 12 * nv_);
    foot_pos_ = bind(b["foot_pos"], "foot_pos", 6);
    foot_rot_ = bind(b["foot_rot"], "foot_rot", 18);
    R_base_ = bind(b["R_base"], "R_base", 9);
    wrench_ = bind(b["wrench_world"], "wrench_world", 12);
    contact_ = bind_bool(b["in_contact"], "in_contact", 2, contact_ref_);
    zmp_ = bind(b["zmp"], "zmp", 2);
    grav_ = bind(b["gravity_torque"], "gravity_torque", n_);
    Ag_ = bind(b["Ag"], "Ag", 6 * nv_);
    state_bound_ = true;
  }

  // M: the stack's rows [J | v]; rows: block name -> (first row, number of rows). The
  // blocks the core writes must have their sizes; absent ones are -1 (not written).
  void bind_stack(py::object M, py::dict rows) {
    const py::ssize_t R = py::reinterpret_borrow<py::array>(M).shape(0);
    M_ = bind(M, "stack rows", R * (n_ + 1));
    rows_M_ = R;
    auto row = [&](const char* k, long size) {
      if (!rows.contains(k)) return -1L;
      py::tuple t = rows[k].cast<py::tuple>();
      const long r0 = t[0].cast<long>(), r = t[1].cast<long>();
      if (r0 < 0 || r0 + r > R || (size > 0 && r != size))
        throw std::invalid_argument(std::string("stack block ") + k + ": rows " + std::to_string(r0) + "+" +
                                    std::to_string(r) + " do not fit (expected " + std::to_string(size) + " rows)");
      return r0;
    };
    r_foot_rel_ = row("foot_rel", 6);
    r_cog_ = row("cog", 3);
    r_att_ = row("attitude", 3);
    r_post_ = row("upper_posture", -1);
    post_rows_ = rows.contains("upper_posture") ? rows["upper_posture"].cast<py::tuple>()[1].cast<long>() : 0;
    r_am_ = row("ang_mom", 3);
    r_fl_ = row("foot_left_base", 6);
    r_fr_ = row("foot_right_base", 6);
  }

  // what the scheme holds fixed between ticks (updated in place by the scheme)
  void bind_targets(py::dict b) {
    rel_R_ = bind(b["rel_R"], "rel_R", 18);
    rel_p_ = bind(b["rel_p"], "rel_p", 6);
    R_att_ = bind(b["R_attitude"], "R_attitude", 9);
    air_R_ = bind(b["air_R"], "air_R", 18);
    air_d_ = bind(b["air_d"], "air_d", 6);
    theta_ref_post_ = bind(b["theta_ref"], "theta_ref", n_);
    py::array_t<long> idx = py::array_t<long, py::array::c_style | py::array::forcecast>::ensure(b["upper_idx"]);
    upper_idx_.assign(idx.data(), idx.data() + idx.size());
    for (long i : upper_idx_)
      if (i < 0 || i >= n_) throw std::invalid_argument("upper_idx: joint index out of range");
    nominal_ = bind(b["upper_nominal"], "upper_nominal", static_cast<py::ssize_t>(upper_idx_.size()));
    targets_bound_ = true;
  }

  void bind_command(py::dict b) {
    theta_ref_ = bind(b["theta_ref"], "theta_ref", n_);
    theta_dot_ref_ = bind(b["theta_dot_ref"], "theta_dot_ref", n_);
    tau_ff_ = bind(b["tau_ff"], "tau_ff", n_);
    lo_ = bind(b["lower"], "lower", n_);
    hi_ = bind(b["upper"], "upper", n_);
    vlim_ = bind(b["vlim"], "vlim", n_);
    force_ref_ = bind(b["force_ref"], "force_ref", 3);
    zmp_ref_ = bind(b["zmp_ref"], "zmp_ref", 2);
    command_bound_ = true;
  }

  // -- the state (RobotState.update) -------------------------------------------------------
  // Returns the floor height: the mean height of the soles in contact, else floor_z.
  double update(py::handle m, double floor_z) {
    if (!state_bound_) throw std::runtime_error("Core.update: bind_state first");
    Arr bp = field(m, "base_pos", 3), bq = field(m, "base_quat", 4), qj = field(m, "q_joints", n_);
    Arr vj = field(m, "v_joints", n_), bl = field(m, "base_linvel", 3), ba = field(m, "base_angvel", 3);
    Arr aw = field(m, "ankle_wrench", 12);
    double* q = q_.p;
    const double* p = bp.data();
    q[0] = p[0]; q[1] = p[1]; q[2] = p[2];
    const double* u = bq.data();
    const double n2 = u[0] * u[0] + u[1] * u[1] + u[2] * u[2] + u[3] * u[3];
    if (std::abs(n2 - 1.0) > 1e-12) {  // an estimator's quaternion drifted off the unit sphere
      const double nn = std::sqrt(n2);
      for (int i = 0; i < 4; ++i) q[3 + i] = u[i] / nn;
    } else {
      for (int i = 0; i < 4; ++i) q[3 + i] = u[i];
    }
    std::copy(qj.data(), qj.data() + n_, q + 7);
    MapVecX qmap(q, nq_);
    // one kinematics pass
    pin::computeJointJacobians(model_, data_, qmap);
    pin::jacobianCenterOfMass(model_, data_, false);
    MapVec3(com_.p) = data_.com[0];
    MapRMatX Jcom(Jcom_.p, 3, nv_);
    Jcom = data_.Jcom;
    // generalized gravity, joint part: g(q) = -m J_com^T g_vec
    MapVecX(grav_.p, n_).noalias() = Jcom.rightCols(n_).transpose() * neg_m_g_;
    const Mat3& R = data_.oMi[1].rotation();
    MapRMat3(R_base_.p) = R;
    double* v = v_.p;
    MapVec3(v).noalias() = R.transpose() * MapVec3(const_cast<double*>(bl.data()));
    std::copy(ba.data(), ba.data() + 3, v + 3);
    std::copy(vj.data(), vj.data() + n_, v + 6);
    MapVec3(com_vel_.p).noalias() = Jcom * MapVecX(v, nv_);
    // soles (frames 0, 1) and sensors (2, 3)
    MapRMatX Jf(J_feet_.p, 12, nv_);
    pin::SE3 oMf[4];
    for (int k = 0; k < 4; ++k) oMf[k] = data_.oMi[frame_joint_[k]] * frame_place_[k];
    for (int k = 0; k < 2; ++k) {
      J6_.setZero();
      pin::getFrameJacobian(model_, data_, frame_joint_[k], frame_place_[k], pin::LOCAL_WORLD_ALIGNED, J6_);
      Jf.middleRows<6>(6 * k) = J6_;
      MapVec3(foot_pos_.p + 3 * k) = oMf[k].translation();
      MapRMat3(foot_rot_.p + 9 * k) = oMf[k].rotation();
    }
    return contacts(aw.data(), oMf, floor_z);
  }

  void centroidal_map() {
    pin::computeCentroidalMap(model_, data_, MapVecX(q_.p, nq_));
    MapRMatX(Ag_.p, 6, nv_) = data_.Ag;
  }

  // -- the blocks (Scheme.write_double_support / write_aerial) ------------------------------
  void double_support(int support, double vx, double vy, double vz, double k_foot, double k_att,
                      double k_post, bool ang_mom, double k_ang_mom) {
    check_blocks();
    if (support != 0 && support != 1) throw std::invalid_argument("support: must be 0 (left) or 1 (right)");
    if (r_cog_ < 0 || r_foot_rel_ < 0 || r_att_ < 0)
      throw std::runtime_error("Core.double_support: the stack needs the cog, foot_rel and attitude blocks");
    const int s = support, o = 1 - support;
    MapRMatX M(M_.p, rows_M_, n_ + 1);
    MapRMatX Jf(J_feet_.p, 12, nv_);
    MapRMatX Jcom(Jcom_.p, 3, nv_);
    const Vec3 ps = MapVec3(foot_pos_.p + 3 * s), po = MapVec3(foot_pos_.p + 3 * o);
    const Mat3 Rs = MapRMat3(foot_rot_.p + 9 * s), Ro = MapRMat3(foot_rot_.p + 9 * o);
    auto JL = [&](int k) { return Jf.block(6 * k, 6, 3, n_); };
    auto JA = [&](int k) { return Jf.block(6 * k + 3, 6, 3, n_); };
    // COG SRV, Eq. (20) with J_G of Eq. (42): J_com - J_F + [(p_G - p_F) x] J_wF
    {
      auto J = M.block(r_cog_, 0, 3, n_);
      J.noalias() = skew(MapVec3(com_.p) - ps) * JA(s);
      J += Jcom.rightCols(n_) - JL(s);
      M(r_cog_, n_) = vx; M(r_cog_ + 1, n_) = vy; M(r_cog_ + 2, n_) = vz;
    }
    // the other sole relative to the support sole, held at the stored relative pose
    {
      auto J = M.block(r_foot_rel_, 0, 6, n_);
      J.topRows(3).noalias() = skew(po - ps) * JA(s);
      J.topRows(3) += JL(o) - JL(s);
      J.bottomRows(3) = JA(o) - JA(s);
      const Mat3 Rrel = MapRMat3(rel_R_.p + 9 * s);
      const Vec3 prel = MapVec3(rel_p_.p + 3 * s);
      const Vec3 e = k_foot * (ps + Rs * prel - po);
      const Vec3 w = k_foot * pin::log3(Mat3((Rs * Rrel) * Ro.transpose()));
      for (int i = 0; i < 3; ++i) { M(r_foot_rel_ + i, n_) = e[i]; M(r_foot_rel_ + 3 + i, n_) = w[i]; }
    }
    attitude_posture(s, k_att, k_post);
    if (ang_mom) {
      if (r_am_ < 0) throw std::runtime_error("Core.double_support: the stack has no ang_mom block");
      centroidal_map();
      MapRMatX Ag(Ag_.p, 6, nv_);
      const Mat3 RT = MapRMat3(R_base_.p).transpose();
      Eigen::Matrix<double, 6, 6> G = Eigen::Matrix<double, 6, 6>::Zero();
      G.topLeftCorner<3, 3>() = RT;
      G.bottomRightCorner<3, 3>() = RT;
      G.topRightCorner<3, 3>() = RT * skew(ps - MapVec3(q_.p));
      const Eigen::Matrix<double, 3, 6> C = Ag.block<3, 6>(3, 0) * G;
      auto J = M.block(r_am_, 0, 3, n_);
      J.noalias() = -C * Jf.block(6 * s, 6, 6, n_);
      J += Ag.block(3, 6, 3, n_);
      const Vec3 h = Ag.bottomRows(3) * MapVecX(v_.p, nv_);
      for (int i = 0; i < 3; ++i) M(r_am_ + i, n_) = -k_ang_mom * h[i];
    }
  }

  void aerial(double k_foot, double k_post) {
    check_blocks();
    MapRMatX M(M_.p, rows_M_, n_ + 1);
    MapRMatX Jf(J_feet_.p, 12, nv_);
    const Mat3 R = MapRMat3(R_base_.p);
    const double* v = v_.p;
    const Vec3 w = R * MapVec3(const_cast<double*>(v) + 3);
    const Vec3 vb = R * MapVec3(const_cast<double*>(v));
    const Vec3 b = MapVec3(q_.p), c = MapVec3(com_.p), cv = MapVec3(com_vel_.p);
    const long rows[2] = {r_fl_, r_fr_};
    for (int k = 0; k < 2; ++k) {
      if (rows[k] < 0) throw std::runtime_error("Core.aerial: the stack has no foot_*_base block");
      M.block(rows[k], 0, 6, n_) = Jf.block(6 * k, 6, 6, n_);
      const Vec3 p = MapVec3(foot_pos_.p + 3 * k), d = MapVec3(air_d_.p + 3 * k);
      const Vec3 lin = cv + k_foot * (c + d - p) - vb - w.cross(p - b);
      const Mat3 Rt = MapRMat3(air_R_.p + 9 * k), Rk = MapRMat3(foot_rot_.p + 9 * k);
      const Vec3 ang = k_foot * pin::log3(Mat3(Rt * Rk.transpose())) - w;
      for (int i = 0; i < 3; ++i) { M(rows[k] + i, n_) = lin[i]; M(rows[k] + 3 + i, n_) = ang[i]; }
    }
    posture(k_post);
  }

  // -- the horizontal law (Scheme.horizontal_accel), its common case ------------------------
  // ZMP manipulation x_Z = x_ref + k1 (x - x_ref) + (qsum / omega) x', omega from Eq. (19)
  // with ref f_z; the ZMP inside the support polygon shrunk by `margin` (edges: rows
  // (ax, ay, ex, ey, |e|), counter-clockwise); then the ref COG acceleration of Eq. (16-18)
  // with n_x = n_y = 0. Returns false, writing nothing, when the ZMP must be clamped or an
  // input is out of the law's domain: the Python path then clamps (or raises).
  bool horizontal(double fz_ref, double floor_z, double xr, double yr, double k1, double qsum, double margin,
                  py::handle edges_obj, int n_vertices, double g, py::handle zmp_obj, py::handle acc_obj) {
    if (!state_bound_) throw std::runtime_error("Core.horizontal: bind_state first");
    const double xG = com_.p[0], yG = com_.p[1], zG = com_.p[2];
    const double h = zG - floor_z;
    if (!(h >= 1e-3) || !(fz_ref >= 0.0) || !std::isfinite(fz_ref) || n_vertices < 3) return false;
    const double omega = std::sqrt(std::max(fz_ref, 1e-9) / (mass_ * h));
    if (!(omega > 0.0)) return false;
    const double k2 = qsum / omega;
    const double zx = xr + k1 * (xG - xr) + k2 * com_vel_.p[0];
    const double zy = yr + k1 * (yG - yr) + k2 * com_vel_.p[1];
    Arr edges = Arr::ensure(edges_obj);
    if (!edges || edges.ndim() != 2 || edges.shape(1) != 5) throw std::invalid_argument("edges: must be (k, 5)");
    const double* e = edges.data();
    for (py::ssize_t i = 0; i < edges.shape(0); ++i, e += 5)
      if (e[2] * (zy - e[1]) - e[3] * (zx - e[0]) < margin * e[4]) return false;
    Buf zmp = bind(zmp_obj, "zmp", 2), acc = bind(acc_obj, "accel", 3);
    zmp.p[0] = zx;
    zmp.p[1] = zy;
    const double mh = mass_ * h, w2 = fz_ref / mh;
    acc.p[0] = w2 * (xG - zx) - 0.0 / mh;  // Eq. (16)
    acc.p[1] = w2 * (yG - zy) + 0.0 / mh;  // Eq. (17)
    acc.p[2] = fz_ref / mass_ - g;         // Eq. (18)
    return true;
  }

  // -- the end of the tick (Controller.tick after the solve) --------------------------------
  // ff_mode: 0 none (in the air), 1 left sole, 2 right sole, 3 both soles
  void finish(double dt, int ff_mode) {
    if (!command_bound_ || !state_bound_) throw std::runtime_error("Core.finish: bind_command first");
    double *qd = theta_dot_ref_.p, *th = theta_ref_.p;
    const double *lo = lo_.p, *hi = hi_.p, *vl = vlim_.p;
    for (int i = 0; i < n_; ++i) {
      qd[i] = std::min(std::max(qd[i], -vl[i]), vl[i]);
      th[i] = std::min(std::max(th[i] + qd[i] * dt, lo[i]), hi[i]);
    }
    feedforward(ff_mode);
  }

 private:
  void check_blocks() const {
    if (!state_bound_ || M_.p == nullptr || !targets_bound_)
      throw std::runtime_error("Core: bind_state, bind_stack and bind_targets first");
  }

  void attitude_posture(int s, double k_att, double k_post) {
    MapRMatX M(M_.p, rows_M_, n_ + 1);
    MapRMatX Jf(J_feet_.p, 12, nv_);
    // base attitude, Eq. (39): omega_0 = -J_wF theta_dot
    M.block(r_att_, 0, 3, n_) = -Jf.block(6 * s + 3, 6, 3, n_);
    const Vec3 e = k_att * pin::log3(Mat3(MapRMat3(R_att_.p) * MapRMat3(R_base_.p).transpose()));
    for (int i = 0; i < 3; ++i) M(r_att_ + i, n_) = e[i];
    posture(k_post);
  }

  void posture(double k_post) {
    if (r_post_ < 0) return;
    if (static_cast<long>(upper_idx_.size()) != post_rows_)
      throw std::runtime_error("Core: upper_posture rows and upper_idx differ in size");
    MapRMatX M(M_.p, rows_M_, n_ + 1);
    const double *nom = nominal_.p, *th = theta_ref_post_.p;
    for (size_t i = 0; i < upper_idx_.size(); ++i) M(r_post_ + i, n_) = k_post * (nom[i] - th[upper_idx_[i]]);
  }

  double contacts(const double* aw, const pin::SE3* oMf, double floor_z) {
    double rows[2][9];
    for (int k = 0; k < 2; ++k) {
      const Mat3& Rs = oMf[2 + k].rotation();
      const Vec3 f = Rs * Vec3(aw[6 * k], aw[6 * k + 1], aw[6 * k + 2]);
      Vec3 n = Rs * Vec3(aw[6 * k + 3], aw[6 * k + 4], aw[6 * k + 5]);
      const Vec3 p = oMf[k].translation();
      n += (oMf[2 + k].translation() - p).cross(f);  // moment about the sole centre
      for (int i = 0; i < 3; ++i) { rows[k][i] = f[i]; rows[k][3 + i] = n[i]; rows[k][6 + i] = p[i]; }
      for (int i = 0; i < 6; ++i) wrench_.p[6 * k + i] = rows[k][i];
    }
    const bool cl = rows[0][2] > threshold_, cr = rows[1][2] > threshold_;
    contact_[0] = cl;
    contact_[1] = cr;
    if (!(cl || cr)) {
      zmp_.p[0] = zmp_.p[1] = std::nan("");
      return floor_z;
    }
    int nz = 0;
    double fz = 0, fx = 0, fy = 0, mx = 0, my = 0, zsum = 0;
    const bool c[2] = {cl, cr};
    for (int k = 0; k < 2; ++k) {
      if (!c[k]) continue;
      const double* r = rows[k];
      ++nz;
      fz += r[2]; fx += r[0]; fy += r[1]; zsum += r[8];
      mx += r[3] + r[7] * r[2] - r[8] * r[1];  // moment about the world origin: n + p x f
      my += r[4] + r[8] * r[0] - r[6] * r[2];
    }
    const double zf = zsum / nz;
    zmp_.p[0] = (-my + zf * fx) / fz;  // ZMP on the plane z = zf
    zmp_.p[1] = (mx + zf * fy) / fz;
    return zf;
  }

  void feedforward(int mode) {
    double* tau = tau_ff_.p;
    if (mode == 0) {  // in the air every body falls alike: no joint torque holds gravity
      std::fill(tau, tau + n_, 0.0);
      return;
    }
    const double fx = force_ref_.p[0], fy = force_ref_.p[1], fz = force_ref_.p[2];
    const double zx = zmp_ref_.p[0], zy = zmp_ref_.p[1];
    const bool has_zmp = std::isfinite(zx);
    MapRMatX Jf(J_feet_.p, 12, nv_);
    Eigen::Matrix<double, 12, 1> w = Eigen::Matrix<double, 12, 1>::Zero();
    auto wrench_at = [&](double gx, double gy, double gz, double ox, double oy, int at) {
      w[at] = gx; w[at + 1] = gy; w[at + 2] = gz;
      w[at + 3] = oy * gz; w[at + 4] = -ox * gz; w[at + 5] = ox * gy - oy * gx;
    };
    if (mode == 1 || mode == 2) {
      const int k = mode - 1;
      const double cx = has_zmp ? zx - foot_pos_.p[3 * k] : 0.0, cy = has_zmp ? zy - foot_pos_.p[3 * k + 1] : 0.0;
      wrench_at(fx, fy, fz, cx, cy, 6 * k);
    } else {
      const double plx = foot_pos_.p[0], ply = foot_pos_.p[1], prx = foot_pos_.p[3], pry = foot_pos_.p[4];
      const double dx = prx - plx, dy = pry - ply, L2 = dx * dx + dy * dy;
      double s = 0.5;
      if (!(L2 < 1e-12 || !has_zmp))  // where the ZMP lies between the soles, in [0, 1]
        s = std::min(std::max(((zx - plx) * dx + (zy - ply) * dy) / L2, 0.0), 1.0);
      const double cx = has_zmp ? zx - (plx + s * dx) : 0.0, cy = has_zmp ? zy - (ply + s * dy) : 0.0;
      const double sl = 1.0 - s, sr = s;
      wrench_at(fx * sl, fy * sl, fz * sl, cx, cy, 0);
      wrench_at(fx * sr, fy * sr, fz * sr, cx, cy, 6);
    }
    // tau_ff = g(q) - J^T w (joint columns)
    MapVecX(tau, n_).noalias() = MapVecX(grav_.p, n_) - Jf.rightCols(n_).transpose() * w;
  }

  pin::Model model_;
  pin::Data data_;
  pin::JointIndex frame_joint_[4];
  pin::SE3 frame_place_[4];
  int nq_ = 0, nv_ = 0, n_ = 0;
  double mass_ = 0, threshold_ = 0;
  Vec3 neg_m_g_;
  pin::Data::Matrix6x J6_;
  bool state_bound_ = false, targets_bound_ = false, command_bound_ = false;
  Buf q_, v_, com_, com_vel_, Jcom_, J_feet_, foot_pos_, foot_rot_, R_base_, wrench_, zmp_, grav_, Ag_;
  bool* contact_ = nullptr;
  py::object contact_ref_;
  Buf M_;
  py::ssize_t rows_M_ = 0;
  long post_rows_ = 0;
  long r_foot_rel_ = -1, r_cog_ = -1, r_att_ = -1, r_post_ = -1, r_am_ = -1, r_fl_ = -1, r_fr_ = -1;
  Buf rel_R_, rel_p_, R_att_, air_R_, air_d_, theta_ref_post_, nominal_;
  std::vector<long> upper_idx_;
  Buf theta_ref_, theta_dot_ref_, tau_ff_, lo_, hi_, vlim_, force_ref_, zmp_ref_;
};

// ------------------------------------------------------------------------------------------
// One active set of a ConstraintStack: gather, scale, Gram, damped SPD solve (Eq. 22-23).
// Writes the scaled rows [Ĵ | v̂] into Ah and y = W^½ θ̇ into y (the Python residuals read
// both), and θ̇ into `out`. Returns λ; NaN if a row is not finite; -1 when λ = 0 is asked
// for with a non-zero demand (the Python path's undamped branch); -2 if the Cholesky
// factorization failed (the Python path's fallback).
class Solver {
 public:
  Solver(py::object M, py::object rows, py::object scale, py::object Ah, py::object y, py::object inv_sqrt_w,
         py::object inv_sqrt_e, py::object block_ids, py::object block_sizes, int n, double inv_k)
      : n_(n), inv_k_(inv_k) {
    const py::ssize_t R = py::reinterpret_borrow<py::array>(M).shape(0);
    M_ = bind(M, "M", R * (n + 1));
    py::array_t<long> r = py::array_t<long, py::array::c_style | py::array::forcecast>::ensure(rows);
    rows_.assign(r.data(), r.data() + r.size());
    m_ = static_cast<int>(rows_.size());
    for (long i : rows_)
      if (i < 0 || i >= R) throw std::invalid_argument("rows: index out of range");
    scale_ = bind(scale, "scale", static_cast<py::ssize_t>(m_) * (n + 1));
    Ah_ = bind(Ah, "Ah", static_cast<py::ssize_t>(m_) * (n + 1));
    y_ = bind(y, "y", n);
    isw_ = bind(inv_sqrt_w, "inv_sqrt_w", n);
    ise_ = bind(inv_sqrt_e, "inv_sqrt_e", m_);
    py::array_t<long> ids = py::array_t<long, py::array::c_style | py::array::forcecast>::ensure(block_ids);
    py::array_t<long> sz = py::array_t<long, py::array::c_style | py::array::forcecast>::ensure(block_sizes);
    block_ids_.assign(ids.data(), ids.data() + ids.size());
    block_sizes_.assign(sz.data(), sz.data() + sz.size());
    long total = 0;
    for (long k : block_sizes_) total += k;
    if (block_ids_.size() != block_sizes_.size() || total != m_)
      throw std::invalid_argument("block_ids, block_sizes: must describe the active rows");
    tall_ = m_ > n;
    const int k = tall_ ? n : m_;
    G_.setZero(k, k);
    rhs_.setZero(k);
  }

  double solve(double floor, double gain, bool unit_scale, py::object out_obj) {
    Buf out = bind(out_obj, "out", n_);
    MapRMatX M(M_.p, M_.size / (n_ + 1), n_ + 1);
    MapRMatX A(Ah_.p, m_, n_ + 1);
    MapVecX y(y_.p, n_);
    double lam = 0.0;
    if (m_ == 0) {
      y.setZero();
    } else {
      for (int i = 0; i < m_; ++i) A.row(i) = M.row(rows_[i]);
      if (!unit_scale) A.array() *= MapRMatX(scale_.p, m_, n_ + 1).array();
      auto J = A.leftCols(n_);
      auto v = A.col(n_);
      double s, vv;
      // the Gram matrix, lower triangle only (all that the Cholesky factorization reads)
      G_.setZero();
      if (tall_) {
        G_.selfadjointView<Eigen::Lower>().rankUpdate(J.transpose());
        rhs_.noalias() = J.transpose() * v;
      } else {
        G_.selfadjointView<Eigen::Lower>().rankUpdate(J);
        rhs_ = v;
      }
      s = G_.trace();
      vv = v.squaredNorm();
      if (!std::isfinite(s + vv)) return std::nan("");
      lam = floor * inv_k_ * s + gain * vv;
      if (vv == 0.0 || s == 0.0) {
        y.setZero();
      } else if (lam > 0.0) {
        G_.diagonal().array() += lam;
        llt_.compute(G_);
        if (llt_.info() != Eigen::Success) return -2.0;
        llt_.solveInPlace(rhs_);
        if (tall_) y = rhs_;
        else y.noalias() = J.transpose() * rhs_;
      } else {
        return -1.0;
      }
    }
    MapVecX(out.p, n_) = y.cwiseProduct(MapVecX(isw_.p, n_));
    return lam;
  }

  // ||J_i theta_dot - v_i|| of each active block from the last solve's Ah and y, written
  // at the blocks' indices of `out` (every other entry NaN): ConstraintStack.residual_array.
  void residuals(py::object out_obj) {
    py::array a = py::reinterpret_borrow<py::array>(out_obj);
    Buf out = bind(out_obj, "out", a.size());
    std::fill(out.p, out.p + out.size, std::nan(""));
    MapRMatX A(Ah_.p, m_, n_ + 1);
    const Eigen::VectorXd r =
        (A.leftCols(n_) * MapVecX(y_.p, n_) - A.col(n_)).cwiseProduct(MapVecX(ise_.p, m_));  // E^-1/2 (..)
    long r0 = 0;
    for (size_t j = 0; j < block_ids_.size(); ++j) {
      const long k = block_sizes_[j];
      if (block_ids_[j] < 0 || block_ids_[j] >= out.size) throw std::invalid_argument("out: too short");
      out.p[block_ids_[j]] = std::sqrt(r.segment(r0, k).squaredNorm());
      r0 += k;
    }
  }

 private:
  int n_, m_ = 0;
  double inv_k_;
  bool tall_ = false;
  std::vector<long> rows_;
  Buf M_, scale_, Ah_, y_, isw_, ise_;
  std::vector<long> block_ids_, block_sizes_;
  Eigen::MatrixXd G_;
  Eigen::VectorXd rhs_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
};

PYBIND11_MODULE(_core, mod) {
  mod.doc() = "viip's compiled tick core (see src/viip/_core.cpp and docs/benchmarks.md)";
  py::class_<Core>(mod, "Core")
      .def(py::init<py::list, Arr, py::list, double, double>(), py::arg("joints"), py::arg("gravity"),
           py::arg("frames"), py::arg("mass"), py::arg("contact_threshold"))
      .def_property_readonly("nq", &Core::nq)
      .def_property_readonly("nv", &Core::nv)
      .def("bind_state", &Core::bind_state)
      .def("bind_stack", &Core::bind_stack)
      .def("bind_targets", &Core::bind_targets)
      .def("bind_command", &Core::bind_command)
      .def("update", &Core::update)
      .def("centroidal_map", &Core::centroidal_map)
      .def("double_support", &Core::double_support)
      .def("aerial", &Core::aerial)
      .def("horizontal", &Core::horizontal)
      .def("finish", &Core::finish);
  py::class_<Solver>(mod, "Solver")
      .def(py::init<py::object, py::object, py::object, py::object, py::object, py::object, py::object,
                    py::object, py::object, int, double>())
      .def("solve", &Solver::solve)
      .def("residuals", &Solver::residuals);
}
