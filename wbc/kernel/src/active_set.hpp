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
  void solve(const Mat& A, const Vec& c, const Mat& G, const Vec& h, const std::vector<int>& warm, Vec& x);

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
  void householder_qr(Mat& M, Eigen::Index k, Vec& tau);

  /// Q (n x n) and R of G_W^T = Q R, in Q_ and the top of B_: the first |W| columns of Q span the
  /// working rows, the rest is null(G_W).
  void factor_working(Eigen::Index n);

  /// step = -Z (A Z)^+ r, Z the last nz columns of Q_: the minimum-norm minimiser on the working
  /// set. A Z changes shape with the working set, so each width nz has a decomposition of its
  /// own (sized on its first use, reused after); its solve is written out below, since Eigen's
  /// takes heap copies.
  void min_norm_step(const Mat& A, Eigen::Index nz, const Vec& r, Vec& step);

  /// lam (the first |W| of lam_w_) with G_W^T lam = -grad, in least squares (exact at a
  /// stationary point of W): R lam = -(Q_1^T grad).
  void multipliers(const Vec& grad);

  /// Whether row i of G is linearly independent of the rows `w` (normalised rows, themselves
  /// independent: each was admitted by this test), by the part of row i outside their span.
  bool independent(const std::vector<int>& w, int i);

  /// The minimiser of ||A x - c|| on {G_w x = h_w} (min-norm in the null space), into x; false
  /// if the rows are inconsistent.
  bool point_on(const Mat& A, const Vec& c, const std::vector<int>& w, Vec& x);

  bool feasible(const Vec& x);

  /// The certificate in the original units.
  void certify(const Mat& A, const Vec& c, const Mat& G, const Vec& h, const Vec& x);
};

}  // namespace wbc
