// The snapshot's shared factorisations (snapshot.hpp states them).
#include "snapshot.hpp"

namespace wbc {

RankRevealing& Snapshot::lr(double rtol) {
  if (!lr_done || lr_rr.rtol() != rtol) {
    const Eigen::Index n3 = J_lr.cols();
    lr_perp = J_lr.rows() > n3 - 6;
    if (lr_perp) {
      Jlr_perp_.noalias() = J_lr * rigid().rightCols(n3 - 6);
      lr_rr.compute(Jlr_perp_, rtol, -1.0, false);
    } else {
      lr_rr.compute(J_lr, rtol, -1.0, false);
    }
    lr_done = true;
  }
  return lr_rr;
}

const Mat& Snapshot::lr_V() {
  if (!lr_perp) return lr_rr.V;
  lr_V_.noalias() = rigid().rightCols(J_lr.cols() - 6) * lr_rr.V;
  return lr_V_;
}

void Snapshot::lr_solve(const Vec& e, Vec& rdot) {
  if (!lr_perp) return lr_rr.solve(e, rdot);
  lr_rr.solve(e, lr_y_);
  rdot.noalias() = rigid().rightCols(J_lr.cols() - 6) * lr_y_;
}

Mat Snapshot::flex_basis() {
  const Eigen::Index n3 = J_lr.cols(), nf = n3 - 6 - lr_rr.rank;
  const auto Qp = rigid().rightCols(n3 - 6);
  // the kept row space in Q_perp's coordinates, and its complement there
  const Mat Vc = lr_perp ? lr_rr.V : Mat(Qp.transpose() * lr_rr.V);   // (the rows' path: may allocate)
  const Mat Qc = Eigen::HouseholderQR<Mat>(Vc).householderQ();
  return Qp * Qc.rightCols(nf);
}

const Mat& Snapshot::Jx() {
  if (!Jx_done) {
    J_x_.noalias() = J_xr * J_rtheta;
    if (J_xq.size()) J_x_ += J_xq;
    Jx_done = true;
  }
  return J_x_;
}

const Mat& Snapshot::Jl() {
  if (!Jl_done) {
    J_l_.noalias() = J_lr * J_rtheta;
    Jl_done = true;
  }
  return J_l_;
}

const Mat& Snapshot::rigid_basis() {
  if (!basis_done) {
    const Eigen::Index n = r.rows();
    const Eigen::RowVector3d c = r.colwise().mean();
    Mat& W = rigid_W_;
    W.resize(3 * n, 3);
    Mat3 G = Mat3::Zero();
    rigid_basis_.setZero(3 * n, 6);
    for (Eigen::Index k = 0; k < n; ++k) {
      const Vec3 d = (r.row(k) - c).transpose();
      rigid_basis_.block<3, 3>(3 * k, 0).setIdentity();
      W.block<3, 3>(3 * k, 0) = -skew(d);   // column j: e_j x d
      G += d.squaredNorm() * Mat3::Identity() - d * d.transpose();
    }
    rigid_basis_.leftCols(3) /= std::sqrt(static_cast<double>(n));
    const Eigen::LLT<Mat3> L(G);
    rigid_basis_.rightCols(3) = L.matrixU().solve<Eigen::OnTheRight>(W);   // W L^-T
    basis_done = true;
  }
  return rigid_basis_;
}

const Mat& Snapshot::rigid() {
  if (!rigid_done) {
    rigid_qr_.compute(J_rp);
    q_columns(rigid_qr_, J_rp.rows(), rigid_Q, rigid_ws_);
    rigid_done = true;
  }
  return rigid_Q;
}
const std::vector<Mat3>& Snapshot::grams(const std::vector<std::vector<int>>& legs) {
  if (!grams_done) {
    grams_.resize(legs.size());
    for (std::size_t i = 0; i < legs.size(); ++i) {
      grams_[i].setZero();
      for (int c : legs[i]) {
        const Vec3 col = J_rtheta.block<3, 1>(3 * i, c);
        grams_[i].noalias() += col * col.transpose();
      }
    }
    grams_done = true;
  }
  return grams_;
}

}  // namespace wbc
