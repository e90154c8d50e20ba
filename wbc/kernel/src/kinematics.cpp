// The snapshot at (q, target points) through Pinocchio's C++ API. With robot_model.cpp the only
// units that include Pinocchio: its algorithms for double are linked from libpinocchio_default.so
// (PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION).
#include "kinematics.hpp"
#include "collision.hpp"
#include "pinocchio_model.hpp"

#include <pinocchio/algorithm/center-of-mass.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace wbc {

namespace {

/// The pinhole image (px) of a point P in the camera frame (m, Z > 0).
Eigen::Vector2d pixel(const Camera& cam, const Vec3& P) {
  return {cam.fx * P.x() / P.z() + cam.cx, cam.fy * P.y() / P.z() + cam.cy};
}

}  // namespace

struct Kinematics::Pinocchio {
  explicit Pinocchio(const pinocchio::Model& model) : data(model), Jf(6, model.nv), q0(pinocchio::neutral(model)) {}
  pinocchio::Data data;
  // one frame's Jacobian (6 x nv), of the type Pinocchio's compiled algorithms take (any other
  // type would instantiate their templates here)
  pinocchio::Data::Matrix6x Jf;
  Vec q0;   // the neutral configuration (feet_in_base)
  pinocchio::Data fk{data};   // the forward kinematics of the const queries (cameras on links)
  std::vector<std::pair<Mat3, Vec3>> poses;   // their cameras' poses
};

Kinematics::Kinematics(std::shared_ptr<const Robot> robot, int n_points, Needs needs)
    : rob_(std::move(robot)), pin_(std::make_unique<Pinocchio>(rob_->model->model)), n_points_(n_points),
      needs_(std::move(needs)) {
  const int n = rob_->n_feet(), nj = rob_->nj, m = 2 * n_points * static_cast<int>(rob_->cameras.size());
  Snapshot& s = snap_;
  s.r.resize(n, 3);
  s.J_rtheta.resize(3 * n, nj);
  s.l.resize(rob_->pairs.size());
  s.J_lr.setZero(rob_->pairs.size(), 3 * n);
  s.J_rp.resize(3 * n, 6);
  s.J_rp_pinv.resize(6, 3 * n);
  s.x.resize(m);
  s.depth.resize(m / 2);
  s.J_xp.resize(m, 6);
  s.J_xr.resize(m, 3 * n);
  if (rob_->link_cameras()) s.J_xq.setZero(m, nj);
  s.J_x_.resize(m, nj);
  s.J_l_.resize(rob_->pairs.size(), nj);
  s.J_com.setZero(3, nj);
  s.frames.resize(needs_.frames.size());
  for (auto& f : s.frames) f.J.setZero(6, nj);
  const int nq = rob_->model->model.nq;
  for (const FrameRef& f : needs_.frames)
    if (f.joint < 1 || f.joint >= rob_->model->model.njoints)
      throw std::invalid_argument("frame on joint " + std::to_string(f.joint) + ": expected 1 .. " +
                                  std::to_string(rob_->model->model.njoints - 1) + " (nq = " + std::to_string(nq) + ")");
}

Kinematics::~Kinematics() = default;

void Kinematics::through_chain(const Eigen::Ref<const Mat>& J, Mat& out) {
  if (!rob_->floating) {   // a fixed base: the joints' own columns
    out = J;
    return;
  }
  const Snapshot& s = snap_;
  const Mat3 Rt = s.R.transpose();
  // J_base [R^T 0; 0 R^T]: the free flyer's velocity is in the base frame
  Eigen::Matrix<double, Eigen::Dynamic, 6> JB(J.rows(), 6);
  JB.leftCols<3>().noalias() = J.leftCols(3) * Rt;
  JB.rightCols<3>().noalias() = J.middleCols(3, 3) * Rt;
  base_map_.noalias() = JB * s.J_rp_pinv;
  out = J.rightCols(rob_->nj);
  out.noalias() += base_map_ * s.J_rtheta;
}

Snapshot& Kinematics::compute(const Eigen::Ref<const Vec>& q, const Eigen::Ref<const RowPoints>& points) {
  const pinocchio::Model& model = rob_->model->model;
  const auto& feet = rob_->model->feet;
  pinocchio::Data& data = pin_->data;
  auto& Jf = pin_->Jf;
  Snapshot& s = snap_;
  s.invalidate();
  pinocchio::computeJointJacobians(model, data, q);
  if (rob_->floating) {
    s.R = data.oMi[1].rotation();
    s.p = data.oMi[1].translation();
  } else {   // the base is the ground frame
    s.R.setIdentity();
    s.p.setZero();
  }
  const Mat3 Rt = s.R.transpose();
  const int n = rob_->n_feet(), nj = rob_->nj;
  for (int k = 0; k < n; ++k) {
    const Vec3 f = point_jacobian(feet[k].joint, feet[k].t);
    s.r.row(k) = (Rt * (f - s.p)).transpose();
    s.J_rtheta.middleRows(3 * k, 3).noalias() = Rt * Jf.topRows(3).rightCols(nj);
  }
  distances(s.r, s.l, s.J_lr);
  for (int k = 0; k < n; ++k) {
    s.J_rp.block(3 * k, 0, 3, 3) = -Rt;
    s.J_rp.block(3 * k, 3, 3, 3).noalias() = Rt * skew(s.R * s.r.row(k).transpose());
  }
  // J_rp has full column rank (n >= 3 feet, not on one line): (J_rp^T J_rp)^-1 J_rp^T; without
  // feet (a fixed base) it is empty, and so are the features' rates through the feet
  if (n > 0) {
    const Mat6 G = s.J_rp.transpose() * s.J_rp;
    s.J_rp_pinv.noalias() = G.partialPivLu().solve(s.J_rp.transpose());
  }

  const int p = n_points_;
  for (std::size_t c = 0; c < rob_->cameras.size(); ++c) {
    const Camera& cam = rob_->cameras[c];
    const pinocchio::SE3& oMj = data.oMi[cam.joint];
    const auto [Rc, pc] = camera_pose(cam, oMj.rotation(), oMj.translation());
    const Mat3 Rct = Rc.transpose();
    Mat6 T = Mat6::Zero();   // camera twist (camera frame) from the base twist (ground frame)
    T.topLeftCorner<3, 3>() = Rct;
    T.topRightCorner<3, 3>() = -Rct * skew(pc - s.p);
    T.bottomRightCorner<3, 3>() = Rct;
    if (cam.on_link()) {   // its twist (camera frame) per joint rate, the base still: cam_q (6 x nj)
      point_jacobian(cam.joint, cam.p);
      cam_q_.resize(6, nj);
      cam_q_.topRows<3>().noalias() = Rct * Jf.topRows<3>().rightCols(nj);
      cam_q_.bottomRows<3>().noalias() = Rct * Jf.bottomRows<3>().rightCols(nj);
    }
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
      s.x.segment<2>(row) = pixel(cam, P);
      s.depth[row / 2] = P.z();
      Eigen::Matrix<double, 2, 6> L;
      L << -iz, 0.0, xn * iz, xn * yn, -(1.0 + xn * xn), yn,
           0.0, -iz, yn * iz, 1.0 + yn * yn, -xn * yn, -xn;
      L.row(0) *= cam.fx;
      L.row(1) *= cam.fy;
      s.J_xp.middleRows<2>(row).noalias() = L * T;
      if (cam.on_link()) s.J_xq.middleRows<2>(row).noalias() = L * cam_q_;
    }
  }
  s.J_xr.noalias() = s.J_xp * s.J_rp_pinv;

  for (std::size_t k = 0; k < needs_.frames.size(); ++k) {
    const FrameRef& f = needs_.frames[k];
    FrameState& out = s.frames[k];
    out.R = data.oMi[f.joint].rotation() * f.R;
    out.p = point_jacobian(f.joint, f.t);
    through_chain(Jf, out.J);
  }
  if (needs_.com) {
    // the overload with q (its own forward pass, same values): the one Pinocchio's library has
    // compiled (the one without would instantiate its templates here: +0.5 GB of compile)
    const auto& Jc = pinocchio::jacobianCenterOfMass(model, data, q, false);
    s.com = data.com[0];
    through_chain(Jc, s.J_com);
  }
  return s;
}

const std::vector<std::pair<Mat3, Vec3>>& Kinematics::camera_poses(const Eigen::Ref<const Vec>& q) const {
  auto& out = pin_->poses;
  out.resize(rob_->cameras.size());
  if (!rob_->link_cameras()) {   // every camera on the base: its pose is q's first seven
    const Mat3 R = base_rotation(q);
    const Vec3 p = q.head<3>();
    for (std::size_t c = 0; c < out.size(); ++c) out[c] = camera_pose(rob_->cameras[c], R, p);
    return out;
  }
  pinocchio::forwardKinematics(rob_->model->model, pin_->fk, q);
  for (std::size_t c = 0; c < out.size(); ++c) {
    const pinocchio::SE3& oMj = pin_->fk.oMi[rob_->cameras[c].joint];
    out[c] = camera_pose(rob_->cameras[c], oMj.rotation(), oMj.translation());
  }
  return out;
}

void Kinematics::project(const Eigen::Ref<const Vec>& q, const Eigen::Ref<const RowPoints>& points, Vec& x) const {
  const auto& poses = camera_poses(q);
  const int n = static_cast<int>(points.rows());
  x.resize(2 * n * static_cast<int>(rob_->cameras.size()));
  for (std::size_t c = 0; c < rob_->cameras.size(); ++c) {
    const auto& [Rc, pc] = poses[c];
    for (int i = 0; i < n; ++i) {
      const Vec3 P = Rc.transpose() * (points.row(i).transpose() - pc);
      const int row = 2 * (static_cast<int>(c) * n + i);
      if (P.z() > 0.0) x.segment<2>(row) = pixel(rob_->cameras[c], P);
      else x.segment<2>(row).setConstant(std::numeric_limits<double>::quiet_NaN());
    }
  }
}

void Kinematics::depths(const Eigen::Ref<const Vec>& q, const Eigen::Ref<const RowPoints>& points, Mat& out) const {
  const auto& poses = camera_poses(q);
  out.resize(static_cast<Eigen::Index>(rob_->cameras.size()), points.rows());
  for (std::size_t c = 0; c < rob_->cameras.size(); ++c)
    for (Eigen::Index i = 0; i < points.rows(); ++i) out(c, i) = depth_in(poses[c], points.row(i).transpose());
}

void Kinematics::triangulate(const Eigen::Ref<const Vec>& q, const Eigen::Ref<const Vec>& x, double min_parallax,
                             double min_depth, RowPoints& world, RowPoints& base, Mat& depth,
                             Eigen::VectorXi& status) const {
  const Mat3 R = base_rotation(q);
  const Vec3 p = q.head<3>();
  const int nc = static_cast<int>(rob_->cameras.size());
  const int n = static_cast<int>(x.size()) / (2 * nc);
  world.resize(n, 3);
  base.resize(n, 3);
  depth.resize(nc, n);
  status.resize(n);
  const auto& poses = camera_poses(q);
  const double cos_min = std::cos(min_parallax);
  std::vector<Vec3> rays(nc);
  std::vector<int> seen;
  for (int i = 0; i < n; ++i) {
    seen.clear();
    for (int c = 0; c < nc; ++c) {
      const auto& cam = rob_->cameras[c];
      const Eigen::Vector2d f = x.segment<2>(2 * (c * n + i));
      if (!f.allFinite()) continue;
      rays[c] = (poses[c].first * Vec3((f.x() - cam.cx) / cam.fx, (f.y() - cam.cy) / cam.fy, 1.0)).normalized();
      seen.push_back(c);
    }
    if (seen.size() < 2) {
      status[i] = seen.empty() ? 4 : 1;
      continue;
    }
    double cos_widest = 1.0;
    Mat3 A = Mat3::Zero();
    Vec3 b = Vec3::Zero();
    for (std::size_t a = 0; a < seen.size(); ++a) {
      const Vec3& d = rays[seen[a]];
      for (std::size_t k = a + 1; k < seen.size(); ++k) cos_widest = std::min(cos_widest, d.dot(rays[seen[k]]));
      const Mat3 P = Mat3::Identity() - d * d.transpose();
      A += P;
      b += P * poses[seen[a]].second;
    }
    if (cos_widest > cos_min) {
      status[i] = 2;
      continue;
    }
    const Vec3 X = A.ldlt().solve(b);
    status[i] = 0;
    for (int c = 0; c < nc; ++c) {
      depth(c, i) = depth_in(poses[c], X);
      if (depth(c, i) < min_depth && std::find(seen.begin(), seen.end(), c) != seen.end()) status[i] = 3;
    }
    world.row(i) = X.transpose();
    base.row(i) = (R.transpose() * (X - p)).transpose();
  }
}

Vec3 Kinematics::point_jacobian(int joint, const Vec3& t) {
  const pinocchio::SE3& oMj = pin_->data.oMi[joint];
  const Vec3 p = oMj.act(t);
  auto& J = pin_->Jf;
  J.setZero();
  pinocchio::getJointJacobian(rob_->model->model, pin_->data, joint, pinocchio::LOCAL_WORLD_ALIGNED, J);
  // the joint origin's Jacobian shifted to the point: v_p = v_j + w x (p - p_j)
  J.topRows<3>() -= skew(p - oMj.translation()) * J.bottomRows<3>();
  return p;
}

void Kinematics::distances(const Mat& r, Vec& l, Mat& J) const {
  for (std::size_t k = 0; k < rob_->pairs.size(); ++k) {
    const auto [i, j] = rob_->pairs[k];
    const Eigen::RowVector3d d = r.row(i) - r.row(j);
    l[k] = d.norm();
    J.block<1, 3>(k, 3 * i) = d / l[k];
    J.block<1, 3>(k, 3 * j) = -d / l[k];
  }
}

void Kinematics::collision_distances(const Eigen::Ref<const Vec>& q, double within, Vec& out) {
  if (!rob_->collision) {
    out.resize(0);
    return;
  }
  const CollisionWorld& world = *rob_->collision;
  const pinocchio::Model& model = rob_->model->model;
  pinocchio::forwardKinematics(model, pin_->data, q);
  std::vector<Mat3> R(model.njoints);
  std::vector<Vec3> p(model.njoints);
  for (int j = 0; j < model.njoints; ++j) R[j] = pin_->data.oMi[j].rotation(), p[j] = pin_->data.oMi[j].translation();
  std::vector<int> all(world.pairs().size());
  for (std::size_t k = 0; k < all.size(); ++k) all[k] = static_cast<int>(k);
  std::vector<PairDistance> found;
  world.distances(all, R, p, within, found);
  out.setConstant(static_cast<Eigen::Index>(all.size()), std::numeric_limits<double>::quiet_NaN());
  for (const PairDistance& f : found) out[f.pair] = f.distance;
}

void Kinematics::feet_in_base(const Eigen::Ref<const Vec>& joints, Mat& r) {
  const pinocchio::Model& model = rob_->model->model;
  pinocchio::Data& data = pin_->data;
  pin_->q0.tail(rob_->nq - rob_->joints_q()) = joints;   // the base at the origin
  pinocchio::forwardKinematics(model, data, pin_->q0);
  const auto& feet = rob_->model->feet;
  for (int k = 0; k < rob_->n_feet(); ++k) r.row(k) = data.oMi[feet[k].joint].act(feet[k].t).transpose();
}

}  // namespace wbc
