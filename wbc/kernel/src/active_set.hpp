// An exact solver for one level of the hierarchical QP: a primal active-set method for
//
//     min 1/2 ||A x - c||^2   s.t.   G x <= h,
//
// a convex QP whose Hessian A^T A may be singular (Nocedal & Wright, Numerical Optimization,
// Alg. 16.3, in the null space of the working set). Why an active-set method: the levels are
// small and dense (6-18 variables, 10-60 rows) and their optimum sits on a vertex of a few
// active rows; an interior or proximal method (proxsuite) reaches it only to its tolerance, at a
// degenerate vertex after thousands of iterations, where an active-set method lands on it
// exactly in a few steps (wbc/kernel/README.md has the measurements).
//
// Each iteration, with W the working set (independent rows of G held at equality) and Z an
// orthonormal basis of null(G_W): the step p = Z q, q = -(A Z)^+ (A x - c), the minimum-norm
// minimiser of the model on W. The gradient A^T (A x - c) lies in range(A^T), so the model is
// never unbounded along null(A Z): a singular Hessian needs no special direction. A row that
// the step would violate blocks it (the ratio test, ties to the lowest index) and joins W; a
// zero step is stationary on W, where the multipliers lambda (G_W^T lambda = -grad) decide: all
// >= 0 is optimal, else the most negative row leaves W. Rows of G are normalised internally (the
// solution does not change; tolerances become distances); multipliers are returned for the
// original rows.
//
// Deterministic: the same input gives bitwise the same output (no randomness, no threads).
//
// No heap allocation in a solve once the solver has seen its problem's shape (n variables, m
// rows of G, the rows of A: constant for one level from step to step): every matrix it keeps
// has a shape fixed by those alone, whatever the working set (an Eigen matrix resized to
// another shape goes back to the heap). The working set's QR is computed in place in an n x n
// buffer (its first |W| columns); the null-space step A Z, whose width changes with the working
// set, has one decomposition per width, and its solve is written out (Eigen's takes heap copies).
#pragma once

#include "linalg.hpp"

#include <algorithm>
#include <cmath>
#include <vector>

namespace wbc {

/// The optimality certificate of a QP solution, in the problem's own units:
/// stationarity ||A^T (A x - c) + G^T lambda|| (gradient units), the largest violation
/// max_i (G_i x - h_i)_+ (units of h), the smallest multiplier (>= 0 at an optimum), the largest
/// |lambda_i (G_i x - h_i)| (complementarity), and `scale`, the gradient's own size
/// max(||A^T A x||, ||A^T c||), against which stationarity is judged.
struct Certificate {
  double stationarity = 0.0, violation = 0.0, dual_min = 0.0, complementarity = 0.0, scale = 0.0;
};

/// The exact solver of one level: min 1/2 ||A x - c||^2 s.t. G x <= h (see the file comment).
struct ActiveSetLS {
  int max_iter = 0;          // 0: 10 (n + m) + 10
  int iterations = 0;        // of the last solve
  bool optimal = false;      // the last solve ended on a certified optimum (false: iteration cap)
  Vec lambda;                // multipliers of G's rows (original units), 0 off the working set
  std::vector<int> working;  // the final working set: the warm start of the next solve
  Certificate cert;

  /// Solve from the feasible point x (overwritten with the solution). `warm`: rows to try as the
  /// first working set (the previous step's active set); used if the least-squares point on them
  /// is feasible, else the solve starts at x with an empty working set.
  void solve(const Mat& A, const Vec& c, const Mat& G, const Vec& h, const std::vector<int>& warm, Vec& x) {
    const Eigen::Index n = A.cols(), m = G.rows();
    working.reserve(m);
    tried_.reserve(m);
    w_.reserve(m);
    kept_.reserve(m);
    tried_ = warm;   // `warm` may be `working` itself
    norm_.resize(m);
    Gn_.resize(m, n);
    hn_.resize(m);
    for (Eigen::Index i = 0; i < m; ++i) {
      const double s = G.row(i).norm();
      norm_[i] = s;
      Gn_.row(i) = G.row(i) / (s > 0 ? s : 1.0);
      hn_[i] = s > 0 ? h[i] / s : h[i];
    }
    Q_.resize(n, n);
    B_.resize(n, n);
    Bi_.resize(n, n);
    tau_.resize(n);
    taui_.resize(n);
    AZ_.resize(A.rows(), n);
    if (static_cast<Eigen::Index>(cods_.size()) != n + 1) cods_.resize(n + 1);
    lam_w_.resize(n);
    hw_.resize(n);
    scratch(ws_, n);
    const double xscale = 1.0 + x.lpNorm<Eigen::Infinity>() + hn_.lpNorm<Eigen::Infinity>();
    feas_tol_ = 1e-12 * xscale;
    rank_tol_ = 1e-12 * std::max(A.norm(), 1e-300);
    step_tol_ = 1e-14 * xscale;
    grad_.noalias() = A.transpose() * c;
    const double dual_tol = 1e-11 * std::max(grad_.norm(), 1e-300);

    working.clear();
    if (!tried_.empty()) {
      w_.clear();
      for (int i : tried_)
        if (i >= 0 && i < m && norm_[i] > 0 && independent(w_, i)) w_.push_back(i);
      xw_ = x;
      if (!w_.empty() && point_on(A, c, w_, xw_) && feasible(xw_)) {
        x = xw_;
        working = w_;
      }
    }
    const int cap = max_iter > 0 ? max_iter : static_cast<int>(10 * (n + m) + 10);
    optimal = false;
    int zero_steps = 0;   // consecutive steps of length 0 (a degenerate vertex): past n of them,
                          // Bland's rule (the lowest index leaves), which cannot cycle
    for (iterations = 0; iterations < cap; ++iterations) {
      r_.noalias() = A * x;
      r_ -= c;
      grad_.noalias() = A.transpose() * r_;
      factor_working(n);
      const Eigen::Index w = static_cast<Eigen::Index>(working.size()), nz = n - w;
      if (nz > 0) min_norm_step(A, nz, r_, p_);
      else p_.setZero(n);
      if (p_.norm() <= step_tol_) {
        // stationary on W: the multipliers of the working rows, G_W^T lam = -grad
        multipliers(grad_);
        Eigen::Index worst = -1;
        double most = -dual_tol;
        const bool bland = zero_steps > n;
        for (Eigen::Index j = 0; j < w; ++j) {
          if (!(lam_w_[j] < -dual_tol)) continue;
          if (bland ? (worst < 0 || working[j] < working[worst]) : lam_w_[j] < most) { most = lam_w_[j]; worst = j; }
        }
        if (worst < 0) {
          optimal = true;
          break;
        }
        working.erase(working.begin() + worst);
        continue;
      }
      // the ratio test over the rows off the working set; ties go to the lowest index
      double alpha = 1.0;
      int block = -1;
      const double pn = p_.norm();
      for (Eigen::Index i = 0; i < m; ++i) {
        if (norm_[i] == 0 || in_working(static_cast<int>(i))) continue;
        const double gp = Gn_.row(i).dot(p_);
        if (gp <= 1e-14 * pn) continue;
        const double a = std::max(hn_[i] - Gn_.row(i).dot(x), 0.0) / gp;
        if (a < alpha) { alpha = a; block = static_cast<int>(i); }
      }
      x.noalias() += alpha * p_;
      zero_steps = alpha == 0.0 ? zero_steps + 1 : 0;
      if (block >= 0) working.push_back(block);
    }
    lambda.setZero(m);
    if (optimal) {
      // the solution as a function of the final working set alone (in index order): the exact
      // least-squares point on it, so that equal working sets give bitwise equal solutions,
      // whichever path (cold, warm) led there
      std::sort(working.begin(), working.end());
      xw_ = x;
      if (point_on(A, c, working, xw_) && feasible(xw_)) x = xw_;
      factor_working(n);
      r_.noalias() = A * x;
      r_ -= c;
      grad_.noalias() = A.transpose() * r_;
      multipliers(grad_);
      for (std::size_t j = 0; j < working.size(); ++j) lambda[working[j]] = lam_w_[j] / norm_[working[j]];
    }
    certify(A, c, G, h, x);
  }

 private:
  Mat Gn_, Q_, B_, Bi_, AZ_;
  Vec norm_, hn_, tau_, taui_, xw_, r_, grad_, p_, lam_w_, hw_, t_, y_, q_, gap_;
  Vec ws_;   // the reflections' workspace (n wide)
  std::vector<int> tried_, w_, kept_;
  double feas_tol_ = 0.0, rank_tol_ = 0.0, step_tol_ = 0.0;
  std::vector<Eigen::CompleteOrthogonalDecomposition<Mat>> cods_;   // by the width nz of A Z

  bool in_working(int i) const { return std::find(working.begin(), working.end(), i) != working.end(); }

  /// The Householder QR of the first k columns of `M` (n x n) in place, LAPACK's layout: R on
  /// and above the diagonal, the reflections' essential parts below it, their factors in tau.
  void householder_qr(Mat& M, Eigen::Index k, Vec& tau) {
    const Eigen::Index n = M.rows();
    for (Eigen::Index j = 0; j < k; ++j) {
      double beta;
      M.col(j).tail(n - j).makeHouseholderInPlace(tau[j], beta);
      M(j, j) = beta;
      if (j + 1 < k)
        M.block(j, j + 1, n - j, k - j - 1).applyHouseholderOnTheLeft(M.col(j).tail(n - j - 1), tau[j], ws_.data());
    }
  }

  /// Q (n x n) and R of G_W^T = Q R, in Q_ and the top of B_: the first |W| columns of Q span the
  /// working rows, the rest is null(G_W).
  void factor_working(Eigen::Index n) {
    const Eigen::Index w = static_cast<Eigen::Index>(working.size());
    for (Eigen::Index j = 0; j < w; ++j) B_.col(j) = Gn_.row(working[j]).transpose();
    householder_qr(B_, w, tau_);
    q_columns(B_, tau_, w, n, Q_, ws_);
  }

  /// step = -Z (A Z)^+ r, Z the last nz columns of Q_: the minimum-norm minimiser on the working
  /// set. A Z changes shape with the working set, so each width nz has a decomposition of its
  /// own (sized on its first use, reused after); its solve is written out below, since Eigen's
  /// takes heap copies.
  void min_norm_step(const Mat& A, Eigen::Index nz, const Vec& r, Vec& step) {
    AZ_.leftCols(nz).noalias() = A * Q_.rightCols(nz);
    Eigen::CompleteOrthogonalDecomposition<Mat>& cod = cods_[nz];
    cod.setThreshold(rank_tol_ / std::max(AZ_.leftCols(nz).norm(), 1e-300));
    cod.compute(AZ_.leftCols(nz));
    // A Z Pi = Q [T11 0; 0 0] V: q = Pi V^T [T11^-1 (Q^T r)_1; 0], the step -Z q
    const Eigen::Index rank = cod.rank();
    step.setZero(A.cols());
    if (rank == 0) return;
    t_ = r;
    qt_apply(cod.matrixQTZ(), cod.hCoeffs(), rank, t_, ws_);   // t = Q^T r
    y_.setZero(A.cols());   // (n long whatever nz: its first nz are used)
    y_.head(rank) = t_.head(rank);
    cod.matrixT().topLeftCorner(rank, rank).triangularView<Eigen::Upper>().solveInPlace(y_.head(rank));
    if (rank < nz) {   // V^T, reflection by reflection (Eigen's own takes a heap temporary)
      for (Eigen::Index k = 0; k < rank; ++k) {
        if (k != rank - 1) std::swap(y_[k], y_[rank - 1]);
        reflect(y_.segment(rank - 1, nz - rank + 1), cod.matrixQTZ().row(k).tail(nz - rank).transpose(),
                cod.zCoeffs()(k));
        if (k != rank - 1) std::swap(y_[k], y_[rank - 1]);
      }
    }
    const auto& perm = cod.colsPermutation().indices();
    q_.resize(A.cols());
    for (Eigen::Index i = 0; i < nz; ++i) q_[perm[i]] = -y_[i];
    step.noalias() = Q_.rightCols(nz) * q_.head(nz);
  }

  /// lam (the first |W| of lam_w_) with G_W^T lam = -grad, in least squares (exact at a
  /// stationary point of W): R lam = -(Q_1^T grad).
  void multipliers(const Vec& grad) {
    const Eigen::Index w = static_cast<Eigen::Index>(working.size());
    if (w == 0) return;
    lam_w_.head(w).noalias() = Q_.leftCols(w).transpose() * grad;
    lam_w_.head(w) *= -1.0;
    B_.topLeftCorner(w, w).triangularView<Eigen::Upper>().solveInPlace(lam_w_.head(w));
  }

  /// Whether row i of G is linearly independent of the rows `w` (normalised rows, themselves
  /// independent: each was admitted by this test), by the part of row i outside their span.
  bool independent(const std::vector<int>& w, int i) {
    if (w.empty()) return true;
    const Eigen::Index n = Gn_.cols(), k = static_cast<Eigen::Index>(w.size());
    if (k >= n) return false;
    for (Eigen::Index j = 0; j < k; ++j) Bi_.col(j) = Gn_.row(w[j]).transpose();
    householder_qr(Bi_, k, taui_);
    t_ = Gn_.row(i).transpose();
    qt_apply(Bi_, taui_, k, t_, ws_);
    return t_.tail(n - k).norm() > 1e-9;
  }

  /// The minimiser of ||A x - c|| on {G_w x = h_w} (min-norm in the null space), into x; false
  /// if the rows are inconsistent.
  bool point_on(const Mat& A, const Vec& c, const std::vector<int>& w, Vec& x) {
    const Eigen::Index n = A.cols();
    kept_ = working;
    working = w;
    factor_working(n);
    const Eigen::Index k = static_cast<Eigen::Index>(w.size());
    for (Eigen::Index j = 0; j < k; ++j) hw_[j] = hn_[w[j]];
    // G_W x = h_W with G_W^T = Q_1 R: x_p = Q_1 R^-T h_W
    B_.topLeftCorner(k, k).transpose().triangularView<Eigen::Lower>().solveInPlace(hw_.head(k));
    x.noalias() = Q_.leftCols(k) * hw_.head(k);
    if (n > k) {
      r_.noalias() = A * x;
      r_ -= c;
      min_norm_step(A, n - k, r_, p_);
      x += p_;
    }
    working = kept_;
    return x.allFinite();
  }

  bool feasible(const Vec& x) {
    gap_.noalias() = Gn_ * x;
    gap_ -= hn_;
    return (gap_.array() <= feas_tol_).all();
  }

  /// The certificate in the original units.
  void certify(const Mat& A, const Vec& c, const Mat& G, const Vec& h, const Vec& x) {
    r_.noalias() = A * x;
    grad_.noalias() = A.transpose() * r_;   // A^T A x
    p_.noalias() = A.transpose() * c;       // A^T c
    cert.scale = std::max(grad_.norm(), p_.norm());
    grad_ -= p_;
    grad_.noalias() += G.transpose() * lambda;
    cert.stationarity = grad_.norm();
    gap_.noalias() = G * x;
    gap_ -= h;
    const Eigen::Index m = gap_.size();
    cert.violation = m ? std::max(gap_.maxCoeff(), 0.0) : 0.0;
    cert.dual_min = m ? std::min(lambda.minCoeff(), 0.0) : 0.0;
    cert.complementarity = m ? (lambda.array() * gap_.array()).abs().maxCoeff() : 0.0;
  }
};

}  // namespace wbc
