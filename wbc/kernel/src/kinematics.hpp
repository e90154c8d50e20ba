// The per-step kinematic snapshot of wbc.kinematics, in C++ over Pinocchio's C++ API.
//
// Same notation and frames as the Python reference (wbc/kinematics.py): n feet, r (n x 3) the
// feet in the base frame, J_rtheta (3n x nj) block diagonal per leg, l (nC2) the pairwise foot
// distances and J_lr (nC2 x 3n), J_rp (3n x 6) the foot velocities of a base twist
// [p-dot_R; omega_R] in the ground frame with the feet fixed, x (m) the features in px
// (camera, then point, then (u, v)), J_xp (m x 6) and J_xr = J_xp J_rp^+ (m x 3n).
// Buffers are sized once (Robot, point count) and reused at every step.
#pragma once

#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

#include "linalg.hpp"

#include <cmath>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace wbc {

/// [a x]: the 3 x 3 matrix with [a x] b = a x b.
inline Mat3 skew(const Vec3& a) {
  Mat3 S;
  S << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return S;
}

/// A camera fixed on the base (rotation: camera axes as columns in the base frame; position in
/// m) with pinhole intrinsics in px.
struct Camera {
  Mat3 R;
  Vec3 p;
  double fx, fy, cx, cy, width, height;
};

/// The robot as the kernel sees it: a Pinocchio model with a free-flyer root (joint 1) and
/// one-DOF revolute joints, its feet (frame ids, foot order), the joint columns of each leg,
/// its cameras and joint limits.
struct Robot {
  pinocchio::Model model;
  std::vector<pinocchio::FrameIndex> feet;
  std::vector<std::vector<int>> legs;
  std::vector<Camera> cameras;
  Vec lower, upper;   // joint position limits, rad
  int nj = 0;
  std::vector<std::pair<int, int>> pairs;   // (i, j), i < j, in combinations() order

  void finish() {
    nj = model.nv - 6;
    const int n = static_cast<int>(feet.size());
    pairs.clear();
    for (int i = 0; i < n; ++i)
      for (int j = i + 1; j < n; ++j) pairs.emplace_back(i, j);
  }
  int n_feet() const { return static_cast<int>(feet.size()); }
};

/// Raised for a target point behind a camera (the Python side turns it into CameraError).
struct CameraDepthError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

/// One step's kinematics at (q, target points); see the file comment for the symbols.
struct Snapshot {
  Mat3 R;
  Vec3 p;
  Mat r;          // n x 3
  Mat J_rtheta;   // 3n x nj
  Vec l;          // nC2
  Mat J_lr;       // nC2 x 3n
  Mat J_rp;       // 3n x 6
  Mat J_rp_pinv;  // 6 x 3n
  Vec x, depth;   // m, m/2
  Mat J_xp;       // m x 6
  Mat J_xr;       // m x 3n
  Mat J_x_;       // m x nj: J_xr J_rtheta (see Jx())
  Mat J_l_;       // nC2 x nj: J_lr J_rtheta (see Jl())
  Mat rigid_basis_;  // 3n x 6 (see rigid_basis())
  Mat rigid_W_;
  Eigen::HouseholderQR<Mat> rigid_qr_;
  Vec rigid_ws_;
  // factorisations shared by the tasks and the solvers, computed at most once per snapshot
  bool lr_done = false, rigid_done = false, Jx_done = false, Jl_done = false, basis_done = false;
  RankRevealing lr_rr;
  bool lr_perp = false;   // lr_rr factorises J_lr Q_perp (see lr())
  Mat Jlr_perp_, lr_V_;
  Vec lr_y_;
  Mat rigid_Q;    // 3n x 3n: an orthonormal basis of range(J_rp) (6 columns), then of its complement

  /// J_lr factorised at the cut rtol (recomputed if another cut is asked at the same state).
  /// No null basis: the kernel works with the rigid motions instead (wbc/kernel/README.md).
  /// With more distances than the 3n - 6 non-rigid directions (6 feet and more), J_lr is
  /// factorised in the complement Q_perp of the rigid motions, J_lr Q_perp (exact: J_lr J_rp = 0),
  /// a smaller problem; lr_V() and lr_solve() return full coordinates either way.
  RankRevealing& lr(double rtol) {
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

  /// J_lr's kept right singular subspace (3n x rank) in full coordinates, after lr(rtol).
  const Mat& lr_V() {
    if (!lr_perp) return lr_rr.V;
    lr_V_.noalias() = rigid().rightCols(J_lr.cols() - 6) * lr_rr.V;
    return lr_V_;
  }

  /// The min-norm least-squares solution (3n) of J_lr r-dot ~ e within the rank, into rdot,
  /// after lr(rtol).
  void lr_solve(const Vec& e, Vec& rdot) {
    if (!lr_perp) return lr_rr.solve(e, rdot);
    lr_rr.solve(e, lr_y_);
    rdot.noalias() = rigid().rightCols(J_lr.cols() - 6) * lr_y_;
  }

  /// An orthonormal basis (3n x nf) of the flexes: the directions neither in J_lr's kept row
  /// space nor rigid motions, after lr(rtol); nf = 3n - 6 - rank > 0.
  Mat flex_basis() {
    const Eigen::Index n3 = J_lr.cols(), nf = n3 - 6 - lr_rr.rank;
    const auto Qp = rigid().rightCols(n3 - 6);
    // the kept row space in Q_perp's coordinates, and its complement there
    const Mat Vc = lr_perp ? lr_rr.V : Mat(Qp.transpose() * lr_rr.V);   // (the rows' path: may allocate)
    const Mat Qc = Eigen::HouseholderQR<Mat>(Vc).householderQ();
    return Qp * Qc.rightCols(nf);
  }

  /// The features' rates per joint rate, J_xr J_rtheta (m x nj), computed on first use.
  const Mat& Jx() {
    if (!Jx_done) {
      J_x_.noalias() = J_xr * J_rtheta;
      Jx_done = true;
    }
    return J_x_;
  }

  /// The distances' rates per joint rate, J_lr J_rtheta (nC2 x nj), computed on first use.
  const Mat& Jl() {
    if (!Jl_done) {
      J_l_.noalias() = J_lr * J_rtheta;
      Jl_done = true;
    }
    return J_l_;
  }

  /// An orthonormal basis (3n x 6) of the rigid motions of the feet, range(J_rp), in closed
  /// form: in the base frame a rigid motion moves foot k by -v + w x r_k, so the basis is the
  /// three translations (e_i at every foot) / sqrt(n) and the three rotations about the feet's
  /// centroid c, (e_j x (r_k - c))_k, orthogonal to the translations and orthonormalised by the
  /// Cholesky factor of their Gram matrix sum_k (|d_k|^2 I - d_k d_k^T), d_k = r_k - c.
  const Mat& rigid_basis() {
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

  /// [Q_rigid, Q_perp]: J_rp = Q_rigid T (QR); the rigid motions of the feet, and the rest.
  const Mat& rigid() {
    if (!rigid_done) {
      rigid_qr_.compute(J_rp);
      q_columns(rigid_qr_, J_rp.rows(), rigid_Q, rigid_ws_);
      rigid_done = true;
    }
    return rigid_Q;
  }
};

/// Computes snapshots for one robot; owns its Pinocchio data and work buffers.
class Kinematics {
 public:
  Kinematics(const Robot& robot, int n_points)
      : rob_(robot), data_(robot.model), n_points_(n_points), Jf_(6, robot.model.nv) {
    const int n = rob_.n_feet(), m = 2 * n_points * static_cast<int>(rob_.cameras.size());
    Snapshot& s = snap_;
    s.r.resize(n, 3);
    s.J_rtheta.resize(3 * n, rob_.nj);
    s.l.resize(rob_.pairs.size());
    s.J_lr.setZero(rob_.pairs.size(), 3 * n);
    s.J_rp.resize(3 * n, 6);
    s.J_rp_pinv.resize(6, 3 * n);
    s.x.resize(m);
    s.depth.resize(m / 2);
    s.J_xp.resize(m, 6);
    s.J_xr.resize(m, 3 * n);
    s.J_x_.resize(m, rob_.nj);
    s.J_l_.resize(rob_.pairs.size(), rob_.nj);
  }

  int n_points() const { return n_points_; }
  int n_features() const { return static_cast<int>(snap_.x.size()); }
  const Robot& robot() const { return rob_; }

  /// One Pinocchio pass (joint Jacobians + frame placements) at q, and the features of the
  /// target points (p x 3, ground frame, m).
  Snapshot& compute(const Eigen::Ref<const Vec>& q, const Eigen::Ref<const RowPoints>& points) {
    const pinocchio::Model& model = rob_.model;
    Snapshot& s = snap_;
    s.lr_done = s.rigid_done = s.Jx_done = s.Jl_done = s.basis_done = false;
    pinocchio::computeJointJacobians(model, data_, q);
    for (const auto f : rob_.feet) pinocchio::updateFramePlacement(model, data_, f);   // the feet only
    s.R = data_.oMi[1].rotation();
    s.p = data_.oMi[1].translation();
    const Mat3 Rt = s.R.transpose();
    const int n = rob_.n_feet();
    for (int k = 0; k < n; ++k) {
      const auto f = rob_.feet[k];
      s.r.row(k) = (Rt * (data_.oMf[f].translation() - s.p)).transpose();
      Jf_.setZero();
      pinocchio::getFrameJacobian(model, data_, f, pinocchio::LOCAL_WORLD_ALIGNED, Jf_);
      s.J_rtheta.middleRows(3 * k, 3).noalias() = Rt * Jf_.topRows(3).rightCols(rob_.nj);
    }
    distances(s.r, s.l, s.J_lr);
    for (int k = 0; k < n; ++k) {
      s.J_rp.block(3 * k, 0, 3, 3) = -Rt;
      s.J_rp.block(3 * k, 3, 3, 3).noalias() = Rt * skew(s.R * s.r.row(k).transpose());
    }
    // J_rp has full column rank (n >= 3 feet, not on one line): (J_rp^T J_rp)^-1 J_rp^T
    const Mat6 G = s.J_rp.transpose() * s.J_rp;
    s.J_rp_pinv.noalias() = G.partialPivLu().solve(s.J_rp.transpose());

    const int p = n_points_;
    for (std::size_t c = 0; c < rob_.cameras.size(); ++c) {
      const Camera& cam = rob_.cameras[c];
      const Mat3 Rc = s.R * cam.R;
      const Vec3 pc = s.p + s.R * cam.p;
      const Mat3 Rct = Rc.transpose();
      Mat6 T = Mat6::Zero();   // camera twist (camera frame) from the base twist (ground frame)
      T.topLeftCorner<3, 3>() = Rct;
      T.topRightCorner<3, 3>() = -Rct * skew(pc - s.p);
      T.bottomRightCorner<3, 3>() = Rct;
      for (int i = 0; i < p; ++i) {
        const Vec3 P = Rct * (points.row(i).transpose() - pc);
        if (!(P.z() > 0.0)) {
          std::ostringstream msg;
          msg << "point " << i << " has depth Z = " << P.z()
              << " m in the camera frame, expected Z > 0 (the point is behind the camera)";
          throw CameraDepthError(msg.str());
        }
        const int row = 2 * (static_cast<int>(c) * p + i);
        const double iz = 1.0 / P.z(), xn = P.x() * iz, yn = P.y() * iz;
        s.x[row] = cam.fx * xn + cam.cx;
        s.x[row + 1] = cam.fy * yn + cam.cy;
        s.depth[row / 2] = P.z();
        Eigen::Matrix<double, 2, 6> L;
        L << -iz, 0.0, xn * iz, xn * yn, -(1.0 + xn * xn), yn,
             0.0, -iz, yn * iz, 1.0 + yn * yn, -xn * yn, -xn;
        L.row(0) *= cam.fx;
        L.row(1) *= cam.fy;
        s.J_xp.middleRows<2>(row).noalias() = L * T;
      }
    }
    s.J_xr.noalias() = s.J_xp * s.J_rp_pinv;
    return s;
  }

  /// (l, J_lr) of eq. 3-4 for feet r (n x 3): row (i, j) is (r_i - r_j)^T / l_ij at r_i and
  /// its negative at r_j.
  void distances(const Mat& r, Vec& l, Mat& J) const {
    for (std::size_t k = 0; k < rob_.pairs.size(); ++k) {
      const auto [i, j] = rob_.pairs[k];
      const Eigen::RowVector3d d = r.row(i) - r.row(j);
      l[k] = d.norm();
      J.block<1, 3>(k, 3 * i) = d / l[k];
      J.block<1, 3>(k, 3 * j) = -d / l[k];
    }
  }

  /// The feet (n x 3) in the base frame from the joint angles of q alone (eq. 1).
  void feet_in_base(const Eigen::Ref<const Vec>& theta, Mat& r) {
    if (q0_.size() != rob_.model.nq) q0_ = pinocchio::neutral(rob_.model);   // base at the origin
    q0_.tail(rob_.nj) = theta;
    pinocchio::forwardKinematics(rob_.model, data_, q0_);
    for (int k = 0; k < rob_.n_feet(); ++k)
      r.row(k) = pinocchio::updateFramePlacement(rob_.model, data_, rob_.feet[k]).translation().transpose();
  }

  /// The last computed snapshot (its factorisations are filled in on use).
  Snapshot& snapshot() { return snap_; }

 private:
  const Robot& rob_;
  pinocchio::Data data_;
  int n_points_;
  Snapshot snap_;
  Mat Jf_;
  Vec q0_;
};

}  // namespace wbc
