// The law's target points from its measured pixels (wbc.core.depth): stereo triangulation, or a
// depth policy, with the fallback on each point's last good position.
#pragma once

#include "kinematics.hpp"

#include <array>
#include <memory>

namespace wbc {

/// Where a point's depth comes from: triangulated over the cameras that see it, the desired
/// pose's depths, or one fixed depth (m).
enum class DepthPolicy { Triangulated, Desired, Fixed };

/// A point's rays below this parallax (rad) give no depth; a triangulated point closer than
/// kMinDepth (m) to a camera's centre plane is behind it (wbc.core.depth's MIN_PARALLAX_RAD, MIN_DEPTH_M).
inline constexpr double kMinParallax = 0.01;
inline constexpr double kMinDepth = 0.01;

/// The causes of a fallback, counted in point-steps (wbc.core.depth's names, in this order).
enum Fallback { OneCamera = 0, Parallel = 1, Behind = 2 };

/// The points (p x 3, ground frame, m) the law takes from features x (2 p per camera, px, NaN:
/// not measured) at its configuration q. Triangulated: X = (sum_c P_c)^-1 sum_c P_c o_c over
/// the cameras that see the point (P_c = I - d_c d_c^T, d_c its unit ray); a policy instead
/// takes the depth Z of each camera as given, X = mean over the cameras that see it of
/// o_c + Z d_c (d_c = R_c [(u - c_x) / f_x, (v - c_y) / f_y, 1]). A point that cannot be
/// triangulated falls back on its last good position, kept in the base frame (the cameras ride
/// on it, or on its links): X = o_c + Z_last d_c along the rays of the cameras that see it in
/// front, or the kept point itself; before any, the desired depths if given, else BadInput
/// naming the point.
class PixelPoints {
 public:
  /// `depth_d` (cameras x p, m): the desired pose's depths (empty: none); `fixed`: the Fixed policy's depth, m.
  PixelPoints(std::shared_ptr<const Robot> robot, int n_points, DepthPolicy policy, double fixed, const Mat& depth_d);

  /// The points from features x at q, into `points`; their depths in each camera into `depth`.
  const RowPoints& compute(const Eigen::Ref<const Vec>& q, const Eigen::Ref<const Vec>& x);

  RowPoints points;                   // the last call's points, m
  Mat depth;                          // cameras x p, m
  std::array<long, 3> fallbacks{};    // point-steps by cause (Fallback)

 private:
  std::shared_ptr<const Robot> rob_;
  Kinematics kin_;
  int n_;
  DepthPolicy policy_;
  double fixed_;
  Mat depth_d_;
  RowPoints kept_;                    // the last good points in the base frame (NaN rows: none yet)
  RowPoints world_, base_;            // triangulation's outputs
  Eigen::VectorXi status_;
  std::vector<std::pair<Mat3, Vec3>> poses_;
  Mat rays_;                          // (3 cameras) x p: each camera's rays, ground frame
  Eigen::Array<bool, Eigen::Dynamic, Eigen::Dynamic> seen_;   // cameras x p

  /// Point j where it cannot be triangulated (class doc).
  Vec3 fallback(int j, const Mat3& R, const Vec3& p);
};

}  // namespace wbc
