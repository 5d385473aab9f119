// viip.core._core — the compiled twin of the controller's tick.
//
// The same computations as the Python reference path, on the same buffers:
//   Core.update          = viip.state.RobotState.update (one kinematics pass, contacts, ZMP)
//   Core.centroidal_map  = pinocchio's computeCentroidalMap (A_g of the angular-momentum block)
//   Core.write_blocks    = Block.write of each compiled block of an active set (viip.wbc.blocks)
//   Core.horizontal      = viip.laws.zmp.HorizontalLaw.step, its common case (contact.hpp)
//   Core.contact         = viip.schemes.stand.StandScheme.step without steps: the vertical
//                          law, the horizontal law and its clamp, the SRV, the plan's contact
//                          writes, one call (contact.hpp; bound by Core.bind_contact)
//   Core.jump            = viip.schemes.jump.JumpScheme.step on an ordinary contact tick
//                          without steps: the phase's reference, gain and transition test
//                          (contact.hpp), then Core.contact's law; bound by Core.bind_jump
//   Core.tick            = Controller.tick where the scheme's step is Core.jump and the set's
//                          rest Core.run: update, jump, run in one call
//   Core.finish          = the end of Controller.tick (clip, feed-forward, integrate)
//   Core.update(checked) = viip.guard.MeasurementGuard.check, its rules bound by bind_guard
//   Solver.solve         = viip.wbc.solve.damped_solve of one active set (Eq. 22-23, damped;
//                          solver.hpp)
//   Core.run             = write_blocks + Solver.solve + finish in one call (the tick of an
//                          active set whose blocks are all compiled)
//
// The Python side is the reference and defines every protocol; this file retypes none:
// the joint types come as pinocchio's own type names (joint_types() lists what is
// rebuilt here), the blocks are bound one by one with the name of their writer (writers()
// lists them) and their rows and target buffers, the feed-forward reads the plan's two
// sole flags, and the constants (gravity, the pendulum's smallest height, the smallest force
// of the ZMP manipulation's pendulum rate) are passed in; a scheme's contact tick is told its
// laws' parameters and buffers by the laws themselves (Core.bind_contact).
// Every array is owned by Python (numpy, C order) and bound once; the core keeps a
// reference and reads or writes it in place. tests/test_core.py holds both paths equal.

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/centroidal.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/spatial.hpp>

#include <pybind11/pybind11.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include "buffers.hpp"
#include "contact.hpp"
#include "fastcall.hpp"
#include "joints.hpp"
#include "solver.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>
#if defined(__AVX__)
#include <immintrin.h>
#endif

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
using viip::bind;
using viip::bind_bool;
using viip::bind_int;
using viip::Buf;
using viip::ContactLaw;
using viip::HorizontalConstants;
using viip::IBuf;
using viip::JumpTick;
using viip::Solver;

namespace {


// A measurement the controller refuses (Python: MeasurementFault, a ValueError); the
// Python guard then names the field and the value (viip.guard).
struct MeasurementFault : std::runtime_error {
  using std::runtime_error::runtime_error;
};

[[noreturn]] void fault(const char* name) { throw MeasurementFault(std::string("measurement ") + name); }

// A measurement field as contiguous doubles (converted only if it is not already); `key`
// is the field's name interned once (no string is made per tick).
Arr field(py::handle m, PyObject* key, const char* name, py::ssize_t size) {
  PyObject* raw = PyObject_GetAttr(m.ptr(), key);
  if (raw == nullptr) throw py::error_already_set();
  py::object obj = py::reinterpret_steal<py::object>(raw);
  Arr a = py::isinstance<Arr>(obj) ? py::reinterpret_steal<Arr>(obj.release()) : Arr::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw std::invalid_argument(std::string("measurement ") + name + ": not convertible to a float array");
  }
  if (a.size() != size)
    throw std::invalid_argument(std::string("measurement ") + name + ": got " + std::to_string(a.size()) +
                                " values; must have " + std::to_string(size));
  return a;
}

// The shape check of a checked measurement: (rows,) or (rows, cols).
void shaped(const Arr& a, const char* name, py::ssize_t rows, py::ssize_t cols = 0) {
  if (cols == 0 ? (a.ndim() != 1 || a.shape(0) != rows) : (a.ndim() != 2 || a.shape(0) != rows || a.shape(1) != cols))
    fault(name);
}

// Every |x_i| <= lim (false for NaN and inf).
inline bool within(const double* x, py::ssize_t n, double lim) {
  for (py::ssize_t i = 0; i < n; ++i)
    if (!(std::abs(x[i]) <= lim)) return false;
  return true;
}

inline Mat3 skew(const Vec3& a) {
  Mat3 S;
  S << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return S;
}

// pinocchio::log3, entered with the vector registers' upper halves clean: log3 calls glibc's
// atan2 and acos, whose entry points are legacy SSE code, and after Eigen's 512-bit code (a
// block's rows) every SSE instruction there would pay the AVX-SSE transition (about 1 µs a
// call measured here). The same result.
inline Vec3 log3(const Mat3& R) {
#if defined(__AVX__)
  _mm256_zeroupper();
#endif
  return pin::log3(R);
}

inline pin::SE3 se3_from(py::handle h) {
  Arr a = Arr::ensure(h);
  if (!a || a.size() != 16) throw std::invalid_argument("placement: must be a 4x4 array");
  Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>> T(a.data());
  return pin::SE3(Mat3(T.block<3, 3>(0, 0)), Vec3(T.block<3, 1>(0, 3)));
}

}  // namespace

namespace {

py::handle item(py::dict d, const char* key, const std::string& block) {
  if (!d.contains(key)) throw std::invalid_argument("block " + block + ": buffer '" + key + "' missing");
  return d[key];
}

using viip::kJointTypes;  // core/joints.hpp

// the block writers compiled here (Block.twin names their Python reference's twin)
enum class Kind { Cog, SoleRelative, Attitude, Posture, AngularMomentum, SoleToBase };
const std::vector<std::pair<std::string, Kind>> kWriters = {
    {"cog", Kind::Cog}, {"sole_relative", Kind::SoleRelative}, {"attitude", Kind::Attitude},
    {"posture", Kind::Posture}, {"angular_momentum", Kind::AngularMomentum}, {"sole_to_base", Kind::SoleToBase}};

std::vector<std::string> writer_names() {
  std::vector<std::string> out;
  for (const auto& w : kWriters) out.push_back(w.first);
  return out;
}

struct BlockRec {
  Kind kind;
  std::string name;
  long r0 = 0, rows = 0;
  Buf a, b, c, gain, theta;
  IBuf idx;
  long side = 0;
};

}  // namespace

// ------------------------------------------------------------------------------------------
class Core {
 public:
  // joints: list of (pinocchio type name, parent, placement 4x4, axis 3, mass, lever 3,
  // inertia 3x3) for pinocchio joints 1..njoints-1. frames: [(joint, placement 4x4)] x 4:
  // left sole, right sole, left sensor, right sensor. constants: {"g": gravity magnitude,
  // "min_pendulum_height": m, "min_omega_force": N}.
  Core(py::list joints, Arr gravity, py::list frames, double mass, double contact_threshold, py::dict constants) {
    model_.gravity.linear(Vec3(gravity.at(0), gravity.at(1), gravity.at(2)));
    for (py::handle j : joints) {
      py::tuple t = py::reinterpret_borrow<py::tuple>(j);
      const std::string type = t[0].cast<std::string>();
      const auto parent = static_cast<pin::JointIndex>(t[1].cast<long>());
      const pin::SE3 M = se3_from(t[2]);
      Arr ax = Arr::ensure(t[3]);
      const Vec3 axis(ax.at(0), ax.at(1), ax.at(2));
      const std::string name = "j" + std::to_string(model_.njoints);
      const pin::JointIndex id = viip::add_joint(model_, parent, type, axis, M, name, "core");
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
    if (!constants.contains("g") || !constants.contains("min_pendulum_height") || !constants.contains("min_omega_force"))
      throw std::invalid_argument("constants: must give 'g', 'min_pendulum_height' and 'min_omega_force'");
    hc_.g = constants["g"].cast<double>();
    hc_.min_height = constants["min_pendulum_height"].cast<double>();
    hc_.min_omega_force = constants["min_omega_force"].cast<double>();
    hc_.mass = mass;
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

  // M: the stack's rows [J | v] (every block writes its own rows of it)
  void bind_stack(py::object M) {
    rows_M_ = py::reinterpret_borrow<py::array>(M).shape(0);
    M_ = bind(M, "stack rows", rows_M_ * (n_ + 1));
  }

  // the plan's buffers the blocks and the feed-forward read: the support sole (0 left,
  // 1 right), the soles carrying the feed-forward wrench, the wrench's force and ZMP
  void bind_plan(py::dict b) {
    support_ = bind_int(b["support"], "support", 1);
    ff_ = bind_bool(b["ff_soles"], "ff_soles", 2, ff_ref_);
    force_ref_ = bind(b["force_ref"], "force_ref", 3);
    zmp_ref_ = bind(b["zmp_ref"], "zmp_ref", 2);
    plan_bound_ = true;
  }

  // the command, its limits (position, velocity, effort) and the copy of the last good
  // feed-forward torque that a hold keeps
  void bind_command(py::dict b) {
    theta_ref_ = bind(b["theta_ref"], "theta_ref", n_);
    theta_dot_ref_ = bind(b["theta_dot_ref"], "theta_dot_ref", n_);
    tau_ff_ = bind(b["tau_ff"], "tau_ff", n_);
    lo_ = bind(b["lower"], "lower", n_);
    hi_ = bind(b["upper"], "upper", n_);
    vlim_ = bind(b["vlim"], "vlim", n_);
    tlim_ = bind(b["tau_limit"], "tau_limit", n_);
    tau_hold_ = bind(b["tau_hold"], "tau_hold", n_);
    command_bound_ = true;
  }

  // the measurement's rules (viip.guard.MeasurementGuard.bounds: its numbers, not retyped)
  // and its clock [time of the last good sample (NaN: none), 1 if the next may repeat it]
  void bind_guard(py::dict b) {
    q_lo_ = bind(b["q_lo"], "q_lo", n_);
    q_hi_ = bind(b["q_hi"], "q_hi", n_);
    clock_ = bind(b["clock"], "clock", 2);
    watchdog_ = b["watchdog"].cast<double>();
    max_pos_ = b["max_base_distance"].cast<double>();
    max_speed_ = b["max_speed"].cast<double>();
    max_rate_ = b["max_rate"].cast<double>();
    max_wrench_ = b["max_wrench"].cast<double>();
    quat_tol_ = b["quat_tol"].cast<double>();
    guard_bound_ = true;
  }

  // One block: the writer's name, its first row and row count in the stack, its buffers.
  // Returns the block's index (for block_set).
  int bind_block(const std::string& writer, long first_row, long rows, py::dict buf) {
    if (M_.p == nullptr) throw std::runtime_error("Core.bind_block: bind_stack first");
    BlockRec r;
    bool found = false;
    for (const auto& w : kWriters)
      if (w.first == writer) { r.kind = w.second; found = true; }
    if (!found) throw std::invalid_argument("block writer '" + writer + "' is not compiled");
    r.name = writer;
    if (first_row < 0 || first_row + rows > rows_M_)
      throw std::invalid_argument("block " + writer + ": rows " + std::to_string(first_row) + "+" +
                                  std::to_string(rows) + " do not fit the stack");
    r.r0 = first_row;
    r.rows = rows;
    auto need = [&](long want) {
      if (rows != want)
        throw std::invalid_argument("block " + writer + ": got " + std::to_string(rows) + " rows; must have " +
                                    std::to_string(want));
    };
    switch (r.kind) {
      case Kind::Cog:
        need(3);
        r.a = bind(item(buf, "velocity", writer), "velocity", 3);
        break;
      case Kind::SoleRelative:
        need(6);
        r.a = bind(item(buf, "R", writer), "R", 9);
        r.b = bind(item(buf, "p", writer), "p", 3);
        r.c = bind(item(buf, "v_ff", writer), "v_ff", 3);
        r.gain = bind(item(buf, "gain", writer), "gain", 1);
        break;
      case Kind::Attitude:
        need(3);
        r.a = bind(item(buf, "R", writer), "R", 9);
        r.gain = bind(item(buf, "gain", writer), "gain", 1);
        break;
      case Kind::Posture:
        r.a = bind(item(buf, "nominal", writer), "nominal", rows);
        r.gain = bind(item(buf, "gain", writer), "gain", 1);
        r.idx = bind_int(item(buf, "joints", writer), "joints", rows);
        for (long k = 0; k < rows; ++k)
          if (r.idx.p[k] < 0 || r.idx.p[k] >= n_) throw std::invalid_argument("joints: index out of range");
        r.theta = bind(item(buf, "theta_ref", writer), "theta_ref", n_);
        break;
      case Kind::AngularMomentum:
        need(3);
        r.gain = bind(item(buf, "gain", writer), "gain", 1);
        break;
      case Kind::SoleToBase: {
        need(6);
        r.a = bind(item(buf, "R", writer), "R", 9);
        r.b = bind(item(buf, "d", writer), "d", 3);
        r.gain = bind(item(buf, "gain", writer), "gain", 1);
        IBuf side = bind_int(item(buf, "side", writer), "side", 1);
        if (side.p[0] != 0 && side.p[0] != 1) throw std::invalid_argument("side: must be 0 (left) or 1 (right)");
        r.side = side.p[0];
        break;
      }
    }
    blocks_.push_back(r);
    return static_cast<int>(blocks_.size()) - 1;
  }

  // A list of bound blocks written together (an active set); returns its handle.
  int block_set(std::vector<int> ids) {
    for (int i : ids)
      if (i < 0 || i >= static_cast<int>(blocks_.size())) throw std::invalid_argument("block_set: unknown block");
    sets_.push_back(SetRec{ids, py::none(), nullptr});
    return static_cast<int>(sets_.size()) - 1;
  }

  // The set's solve (a Solver of the same active set, on the stack bound here): run() then
  // writes, solves and finishes in one call.
  void attach_solver(int handle, py::object solver) {
    check_handle(handle, "attach_solver");
    Solver* s = solver.cast<Solver*>();
    sets_[handle].solver_ref = solver;
    sets_[handle].solver = s;
  }

  // -- the state (RobotState.update) -------------------------------------------------------
  // Returns the floor height: the mean height of the soles in contact, else floor_z.
  // `checked`: the measurement is refused (MeasurementFault, nothing written) unless it
  // keeps every rule of bind_guard; a good one advances the clock.
  double update(py::handle m, double floor_z, bool checked = false) {
    if (!state_bound_) throw std::runtime_error("Core.update: bind_state first");
    if (checked && !guard_bound_) throw std::runtime_error("Core.update: bind_guard first");
    const double t = checked ? time_of(m) : 0.0;
    static PyObject* const k_bp = PyUnicode_InternFromString("base_pos");
    static PyObject* const k_bq = PyUnicode_InternFromString("base_quat");
    static PyObject* const k_qj = PyUnicode_InternFromString("q_joints");
    static PyObject* const k_vj = PyUnicode_InternFromString("v_joints");
    static PyObject* const k_bl = PyUnicode_InternFromString("base_linvel");
    static PyObject* const k_ba = PyUnicode_InternFromString("base_angvel");
    static PyObject* const k_aw = PyUnicode_InternFromString("ankle_wrench");
    Arr bp = field(m, k_bp, "base_pos", 3), bq = field(m, k_bq, "base_quat", 4), qj = field(m, k_qj, "q_joints", n_);
    Arr vj = field(m, k_vj, "v_joints", n_), bl = field(m, k_bl, "base_linvel", 3);
    Arr ba = field(m, k_ba, "base_angvel", 3), aw = field(m, k_aw, "ankle_wrench", 12);
    if (checked) {
      shaped(bp, "base_pos", 3); shaped(bq, "base_quat", 4); shaped(qj, "q_joints", n_); shaped(vj, "v_joints", n_);
      shaped(bl, "base_linvel", 3); shaped(ba, "base_angvel", 3); shaped(aw, "ankle_wrench", 2, 6);
      check_values(bp.data(), bq.data(), qj.data(), vj.data(), bl.data(), ba.data(), aw.data());
      clock_.p[1] = std::isnan(clock_.p[0]) ? 1.0 : 0.0;
      clock_.p[0] = t;
    }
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
    kin_q_ = qmap;  // the configuration data_'s placements and joint data are of (centroidal_map)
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

  // A_g at q_: pinocchio's computeCentroidalMap, without its forward kinematics when this
  // tick's update already placed the joints at exactly this q (the same oMi and joint data
  // that pass would compute again, so A_g is the same to the bit: tests/test_core.py);
  // ``full`` runs the whole of computeCentroidalMap (the test's reference).
  void centroidal_map(bool full = false) {
    const MapVecX q(q_.p, nq_);
    if (full || kin_q_.size() != nq_ || !(kin_q_.array() == q.array()).all()) {
      pin::computeCentroidalMap(model_, data_, q);
    } else {
      data_.oYcrb[0].setZero();
      for (pin::JointIndex i = 1; i < static_cast<pin::JointIndex>(model_.njoints); ++i)
        data_.oYcrb[i] = data_.oMi[i].act(model_.inertias[i]);
      data_.Ag.setZero();
      typedef pin::impl::CcrbaBackwardStep<double, 0, pin::JointCollectionDefaultTpl> Backward;
      for (pin::JointIndex i = static_cast<pin::JointIndex>(model_.njoints - 1); i > 0; --i)
        Backward::run(model_.joints[i], data_.joints[i], Backward::ArgsType(model_, data_));
      data_.com[0] = data_.oYcrb[0].lever();  // about the COG, as computeCentroidalMap ends
      auto Ag_lin = data_.Ag.middleRows<3>(pin::Force::LINEAR);
      auto Ag_ang = data_.Ag.middleRows<3>(pin::Force::ANGULAR);
      for (long i = 0; i < nv_; ++i) Ag_ang.col(i) += Ag_lin.col(i).cross(data_.com[0]);
    }
    MapRMatX(Ag_.p, 6, nv_) = data_.Ag;
  }

  // -- the blocks (viip.wbc.blocks) ---------------------------------------------------------
  void write_blocks(int handle) {
    if (!state_bound_ || !plan_bound_ || M_.p == nullptr) throw std::runtime_error("Core: bind state, stack, plan first");
    check_handle(handle, "write_blocks");
    const long s = support_.p[0];
    if (s != 0 && s != 1) throw std::invalid_argument("plan support: must be 0 (left) or 1 (right)");
    for (int i : sets_[handle].ids) write(blocks_[i], static_cast<int>(s));
  }

  // -- the tick after the plan (Controller.tick): write_blocks, the set's solve into
  // theta_dot_ref, finish. Returns λ >= 0 when all went; else what stopped it, the Python
  // path taking over from there: the solve's NaN / -1 / -2 (Solver::solve_into; the blocks
  // are written, nothing else), or -3 when finish refused a non-finite command.
  double run(int handle, double floor, double gain, bool unit_scale, double dt) {
    if (!command_bound_) throw std::runtime_error("Core.run: bind_command first");
    write_blocks(handle);
    Solver* solver = sets_[handle].solver;
    if (solver == nullptr) throw std::runtime_error("Core.run: attach_solver first");
    const double lam = solver->solve_into(floor, gain, unit_scale, theta_dot_ref_.p);
    if (!(lam >= 0.0)) return lam;
    return finish(dt) ? lam : -3.0;
  }

  // -- the horizontal law (HorizontalLaw.step), its common case ------------------------------
  // viip::horizontal_inside (contact.hpp) on the state's COG. Returns false, writing
  // nothing, when the ZMP must be clamped or an input is out of the law's domain: the Python
  // path then clamps (or raises).
  bool horizontal(double fz_ref, double floor_z, double xr, double yr, double k1, double qsum, double margin,
                  py::handle edges_obj, int n_vertices, py::handle zmp_obj, py::handle acc_obj) {
    if (!state_bound_) throw std::runtime_error("Core.horizontal: bind_state first");
    const double h = com_.p[2] - floor_z;
    if (!(h >= hc_.min_height) || !(fz_ref >= 0.0) || !std::isfinite(fz_ref) || n_vertices < 3) return false;
    Arr edges = Arr::ensure(edges_obj);
    if (!edges || edges.ndim() != 2 || edges.shape(1) != 5) throw std::invalid_argument("edges: must be (k, 5)");
    Buf zmp = bind(zmp_obj, "zmp", 2), acc = bind(acc_obj, "accel", 3);
    return viip::horizontal_inside(hc_, com_.p, com_vel_.p, fz_ref, floor_z, xr, yr, k1, qsum, margin, edges.data(),
                                   edges.shape(0), n_vertices, zmp.p, acc.p);
  }

  // -- a scheme's contact tick (StandScheme.step without steps) -----------------------------
  // The laws' parameters and buffers (Scheme.bind_contact_twin: VerticalImpedance.twin_params,
  // HorizontalLaw.twin_buffers, SrvIntegrator.twin_buffers) and the plan's contact buffers.
  void bind_contact(py::dict b) {
    if (!state_bound_) throw std::runtime_error("Core.bind_contact: bind_state first");
    auto get = [&](const char* k) -> py::handle {
      if (!b.contains(k)) throw std::invalid_argument(std::string("bind_contact: '") + k + "' missing");
      return b[k];
    };
    auto num = [&](const char* k) { return get(k).cast<double>(); };
    ContactLaw L;
    L.mass = num("mass");
    L.g = num("g");
    if (!(L.mass > 0.0 && std::isfinite(L.mass))) throw std::invalid_argument("bind_contact: mass must be > 0");
    L.imp.K_Dz = num("K_Dz");
    L.imp.fz_min = num("fz_min");
    L.imp.fz_min_ratio = num("fz_min_ratio");
    L.k1 = num("k1");
    L.qsum = num("qsum");
    L.margin = num("margin");
    if (!(L.margin >= 0.0 && std::isfinite(L.margin))) throw std::invalid_argument("bind_contact: margin must be >= 0");
    Arr edges = Arr::ensure(get("edges"));
    if (!edges || edges.ndim() != 2 || edges.shape(1) != 5) throw std::invalid_argument("edges: must be (k, 5)");
    L.edges.assign(edges.data(), edges.data() + edges.size());
    L.n_edges = edges.shape(0);
    L.n_vertices = get("n_vertices").cast<int>();
    Arr target = Arr::ensure(get("target"));
    if (!target || target.ndim() != 2 || target.shape(1) != 2) throw std::invalid_argument("target: must be (t, 2)");
    L.target.assign(target.data(), target.data() + target.size());
    L.n_target = target.shape(0);
    Arr centroid = Arr::ensure(get("centroid"));
    if (!centroid || centroid.size() != 2) throw std::invalid_argument("centroid: must have 2 entries");
    L.centroid[0] = centroid.data()[0];
    L.centroid[1] = centroid.data()[1];
    L.xy_ref = bind(get("xy_ref"), "xy_ref", 2);
    L.zmp = bind(get("zmp"), "zmp", 2);
    L.accel = bind(get("accel"), "accel", 3);
    L.srv_v = bind(get("srv_v"), "srv_v", 3);
    L.srv_dt = num("srv_dt");
    L.srv_alpha = num("srv_alpha");
    L.srv_measured = get("srv_measured").cast<bool>();
    L.support = bind_int(get("support"), "support", 1);
    L.ff_soles = viip::bind_bool(get("ff_soles"), "ff_soles", 2, L.ff_ref);
    L.force_ref = bind(get("force_ref"), "force_ref", 3);
    L.zmp_ref = bind(get("zmp_ref"), "zmp_ref", 2);
    L.com_ref = bind(get("com_ref"), "com_ref", 3);
    L.cog_velocity = bind(get("cog_velocity"), "cog_velocity", 3);
    L.support_side = get("support_side").cast<long>();
    if (L.support_side != 0 && L.support_side != 1) throw std::invalid_argument("support_side: must be 0 or 1");
    L.bound = true;
    contact_law_ = std::move(L);
    ++contact_bindings_;
  }

  // The contact tick for the impedance's fields a scheme retunes per tick (ref z_G, m;
  // ref z_G', m/s; K_Pz, 1/s^2): ref f_z (Eq. 8, 15), the ZMP
  // and the ref COG acceleration (Eq. 16-19: the common case as Core.horizontal, else the
  // clamp), the SRV into the COG block's target, the plan's support, feed-forward wrench
  // and COG reference. Returns ref f_z; NaN, writing nothing, where the Python path raises.
  double contact(double floor_z, double z_ref, double zd_ref, double K_Pz) {
    if (!contact_law_.bound || !state_bound_) throw std::runtime_error("Core.contact: bind_contact first");
    return contact_tick(floor_z, z_ref, zd_ref, K_Pz);
  }

  // -- the jump's contact tick (JumpScheme.step without steps) ------------------------------
  // The phase's mode ("stoop", "liftoff", "landing", "stand"), its constants and its
  // impedance (JumpScheme._jump_params), for the contact tick bound last (bind_contact).
  void bind_jump(py::dict b) {
    if (!contact_law_.bound) throw std::runtime_error("Core.bind_jump: bind_contact first");
    auto get = [&](const char* k) -> py::handle {
      if (!b.contains(k)) throw std::invalid_argument(std::string("bind_jump: '") + k + "' missing");
      return b[k];
    };
    auto num = [&](const char* k, bool positive) {
      const double x = get(k).cast<double>();
      if (!std::isfinite(x) || (positive && !(x > 0.0)))
        throw std::invalid_argument(std::string("bind_jump: ") + k + ": got " + std::to_string(x) + "; must be finite" +
                                    (positive ? " and > 0" : ""));
      return x;
    };
    JumpTick J;
    const std::string mode = get("mode").cast<std::string>();
    if (mode == "stoop") J.mode = JumpTick::Stoop;
    else if (mode == "liftoff") J.mode = JumpTick::Liftoff;
    else if (mode == "landing") J.mode = JumpTick::Landing;
    else if (mode == "stand") J.mode = JumpTick::Stand;
    else throw std::invalid_argument("bind_jump: mode: got '" + mode + "'; must be stoop, liftoff, landing or stand");
    J.t0 = num("t0", false);
    J.stoop_time = num("stoop_time", true);
    J.h0 = num("h0", false);
    J.z_lo = num("z_lo", true);
    J.z_d = num("z_d", true);
    J.bottom_tol = num("bottom_tol", true);
    J.rest_speed = num("rest_speed", true);
    J.z_H = num("z_H", false);
    J.g = num("g", true);
    J.cap_ratio = num("cap_ratio", true);
    if (!(J.cap_ratio >= 1.0)) throw std::invalid_argument("bind_jump: cap_ratio: must be >= 1");
    J.online_gain = get("online_gain").cast<bool>();
    py::object imp = py::reinterpret_borrow<py::object>(get("impedance"));
    for (const char* k : {"z_ref", "zd_ref", "K_Pz"})
      if (!py::hasattr(imp, k)) throw std::invalid_argument(std::string("bind_jump: impedance: has no ") + k);
    jump_ = J;
    jump_impedance_ = imp;
    jump_contact_binding_ = contact_bindings_;
    jump_bound_ = true;
  }

  // One ordinary tick of the jump's contact phase at the clock t (s): the phase's reference,
  // gain and transition test (JumpTick::prepare), then the contact law (Core.contact); the
  // impedance's retuned fields written back to it. Returns ref f_z; NaN, having changed
  // nothing, when a transition is due or where the contact law declines (the scheme then
  // runs its Python reference for the tick).
  double jump(double t, double floor_z) {
    if (!jump_bound_) throw std::runtime_error("Core.jump: bind_jump first");
    if (jump_contact_binding_ != contact_bindings_)
      throw std::runtime_error("Core.jump: the contact tick was bound again since bind_jump; bind_jump again");
    const JumpTick& J = jump_;
    static PyObject* const names[3] = {PyUnicode_InternFromString("z_ref"), PyUnicode_InternFromString("zd_ref"),
                                       PyUnicode_InternFromString("K_Pz")};
    // the impedance's fields as the Python reference reads them, each tick (a user may
    // retune them between two ticks)
    double z_ref = viip::fastcall::get_float(jump_impedance_, names[0]);
    double zd_ref = viip::fastcall::get_float(jump_impedance_, names[1]);
    double K_Pz = viip::fastcall::get_float(jump_impedance_, names[2]);
    if (!J.prepare(t, floor_z, com_.p[2], com_vel_.p[2], z_ref, zd_ref, K_Pz)) return std::nan("");
    const double fz = contact_tick(floor_z, z_ref, zd_ref, K_Pz);
    if (fz != fz) return fz;
    // the impedance as the Python reference leaves it (the fields this phase retunes)
    if (J.mode == JumpTick::Stoop) {
      viip::fastcall::set_float(jump_impedance_, names[0], z_ref);
      viip::fastcall::set_float(jump_impedance_, names[1], zd_ref);
    } else if (J.mode == JumpTick::Liftoff && J.online_gain) {
      viip::fastcall::set_float(jump_impedance_, names[2], K_Pz);
    }
    return fz;
  }

  // -- the whole ordinary tick (Controller.tick) ----------------------------------------------
  // Controller.tick on a tick whose scheme step is the bound jump (JumpScheme.compiled_tick)
  // and whose active set's blocks, solve and end are `handle` (Core.run): the checked update
  // (the RobotState `state`'s floor_z and t set, as RobotState.update sets them), Core.jump
  // (the TickPlan `plan`'s fz_ref set), Core.run. The two objects are passed, not kept: the
  // state holds this core, and a reference back would keep both alive for ever. Returns
  // run's result; -10, after the update only, where the jump declines (a transition is due,
  // or its law's domain ends): the scheme's Python step goes on from the updated state.
  double tick(py::handle m, py::handle state, py::handle plan, double floor_z, int handle, double floor, double gain,
              bool unit_scale, double dt) {
    static PyObject* const k_floor = PyUnicode_InternFromString("floor_z");
    static PyObject* const k_t = PyUnicode_InternFromString("t");
    static PyObject* const k_fz = PyUnicode_InternFromString("fz_ref");
    const double fl = update(m, floor_z, true);
    viip::fastcall::set_float(state, k_floor, fl);
    PyObject* t = PyObject_GetAttr(m.ptr(), k_t);  // the measurement's own t, as RobotState.update keeps it
    if (t == nullptr) throw py::error_already_set();
    const int r = PyObject_SetAttr(state.ptr(), k_t, t);
    const double tt = PyFloat_AsDouble(t);  // what st.t gives Core.jump
    Py_DECREF(t);
    if (r < 0 || (tt == -1.0 && PyErr_Occurred())) throw py::error_already_set();
    const double fz = jump(tt, fl);
    if (fz != fz) return -10.0;
    viip::fastcall::set_float(plan, k_fz, fz);
    return run(handle, floor, gain, unit_scale, dt);
  }

  // -- the end of the tick (Controller.tick after the solve) --------------------------------
  // Clip theta_dot_ref to the velocity limits, the feed-forward clipped to the effort
  // limits; only if both are finite, integrate theta_ref (inside the position limits) and
  // keep tau_ff as the last good one. Returns false, theta_ref untouched, if not.
  bool finish(double dt) {
    if (!command_bound_ || !state_bound_ || !plan_bound_) throw std::runtime_error("Core.finish: bind_command first");
    double *qd = theta_dot_ref_.p, *th = theta_ref_.p, *tau = tau_ff_.p;
    const double *lo = lo_.p, *hi = hi_.p, *vl = vlim_.p, *tl = tlim_.p;
    bool ok = true;
    for (int i = 0; i < n_; ++i) {
      qd[i] = std::min(std::max(qd[i], -vl[i]), vl[i]);
      ok = ok && std::isfinite(qd[i]);
    }
    feedforward();
    for (int i = 0; i < n_; ++i) {
      tau[i] = std::min(std::max(tau[i], -tl[i]), tl[i]);
      ok = ok && std::isfinite(tau[i]);
    }
    if (!ok) return false;
    for (int i = 0; i < n_; ++i) th[i] = std::min(std::max(th[i] + qd[i] * dt, lo[i]), hi[i]);
    std::copy(tau, tau + n_, tau_hold_.p);
    return true;
  }

 private:
  // Core.contact's law (its bindings checked by the caller)
  double contact_tick(double floor_z, double z_ref, double zd_ref, double K_Pz) {
    ContactLaw& L = contact_law_;
    L.imp.zd_ref = zd_ref;
    L.imp.K_Pz = K_Pz;
    const double* com = com_.p;
    const double* vel = com_vel_.p;
    const double fz = viip::vertical_fz_ref(L.imp, z_ref, com[2], vel[2], L.mass, L.g);  // Eq. (8), (15)
    const double xr = L.xy_ref.p[0], yr = L.xy_ref.p[1];
    if (!viip::horizontal_inside(hc_, com, vel, fz, floor_z, xr, yr, L.k1, L.qsum, L.margin, L.edges.data(),
                                 L.n_edges, L.n_vertices, L.zmp.p, L.accel.p) &&
        !L.clamped(hc_, com, vel, fz, floor_z, xr, yr))
      return std::nan("");
    L.write_plan(vel, z_ref);
    return fz;
  }

  // the measurement's time, checked against the clock (finite, increasing, not stale)
  double time_of(py::handle m) {
    static PyObject* name = PyUnicode_InternFromString("t");
    PyObject* obj = PyObject_GetAttr(m.ptr(), name);
    if (obj == nullptr) throw py::error_already_set();
    const bool text = PyUnicode_Check(obj) || PyBytes_Check(obj);
    const double t = text ? std::nan("") : PyFloat_AsDouble(obj);
    Py_DECREF(obj);
    if (PyErr_Occurred()) PyErr_Clear();
    if (!std::isfinite(t)) fault("t");
    const double last = clock_.p[0];
    if (!std::isnan(last) && (!(t > last || (clock_.p[1] != 0.0 && t == last)) || !(t - last <= watchdog_)))
      fault("t");
    return t;
  }

  // the rules of viip.guard, in its order (the Python guard names what is wrong)
  void check_values(const double* bp, const double* bq, const double* qj, const double* vj, const double* bl,
                    const double* ba, const double* aw) {
    if (!within(bp, 3, max_pos_)) fault("base_pos");
    const double n2 = bq[0] * bq[0] + bq[1] * bq[1] + bq[2] * bq[2] + bq[3] * bq[3];
    if (!(std::abs(std::sqrt(n2) - 1.0) <= quat_tol_)) fault("base_quat");
    for (int i = 0; i < n_; ++i)
      if (!(qj[i] >= q_lo_.p[i] && qj[i] <= q_hi_.p[i])) fault("q_joints");
    if (!within(vj, n_, max_rate_)) fault("v_joints");
    if (!within(bl, 3, max_speed_)) fault("base_linvel");
    if (!within(ba, 3, max_rate_)) fault("base_angvel");
    if (!within(aw, 12, max_wrench_)) fault("ankle_wrench");
  }

  void write(const BlockRec& r, int s) {
    MapRMatX M(M_.p, rows_M_, n_ + 1);
    MapRMatX Jf(J_feet_.p, 12, nv_);
    auto JL = [&](int k) { return Jf.block(6 * k, 6, 3, n_); };
    auto JA = [&](int k) { return Jf.block(6 * k + 3, 6, 3, n_); };
    const long r0 = r.r0;
    switch (r.kind) {
      case Kind::Cog: {  // Eq. (20) with J_G of Eq. (42): J_com - J_F + [(p_G - p_F) x] J_wF
        MapRMatX Jcom(Jcom_.p, 3, nv_);
        const Vec3 ps = MapVec3(foot_pos_.p + 3 * s);
        auto J = M.block(r0, 0, 3, n_);
        J.noalias() = skew(MapVec3(com_.p) - ps) * JA(s);
        J += Jcom.rightCols(n_) - JL(s);
        for (int i = 0; i < 3; ++i) M(r0 + i, n_) = r.a.p[i];
        break;
      }
      case Kind::SoleRelative: {  // the other sole relative to the support sole
        const int o = 1 - s;
        const Vec3 ps = MapVec3(foot_pos_.p + 3 * s), po = MapVec3(foot_pos_.p + 3 * o);
        const Mat3 Rs = MapRMat3(foot_rot_.p + 9 * s), Ro = MapRMat3(foot_rot_.p + 9 * o);
        auto J = M.block(r0, 0, 6, n_);
        J.topRows(3).noalias() = skew(po - ps) * JA(s);
        J.topRows(3) += JL(o) - JL(s);
        J.bottomRows(3) = JA(o) - JA(s);
        const double k = r.gain.p[0];
        const Mat3 Rrel = MapRMat3(r.a.p);
        const Vec3 prel = MapVec3(r.b.p);
        const Vec3 e = k * (ps + Rs * prel - po);
        const Vec3 w = k * log3(Mat3((Rs * Rrel) * Ro.transpose()));
        for (int i = 0; i < 3; ++i) { M(r0 + i, n_) = r.c.p[i] + e[i]; M(r0 + 3 + i, n_) = w[i]; }
        break;
      }
      case Kind::Attitude: {  // base attitude, Eq. (39): omega_0 = -J_wF theta_dot
        const Vec3 e = r.gain.p[0] * log3(Mat3(MapRMat3(r.a.p) * MapRMat3(R_base_.p).transpose()));
        M.block(r0, 0, 3, n_) = -JA(s);
        for (int i = 0; i < 3; ++i) M(r0 + i, n_) = e[i];
        break;
      }
      case Kind::Posture: {  // J is a constant selection, written once by Python
        const double k = r.gain.p[0];
        for (long i = 0; i < r.rows; ++i) M(r0 + i, n_) = k * (r.a.p[i] - r.theta.p[r.idx.p[i]]);
        break;
      }
      case Kind::AngularMomentum: {  // centroidal angular momentum with the support sole at rest
        centroidal_map();
        MapRMatX Ag(Ag_.p, 6, nv_);
        const Vec3 ps = MapVec3(foot_pos_.p + 3 * s);
        const Mat3 RT = MapRMat3(R_base_.p).transpose();
        Eigen::Matrix<double, 6, 6> G = Eigen::Matrix<double, 6, 6>::Zero();
        G.topLeftCorner<3, 3>() = RT;
        G.bottomRightCorner<3, 3>() = RT;
        G.topRightCorner<3, 3>() = RT * skew(ps - MapVec3(q_.p));
        const Eigen::Matrix<double, 3, 6> C = Ag.block<3, 6>(3, 0) * G;
        auto J = M.block(r0, 0, 3, n_);
        J.noalias() = -C * Jf.block(6 * s, 6, 6, n_);
        J += Ag.block(3, 6, 3, n_);
        const Vec3 h = Ag.bottomRows(3) * MapVecX(v_.p, nv_);
        for (int i = 0; i < 3; ++i) M(r0 + i, n_) = -r.gain.p[0] * h[i];
        break;
      }
      case Kind::SoleToBase: {  // a sole relative to the base, at its offset from the COG
        const int k = static_cast<int>(r.side);
        const Mat3 R = MapRMat3(R_base_.p);
        const double* v = v_.p;
        const Vec3 w = R * MapVec3(const_cast<double*>(v) + 3);
        const Vec3 vb = R * MapVec3(const_cast<double*>(v));
        const Vec3 b = MapVec3(q_.p), c = MapVec3(com_.p), cv = MapVec3(com_vel_.p);
        const double kf = r.gain.p[0];
        M.block(r0, 0, 6, n_) = Jf.block(6 * k, 6, 6, n_);
        const Vec3 p = MapVec3(foot_pos_.p + 3 * k), d = MapVec3(r.b.p);
        const Vec3 lin = cv + kf * (c + d - p) - vb - w.cross(p - b);
        const Mat3 Rt = MapRMat3(r.a.p), Rk = MapRMat3(foot_rot_.p + 9 * k);
        const Vec3 ang = kf * log3(Mat3(Rt * Rk.transpose())) - w;
        for (int i = 0; i < 3; ++i) { M(r0 + i, n_) = lin[i]; M(r0 + 3 + i, n_) = ang[i]; }
        break;
      }
    }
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

  // tau_ff = g(q) - sum_i J_i^T F_i: the plan's ground force at its ZMP, split between the
  // soles it names (none: in the air every body falls alike, no joint torque holds gravity)
  void feedforward() {
    double* tau = tau_ff_.p;
    const bool l = ff_[0], rr = ff_[1];
    if (!l && !rr) {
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
    if (l != rr) {
      const int k = l ? 0 : 1;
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
  Eigen::VectorXd kin_q_;  // q of the last update's kinematics pass (empty before the first)
  int nq_ = 0, nv_ = 0, n_ = 0;
  double mass_ = 0, threshold_ = 0;
  HorizontalConstants hc_;
  ContactLaw contact_law_;
  long contact_bindings_ = 0;  // how often bind_contact has bound a contact tick
  JumpTick jump_;
  py::object jump_impedance_;
  long jump_contact_binding_ = -1;
  bool jump_bound_ = false;
  Vec3 neg_m_g_;
  pin::Data::Matrix6x J6_;
  bool state_bound_ = false, plan_bound_ = false, command_bound_ = false, guard_bound_ = false;
  Buf q_, v_, com_, com_vel_, Jcom_, J_feet_, foot_pos_, foot_rot_, R_base_, wrench_, zmp_, grav_, Ag_;
  bool* contact_ = nullptr;
  py::object contact_ref_;
  Buf M_;
  py::ssize_t rows_M_ = 0;
  IBuf support_;
  bool* ff_ = nullptr;
  py::object ff_ref_;
  Buf force_ref_, zmp_ref_;
  Buf theta_ref_, theta_dot_ref_, tau_ff_, lo_, hi_, vlim_, tlim_, tau_hold_;
  Buf q_lo_, q_hi_, clock_;
  double watchdog_ = 0, max_pos_ = 0, max_speed_ = 0, max_rate_ = 0, max_wrench_ = 0, quat_tol_ = 0;
  std::vector<BlockRec> blocks_;
  struct SetRec {
    std::vector<int> ids;
    py::object solver_ref;  // keeps the Solver alive
    Solver* solver;
  };
  std::vector<SetRec> sets_;

  void check_handle(int handle, const char* what) const {
    if (handle < 0 || handle >= static_cast<int>(sets_.size()))
      throw std::invalid_argument(std::string(what) + ": bad handle");
  }
};

PYBIND11_MODULE(_core, mod) {
  mod.doc() = "viip's compiled tick core (see src/viip/core/_core.cpp and docs/control.md)";
  mod.def("joint_types", []() { return kJointTypes; }, "pinocchio joint type names the core rebuilds");
  mod.def("writers", &writer_names, "names of the compiled block writers");
  py::register_exception<MeasurementFault>(mod, "MeasurementFault", PyExc_ValueError);
  py::class_<Core> core_cls(mod, "Core");
  core_cls
      .def(py::init<py::list, Arr, py::list, double, double, py::dict>(), py::arg("joints"), py::arg("gravity"),
           py::arg("frames"), py::arg("mass"), py::arg("contact_threshold"), py::arg("constants"))
      .def_property_readonly("nq", &Core::nq)
      .def_property_readonly("nv", &Core::nv)
      .def("bind_state", &Core::bind_state)
      .def("bind_stack", &Core::bind_stack)
      .def("bind_plan", &Core::bind_plan)
      .def("bind_command", &Core::bind_command)
      .def("bind_guard", &Core::bind_guard)
      .def("bind_block", &Core::bind_block)
      .def("block_set", &Core::block_set)
      .def("attach_solver", &Core::attach_solver)
      .def("run", &Core::run)
      .def("update", &Core::update, py::arg("m"), py::arg("floor_z"), py::arg("checked") = false)
      .def("centroidal_map", &Core::centroidal_map, py::arg("full") = false)
      .def("write_blocks", &Core::write_blocks)
      .def("horizontal", &Core::horizontal)
      .def("bind_contact", &Core::bind_contact)
      .def("contact", &Core::contact, py::arg("floor_z"), py::arg("z_ref"), py::arg("zd_ref"), py::arg("K_Pz"))
      .def("bind_jump", &Core::bind_jump)
      .def("tick", &Core::tick)
      .def("jump", &Core::jump, py::arg("t"), py::arg("floor_z"))
      .def("finish", &Core::finish);
  // the calls of every tick, without pybind11's generic dispatch (fastcall.hpp): the
  // same members, positional arguments and results as the bindings above, which they replace
  static PyMethodDef tick_calls[] = {
      {"update", viip::fastcall::method(&viip::fastcall::call<&Core::update, true>),
       METH_FASTCALL, "update(m, floor_z, checked=False) -> float: the state (RobotState.update); positional"},
      {"contact", viip::fastcall::method(&viip::fastcall::call<&Core::contact>),
       METH_FASTCALL, "contact(floor_z, z_ref, zd_ref, K_Pz) -> float: the scheme's contact tick; positional"},
      {"jump", viip::fastcall::method(&viip::fastcall::call<&Core::jump>),
       METH_FASTCALL, "jump(t, floor_z) -> float: the jump's contact tick (NaN: run the reference); positional"},
      {"tick", viip::fastcall::method(&viip::fastcall::call<&Core::tick>),
       METH_FASTCALL, "tick(m, state, plan, floor_z, handle, floor, gain, unit_scale, dt) -> float: update, jump, run"},
      {"run", viip::fastcall::method(&viip::fastcall::call<&Core::run>),
       METH_FASTCALL, "run(handle, floor, gain, unit_scale, dt) -> float: blocks, solve, finish; positional"},
  };
  for (PyMethodDef& def : tick_calls) viip::fastcall::bind(core_cls, &def);
  py::object solver_cls = py::class_<Solver>(mod, "Solver")
      .def(py::init<py::object, py::object, py::object, py::object, py::object, py::object, py::object,
                    py::object, py::object, int, double>())
      .def("solve", &Solver::solve)
      .def_property_readonly("damping", &Solver::damping)
      .def("residuals", &Solver::residuals);
  // the residuals the closed loop logs every period (Workspace.residual_array), likewise
  static PyMethodDef residuals_call[] = {
      {"residuals",
       viip::fastcall::method(&viip::fastcall::call<&Solver::residuals>),
       METH_FASTCALL, "residuals(out): |J_i theta_dot - v_i| per block into out, NaN where inactive; positional"}};
  viip::fastcall::bind(solver_cls, &residuals_call[0]);
}
