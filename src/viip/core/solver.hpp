// viip.core._core's damped solve of one active set (viip.wbc.solve.damped_solve, Eq. 22-23).
#pragma once

#include "buffers.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <cmath>
#include <vector>

namespace viip {

using SRMatX = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using SMapRMatX = Eigen::Map<SRMatX>;
using SMapVecX = Eigen::Map<Eigen::VectorXd>;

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

  // the Python entry (Workspace.native.solve): out is bound again only when it changes
  double solve(double floor, double gain, bool unit_scale, py::object out_obj) {
    if (out_obj.ptr() != out_.ref.ptr()) out_ = bind(out_obj, "out", n_);
    return solve_into(floor, gain, unit_scale, out_.p);
  }

  // λ of the last solve that returned one (NaN before)
  double damping() const { return lam_; }

  double solve_into(double floor, double gain, bool unit_scale, double* out) {
    SMapRMatX M(M_.p, M_.size / (n_ + 1), n_ + 1);
    SMapRMatX A(Ah_.p, m_, n_ + 1);
    SMapVecX y(y_.p, n_);
    double lam = 0.0;
    if (m_ == 0) {
      y.setZero();
      lam_ = 0.0;
    } else {
      for (int i = 0; i < m_; ++i) A.row(i) = M.row(rows_[i]);
      if (!unit_scale) A.array() *= SMapRMatX(scale_.p, m_, n_ + 1).array();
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
      lam_ = lam;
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
    SMapVecX(out, n_) = y.cwiseProduct(SMapVecX(isw_.p, n_));
    return lam;
  }

  // ||J_i theta_dot - v_i|| of each active block from the last solve's Ah and y, written
  // at the blocks' indices of `out` (every other entry NaN): Workspace.residual_array.
  void residuals(py::object out_obj) {
    if (out_obj.ptr() != res_.ref.ptr()) {  // bound again only when it changes
      py::array a = py::reinterpret_borrow<py::array>(out_obj);
      res_ = bind(out_obj, "out", a.size());
    }
    const Buf& out = res_;
    std::fill(out.p, out.p + out.size, std::nan(""));
    SMapRMatX A(Ah_.p, m_, n_ + 1);
    const Eigen::VectorXd r =
        (A.leftCols(n_) * SMapVecX(y_.p, n_) - A.col(n_)).cwiseProduct(SMapVecX(ise_.p, m_));  // E^-1/2 (..)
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
  double lam_ = std::nan("");
  Buf out_, res_;
  bool tall_ = false;
  std::vector<long> rows_;
  Buf M_, scale_, Ah_, y_, isw_, ise_;
  std::vector<long> block_ids_, block_sizes_;
  Eigen::MatrixXd G_;
  Eigen::VectorXd rhs_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
};

}  // namespace viip
