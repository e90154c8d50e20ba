// Rank-revealing factorisations for small matrices, without an SVD (wbc.linalg's reference
// uses numpy's SVD; Eigen's JacobiSVD costs 5-9 us for a 6 x 12 matrix, a Householder QR 0.8 us,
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

  void compute(const Mat& A, double rtol, double scale, bool want_null) {
    const Eigen::Index rows = A.rows(), cols = A.cols(), k = std::min(rows, cols);
    A_ = A;
    rtol_ = rtol;
    if (k == 0) {
      rank = 0;
      full = false;
      V.resize(cols, 0);
      null = Mat::Identity(cols, cols);
      tall_ = true;
      return;
    }
    tall_ = rows >= cols;
    if (tall_) {
      qr_.compute(A);                       // A = Q R
      R_ = qr_.matrixQR().topRows(cols).triangularView<Eigen::Upper>();
    } else {
      qr_.compute(A.transpose());           // A^T = Q R, so A = R^T Q_1^T
      R_ = qr_.matrixQR().topRows(rows).triangularView<Eigen::Upper>();
    }
    full = false;
    refined_ = false;
    if ((R_.diagonal().array() != 0.0).all()) {
      Rinv_ = R_.triangularView<Eigen::Upper>().solve(Mat::Identity(k, k));
      const double ref = scale < 0 ? R_.norm() : scale;
      full = 1.0 / Rinv_.norm() > rtol * ref;
    }
    // wide: Q_1 (cols x rows); with a null space asked for, the whole Q at once (its last
    // cols - rows columns complete the null space), one application of the reflections
    const bool whole_q = !tall_ && want_null && cols > rows;
    if (whole_q) {
      q_columns(qr_, cols, Qall_, ws_);
      Q1_ = Qall_.leftCols(rows);
    } else if (!tall_) {
      q_columns(qr_, rows, Q1_, ws_);
    }
    if (full) {
      rank = static_cast<int>(k);
      if (tall_) V = Mat::Identity(cols, cols);
      else V = Q1_;
    } else {
      if (tall_) G_.noalias() = R_.transpose() * R_;
      else G_.noalias() = R_ * R_.transpose();
      // tall: eigenvectors of A^T A; wide: of A^T A in Q_1's coordinates (up to kSmallEig
      // columns on matrices of fixed capacity, whose solver needs no heap)
      if (k <= kSmallEig) {
        eig_small_.compute(G_);
        take_eigen(eig_small_, k);
      } else {
        eig_.compute(G_);
        take_eigen(eig_, k);
      }
      if (tall_) Vall_ = W_;
      else Vall_.noalias() = Q1_ * W_;
      const double ref = scale < 0 ? s[0] : scale;
      rank = 0;
      if (ref > 0)
        while (rank < k && s[rank] > rtol * ref) ++rank;
      if (rank == k) {   // every singular value kept: the triangle solves it (R is invertible)
        full = true;
        if (tall_) V = Mat::Identity(cols, cols);
        else V = Q1_;
      } else if (rank > 0 && s[rank - 1] >= kRefineBelow * s[0]) {
        // well-conditioned kept part: the eigenvectors are accurate to ~k eps (s_1 / s_r)^2 < 1e-11
        refined_ = false;
        V = Vall_.leftCols(rank);
      } else if (rank > 0) {
        // A = Q_a B (tall, B = R) or A = B Q_1^T (wide, B = R^T), B k x k. The eigenvectors give
        // the kept subspace W_r of B to an angle ~eps (s_1 / s_r)^2; one two-sided step
        // U = orth(B W_r), W_r = orth(B^T U) brings it to ~eps s_1 / s_r, like an SVD, where
        // the cut singular values are well below the kept ones. Solves then go through the QR
        // of B W_r (condition s_1 / s_r), never through S_r^-2.
        refined_ = true;
        const Mat B = tall_ ? R_ : Mat(R_.transpose());
        Mat Wr = W_.leftCols(rank);
        qr_kept_.compute(B * Wr);
        const Mat U = qr_kept_.householderQ() * Mat::Identity(k, rank);
        qr_kept_.compute(B.transpose() * U);
        Wr = qr_kept_.householderQ() * Mat::Identity(k, rank);
        qr_kept_.compute(B * Wr);
        Rk_ = qr_kept_.matrixQR().topRows(rank).triangularView<Eigen::Upper>();
        V = tall_ ? Wr : Mat(Q1_ * Wr);
        // the null space: the complement of W_r (refined) in B's coordinates
        if (want_null) {
          Eigen::HouseholderQR<Mat> comp(Wr);
          const Mat full_basis = comp.householderQ() * Mat::Identity(k, k);
          if (tall_) Vall_ = full_basis;
          else Vall_.noalias() = Q1_ * full_basis;
        }
      } else {
        V.resize(cols, 0);
      }
    }
    if (want_null) {
      null.resize(cols, cols - rank);
      if (!full) null.leftCols(k - rank) = Vall_.rightCols(k - rank);   // rank 0: all of Vall_
      if (whole_q) null.rightCols(cols - rows) = Qall_.rightCols(cols - rows);
    } else {
      null.resize(0, 0);
    }
  }

  /// The tolerance of the last compute().
  double rtol() const { return rtol_; }

  /// y = min-norm least-squares solution of A y ~ c within the rank: from the QR factor at full
  /// rank, else V_r (A V_r)^+ c through the QR of B W_r. No heap on the full-rank paths.
  void solve(const Vec& c, Vec& y) {
    const Eigen::Index cols = A_.cols(), k = std::min(A_.rows(), cols);
    if (k == 0 || rank == 0) {
      y.setZero(cols);
      return;
    }
    if (full) {
      if (tall_) {   // y = R^-1 (Q^T c)_1
        t_ = c;
        qt_apply(qr_, t_, ws_);
        y.noalias() = Rinv_ * t_.head(cols);
      } else {       // A = R^T Q_1^T: y = Q_1 R^-T c
        t_.noalias() = Rinv_.transpose() * c;
        y.noalias() = Q1_ * t_;
      }
      return;
    }
    if (!refined_) {
      t_.noalias() = A_.transpose() * c;
      t2_.noalias() = V.transpose() * t_;
      t2_.array() /= s.head(rank).array().square();
      y.noalias() = V * t2_;
      return;
    }
    // A V_r = Q_a (B W_r) (tall) or B W_r (wide), B W_r = Q_k R_k
    t_ = c;
    if (tall_) qt_apply(qr_, t_, ws_);
    t2_ = t_.head(k);
    qt_apply(qr_kept_, t2_, ws_);
    t_ = t2_.head(rank);
    Rk_.triangularView<Eigen::Upper>().solveInPlace(t_);
    y.noalias() = V * t_;
  }

  /// An orthonormal basis (rows x rank) of the kept left singular subspace, range(A V_r), into U.
  void left(Mat& U) {
    const Eigen::Index rows = A_.rows(), k = std::min(rows, A_.cols());
    if (full) {
      if (tall_) q_columns(qr_, k, U, ws_);
      else U.setIdentity(rows, rows);
      return;
    }
    if (rank == 0) {
      U.resize(rows, 0);
      return;
    }
    if (!refined_) {
      U.noalias() = A_ * V;
      for (int j = 0; j < rank; ++j) U.col(j) /= s[j];
      return;
    }
    q_columns(qr_kept_, rank, Uk_, ws_);
    if (!tall_) {
      U = Uk_;
      return;
    }
    U.setZero(rows, rank);
    U.topRows(k) = Uk_;
    q_apply(qr_, U, ws_);
  }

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
