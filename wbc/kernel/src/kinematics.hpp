// The per-step kinematics over Pinocchio's C++ API (kinematics.cpp, the one unit that includes
// Pinocchio): the snapshot of snapshot.hpp at a configuration and target points.
// Buffers are sized once (robot, point count, needs) and reused at every step.
#pragma once

#include "snapshot.hpp"

#include <memory>

namespace wbc {

/// Computes snapshots for one robot; owns its Pinocchio data and work buffers.
class Kinematics {
 public:
  /// `needs`: the centre of mass and frames the tasks read (snapshot.hpp).
  Kinematics(std::shared_ptr<const Robot> robot, int n_points, Needs needs = {});
  ~Kinematics();
  Kinematics(const Kinematics&) = delete;
  Kinematics& operator=(const Kinematics&) = delete;

  int n_points() const { return n_points_; }
  int n_features() const { return static_cast<int>(snap_.x.size()); }
  const Robot& robot() const { return *rob_; }

  /// One Pinocchio pass (joint Jacobians + the feet's placements) at q (nq), the features of
  /// the target points (p x 3, ground frame, m), and what `needs` asked for.
  Snapshot& compute(const Eigen::Ref<const Vec>& q, const Eigen::Ref<const RowPoints>& points);

  /// Each camera's orientation and optical centre in the ground frame at q (nq): from the base
  /// pose alone where every camera is on the base, else through the forward kinematics (valid
  /// until the next call).
  const std::vector<std::pair<Mat3, Vec3>>& camera_poses(const Eigen::Ref<const Vec>& q) const;

  /// The features x (2 p per camera, px) of target points (p x 3, ground frame, m) seen from the
  /// camera poses at q (nq), NaN for a point behind a camera (no snapshot, no exception: for
  /// records of what a camera would see).
  void project(const Eigen::Ref<const Vec>& q, const Eigen::Ref<const RowPoints>& points, Vec& x) const;

  /// Each point's depth (cameras x p, m) in each camera at q: the optical-axis
  /// coordinate e_3^T R_c^T (X - o_c) of the points (p x 3, ground frame, m).
  void depths(const Eigen::Ref<const Vec>& q, const Eigen::Ref<const RowPoints>& points, Mat& out) const;

  /// Stereo triangulation (wbc.core.depth): each point's least-squares meeting point of the rays of
  /// its measured features x (2 p per camera, px, NaN: not measured) through the cameras at q,
  /// X = (sum_c P_c)^-1 sum_c P_c o_c with P_c = I - d_c d_c^T (d_c the unit
  /// ray). Into `world` (p x 3, ground frame, m) and `base` (the same in the base frame), the
  /// depths (cameras x p, m) and each point's status: 0 triangulated, 1 seen by one camera,
  /// 2 rays within `min_parallax` rad of parallel, 3 less than `min_depth` m in front of a
  /// camera that sees it, 4 seen by none (for status > 0, world, base and depth are not set).
  void triangulate(const Eigen::Ref<const Vec>& q, const Eigen::Ref<const Vec>& x, double min_parallax,
                   double min_depth, RowPoints& world, RowPoints& base, Mat& depth, Eigen::VectorXi& status) const;

  /// The feet (n x 3) in the base frame from the joints' coordinates alone (q after the base:
  /// nq - 7 of a floating base) (eq. 1).
  void feet_in_base(const Eigen::Ref<const Vec>& joints, Mat& r);

  /// The distance (m, negative: overlapping) of every watched collision pair at q (nq), in the
  /// order of the robot's CollisionWorld::pairs (none without collision geometry); NaN for a pair
  /// at `within` m or more.
  void collision_distances(const Eigen::Ref<const Vec>& q, double within, Vec& out);

  /// The last computed snapshot (its factorisations are filled in on use).
  Snapshot& snapshot() { return snap_; }

 private:
  struct Pinocchio;   // the model's data and Jacobian buffers (kinematics.cpp)
  std::shared_ptr<const Robot> rob_;
  std::unique_ptr<Pinocchio> pin_;
  int n_points_;
  Needs needs_;
  Snapshot snap_;

  /// (l, J_lr) of eq. 3-4 for feet r (n x 3): row (i, j) is (r_i - r_j)^T / l_ij at r_i and
  /// its negative at r_j.
  void distances(const Mat& r, Vec& l, Mat& J) const;
  /// J (6 x nv, free-flyer columns first) through the closed chain: the base moves as the feet
  /// allow, p-dot = J_rp^+ J_rtheta u, so J_cc = J_base [R^T 0; 0 R^T] J_rp^+ J_rtheta + J_joints.
  void through_chain(const Eigen::Ref<const Mat>& J, Mat& out);
  /// The ground-frame position of point t of joint `joint`'s frame at the last computed state,
  /// with its Jacobian (LOCAL_WORLD_ALIGNED: [linear; angular], 6 x nv) into the Jacobian buffer.
  Vec3 point_jacobian(int joint, const Vec3& t);
  Mat base_map_;   // J_base [R^T 0; 0 R^T] J_rp^+ (scratch of through_chain)
  Mat cam_q_;      // a link camera's twist (camera frame) per joint rate (scratch of compute)
};

}  // namespace wbc
