// viip.sim._harness — the compiled twin of the MuJoCo harness's per-tick work, on MuJoCo's C API.
//
// The same computations as the Python reference (viip.sim.harness.MujocoSim, viip.sim.runner):
//   Harness.measure       = MujocoSim.measure (a Measurement of fresh arrays)
//   Harness.measure_truth = measure's sensor fields copied into the sensor models' truth
//                           (viip.sim.sensors.RobotSensors.__call__'s copies), no Measurement
//   Harness.apply         = MujocoSim.apply (gains into actuator_biasprm when they change, ctrl)
//   Harness.step          = MujocoSim.step (the push force, mj_step; with the IMU, its mean)
//   Harness.record        = the runner's log row: the controller's side (runner._log_controller's
//                           fixed fields) and MujocoSim.truth, then the loop's checks (a
//                           simulator state that is not finite, the torso tilt, a geom other
//                           than the soles on the floor)
//   Harness.record_step   = record, then step when the checks passed
//   Harness.period        = apply on the bound command when it is finite, then record_step: the
//                           period after the tick, one call (the runner's compiled loop)
//   Harness.clock         = MujocoSim.time
//   Sensors.sample        = viip.sim.sensors.SensorSuite.sample without faults: the noise
//                           drawn from the suite's numpy generator by numpy's own fill
//                           (random_standard_normal_fill of libnpyrandom, under the
//                           generator's lock: the numbers and the generator's state of
//                           rng.standard_normal(out=w)), scaled, the biases' walk, the IMU
//                           with its ranges, the encoders' quantization and velocity, the
//                           F/T offset and noise
//
// No index or constant is retyped: MujocoSim gives every index (actuators, sensors, sites,
// bodies, the floor's geoms, the gathers of the configuration), the force/torque sign, the
// torque clip and the Measurement class; the runner gives the fall tilt and the log's
// buffers, which bind_log takes by the log schema's field names (viip.log.SCHEMA), as
// MujocoSim.truth and the runner write them.
// The arithmetic is the reference's, operation by operation and in its order; the file is
// compiled without floating-point contraction (-ffp-contract=off), so the harness's numbers
// are the Python reference's to the bit (tests/test_harness_compiled.py).
//
// mjModel and mjData are the Python objects' own (their _address); `import mujoco` has
// loaded libmujoco, whose soname this module was linked against.

#include <mujoco/mujoco.h>

#include <pybind11/pybind11.h>
#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include "../core/buffers.hpp"
#include "../core/fastcall.hpp"

#include <numpy/random/distributions.h>

#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

namespace py = pybind11;
using viip::bind;
using viip::bind_bool;
using viip::bind_int;
using viip::Buf;
using viip::IBuf;
using Arr = py::array_t<double, py::array::c_style>;

namespace {

// an index array as ints, each in [0, bound)
std::vector<int> indices(py::handle obj, const char* name, int bound, py::ssize_t size = -1) {
  py::array_t<long, py::array::c_style | py::array::forcecast> a =
      py::array_t<long, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!a) throw std::invalid_argument(std::string(name) + ": must be an integer array");
  if (size >= 0 && a.size() != size)
    throw std::invalid_argument(std::string(name) + ": got " + std::to_string(a.size()) + " entries; must have " +
                                std::to_string(size));
  std::vector<int> out(a.data(), a.data() + a.size());
  for (int i : out)
    if (i < 0 || i >= bound) throw std::invalid_argument(std::string(name) + ": index " + std::to_string(i) +
                                                         " out of range [0, " + std::to_string(bound) + ")");
  return out;
}

int index(py::dict spec, const char* name, int bound) {
  const int i = spec[name].cast<int>();
  if (i < 0 || i >= bound) throw std::invalid_argument(std::string(name) + ": out of range");
  return i;
}

// math.isfinite(sum(x)) of the reference (a sum of finite entries overflows only past 1e308)
inline bool all_finite(const double* x, int n) {
  double s = 0.0;
  for (int i = 0; i < n; ++i) s += x[i];
  return std::isfinite(s);
}

// a log field bound by name, or absent (optional fields)
struct Field {
  Buf f;
  bool* b = nullptr;
  long* i = nullptr;
  py::object keep;
  bool bound = false;
};

}  // namespace

class Harness {
 public:
  // spec: MujocoSim's indices and constants (see MujocoSim._compiled_spec)
  Harness(py::object model, py::object data, py::dict spec, py::object measurement_cls)
      : model_ref_(model), data_ref_(data), meas_cls_(measurement_cls) {
    m_ = reinterpret_cast<mjModel*>(model.attr("_address").cast<std::uintptr_t>());
    d_ = reinterpret_cast<mjData*>(data.attr("_address").cast<std::uintptr_t>());
    n_ = spec["n"].cast<int>();
    q_idx_ = indices(spec["meas_q_idx"], "meas_q_idx", m_->nq, 7 + n_);
    v_idx_ = indices(spec["meas_v_idx"], "meas_v_idx", m_->nv, 6 + n_);
    ft_idx_ = indices(spec["ft_idx"], "ft_idx", m_->nsensordata, 12);
    act_ = indices(spec["act"], "act", m_->nu, n_);
    q_pin_idx_ = indices(spec["q_pin_idx"], "q_pin_idx", m_->nq);
    sole_site_ = indices(spec["sole_site"], "sole_site", m_->nsite, 2);
    sole_geom_ = indices(spec["sole_geom"], "sole_geom", m_->ngeom, 2);
    std::vector<int> floor = indices(spec["floor_geoms"], "floor_geoms", m_->ngeom);
    is_floor_.assign(m_->ngeom, 0);
    for (int g : floor) is_floor_[g] = 1;
    base_body_ = index(spec, "base_body", m_->nbody);
    floor_mocap_ = index(spec, "floor_mocap", m_->nmocap);
    ft_sign_ = spec["ft_sign"].cast<double>();
    tau_clip_ = bind(spec["tau_clip"], "tau_clip", n_);
    push_ = bind(spec["push_force"], "push_force", 3);
    imu_ = spec["imu"].cast<bool>();
    gyro_ = bind(spec["imu_gyro"], "imu_gyro", 3);
    acc_ = bind(spec["imu_acc"], "imu_acc", 3);
    kp_set_.assign(n_, std::nan(""));
    kd_set_.assign(n_, std::nan(""));
  }

  // -- sensing (MujocoSim.measure) ------------------------------------------------------------
  py::object measure() {
    // each array its own (an estimator may keep old ones), made by numpy's C API without
    // pybind11's shape and stride containers; the Measurement called with vectorcall
    py::object qj = new_array(n_), vj = new_array(n_), bp = new_array(3), bq = new_array(4), bl = new_array(3),
               ba = new_array(3), aw = new_array(2, 6);
    const double *qpos = d_->qpos, *qvel = d_->qvel;
    double* p = data(bp);
    for (int i = 0; i < 3; ++i) p[i] = qpos[q_idx_[i]];
    p = data(bq);
    for (int i = 0; i < 4; ++i) p[i] = qpos[q_idx_[3 + i]];
    p = data(bl);
    for (int i = 0; i < 3; ++i) p[i] = qvel[v_idx_[i]];
    p = data(ba);
    for (int i = 0; i < 3; ++i) p[i] = qvel[v_idx_[3 + i]];
    gather_sensors(data(qj), data(vj), data(aw));
    py::object gyro = py::none(), acc = py::none();
    if (imu_) {
      gyro = new_array(3);
      acc = new_array(3);
      std::copy(gyro_.p, gyro_.p + 3, data(gyro));
      std::copy(acc_.p, acc_.p + 3, data(acc));
    }
    py::object t = py::reinterpret_steal<py::object>(PyFloat_FromDouble(d_->time));
    if (!t) throw py::error_already_set();
    PyObject* args[10] = {t.ptr(), qj.ptr(), vj.ptr(), bp.ptr(), bq.ptr(), bl.ptr(), ba.ptr(), aw.ptr(),
                          gyro.ptr(), acc.ptr()};
    PyObject* m = PyObject_Vectorcall(meas_cls_.ptr(), args, 10, nullptr);
    if (m == nullptr) throw py::error_already_set();
    return py::reinterpret_steal<py::object>(m);
  }

  // measure's sensor fields (the IMU's means, the joints, the ankle wrenches) into the bound
  // truth of the sensor models (RobotSensors.sense), with no Measurement; returns the time
  void bind_sensor_truth(py::dict truth) {
    if (!imu_) throw std::invalid_argument("Harness.bind_sensor_truth: the harness samples no IMU (imu=True)");
    truth_gyro_ = bind(truth["gyro"], "gyro", 3);
    truth_acc_ = bind(truth["acc"], "acc", 3);
    truth_q_ = bind(truth["q"], "q", n_);
    truth_v_ = bind(truth["v"], "v", n_);
    truth_wrench_ = bind(truth["wrench"], "wrench", 12);
  }

  double measure_truth() {
    if (truth_q_.p == nullptr) throw std::runtime_error("Harness.measure_truth: bind_sensor_truth first");
    std::copy(gyro_.p, gyro_.p + 3, truth_gyro_.p);
    std::copy(acc_.p, acc_.p + 3, truth_acc_.p);
    gather_sensors(truth_q_.p, truth_v_.p, truth_wrench_.p);
    return d_->time;
  }

  // -- actuation (MujocoSim.apply) -------------------------------------------------------------
  // the Command's arrays are read from `cmd` (any Command), or from the bound one (bind_command)
  void apply(py::handle cmd) {
    Buf th = field(cmd, "theta_ref"), thd = field(cmd, "theta_dot_ref"), tau = field(cmd, "tau_ff");
    Buf kp = field(cmd, "kp"), kd = field(cmd, "kd");
    write_command(th.p, thd.p, tau.p, kp.p, kd.p);
  }

  void bind_command(py::handle cmd) {
    th_ = field(cmd, "theta_ref");
    thd_ = field(cmd, "theta_dot_ref");
    tau_ = field(cmd, "tau_ff");
    kp_ = field(cmd, "kp");
    kd_ = field(cmd, "kd");
  }

  // the runner's check (theta_ref and tau_ff finite), then apply, on the bound command;
  // false (nothing applied) if the command is not finite
  bool apply_checked() {
    if (th_.p == nullptr) throw std::runtime_error("Harness.apply_checked: bind_command first");
    if (!(all_finite(th_.p, n_) && all_finite(tau_.p, n_))) return false;
    write_command(th_.p, thd_.p, tau_.p, kp_.p, kd_.p);
    return true;
  }

  // -- physics (MujocoSim.step) ----------------------------------------------------------------
  void step(int nstep) {
    if (nstep < 1) throw std::invalid_argument("step: nstep must be >= 1");
    double* xf = d_->xfrc_applied + 6 * base_body_;
    for (int i = 0; i < 3; ++i) xf[i] = push_.p[i];
    // the sensors are read after the period only: the substeps before the last skip them
    // (mjDSBL_SENSOR changes no physics; the last substep computes them as before)
    const int flags = m_->opt.disableflags;
    auto substep = [&](int k) {
      m_->opt.disableflags = k + 1 < nstep ? (flags | mjDSBL_SENSOR) : flags;
      mj_step(m_, d_);
      m_->opt.disableflags = flags;
    };
    if (!imu_) {
      for (int k = 0; k < nstep; ++k) substep(k);
      return;
    }
    // the IMU sample: the mean over the substeps of the base's angular velocity and of its
    // specific force R^T (dv/h - g), R before the substep
    const double h = m_->opt.timestep, *g = m_->opt.gravity, *qvel = d_->qvel;
    const double* xmat = d_->xmat + 9 * base_body_;
    double* gyro = gyro_.p;
    double* acc = acc_.p;
    for (int i = 0; i < 3; ++i) gyro[i] = acc[i] = 0.0;
    for (int k = 0; k < nstep; ++k) {
      const double v0[3] = {qvel[0], qvel[1], qvel[2]};
      double R[9];
      std::copy(xmat, xmat + 9, R);
      substep(k);
      double a[3];
      for (int j = 0; j < 3; ++j) a[j] = (qvel[j] - v0[j]) / h - g[j];
      for (int i = 0; i < 3; ++i) acc[i] += R[i] * a[0] + R[3 + i] * a[1] + R[6 + i] * a[2];
      for (int i = 0; i < 3; ++i) gyro[i] += qvel[3 + i];
    }
    for (int i = 0; i < 3; ++i) {
      gyro[i] /= nstep;
      acc[i] /= nstep;
    }
  }

  // -- the log row ------------------------------------------------------------------------------
  // buffers: the log's per-tick arrays by name (RunLog.buf); the controller's zmp (state),
  // zmp_ref and com_ref (plan); the fall tilt (rad). Returns the rows the arrays hold.
  long bind_log(py::dict buf, py::dict controller, double fall_tilt) {
    fall_tilt_ = fall_tilt;
    buf_ = buf;
    cap_ = py::reinterpret_borrow<py::array>(buf["t"]).shape(0);
    const long n = n_;
    auto f = [&](const char* name, long per_row, bool required) {
      Field out;
      if (!buf.contains(name)) {
        if (required) throw std::invalid_argument(std::string("log: field '") + name + "' missing");
        return out;
      }
      py::array a = py::reinterpret_borrow<py::array>(buf[name]);
      if (a.shape(0) != cap_) throw std::invalid_argument(std::string("log: field '") + name + "': rows differ");
      if (a.dtype().is(py::dtype::of<bool>())) {
        out.b = bind_bool(a, name, cap_ * per_row, out.keep);
      } else if (a.dtype().is(py::dtype::of<long>())) {
        IBuf ib = bind_int(a, name, cap_ * per_row);
        out.i = ib.p;
        out.keep = ib.ref;
      } else {
        out.f = bind(a, name, cap_ * per_row);
      }
      out.bound = true;
      return out;
    };
    t_ = f("t", 1, true);
    phase_ = f("phase", 1, true);
    zmp_ = f("zmp", 2, true);
    zmp_ref_ = f("zmp_ref", 2, true);
    com_ref_ = f("com_ref", 3, true);
    fz_ref_ = f("fz_ref", 1, true);
    fault_ = f("fault", 1, false);
    n_res_ = buf.contains("residual") ? py::reinterpret_borrow<py::array>(buf["residual"]).size() / cap_ : 0;
    residual_ = f("residual", n_res_, false);
    com_ = f("com", 3, true);
    com_vel_ = f("com_vel", 3, true);
    ang_mom_ = f("ang_mom", 3, true);
    grf_ = f("grf", 3, true);
    contact_ = f("contact", 2, true);
    sole_fz_ = f("sole_fz", 2, false);
    zmp_true_ = f("zmp_true", 2, false);
    sole_pos_ = f("sole_pos", 6, true);
    sole_yaw_ = f("sole_yaw", 2, true);
    torso_tilt_ = f("torso_tilt", 1, true);
    floor_z_ = f("floor_z", 1, true);
    tau_log_ = f("tau", n, true);
    tau_clipped_ = f("tau_clipped", 1, true);
    q_ = f("q", static_cast<long>(q_pin_idx_.size()), false);
    base_vel_ = f("base_vel", 3, false);
    if (!phase_.i || !tau_clipped_.i || !contact_.b || (fault_.bound && !fault_.b))
      throw std::invalid_argument("log: phase, tau_clipped (int64), contact, fault (bool) have other types");
    state_zmp_ = bind(controller["zmp"], "zmp", 2);
    plan_zmp_ref_ = bind(controller["zmp_ref"], "zmp_ref", 2);
    plan_com_ref_ = bind(controller["com_ref"], "com_ref", 3);
    log_bound_ = true;
    return cap_;
  }

  // Row i of the log: the controller's side and the truth, then the loop's checks. Returns
  // 0, or what ends the run: 1 the simulator state is not finite, 2 the torso tilts past the
  // fall tilt, 3 a geom other than the soles presses on the floor (its id: `bad`); -1 when
  // row i is past the bound arrays (the log grew: bind_log again), nothing written.
  int record(long i, double t, long phase, double fz_ref, bool fault, py::handle residual) {
    if (!log_bound_) throw std::runtime_error("Harness.record: bind_log first");
    if (i < 0) throw std::invalid_argument("record: row must be >= 0");
    if (i >= cap_) return -1;
    // the controller's side (runner._log_controller)
    t_.f.p[i] = t;
    phase_.i[i] = phase;
    copy(state_zmp_.p, zmp_.f.p + 2 * i, 2);
    if (std::isfinite(plan_zmp_ref_.p[0])) copy(plan_zmp_ref_.p, zmp_ref_.f.p + 2 * i, 2);
    else zmp_ref_.f.p[2 * i] = zmp_ref_.f.p[2 * i + 1] = std::nan("");
    copy(plan_com_ref_.p, com_ref_.f.p + 3 * i, 3);
    fz_ref_.f.p[i] = fz_ref;
    if (residual_.bound) {
      if (residual.ptr() != res_in_.ptr()) {  // another array than the last row's (a new active set)
        Arr r = Arr::ensure(residual);
        if (!r || r.size() != n_res_) throw std::invalid_argument("record: residual must have one entry per block");
        copy(r.data(), residual_.f.p + n_res_ * i, n_res_);
        // kept, its data read straight on the next rows, when it is a float64 C array itself
        res_in_ = r.ptr() == residual.ptr() ? py::reinterpret_borrow<py::object>(residual) : py::object();
      } else {
        copy(reinterpret_cast<const double*>(py::detail::array_proxy(residual.ptr())->data),
             residual_.f.p + n_res_ * i, n_res_);
      }
    }
    if (fault_.bound) fault_.b[i] = fault;
    // the truth (MujocoSim.truth)
    mj_subtreeVel(m_, d_);
    copy(d_->subtree_com + 3 * base_body_, com_.f.p + 3 * i, 3);
    copy(d_->subtree_linvel + 3 * base_body_, com_vel_.f.p + 3 * i, 3);
    copy(d_->subtree_angmom + 3 * base_body_, ang_mom_.f.p + 3 * i, 3);
    const int bad = floor_contacts(i);
    for (int k = 0; k < 2; ++k) {
      const double* x = d_->site_xpos + 3 * sole_site_[k];
      copy(x, sole_pos_.f.p + 6 * i + 3 * k, 3);
      const double* R = d_->site_xmat + 9 * sole_site_[k];
      sole_yaw_.f.p[2 * i + k] = std::atan2(R[3], R[0]);
    }
    double zb = d_->xmat[9 * base_body_ + 8];  // the base z axis' world z component
    if (-1.0 > zb) zb = -1.0;  // min(max(zb, -1), 1), as Python's min and max decide (NaN stays)
    if (1.0 < zb) zb = 1.0;
    const double tilt = std::acos(zb);
    torso_tilt_.f.p[i] = tilt;
    floor_z_.f.p[i] = d_->mocap_pos[3 * floor_mocap_ + 2];
    long clipped = 0;
    for (int j = 0; j < n_; ++j) {
      const double tau = d_->actuator_force[act_[j]];
      tau_log_.f.p[n_ * i + j] = tau;
      clipped += std::abs(tau) >= tau_clip_.p[j];
    }
    tau_clipped_.i[i] = clipped;
    if (q_.bound) {
      const long nq = static_cast<long>(q_pin_idx_.size());
      for (long j = 0; j < nq; ++j) q_.f.p[nq * i + j] = d_->qpos[q_pin_idx_[j]];
    }
    if (base_vel_.bound) copy(d_->qvel, base_vel_.f.p + 3 * i, 3);
    // the loop's checks, in the runner's order
    bad_ = bad;
    if (!(all_finite(d_->qpos, m_->nq) && all_finite(d_->qvel, m_->nv))) return 1;
    if (tilt > fall_tilt_) return 2;
    if (bad >= 0) return 3;
    return 0;
  }

  int record_step(long i, double t, long phase, double fz_ref, bool fault, py::handle residual, int nstep) {
    const int code = record(i, t, phase, fz_ref, fault, residual);
    if (code == 0) step(nstep);
    return code;
  }

  // the runner's whole compiled period after the tick: apply_checked, then record_step;
  // 4 (nothing applied, recorded or stepped) when the command is not finite
  int period(long i, double t, long phase, double fz_ref, bool fault, py::handle residual, int nstep) {
    if (!apply_checked()) return 4;
    return record_step(i, t, phase, fz_ref, fault, residual, nstep);
  }

  // -- the loop (runner._loop's compiled branch, one period after another) ---------------------
  // From tick k to n_ticks, the runner's period with the bound command and log: the clock
  // t = MuJoCo's time - t_cal, cmd = tick(read()), then, cmd being ctrl.command, `period` on
  // log row `row` with the plan's phase and fz_ref, the fault and the residuals read from
  // ctrl as the runner reads them, the plan's own log values into the row, and progress(t)
  // where progress is not None. Signals are checked each period. Returns (code, k, t, cmd)
  // where it stops:
  //   0   every tick done (k = n_ticks)
  //   1-3 `period`'s stop (the row written), 4 tick k's command not finite (nothing written)
  //   5   tick k ran at t, returning cmd, and its period needs the runner's Python: cmd is
  //       not ctrl.command, a value the plan logs of its own is not a float64 array of its
  //       field's row (scheme_fields), or the log is full
  // `rows` holds the log rows written so far, also when tick(...) raised.
  py::object periods(long k, long n_ticks, long row, double t_cal, py::handle read, py::handle tick, py::handle ctrl,
                     py::handle progress, int nstep) {
    rows_ = row;
    if (!log_bound_ || th_.p == nullptr) throw std::runtime_error("Harness.periods: bind_command and bind_log first");
    if (row < 0) throw std::invalid_argument("periods: row must be >= 0");
    static PyObject* const k_plan = PyUnicode_InternFromString("plan");
    static PyObject* const k_command = PyUnicode_InternFromString("command");
    static PyObject* const k_log = PyUnicode_InternFromString("log");
    static PyObject* const k_phase = PyUnicode_InternFromString("phase");
    static PyObject* const k_fz_ref = PyUnicode_InternFromString("fz_ref");
    static PyObject* const k_fault = PyUnicode_InternFromString("fault");
    static PyObject* const k_residual = PyUnicode_InternFromString("residual_array");
    using viip::fastcall::get_attr;
    const bool report = !progress.is_none();
    double t = std::nan("");
    auto stop = [&](int code, py::object cmd) { return py::make_tuple(code, k, t, std::move(cmd)); };
    for (; k < n_ticks; ++k) {
      if (PyErr_CheckSignals() < 0) throw py::error_already_set();
      t = d_->time - t_cal;
      PyObject* m = PyObject_CallNoArgs(read.ptr());
      if (m == nullptr) throw py::error_already_set();
      PyObject* r = PyObject_CallOneArg(tick.ptr(), m);
      Py_DECREF(m);
      if (r == nullptr) throw py::error_already_set();
      py::object cmd = py::reinterpret_steal<py::object>(r);
      py::object plan = get_attr(ctrl, k_plan);
      if (cmd.ptr() != get_attr(ctrl, k_command).ptr() || row >= cap_ || !scheme_fields(get_attr(plan, k_log), row))
        return stop(5, std::move(cmd));
      const long phase = PyLong_AsLong(get_attr(plan, k_phase).ptr());
      if (phase == -1 && PyErr_Occurred()) throw py::error_already_set();
      const double fz_ref = viip::fastcall::get_float(plan, k_fz_ref);
      const bool fault = !get_attr(ctrl, k_fault).is_none();
      const int code = period(row, t, phase, fz_ref, fault, get_attr(ctrl, k_residual), nstep);
      if (code == 4) return stop(4, py::none());
      for (const FieldCopy& c : copies_) std::copy(c.from, c.from + c.n, c.to);  // runner._log_scheme
      rows_ = ++row;
      if (code) return stop(code, py::none());
      if (report) {
        PyObject* tt = PyFloat_FromDouble(t);
        if (tt == nullptr) throw py::error_already_set();
        PyObject* u = PyObject_CallOneArg(progress.ptr(), tt);
        Py_DECREF(tt);
        if (u == nullptr) throw py::error_already_set();
        Py_DECREF(u);
      }
    }
    return stop(0, py::none());
  }

  // the log rows `periods` has written (its last call's, where it stopped or raised)
  long rows() const { return rows_; }

  // The plan's own log values (TickPlan.log: {name: array}) for row `row`, as runner._log_scheme
  // writes them (B[name][row] = value), into copies_; false where one is not a float64 C
  // array of the row's shape of a float64 C field of that name (the runner writes it then)
  bool scheme_fields(py::handle log, long row) {
    copies_.clear();
    if (!PyDict_Check(log.ptr())) return false;
    Py_ssize_t pos = 0;
    PyObject *key, *value;
    while (PyDict_Next(log.ptr(), &pos, &key, &value)) {
      PyObject* field = PyDict_GetItemWithError(buf_.ptr(), key);
      if (field == nullptr) {
        if (PyErr_Occurred()) throw py::error_already_set();
        return false;
      }
      if (!Arr::check_(value) || !Arr::check_(field)) return false;
      auto* v = py::detail::array_proxy(value);
      auto* f = py::detail::array_proxy(field);
      // the value of the row's own shape (numpy's broadcasts are the runner's)
      if (f->nd != v->nd + 1 || f->dimensions[0] != cap_) return false;
      Py_ssize_t n = 1;
      for (int k = 0; k < v->nd; ++k) {
        if (v->dimensions[k] != f->dimensions[k + 1]) return false;
        n *= v->dimensions[k];
      }
      copies_.push_back({reinterpret_cast<const double*>(v->data), reinterpret_cast<double*>(f->data) + n * row, n});
    }
    return true;
  }

  // MuJoCo's clock (MujocoSim.time)
  double clock() const { return d_->time; }

  int bad() const { return bad_; }
  long capacity() const { return cap_; }

 private:
  static void copy(const double* from, double* to, long n) { std::copy(from, from + n, to); }

  // a new C-ordered float64 array of shape (n0) or (n0, n1), uninitialized
  static py::object new_array(Py_intptr_t n0, Py_intptr_t n1 = -1) {
    auto& api = py::detail::npy_api::get();
    PyObject* descr = api.PyArray_DescrFromType_(py::detail::npy_api::NPY_DOUBLE_);
    Py_intptr_t dims[2] = {n0, n1};
    PyObject* a = api.PyArray_NewFromDescr_(api.PyArray_Type_, descr, n1 < 0 ? 1 : 2, dims, nullptr, nullptr, 0,
                                            nullptr);  // steals descr
    if (a == nullptr) throw py::error_already_set();
    return py::reinterpret_steal<py::object>(a);
  }

  static double* data(const py::object& a) {
    return reinterpret_cast<double*>(py::detail::array_proxy(a.ptr())->data);
  }

  // the joints' encoders (n), their velocities (n) and the ankle F/T wrenches (2 x 6, the
  // force the foot exerts on the leg): measure's and measure_truth's one gather
  void gather_sensors(double* q, double* v, double* wrench) const {
    const double *qpos = d_->qpos, *qvel = d_->qvel, *sd = d_->sensordata;
    for (int i = 0; i < n_; ++i) q[i] = qpos[q_idx_[7 + i]];
    for (int i = 0; i < n_; ++i) v[i] = qvel[v_idx_[6 + i]];
    for (int i = 0; i < 12; ++i) wrench[i] = sd[ft_idx_[i]] * ft_sign_;
  }

  Buf field(py::handle cmd, const char* name) {
    py::object a = cmd.attr(name);
    return bind(a, name, n_);
  }

  void write_command(const double* th, const double* thd, const double* tau, const double* kp, const double* kd) {
    bool same = true;
    for (int i = 0; i < n_ && same; ++i) same = kp[i] == kp_set_[i] && kd[i] == kd_set_[i];
    if (!same) {  // the gains changed: the servo's bias [0, -kp, -kd]
      for (int i = 0; i < n_; ++i) {
        double* bias = m_->actuator_biasprm + mjNBIAS * act_[i];
        bias[1] = -kp[i];
        bias[2] = -kd[i];
        kp_set_[i] = kp[i];
        kd_set_[i] = kd[i];
      }
    }
    for (int i = 0; i < n_; ++i) {
      double u = kp[i] * th[i];
      u += kd[i] * thd[i];
      u += tau[i];
      d_->ctrl[act_[i]] = u;
    }
  }

  // MujocoSim._floor_contacts into row i: grf, contact, sole_fz, zmp_true; returns the id of
  // another geom pressing on the floor, else -1
  int floor_contacts(long i) {
    double gx = 0.0, gy = 0.0, gz = 0.0, cop_x = 0.0, cop_y = 0.0, fz_sum = 0.0;
    double sole_fz[2] = {0.0, 0.0};
    bool pressed[2] = {false, false};
    int bad = -1;
    mjtNum cf[6];
    for (int c = 0; c < d_->ncon; ++c) {
      const mjContact& con = d_->contact[c];
      int other;
      bool flip;
      if (on_floor(con.geom1)) {
        other = con.geom2;
        flip = false;
      } else if (on_floor(con.geom2)) {
        other = con.geom1;
        flip = true;
      } else {
        continue;
      }
      mj_contactForce(m_, d_, c, cf);
      const double c0 = cf[0], c1 = cf[1], c2 = cf[2];
      const double* r = con.frame;  // rows: normal first; force of geom1 on geom2 in that frame
      double fx = r[0] * c0 + r[3] * c1 + r[6] * c2;
      double fy = r[1] * c0 + r[4] * c1 + r[7] * c2;
      double fz = r[2] * c0 + r[5] * c1 + r[8] * c2;
      if (flip) {  // the floor is geom2: the force on the robot is the opposite
        fx = -fx;
        fy = -fy;
        fz = -fz;
      }
      gx += fx;
      gy += fy;
      gz += fz;
      if (fz > 0) {
        fz_sum += fz;
        cop_x += fz * con.pos[0];
        cop_y += fz * con.pos[1];
      }
      const int k = other == sole_geom_[0] ? 0 : (other == sole_geom_[1] ? 1 : -1);
      if (k >= 0) sole_fz[k] += fz;
      if (c0 > 0) {
        if (k < 0) bad = other;
        else pressed[k] = true;
      }
    }
    double* g = grf_.f.p + 3 * i;
    g[0] = gx;
    g[1] = gy;
    g[2] = gz;
    contact_.b[2 * i] = pressed[0];
    contact_.b[2 * i + 1] = pressed[1];
    if (sole_fz_.bound) {
      sole_fz_.f.p[2 * i] = sole_fz[0];
      sole_fz_.f.p[2 * i + 1] = sole_fz[1];
    }
    if (zmp_true_.bound) {
      double* z = zmp_true_.f.p + 2 * i;
      if (fz_sum > 0) {
        z[0] = cop_x / fz_sum;
        z[1] = cop_y / fz_sum;
      } else {
        z[0] = z[1] = std::nan("");
      }
    }
    return bad;
  }

  bool on_floor(int g) const { return g >= 0 && g < static_cast<int>(is_floor_.size()) && is_floor_[g]; }

  py::object model_ref_, data_ref_, meas_cls_;
  mjModel* m_ = nullptr;
  mjData* d_ = nullptr;
  int n_ = 0, base_body_ = 0, floor_mocap_ = 0, bad_ = -1;
  std::vector<int> q_idx_, v_idx_, ft_idx_, act_, q_pin_idx_, sole_site_, sole_geom_;
  std::vector<char> is_floor_;
  double ft_sign_ = -1.0, fall_tilt_ = 0.0;
  Buf tau_clip_, push_, gyro_, acc_;
  bool imu_ = false, log_bound_ = false;
  std::vector<double> kp_set_, kd_set_;
  Buf th_, thd_, tau_, kp_, kd_;
  Buf truth_gyro_, truth_acc_, truth_q_, truth_v_, truth_wrench_;
  long cap_ = 0, n_res_ = 0, rows_ = 0;
  py::dict buf_;  // the log's arrays by name (bind_log)
  struct FieldCopy {
    const double* from;
    double* to;
    Py_ssize_t n;
  };
  std::vector<FieldCopy> copies_;  // the plan's log values of the period (scheme_fields)
  py::object res_in_;  // the residual array of the last row, when it is read in place
  Field t_, phase_, zmp_, zmp_ref_, com_ref_, fz_ref_, fault_, residual_, com_, com_vel_, ang_mom_, grf_, contact_,
      sole_fz_, zmp_true_, sole_pos_, sole_yaw_, torso_tilt_, floor_z_, tau_log_, tau_clipped_, q_, base_vel_;
  Buf state_zmp_, plan_zmp_ref_, plan_com_ref_;
};

// The sensor models' sample (SensorSuite.sample), bound once to the suite's arrays: `arrays`
// maps the reference's names to its numpy buffers (the noise buffer w and its sigmas sig,
// laid out [gyro 3, acc 3, gyro bias walk 3, acc bias walk 3, encoders n, joint velocity n,
// F/T 12]; the biases; the F/T offsets; the truth; the readings; the previous encoder
// reading), `consts` its scalars. Each operation is the reference's numpy call, element by
// element, in its order (a clip keeps NaN, as np.clip; np.round is std::nearbyint's
// round-half-to-even).
class Sensors {
 public:
  Sensors(py::dict arrays, py::dict consts) {
    n_ = consts["n"].cast<int>();
    const int nw = 12 + 2 * n_ + 12;
    auto a = [&](const char* name, py::ssize_t size) { return bind(arrays[name], name, size); };
    w_ = a("w", nw);
    sig_ = a("sig", nw);
    gb_ = a("gyro_bias", 3);
    ab_ = a("acc_bias", 3);
    off_ = a("ft_offset", 12);
    tg_ = a("truth_gyro", 3);
    ta_ = a("truth_acc", 3);
    tq_ = a("truth_q", n_);
    tw_ = a("truth_wrench", 12);
    rg_ = a("gyro", 3);
    ra_ = a("acc", 3);
    rq_ = a("q", n_);
    rv_ = a("v", n_);
    rw_ = a("wrench", 12);
    qp_ = a("q_prev", n_);
    differentiate_ = consts["differentiate"].cast<bool>();
    if (!differentiate_) tv_ = a("truth_v", n_);
    gyro_range_ = consts["gyro_range"].cast<double>();
    acc_range_ = consts["acc_range"].cast<double>();
    step_ = consts["step"].cast<double>();
    dt_ = consts["dt"].cast<double>();
    // the generator's bit generator (numpy.random.BitGenerator): its C state and its lock
    py::object bg = consts["bit_generator"];
    py::object capsule = bg.attr("capsule");
    bitgen_ = static_cast<bitgen_t*>(PyCapsule_GetPointer(capsule.ptr(), "BitGenerator"));
    if (bitgen_ == nullptr) throw py::error_already_set();
    bit_generator_ = bg;
    capsule_ = capsule;
    py::object lock = bg.attr("lock");
    acquire_ = lock.attr("acquire");
    release_ = lock.attr("release");
  }

  void sample() {
    const int n = n_, nw = 12 + 2 * n_ + 12;
    double* w = w_.p;
    acquire_();  // numpy's fill holds it too: one generator, one draw at a time
    random_standard_normal_fill(bitgen_, nw, w);
    release_();
    for (int i = 0; i < nw; ++i) w[i] *= sig_.p[i];
    const double *ng = w, *na = w + 3, *nbg = w + 6, *nba = w + 9, *nq = w + 12, *nv = w + 12 + n,
                 *nft = w + 12 + 2 * n;
    for (int i = 0; i < 3; ++i) gb_.p[i] += nbg[i];
    for (int i = 0; i < 3; ++i) ab_.p[i] += nba[i];
    for (int i = 0; i < 3; ++i) {
      double x = tg_.p[i] + gb_.p[i];
      x += ng[i];
      rg_.p[i] = clip(x, -gyro_range_, gyro_range_);
    }
    for (int i = 0; i < 3; ++i) {
      double x = ta_.p[i] + ab_.p[i];
      x += na[i];
      ra_.p[i] = clip(x, -acc_range_, acc_range_);
    }
    for (int i = 0; i < n; ++i) {
      double x = tq_.p[i] + nq[i];
      if (step_ > 0) {
        x /= step_;
        x = std::nearbyint(x);
        x *= step_;
      }
      rq_.p[i] = x;
    }
    if (differentiate_) {
      for (int i = 0; i < n; ++i) {
        double v = rq_.p[i] - qp_.p[i];
        v /= dt_;
        rv_.p[i] = v;
        qp_.p[i] = rq_.p[i];
      }
    } else {
      for (int i = 0; i < n; ++i) rv_.p[i] = tv_.p[i] + nv[i];
    }
    for (int i = 0; i < 12; ++i) {
      double x = tw_.p[i] + off_.p[i];
      x += nft[i];
      rw_.p[i] = x;
    }
  }

 private:
  // np.clip(x, lo, hi): max then min, NaN kept
  static double clip(double x, double lo, double hi) {
    if (x < lo) return lo;
    if (x > hi) return hi;
    return x;
  }

  int n_ = 0;
  bool differentiate_ = false;
  double gyro_range_ = 0.0, acc_range_ = 0.0, step_ = 0.0, dt_ = 0.0;
  Buf w_, sig_, gb_, ab_, off_, tg_, ta_, tq_, tv_, tw_, rg_, ra_, rq_, rv_, rw_, qp_;
  bitgen_t* bitgen_ = nullptr;
  py::object bit_generator_, capsule_, acquire_, release_;  // kept alive with bitgen_
};

PYBIND11_MODULE(_harness, mod) {
  mod.doc() = "viip's compiled closed-loop harness on MuJoCo's C API (see src/viip/sim/_harness.cpp)";
  mod.def("header_version", []() { return mjVERSION_HEADER; }, "the MuJoCo header version this was built with");
  mod.def("library_version", []() { return mj_version(); }, "the version of the libmujoco it runs on");
  py::object harness_cls = py::class_<Harness>(mod, "Harness")
      .def(py::init<py::object, py::object, py::dict, py::object>(), py::arg("model"), py::arg("data"),
           py::arg("spec"), py::arg("measurement_cls"))
      .def("measure", &Harness::measure)
      .def("bind_sensor_truth", &Harness::bind_sensor_truth)
      .def("measure_truth", &Harness::measure_truth)
      .def("apply", &Harness::apply)
      .def("bind_command", &Harness::bind_command)
      .def("apply_checked", &Harness::apply_checked)
      .def("step", &Harness::step)
      .def("bind_log", &Harness::bind_log)
      .def("record", &Harness::record)
      .def("record_step", &Harness::record_step)
      .def("period", &Harness::period)
      .def("clock", &Harness::clock)
      .def("periods", &Harness::periods)
      .def_property_readonly("rows", &Harness::rows)
      .def_property_readonly("bad", &Harness::bad)
      .def_property_readonly("capacity", &Harness::capacity);
  py::object sensors_cls = py::class_<Sensors>(mod, "Sensors")
      .def(py::init<py::dict, py::dict>(), py::arg("arrays"), py::arg("consts"))
      .def("sample", &Sensors::sample);
  // the calls of every period, without pybind11's generic dispatch (fastcall.hpp): the same
  // members, positional arguments and results as the bindings above, which they replace
  static PyMethodDef period_calls[] = {
      {"measure", viip::fastcall::method(&viip::fastcall::call<&Harness::measure>), METH_FASTCALL,
       "measure() -> Measurement: the sensors now (MujocoSim.measure)"},
      {"measure_truth", viip::fastcall::method(&viip::fastcall::call<&Harness::measure_truth>), METH_FASTCALL,
       "measure_truth() -> float: the sensors' truth into the bound arrays; the time"},
      {"apply_checked", viip::fastcall::method(&viip::fastcall::call<&Harness::apply_checked>), METH_FASTCALL,
       "apply_checked() -> bool: the bound command applied if it is finite"},
      {"record_step", viip::fastcall::method(&viip::fastcall::call<&Harness::record_step>), METH_FASTCALL,
       "record_step(i, t, phase, fz_ref, fault, residual, nstep) -> int: log row i, checks, physics; positional"},
      {"period", viip::fastcall::method(&viip::fastcall::call<&Harness::period>), METH_FASTCALL,
       "period(i, t, phase, fz_ref, fault, residual, nstep) -> int: apply_checked (4 if not), record_step"},
      {"clock", viip::fastcall::method(&viip::fastcall::call<&Harness::clock>), METH_FASTCALL,
       "clock() -> float: MuJoCo's time"},
      {"periods", viip::fastcall::method(&viip::fastcall::call<&Harness::periods>), METH_FASTCALL,
       "periods(k, n_ticks, row, t_cal, read, tick, ctrl, progress, nstep) -> (code, k, t, cmd): the loop"},
  };
  for (PyMethodDef& def : period_calls) viip::fastcall::bind(harness_cls, &def);
  static PyMethodDef sample_call[] = {
      {"sample", viip::fastcall::method(&viip::fastcall::call<&Sensors::sample>), METH_FASTCALL,
       "sample(): the sensor models' sample (SensorSuite.sample without faults)"}};
  viip::fastcall::bind(sensors_cls, &sample_call[0]);
}
