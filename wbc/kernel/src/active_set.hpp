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
// No heap allocation in a solve once the solver has seen its sizes: the levels' problems
// (variables n = joints + slacks, rows m) fit matrices of a fixed capacity (kSmallN x kSmallN,
// kSmallM rows) held inside the solver, which Eigen sizes without the heap, temporaries
// included; a larger problem runs the same code on heap matrices (ActiveSetCore<Dynamic, ..>).
#pragma once

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <memory>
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

/// The active-set method on matrices of capacity MaxN (variables, rows of A) and MaxM (rows
/// of G); Eigen::Dynamic: on the heap.
template <int MaxN, int MaxM>
class ActiveSetCore {
 public:
  using MatN = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, MaxN, MaxN>;
  using MatG = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, MaxM, MaxN>;
  using VecN = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, MaxN, 1>;
  using VecM = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, MaxM, 1>;

  ActiveSetCore() {}   // user-provided: `new ActiveSetCore` does not zero its capacity

  int iterations = 0;
  bool optimal = false;
  VecM lambda;               // multipliers of G's rows (original units), 0 off the working set
  std::vector<int> working;  // the final working set
  Certificate cert;

  /// See ActiveSetLS::solve; x (n) is read and overwritten.
  void solve(const Mat& A, const Vec& c, const Mat& G, const Vec& h, const std::vector<int>& warm, Vec& xio,
             int max_iter) {
    const Eigen::Index n = A.cols(), m = G.rows();
    A_ = A;
    c_ = c;
    G_ = G;
    x_ = xio;
    working.reserve(m);
    tried_.reserve(m);
    w_.reserve(m);
    kept_.reserve(m);
    norm_.resize(m);
    Gn_.resize(m, n);
    hn_.resize(m);
    for (Eigen::Index i = 0; i < m; ++i) {
      const double s = G_.row(i).norm();
      norm_[i] = s;
      Gn_.row(i) = G_.row(i) / (s > 0 ? s : 1.0);
      hn_[i] = s > 0 ? h[i] / s : h[i];
    }
    const double xscale = 1.0 + x_.template lpNorm<Eigen::Infinity>() + hn_.template lpNorm<Eigen::Infinity>();
    feas_tol_ = 1e-12 * xscale;
    rank_tol_ = 1e-12 * std::max(A_.norm(), 1e-300);
    step_tol_ = 1e-14 * xscale;
    grad_.noalias() = A_.transpose() * c_;
    const double dual_tol = 1e-11 * std::max(grad_.norm(), 1e-300);

    tried_ = warm;   // `warm` may be `working` itself
    working.clear();
    if (!tried_.empty()) {
      w_.clear();
      for (int i : tried_)
        if (i >= 0 && i < m && norm_[i] > 0 && independent(w_, i)) w_.push_back(i);
      xw_ = x_;
      if (!w_.empty() && point_on(w_, xw_) && feasible(xw_)) {
        x_ = xw_;
        working = w_;
      }
    }
    const int cap = max_iter > 0 ? max_iter : static_cast<int>(10 * (n + m) + 10);
    optimal = false;
    lambda.setZero(m);
    int zero_steps = 0;   // consecutive steps of length 0 (a degenerate vertex): past n of them,
                          // Bland's rule (the lowest index leaves), which cannot cycle
    for (iterations = 0; iterations < cap; ++iterations) {
      r_.noalias() = A_ * x_;
      r_ -= c_;
      grad_.noalias() = A_.transpose() * r_;
      factor_working(n);
      p_.setZero(n);
      const Eigen::Index nz = n - static_cast<Eigen::Index>(working.size());
      if (nz > 0) min_norm_step(nz, r_, p_);
      if (p_.norm() <= step_tol_) {
        // stationary on W: the multipliers of the working rows, G_W^T lam = -grad
        Eigen::Index worst = -1;
        multipliers(grad_, lam_w_);
        double most = -dual_tol;
        const bool bland = zero_steps > n;
        for (Eigen::Index j = 0; j < lam_w_.size(); ++j) {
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
        const double a = std::max(hn_[i] - Gn_.row(i).dot(x_), 0.0) / gp;
        if (a < alpha) { alpha = a; block = static_cast<int>(i); }
      }
      x_.noalias() += alpha * p_;
      zero_steps = alpha == 0.0 ? zero_steps + 1 : 0;
      if (block >= 0) working.push_back(block);
    }
    lambda.setZero(m);
    if (optimal) {
      // the solution as a function of the final working set alone (in index order): the exact
      // least-squares point on it, so that equal working sets give bitwise equal solutions,
      // whichever path (cold, warm) led there
      std::sort(working.begin(), working.end());
      xw_ = x_;
      if (point_on(working, xw_) && feasible(xw_)) x_ = xw_;
      factor_working(n);
      r_.noalias() = A_ * x_;
      r_ -= c_;
      grad_.noalias() = A_.transpose() * r_;
      multipliers(grad_, lam_w_);
      for (std::size_t j = 0; j < working.size(); ++j) lambda[working[j]] = lam_w_[j] / norm_[working[j]];
    }
    certify(h);
    xio = x_;
  }

 private:
  MatN A_, Q_, R_, Z_, AZ_, B_;
  MatG G_, Gn_;
  VecN c_, x_, xw_, r_, grad_, p_, q_, hw_, lam_w_, t_;
  VecM norm_, hn_, gap_;
  std::vector<int> tried_, w_, kept_;
  double feas_tol_ = 0.0, rank_tol_ = 0.0, step_tol_ = 0.0;
  Eigen::CompleteOrthogonalDecomposition<MatN> cod_;
  Eigen::HouseholderQR<MatN> qr_;
  Eigen::ColPivHouseholderQR<MatN> cpqr_;

  bool in_working(int i) const { return std::find(working.begin(), working.end(), i) != working.end(); }

  /// Q (n x n) and R of G_W^T = Q R: the first |W| columns span the working rows, the rest is null(G_W).
  void factor_working(Eigen::Index n) {
    const Eigen::Index w = static_cast<Eigen::Index>(working.size());
    if (w == 0) {
      Q_.setIdentity(n, n);
      R_.resize(0, 0);
      return;
    }
    B_.resize(n, w);
    for (Eigen::Index j = 0; j < w; ++j) B_.col(j) = Gn_.row(working[j]).transpose();
    qr_.compute(B_);
    // Q = H_0 ... H_{w-1} applied to I from the last reflection on, each to the part of I it
    // changes (Eigen's own application takes a heap block path from 48 reflections on)
    Q_.setIdentity(n, n);
    t_.resize(n);
    for (Eigen::Index k = w - 1; k >= 0; --k)
      Q_.bottomRightCorner(n - k, n - k)
          .applyHouseholderOnTheLeft(qr_.matrixQR().col(k).tail(n - k - 1), qr_.hCoeffs().coeff(k), t_.data());
    R_ = qr_.matrixQR().topRows(w).template triangularView<Eigen::Upper>();
  }

  /// step = -Z (A Z)^+ r, Z the last nz columns of Q_: the minimum-norm minimiser on the working set.
  void min_norm_step(Eigen::Index nz, const VecN& r, VecN& step) {
    Z_ = Q_.rightCols(nz);
    AZ_.noalias() = A_ * Z_;
    cod_.setThreshold(rank_tol_ / std::max(AZ_.norm(), 1e-300));
    cod_.compute(AZ_);
    q_ = cod_.solve(r);
    step.noalias() = -(Z_ * q_);
  }

  /// lam with G_W^T lam = -grad, in least squares (exact at a stationary point of W).
  void multipliers(const VecN& grad, VecN& lam) {
    const Eigen::Index w = R_.rows();
    lam.resize(w);
    if (w == 0) return;
    lam.noalias() = -(Q_.leftCols(w).transpose() * grad);
    R_.template triangularView<Eigen::Upper>().solveInPlace(lam);
  }

  /// Whether row i of G is linearly independent of the rows `w` (normalised rows).
  bool independent(const std::vector<int>& w, int i) {
    if (w.empty()) return true;
    B_.resize(Gn_.cols(), static_cast<Eigen::Index>(w.size()));
    for (std::size_t j = 0; j < w.size(); ++j) B_.col(j) = Gn_.row(w[j]).transpose();
    cpqr_.compute(B_);
    t_ = Gn_.row(i).transpose();
    q_ = cpqr_.solve(t_);
    t_.noalias() -= B_ * q_;
    return t_.norm() > 1e-9;
  }

  /// The minimiser of ||A x - c|| on {G_w x = h_w} (min-norm in the null space), into x; false
  /// if the rows are inconsistent.
  bool point_on(const std::vector<int>& w, VecN& x) {
    const Eigen::Index n = A_.cols();
    kept_ = working;
    working = w;
    factor_working(n);
    const Eigen::Index k = static_cast<Eigen::Index>(w.size());
    hw_.resize(k);
    for (Eigen::Index j = 0; j < k; ++j) hw_[j] = hn_[w[j]];
    // G_W x = h_W with G_W^T = Q_1 R: x_p = Q_1 R^-T h_W
    R_.transpose().template triangularView<Eigen::Lower>().solveInPlace(hw_);
    x.noalias() = Q_.leftCols(k) * hw_;
    if (n > k) {
      r_.noalias() = A_ * x;
      r_ -= c_;
      min_norm_step(n - k, r_, p_);
      x += p_;
    }
    working = kept_;
    return x.allFinite();
  }

  bool feasible(const VecN& x) {
    gap_.noalias() = Gn_ * x;
    gap_ -= hn_;
    return (gap_.array() <= feas_tol_).all();
  }

  /// The certificate in the original units: G^T lambda = Gn^T (norm .* lambda), G x - h.
  void certify(const Vec& h) {
    r_.noalias() = A_ * x_;
    grad_.noalias() = A_.transpose() * r_;   // A^T A x
    p_.noalias() = A_.transpose() * c_;      // A^T c
    cert.scale = std::max(grad_.norm(), p_.norm());
    grad_ -= p_;
    hn_ = norm_.cwiseProduct(lambda);
    grad_.noalias() += Gn_.transpose() * hn_;
    cert.stationarity = grad_.norm();
    gap_.noalias() = G_ * x_;
    gap_ -= h;
    const Eigen::Index m = gap_.size();
    cert.violation = m ? std::max(gap_.maxCoeff(), 0.0) : 0.0;
    cert.dual_min = m ? std::min(lambda.minCoeff(), 0.0) : 0.0;
    cert.complementarity = m ? (lambda.array() * gap_.array()).abs().maxCoeff() : 0.0;
  }
};

/// The capacity of the solver's allocation-free matrices: variables (and rows of A), rows of G.
constexpr int kSmallN = 96, kSmallM = 160;   // (Eigen's bound on one such matrix: 128 KiB)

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
    if (std::max(A.rows(), A.cols()) <= kSmallN && G.rows() <= kSmallM) {
      if (!small_) small_.reset(new Small);
      run(*small_, A, c, G, h, warm, x);
    } else {
      if (!large_) large_.reset(new Large);
      run(*large_, A, c, G, h, warm, x);
    }
  }

 private:
  using Small = ActiveSetCore<kSmallN, kSmallM>;
  using Large = ActiveSetCore<Eigen::Dynamic, Eigen::Dynamic>;
  std::unique_ptr<Small> small_;
  std::unique_ptr<Large> large_;

  template <typename Core>
  void run(Core& core, const Mat& A, const Vec& c, const Mat& G, const Vec& h, const std::vector<int>& warm, Vec& x) {
    core.solve(A, c, G, h, warm, x, max_iter);
    iterations = core.iterations;
    optimal = core.optimal;
    lambda = core.lambda;
    working.reserve(core.working.capacity());
    working = core.working;
    cert = core.cert;
  }
};

}  // namespace wbc
