// RankRevealing's factorisation and solves (linalg.hpp states the method).
#include "linalg.hpp"

namespace wbc {

void RankRevealing::compute(const Mat& A, double rtol, double scale, bool want_null) {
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

void RankRevealing::solve(const Vec& c, Vec& y) {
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

void RankRevealing::left(Mat& U) {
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
}  // namespace wbc
