// The active-set least-squares solver (active_set.hpp states the method).
#include "active_set.hpp"

namespace wbc {

void ActiveSetLS::solve(const Mat& A, const Vec& c, const Mat& G, const Vec& h, const std::vector<int>& warm, Vec& x) {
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

void ActiveSetLS::householder_qr(Mat& M, Eigen::Index k, Vec& tau) {
  const Eigen::Index n = M.rows();
  for (Eigen::Index j = 0; j < k; ++j) {
    double beta;
    M.col(j).tail(n - j).makeHouseholderInPlace(tau[j], beta);
    M(j, j) = beta;
    if (j + 1 < k)
      M.block(j, j + 1, n - j, k - j - 1).applyHouseholderOnTheLeft(M.col(j).tail(n - j - 1), tau[j], ws_.data());
  }
}

void ActiveSetLS::factor_working(Eigen::Index n) {
  const Eigen::Index w = static_cast<Eigen::Index>(working.size());
  for (Eigen::Index j = 0; j < w; ++j) B_.col(j) = Gn_.row(working[j]).transpose();
  householder_qr(B_, w, tau_);
  q_columns(B_, tau_, w, n, Q_, ws_);
}

void ActiveSetLS::min_norm_step(const Mat& A, Eigen::Index nz, const Vec& r, Vec& step) {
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

void ActiveSetLS::multipliers(const Vec& grad) {
  const Eigen::Index w = static_cast<Eigen::Index>(working.size());
  if (w == 0) return;
  lam_w_.head(w).noalias() = Q_.leftCols(w).transpose() * grad;
  lam_w_.head(w) *= -1.0;
  B_.topLeftCorner(w, w).triangularView<Eigen::Upper>().solveInPlace(lam_w_.head(w));
}

bool ActiveSetLS::independent(const std::vector<int>& w, int i) {
  if (w.empty()) return true;
  const Eigen::Index n = Gn_.cols(), k = static_cast<Eigen::Index>(w.size());
  if (k >= n) return false;
  for (Eigen::Index j = 0; j < k; ++j) Bi_.col(j) = Gn_.row(w[j]).transpose();
  householder_qr(Bi_, k, taui_);
  t_ = Gn_.row(i).transpose();
  qt_apply(Bi_, taui_, k, t_, ws_);
  return t_.tail(n - k).norm() > 1e-9;
}

bool ActiveSetLS::point_on(const Mat& A, const Vec& c, const std::vector<int>& w, Vec& x) {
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

bool ActiveSetLS::feasible(const Vec& x) {
  gap_.noalias() = Gn_ * x;
  gap_ -= hn_;
  return (gap_.array() <= feas_tol_).all();
}

void ActiveSetLS::certify(const Mat& A, const Vec& c, const Mat& G, const Vec& h, const Vec& x) {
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
}  // namespace wbc
