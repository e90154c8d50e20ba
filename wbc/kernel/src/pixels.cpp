// The law's points from its pixels (pixels.hpp; wbc.core.depth states the method).
#include "pixels.hpp"

#include "checks.hpp"

#include <limits>

namespace wbc {

PixelPoints::PixelPoints(std::shared_ptr<const Robot> robot, int n_points, DepthPolicy policy, double fixed,
                         const Mat& depth_d)
    : rob_(robot), kin_(robot, n_points), n_(n_points), policy_(policy), fixed_(fixed), depth_d_(depth_d) {
  const int nc = static_cast<int>(rob_->cameras.size());
  points.setZero(n_, 3);
  depth.setConstant(nc, n_, std::numeric_limits<double>::quiet_NaN());
  kept_.setConstant(n_, 3, std::numeric_limits<double>::quiet_NaN());
  rays_.setZero(3 * nc, n_);
  seen_.setConstant(nc, n_, false);
  poses_.resize(nc);
}

const RowPoints& PixelPoints::compute(const Eigen::Ref<const Vec>& q, const Eigen::Ref<const Vec>& x) {
  const int nc = static_cast<int>(rob_->cameras.size());
  if (x.size() != 2 * nc * n_)
    throw BadInput("x has " + std::to_string(x.size()) + " features, expected " + std::to_string(2 * nc * n_));
  if (policy_ == DepthPolicy::Triangulated) {
    kin_.triangulate(q, x, kMinParallax, kMinDepth, world_, base_, depth, status_);
    if ((status_.array() == 0).all()) {
      points = world_;
      kept_ = base_;
      return points;
    }
  } else {
    status_.setConstant(n_, 4);
  }
  const Mat3 R = base_rotation(q);
  const Vec3 p = q.head<3>();
  poses_ = kin_.camera_poses(q);
  for (int c = 0; c < nc; ++c) {
    const Camera& cam = rob_->cameras[c];
    for (int j = 0; j < n_; ++j) {
      const double u = x[2 * (c * n_ + j)], v = x[2 * (c * n_ + j) + 1];
      seen_(c, j) = std::isfinite(u) && std::isfinite(v);
      rays_.block<3, 1>(3 * c, j) = poses_[c].first * Vec3((u - cam.cx) / cam.fx, (v - cam.cy) / cam.fy, 1.0);
    }
  }
  for (int j = 0; j < n_; ++j) {
    if (status_[j] == 0) {
      points.row(j) = world_.row(j);
      continue;
    }
    if (policy_ != DepthPolicy::Triangulated) {   // the policy's depths along the rays that see it
      Vec3 sum = Vec3::Zero();
      int count = 0;
      for (int c = 0; c < nc; ++c) {
        if (!seen_(c, j)) continue;
        const double Z = policy_ == DepthPolicy::Desired ? depth_d_(c, j) : fixed_;
        sum += poses_[c].second + Z * rays_.block<3, 1>(3 * c, j);
        ++count;
      }
      if (count) {
        points.row(j) = (sum / count).transpose();
        status_[j] = 0;
        continue;
      }
    }
    points.row(j) = fallback(j, R, p).transpose();
    if (status_[j] >= 1 && status_[j] <= 3) ++fallbacks[status_[j] - 1];
  }
  for (int j = 0; j < n_; ++j) {
    if (status_[j] == 0) kept_.row(j) = (R.transpose() * (points.row(j).transpose() - p)).transpose();
    for (int c = 0; c < nc; ++c) depth(c, j) = depth_in(poses_[c], points.row(j).transpose());
  }
  return points;
}

Vec3 PixelPoints::fallback(int j, const Mat3& R, const Vec3& p) {
  const int nc = static_cast<int>(rob_->cameras.size());
  Vec Z(nc);
  const bool kept = kept_.row(j).allFinite();
  const Vec3 X_last = kept ? Vec3(p + R * kept_.row(j).transpose()) : Vec3::Zero();
  if (kept) {
    for (int c = 0; c < nc; ++c) Z[c] = depth_in(poses_[c], X_last);
  } else if (depth_d_.size()) {
    Z = depth_d_.col(j);
  } else {
    throw BadInput("target point " + std::to_string(j) + ": no depth from the pixels at the first step (seen by " +
                   std::to_string(seen_.col(j).count()) + " camera(s)) and none to fall back on: expected it seen "
                   "by two cameras, or the desired depths (depth_d)");
  }
  Vec3 sum = Vec3::Zero();
  int count = 0;
  for (int c = 0; c < nc; ++c) {
    if (!(seen_(c, j) && Z[c] > kMinDepth)) continue;
    sum += poses_[c].second + Z[c] * rays_.block<3, 1>(3 * c, j);
    ++count;
  }
  if (count) return sum / count;
  if (!kept)
    throw BadInput("target point " + std::to_string(j) +
                   ": seen by no camera at the first step: expected a complete first measurement");
  return X_last;
}

}  // namespace wbc
