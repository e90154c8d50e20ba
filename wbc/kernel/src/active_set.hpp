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
#pragma once

#include <Eigen/Dense>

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
    norm_.resize(m);
    Gn_.resize(m, n);
    hn_.resize(m);
    for (Eigen::Index i = 0; i < m; ++i) {
      const double s = G.row(i).norm();
      norm_[i] = s;
      Gn_.row(i) = G.row(i) / (s > 0 ? s : 1.0);
      hn_[i] = s > 0 ? h[i] / s : h[i];
    }
    const double xscale = 1.0 + x.lpNorm<Eigen::Infinity>() + hn_.lpNorm<Eigen::Infinity>();
    feas_tol_ = 1e-12 * xscale;
    const double a_norm = A.norm();
    rank_tol_ = 1e-12 * std::max(a_norm, 1e-300);
    step_tol_ = 1e-14 * xscale;
    const double grad_scale = std::max((A.transpose() * c).norm(), 1e-300);
    const double dual_tol = 1e-11 * grad_scale;

    const std::vector<int> tried = warm;   // `warm` may be `working` itself
    working.clear();
    if (!tried.empty()) {
      std::vector<int> w;
      for (int i : tried)
        if (i >= 0 && i < m && norm_[i] > 0 && independent(w, i)) w.push_back(i);
      Vec xw = x;
      if (!w.empty() && point_on(A, c, w, xw) && feasible(xw)) {
        x = xw;
        working = w;
      }
    }
    const int cap = max_iter > 0 ? max_iter : static_cast<int>(10 * (n + m) + 10);
    optimal = false;
    lambda = Vec::Zero(m);
    int zero_steps = 0;   // consecutive steps of length 0 (a degenerate vertex): past n of them,
                          // Bland's rule (the lowest index leaves), which cannot cycle
    for (iterations = 0; iterations < cap; ++iterations) {
      const Vec r = A * x - c;
      const Vec grad = A.transpose() * r;
      factor_working(n);
      Vec p = Vec::Zero(n);
      const Eigen::Index nz = n - static_cast<Eigen::Index>(working.size());
      if (nz > 0) {
        const Mat Z = Q_.rightCols(nz);
        cod_.setThreshold(rank_tol_ / std::max((A * Z).norm(), 1e-300));
        cod_.compute(A * Z);
        p.noalias() = -(Z * cod_.solve(r));
      }
      if (p.norm() <= step_tol_) {
        // stationary on W: the multipliers of the working rows, G_W^T lam = -grad
        Eigen::Index worst = -1;
        Vec lam_w = multipliers(grad);
        double most = -dual_tol;
        const bool bland = zero_steps > n;
        for (Eigen::Index j = 0; j < lam_w.size(); ++j) {
          if (!(lam_w[j] < -dual_tol)) continue;
          if (bland ? (worst < 0 || working[j] < working[worst]) : lam_w[j] < most) { most = lam_w[j]; worst = j; }
        }
        if (worst < 0) {
          optimal = true;
          lambda.setZero();
          for (std::size_t j = 0; j < working.size(); ++j) lambda[working[j]] = lam_w[j] / norm_[working[j]];
          break;
        }
        working.erase(working.begin() + worst);
        continue;
      }
      // the ratio test over the rows off the working set; ties go to the lowest index
      double alpha = 1.0;
      int block = -1;
      const double pn = p.norm();
      for (Eigen::Index i = 0; i < m; ++i) {
        if (norm_[i] == 0 || in_working(static_cast<int>(i))) continue;
        const double gp = Gn_.row(i).dot(p);
        if (gp <= 1e-14 * pn) continue;
        const double a = std::max(hn_[i] - Gn_.row(i).dot(x), 0.0) / gp;
        if (a < alpha) { alpha = a; block = static_cast<int>(i); }
      }
      x.noalias() += alpha * p;
      zero_steps = alpha == 0.0 ? zero_steps + 1 : 0;
      if (block >= 0) working.push_back(block);
    }
    if (optimal) {
      // the solution as a function of the final working set alone (in index order): the exact
      // least-squares point on it, so that equal working sets give bitwise equal solutions,
      // whichever path (cold, warm) led there
      std::sort(working.begin(), working.end());
      Vec xw = x;
      if (point_on(A, c, working, xw) && feasible(xw)) x = xw;
      factor_working(n);
      const Vec lam_w = multipliers(A.transpose() * (A * x - c));
      lambda.setZero();
      for (std::size_t j = 0; j < working.size(); ++j) lambda[working[j]] = lam_w[j] / norm_[working[j]];
    }
    certify(A, c, G, h, x);
  }

 private:
  Vec norm_, hn_;
  Mat Gn_, Q_, R_;
  double feas_tol_ = 0.0, rank_tol_ = 0.0, step_tol_ = 0.0;
  Eigen::CompleteOrthogonalDecomposition<Mat> cod_;
  Eigen::HouseholderQR<Mat> qr_;

  bool in_working(int i) const { return std::find(working.begin(), working.end(), i) != working.end(); }

  /// Q (n x n) and R of G_W^T = Q R: the first |W| columns span the working rows, the rest is null(G_W).
  void factor_working(Eigen::Index n) {
    const Eigen::Index w = static_cast<Eigen::Index>(working.size());
    if (w == 0) {
      Q_ = Mat::Identity(n, n);
      R_.resize(0, 0);
      return;
    }
    Mat GwT(n, w);
    for (Eigen::Index j = 0; j < w; ++j) GwT.col(j) = Gn_.row(working[j]).transpose();
    qr_.compute(GwT);
    Q_ = qr_.householderQ() * Mat::Identity(n, n);
    R_ = qr_.matrixQR().topRows(w).triangularView<Eigen::Upper>();
  }

  /// lam with G_W^T lam = -grad, in least squares (exact at a stationary point of W).
  Vec multipliers(const Vec& grad) const {
    const Eigen::Index w = R_.rows();
    if (w == 0) return Vec(0);
    return R_.triangularView<Eigen::Upper>().solve(-(Q_.leftCols(w).transpose() * grad));
  }

  /// Whether row i of G is linearly independent of the rows `w` (normalised rows).
  bool independent(const std::vector<int>& w, int i) const {
    if (w.empty()) return true;
    Mat B(Gn_.cols(), w.size());
    for (std::size_t j = 0; j < w.size(); ++j) B.col(j) = Gn_.row(w[j]).transpose();
    const Vec row = Gn_.row(i).transpose();
    const Vec resid = row - B * B.colPivHouseholderQr().solve(row);
    return resid.norm() > 1e-9;
  }

  /// The minimiser of ||A x - c|| on {G_w x = h_w} (min-norm in the null space), into x; false
  /// if the rows are inconsistent.
  bool point_on(const Mat& A, const Vec& c, const std::vector<int>& w, Vec& x) {
    const Eigen::Index n = A.cols();
    const std::vector<int> kept = working;
    working = w;
    factor_working(n);
    const Eigen::Index k = static_cast<Eigen::Index>(w.size());
    Vec hw(k);
    for (Eigen::Index j = 0; j < k; ++j) hw[j] = hn_[w[j]];
    // G_W x = h_W with G_W^T = Q_1 R: x_p = Q_1 R^-T h_W
    const Vec xp = Q_.leftCols(k) * R_.transpose().triangularView<Eigen::Lower>().solve(hw);
    x = xp;
    if (n > k) {
      const Mat Z = Q_.rightCols(n - k);
      cod_.setThreshold(rank_tol_ / std::max((A * Z).norm(), 1e-300));
      cod_.compute(A * Z);
      x.noalias() -= Z * cod_.solve(A * xp - c);
    }
    working = kept;
    return x.allFinite();
  }

  bool feasible(const Vec& x) const {
    return ((Gn_ * x - hn_).array() <= feas_tol_).all();
  }

  void certify(const Mat& A, const Vec& c, const Mat& G, const Vec& h, const Vec& x) {
    const Vec AtAx = A.transpose() * (A * x);
    const Vec Atc = A.transpose() * c;
    const Vec gap = G * x - h;
    cert.stationarity = (AtAx - Atc + G.transpose() * lambda).norm();
    cert.scale = std::max(AtAx.norm(), Atc.norm());
    cert.violation = gap.size() ? std::max(gap.maxCoeff(), 0.0) : 0.0;
    cert.dual_min = lambda.size() ? std::min(lambda.minCoeff(), 0.0) : 0.0;
    cert.complementarity = gap.size() ? (lambda.array() * gap.array()).abs().maxCoeff() : 0.0;
  }
};

}  // namespace wbc
