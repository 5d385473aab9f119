// viip.core._core's damped solve of one active set (viip.wbc.solve.damped_solve, Eq. 22-23).
#pragma once

#include "buffers.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <vector>

namespace viip {

using SRMatX = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using SMapRMatX = Eigen::Map<SRMatX>;
using SMapVecX = Eigen::Map<Eigen::VectorXd>;

// a · b over n entries: eight partial sums in a fixed order, which the compiler vectorizes
// without reassociating anything (the order does not depend on the vector width)
inline double dot_n(const double* a, const double* b, int n) {
  double acc[8] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
  int j = 0;
  for (; j + 8 <= n; j += 8)
    for (int t = 0; t < 8; ++t) acc[t] += a[j + t] * b[j + t];
  double s = 0.0;
  for (; j < n; ++j) s += a[j] * b[j];
  return s + (((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])));
}

// In place, the lower Cholesky factor L of the k x k symmetric positive definite K (row-major,
// leading dimension k; only its lower triangle is read), right-looking; the inverse of L's
// diagonal into dinv (col: k scratch). False if a pivot is not > 0.
inline bool cholesky_lower(double* K, int k, double* dinv, double* col) {
  for (int j = 0; j < k; ++j) {
    const double d = K[j * k + j];
    if (!(d > 0.0)) return false;
    const double root = std::sqrt(d), inv = 1.0 / root;
    K[j * k + j] = root;
    dinv[j] = inv;
    const int t = k - j - 1;
    for (int i = 0; i < t; ++i) col[i] = K[(j + 1 + i) * k + j] *= inv;
    for (int i = 0; i < t; ++i) {  // the trailing lower triangle minus col colᵀ
      double* Ki = K + (j + 1 + i) * k + j + 1;
      const double ci = col[i];
      for (int p = 0; p <= i; ++p) Ki[p] -= ci * col[p];
    }
  }
  return true;
}

// r <- (L Lᵀ)⁻¹ r for the factor of cholesky_lower
inline void cholesky_solve(const double* L, int k, const double* dinv, double* r) {
  for (int i = 0; i < k; ++i) {
    const double ri = (r[i] *= dinv[i]);
    for (int p = i + 1; p < k; ++p) r[p] -= L[p * k + i] * ri;
  }
  for (int i = k - 1; i >= 0; --i) {
    double s = r[i];
    for (int p = i + 1; p < k; ++p) s -= L[p * k + i] * r[p];
    r[i] = s * dinv[i];
  }
}

// One active set of a ConstraintStack: gather, scale, Gram, damped SPD solve (Eq. 22-23).
// Writes the scaled rows [Ĵ | v̂] into Ah and y = W^½ θ̇ into y (the Python residuals read
// both), and θ̇ into `out`. Returns λ; NaN if a row is not finite; -1 when λ = 0 is asked
// for with a non-zero demand (the Python path's undamped branch); -2 if the Cholesky
// factorization failed (the Python path's fallback).
//
// m > n: the normal equations (ĴᵀĴ + λI) y = Ĵᵀv̂, as viip.wbc.solve.damped_solve writes
// them. m <= n: the same system as the reference's (ĴĴᵀ + λI) u = v̂, y = Ĵᵀu, with the
// rows that have a single non-zero entry (a posture block's selection rows: Ĵ_i = d_i e_cᵀ,
// each on a column of its own) eliminated in closed form (wide_solve): only the other rows'
// system is factorized. The same y in exact arithmetic; tests/test_core.py holds it to the
// reference.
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
    if (tall_) {
      G_.setZero(n, n);
      rhs_.setZero(n);
    } else {
      col_sel_.assign(n, -1);
      sel_row_.assign(m_, 0);
      sel_col_.assign(m_, 0);
      dense_.assign(m_, 0);
      omega_.assign(n, 1.0);
      y0_.assign(n, 0.0);
      Aw_.assign(static_cast<size_t>(m_) * n, 0.0);
      K_.assign(static_cast<size_t>(m_) * m_, 0.0);
      r_.assign(m_, 0.0);
      dinv_.assign(m_, 0.0);
      col_.assign(m_, 0.0);
    }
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
      if (tall_) {  // (ĴᵀĴ + λI) y = Ĵᵀv̂
        auto J = A.leftCols(n_);
        auto v = A.col(n_);
        // the Gram matrix, lower triangle only (all that the Cholesky factorization reads)
        G_.setZero();
        G_.selfadjointView<Eigen::Lower>().rankUpdate(J.transpose());
        rhs_.noalias() = J.transpose() * v;
        const double s = G_.trace(), vv = v.squaredNorm();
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
          y = rhs_;
        } else {
          return -1.0;
        }
      } else {
        lam = wide_solve(floor, gain);
        if (!(lam >= 0.0)) return lam;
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
  // m <= n. Rows S with a single non-zero entry, Ĵ_i = d_i e_cᵀ on distinct columns c, and
  // the other rows A: with ω_c = λ / (d_i² + λ) (1 on the other columns) and y0_c =
  // d_i v̂_i / (d_i² + λ), eliminating the S rows' unknowns from (ĴĴᵀ + λI) u = v̂ leaves
  //   (A Ω Aᵀ + λI) u_A = v̂_A - A y0,     y = Ĵᵀu = Ω Aᵀ u_A + y0
  // (the Schur complement; its condition number is at most that of ĴĴᵀ + λI). Writes y into
  // y_; returns λ, or NaN / -1 / -2 as solve_into.
  double wide_solve(double floor, double gain) {
    const int n = n_, W = n_ + 1;
    const double* a = Ah_.p;
    double* y = y_.p;
    int nd = 0, ns = 0;
    double s = 0.0, vv = 0.0;
    std::fill(col_sel_.begin(), col_sel_.end(), -1);
    for (int i = 0; i < m_; ++i) {
      const double* row = a + static_cast<size_t>(i) * W;
      s += dot_n(row, row, n);  // ‖Ĵ‖²_F, row by row
      vv += row[n] * row[n];
      int count = 0, j = 0;  // non-zero entries, up to 2 (NaN counts)
      for (; j + 8 <= n && count < 2; j += 8) {
        int c8 = 0;
        for (int t = 0; t < 8; ++t) c8 += row[j + t] != 0.0;
        count += c8;
      }
      for (; j < n && count < 2; ++j) count += row[j] != 0.0;
      int c = 0;
      if (count == 1)
        while (row[c] == 0.0) ++c;
      if (count == 1 && col_sel_[c] < 0) {
        col_sel_[c] = ns;
        sel_row_[ns] = i;
        sel_col_[ns++] = c;
      } else {
        dense_[nd++] = i;
      }
    }
    if (!std::isfinite(s + vv)) return std::nan("");
    const double lam = floor * inv_k_ * s + gain * vv;
    lam_ = lam;
    if (vv == 0.0 || s == 0.0) {
      std::fill(y, y + n, 0.0);
      return lam;
    }
    if (!(lam > 0.0)) return -1.0;
    std::fill(omega_.begin(), omega_.end(), 1.0);
    std::fill(y0_.begin(), y0_.end(), 0.0);
    for (int q = 0; q < ns; ++q) {
      const double* row = a + static_cast<size_t>(sel_row_[q]) * W;
      const int c = sel_col_[q];
      const double d = row[c], den = d * d + lam;
      omega_[c] = lam / den;
      y0_[c] = d * row[n] / den;
    }
    double* K = K_.data();
    for (int k = 0; k < nd; ++k) {
      const double* rk = a + static_cast<size_t>(dense_[k]) * W;
      double* awk = Aw_.data() + static_cast<size_t>(k) * n;
      for (int j = 0; j < n; ++j) awk[j] = rk[j] * omega_[j];
      for (int l = 0; l <= k; ++l) K[k * nd + l] = dot_n(awk, a + static_cast<size_t>(dense_[l]) * W, n);
      K[k * nd + k] += lam;
      double b = rk[n];
      for (int q = 0; q < ns; ++q) b -= rk[sel_col_[q]] * y0_[sel_col_[q]];
      r_[k] = b;
    }
    if (!cholesky_lower(K, nd, dinv_.data(), col_.data())) return -2.0;
    cholesky_solve(K, nd, dinv_.data(), r_.data());
    std::copy(y0_.begin(), y0_.end(), y);
    for (int k = 0; k < nd; ++k) {
      const double uk = r_[k];
      const double* awk = Aw_.data() + static_cast<size_t>(k) * n;
      for (int j = 0; j < n; ++j) y[j] += uk * awk[j];
    }
    return lam;
  }

  int n_, m_ = 0;
  double inv_k_;
  double lam_ = std::nan("");
  Buf out_, res_;
  bool tall_ = false;
  std::vector<long> rows_;
  Buf M_, scale_, Ah_, y_, isw_, ise_;
  std::vector<long> block_ids_, block_sizes_;
  Eigen::MatrixXd G_;  // m > n
  Eigen::VectorXd rhs_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
  std::vector<int> col_sel_, sel_row_, sel_col_, dense_;  // m <= n (wide_solve)
  std::vector<double> omega_, y0_, Aw_, K_, r_, dinv_, col_;
};

}  // namespace viip
