// The per-step kinematic snapshot (computed by kinematics.cpp) and the factorisations the
// tasks and solvers share, computed at most once per snapshot.
//
// n feet, r (n x 3) the feet in the base frame, J_rtheta (3n x nj) block diagonal per leg, l
// (nC2) the pairwise foot distances and J_lr (nC2 x 3n), J_rp (3n x 6) the foot velocities of a
// base twist [p-dot_R; omega_R] in the ground frame with the feet fixed, x (m) the features in
// px (camera, then point, then (u, v)), J_xp (m x 6) and J_xr = J_xp J_rp^+ (m x 3n), and for a
// camera on a link J_xq (m x nj), the features' rates per joint rate with the base still; where a
// task asks for them (Needs), the centre of mass and frames with their Jacobians through the
// closed chain (the base moving as the fixed feet allow, p-dot = J_rp^+ J_rtheta u).
// docs/method.md states the method.
#pragma once

#include "robot.hpp"

#include <vector>

namespace wbc {

/// [a x]: the 3 x 3 matrix with [a x] b = a x b.
inline Mat3 skew(const Vec3& a) {
  Mat3 S;
  S << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return S;
}

/// A frame some task follows: a point and axes fixed in joint `joint`'s frame at (R, t).
struct FrameRef {
  int joint = 0;
  Mat3 R = Mat3::Identity();
  Vec3 t = Vec3::Zero();
};

/// What the tasks of a controller read from the snapshot beyond its usual content.
struct Needs {
  bool com = false;
  std::vector<FrameRef> frames;
  /// Adds a frame to compute at every step; its index into Snapshot::frames.
  int add_frame(const FrameRef& f) {
    frames.push_back(f);
    return static_cast<int>(frames.size()) - 1;
  }
};

/// A frame at one step: its orientation and position in the ground frame, and J (6 x nj): its
/// linear (rows 0-2, m/s) and angular (rows 3-5, rad/s) velocity in the ground frame per joint
/// rate, through the closed chain.
struct FrameState {
  Mat3 R;
  Vec3 p;
  Mat J;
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
  Mat J_xq;       // m x nj with a camera on a link (its joints move it: rows of base cameras 0), else empty
  Vec3 com = Vec3::Zero();   // the centre of mass, ground frame, m (Needs::com)
  Mat J_com;                 // 3 x nj: its velocity per joint rate through the closed chain, m/rad
  std::vector<FrameState> frames;   // Needs::frames, in their order
  Mat J_x_;       // m x nj: J_xr J_rtheta + J_xq (see Jx())
  Mat J_l_;       // nC2 x nj: J_lr J_rtheta (see Jl())
  Mat rigid_basis_;  // 3n x 6 (see rigid_basis())
  Mat rigid_W_;
  Eigen::HouseholderQR<Mat> rigid_qr_;
  Vec rigid_ws_;
  // factorisations shared by the tasks and the solvers, computed at most once per snapshot
  bool lr_done = false, rigid_done = false, Jx_done = false, Jl_done = false, basis_done = false,
       grams_done = false;
  std::vector<Mat3> grams_;   // see grams()
  RankRevealing lr_rr;
  bool lr_perp = false;   // lr_rr factorises J_lr Q_perp (see lr())
  Mat Jlr_perp_, lr_V_;
  Vec lr_y_;
  Mat rigid_Q;    // 3n x 3n: an orthonormal basis of range(J_rp) (6 columns), then of its complement

  /// Forgets the factorisations of the last state (a new one was computed).
  void invalidate() { lr_done = rigid_done = Jx_done = Jl_done = basis_done = grams_done = false; }

  /// J_lr factorised at the cut rtol (recomputed if another cut is asked at the same state).
  /// No null basis: the kernel works with the rigid motions instead (wbc/kernel/README.md).
  /// With more distances than the 3n - 6 non-rigid directions (6 feet and more), J_lr is
  /// factorised in the complement Q_perp of the rigid motions, J_lr Q_perp (exact: J_lr J_rp = 0),
  /// a smaller problem; lr_V() and lr_solve() return full coordinates either way.
  RankRevealing& lr(double rtol);

  /// J_lr's kept right singular subspace (3n x rank) in full coordinates, after lr(rtol).
  const Mat& lr_V();

  /// The min-norm least-squares solution (3n) of J_lr r-dot ~ e within the rank, into rdot,
  /// after lr(rtol).
  void lr_solve(const Vec& e, Vec& rdot);

  /// An orthonormal basis (3n x nf) of the flexes: the directions neither in J_lr's kept row
  /// space nor rigid motions, after lr(rtol); nf = 3n - 6 - rank > 0.
  Mat flex_basis();

  /// The features' rates per joint rate through the closed chain, J_xr J_rtheta (+ J_xq with a
  /// camera on a link) (m x nj), computed on first use.
  const Mat& Jx();

  /// The distances' rates per joint rate, J_lr J_rtheta (nC2 x nj), computed on first use.
  const Mat& Jl();

  /// An orthonormal basis (3n x 6) of the rigid motions of the feet, range(J_rp), in closed
  /// form: in the base frame a rigid motion moves foot k by -v + w x r_k, so the basis is the
  /// three translations (e_i at every foot) / sqrt(n) and the three rotations about the feet's
  /// centroid c, (e_j x (r_k - c))_k, orthogonal to the translations and orthonormalised by the
  /// Cholesky factor of their Gram matrix sum_k (|d_k|^2 I - d_k d_k^T), d_k = r_k - c.
  const Mat& rigid_basis();

  /// The Gram matrices B_i B_i^T (3 x 3) of the leg blocks B_i of J_rtheta (block diagonal:
  /// foot i moves only with its leg's joints `legs[i]`), computed on first use.
  const std::vector<Mat3>& grams(const std::vector<std::vector<int>>& legs);

  /// [Q_rigid, Q_perp]: J_rp = Q_rigid T (QR); the rigid motions of the feet, and the rest.
  const Mat& rigid();
};

}  // namespace wbc
