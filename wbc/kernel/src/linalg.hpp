// Rank-revealing factorisations for small matrices, without an SVD (the tests' oracle,
// tests/oracles.py, uses numpy's SVD; Eigen's JacobiSVD costs 5-9 us for a 6 x 12 matrix, a Householder QR 0.8 us,
// an eigen-decomposition of a 6 x 6 Gram matrix 1.8 us).
//
// Ranks: the singular values of A are the square roots of the eigenvalues of the smaller Gram
// matrix (A A^T or A^T A, through a QR factor so that it is formed from a triangle). Squaring
// costs accuracy only in the small singular values: an eigenvalue carries an absolute error of
// ~k eps s_max^2, so a singular value is resolved down to ~1e-7 s_max, below every tolerance
// wbc uses (1e-6 and up). Solutions: where A has full rank they come from the QR factor itself
// (backward stable, error ~eps cond(A)); only a rank-deficient A is solved through the
// eigenvectors, whose kept singular values are then above the tolerance.
#pragma once

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

namespace wbc {

using Mat = Eigen::MatrixXd;
using Vec = Eigen::VectorXd;
using Mat3 = Eigen::Matrix3d;
using Vec3 = Eigen::Vector3d;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using RowPoints = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// Scratch for the reflections below: grows to the widest use, never shrinks (no heap once warm).
inline double* scratch(Vec& ws, Eigen::Index n) {
  if (ws.size() < n) ws.resize(n);
  return ws.data();
}

/// y = (I - tau [1; e] [1; e]^T) y for a vector segment y (1 + e.size() long): one Householder
/// reflection written out (Eigen's, on a vector block, evaluates a temporary on the heap).
template <typename Y, typename E>
inline void reflect(Y&& y, const E& essential, double tau) {
  if (tau == 0.0) return;
  const Eigen::Index k = essential.size();
  const double w = tau * (y[0] + essential.dot(y.tail(k)));
  y[0] -= w;
  y.tail(k) -= w * essential;
}

// Q = H_0 ... H_{len-1} of a Householder QR stored as LAPACK (and Eigen's HouseholderQR) does:
// the essential part of reflection k below the diagonal of column k of `vectors`, its factor in
// tau[k]. Applied reflection by reflection, without the heap (Eigen's `householderQ() * M`
// allocates its product and, from 48 reflections on, a block factor).

/// dst = the first `cols` columns of Q (rows x rows), from the last reflection on, each applied
/// to the only block of I it changes.
template <typename V, typename T, typename Dst>
void q_columns(const V& vectors, const T& tau, Eigen::Index len, Eigen::Index cols, Dst& dst, Vec& ws) {
  const Eigen::Index n = vectors.rows();
  dst.setIdentity(n, cols);
  double* w = scratch(ws, cols);
  for (Eigen::Index k = len - 1; k >= 0; --k)
    if (k < cols)
      dst.bottomRightCorner(n - k, cols - k).applyHouseholderOnTheLeft(vectors.col(k).tail(n - k - 1), tau[k], w);
}

/// v = Q v (v: rows x any).
template <typename V, typename T, typename Dst>
void q_apply(const V& vectors, const T& tau, Eigen::Index len, Dst&& v, Vec& ws) {
  const Eigen::Index n = vectors.rows();
  double* w = scratch(ws, v.cols());
  for (Eigen::Index k = len - 1; k >= 0; --k)
    v.bottomRows(n - k).applyHouseholderOnTheLeft(vectors.col(k).tail(n - k - 1), tau[k], w);
}

/// v = Q^T v (v: rows x any; a vector through `reflect`).
template <typename V, typename T, typename Dst>
void qt_apply(const V& vectors, const T& tau, Eigen::Index len, Dst&& v, Vec& ws) {
  const Eigen::Index n = vectors.rows();
  if (v.cols() == 1) {
    for (Eigen::Index k = 0; k < len; ++k) reflect(v.col(0).tail(n - k), vectors.col(k).tail(n - k - 1), tau[k]);
    return;
  }
  double* w = scratch(ws, v.cols());
  for (Eigen::Index k = 0; k < len; ++k)
    v.bottomRows(n - k).applyHouseholderOnTheLeft(vectors.col(k).tail(n - k - 1), tau[k], w);
}

/// The same for an Eigen::HouseholderQR: every one of its reflections.
template <typename QR, typename Dst>
void q_columns(const QR& qr, Eigen::Index cols, Dst& dst, Vec& ws) {
  q_columns(qr.matrixQR(), qr.hCoeffs(), qr.hCoeffs().size(), cols, dst, ws);
}
template <typename QR, typename Dst>
void q_apply(const QR& qr, Dst&& v, Vec& ws) {
  q_apply(qr.matrixQR(), qr.hCoeffs(), qr.hCoeffs().size(), v, ws);
}
template <typename QR, typename Dst>
void qt_apply(const QR& qr, Dst&& v, Vec& ws) {
  qt_apply(qr.matrixQR(), qr.hCoeffs(), qr.hCoeffs().size(), v, ws);
}

/// The rank-r part of A (rows x cols) at a cut s_i > rtol * scale (scale < 0: s_max), with the
/// min-norm least-squares solution of A y ~ c (`solve`), orthonormal bases of the kept right
/// and left singular subspaces (`V`, `left`) and of A's numerical null space (`null`).
///
/// A = Q R (or A^T = Q R when A is wide), R k x k. Full rank is decided first without any
/// eigen-decomposition: s_min >= 1 / ||R^-1||_F and s_max <= ||R||_F, so
/// 1 / ||R^-1||_F > rtol * (scale, or ||R||_F) proves s_min > rtol * (scale, or s_max), the exact
/// rule. Then the QR factor gives everything (`full`). Otherwise the Gram matrix of R is
/// eigen-decomposed and the cut is made on its singular values, as by the reference; the kept
/// subspace V_r comes from its eigenvectors, refined by one two-sided step, and the solves from
/// a QR of A V_r.
struct RankRevealing {
  int rank = 0;
  bool full = false;   // full rank (proven by the bound, or every singular value kept)
  Vec s;               // singular values, largest first (valid on the eigen path only, !full)
  Mat V;               // cols x rank: kept right singular subspace (singular vectors on the eigen path)
  Mat null;            // cols x (cols - rank), if asked for

  void compute(const Mat& A, double rtol, double scale, bool want_null);

  /// The tolerance of the last compute().
  double rtol() const { return rtol_; }

  /// y = min-norm least-squares solution of A y ~ c within the rank: from the QR factor at full
  /// rank, else V_r (A V_r)^+ c through the QR of B W_r. No heap on the full-rank paths.
  void solve(const Vec& c, Vec& y);

  /// An orthonormal basis (rows x rank) of the kept left singular subspace, range(A V_r), into U.
  void left(Mat& U);

 private:
  Mat A_;   // a copy of the factorised matrix
  double rtol_ = 0.0;
  bool tall_ = true, refined_ = false;
  // below this s_r / s_1 the kept subspace is refined and solved through a QR (see compute)
  static constexpr double kRefineBelow = 1e-2;
  Eigen::HouseholderQR<Mat> qr_, qr_kept_;
  Mat R_, Rinv_, G_, W_, Q1_, Qall_, Vall_, Rk_, Uk_;
  Vec t_, t2_, ws_;   // scratch of solve and left
  static constexpr int kSmallEig = 32;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kSmallEig, kSmallEig>>
      eig_small_;
  Eigen::SelfAdjointEigenSolver<Mat> eig_;

  /// s and W_ from an eigen-decomposition of the Gram matrix: largest first.
  template <typename Eig>
  void take_eigen(const Eig& eig, Eigen::Index k) {
    s.resize(k);
    W_.resize(k, k);
    for (Eigen::Index i = 0; i < k; ++i) {
      s[i] = std::sqrt(std::max(eig.eigenvalues()[k - 1 - i], 0.0));
      W_.col(i) = eig.eigenvectors().col(k - 1 - i);
    }
  }
};

}  // namespace wbc
