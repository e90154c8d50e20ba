// The robot as the kernel's tasks and solvers see it. No Pinocchio type appears here: the
// Pinocchio model lives behind `Robot::model` and only kinematics.cpp includes Pinocchio, so
// the other translation units compile without its headers.
#pragma once

#include "linalg.hpp"

#include <cmath>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace wbc {

/// A camera fixed on joint `joint`'s frame (1: the floating base; a later joint: a link, such as
/// an arm's wrist), rotation: camera axes as columns in that frame, position in m, with pinhole
/// intrinsics in px.
struct Camera {
  Mat3 R;
  Vec3 p;
  double fx, fy, cx, cy, width, height;
  std::string name;
  int joint = 1;
  /// Whether it rides on a link (it moves with the joints, not only with the base).
  bool on_link() const { return joint != 1; }
};

struct PinocchioModel;   // kinematics.cpp: the model and the feet's frame ids
class CollisionWorld;    // collision.hpp: the shapes whose distances are watched

/// The joint types the kernel builds a model of (wbc.core.kinematics maps Pinocchio's joint models
/// on them): the free flyer (a floating base's root), revolute, continuous (revolute without
/// limits: nq = 2, q = (cos, sin)) and prismatic joints.
enum class JointType {
  FreeFlyer, RX, RY, RZ, RevoluteUnaligned, RUBX, RUBY, RUBZ, RevoluteUnboundedUnaligned, PX, PY, PZ,
  PrismaticUnaligned
};

/// One joint of the model, in Pinocchio's order: its parent joint (0: the universe), type, axis
/// (RevoluteUnaligned), placement in the parent (R, t, m) and the inertia of the body it carries
/// (mass kg, centre of mass `lever` in the joint frame m, rotational inertia about it kg m^2).
struct JointSpec {
  int parent = 0;
  JointType type = JointType::RZ;
  Vec3 axis = Vec3::Zero();
  Mat3 R = Mat3::Identity();
  Vec3 t = Vec3::Zero();
  double mass = 0.0;
  Vec3 lever = Vec3::Zero();
  Mat3 inertia = Mat3::Zero();
};

/// A foot: the point t (m) fixed in joint `joint`'s frame.
struct FootSpec {
  int joint = 0;
  Vec3 t = Vec3::Zero();
};

/// The robot: a free-flyer root (joint 1: a floating base) or a base fixed in the ground frame,
/// and one-DOF joints, each a column of u (its velocity); its feet (in foot order), the joint
/// columns of each leg, its cameras and joint limits. A floating base stands on its feet (at
/// least three: the closed chain); a fixed base needs none, and its cameras are fixed in the world.
struct Robot {
  std::shared_ptr<const PinocchioModel> model;
  int nq = 0, nj = 0;
  bool floating = true;               // joint 1 is a free flyer
  std::vector<int> column_q;          // per column: its joint's first entry in q
  std::vector<char> continuous;       // per column: a continuous joint (q = (cos, sin), no limits)
  std::vector<std::vector<int>> legs;
  std::vector<Camera> cameras;
  Vec lower, upper;   // joint position limits, rad
  Vec velocity;       // joint velocity limits, rad/s
  Vec neutral;        // the neutral posture's joint angles, rad
  std::vector<std::string> joint_names;   // in column order
  double mass = 0.0;  // total, kg
  std::vector<std::pair<int, int>> pairs;   // (i, j), i < j, in combinations() order
  std::shared_ptr<const CollisionWorld> collision;   // none: no collision geometry (with_collision)
  int n_feet() const { return static_cast<int>(legs.size()); }
  bool shared_legs = false;   // two feet share a joint (the contact points of one flat foot)
  /// Whether a camera rides on a link (its features move with joints as well as with the base).
  bool link_cameras() const {
    for (const Camera& c : cameras)
      if (c.on_link()) return true;
    return false;
  }
  /// Where the joints' coordinates start in q (after the free flyer's 7, or 0).
  int joints_q() const { return floating ? 7 : 0; }
  /// Column j's position at q: its angle (rad; a continuous joint's atan2(sin, cos)) or length (m).
  double position(const double* q, int j) const {
    const double* c = q + column_q[j];
    return continuous[j] ? std::atan2(c[1], c[0]) : c[0];
  }
};

/// The robot's joints by column: their names, position limits (rad), velocity limits (rad/s)
/// and neutral posture (rad).
struct JointColumns {
  std::vector<std::string> names;
  Vec lower, upper, velocity, neutral;
};

/// The kernel's robot from its joints (Pinocchio order, joint 1 the free flyer), feet, legs
/// (joint columns per foot), cameras and joint columns.
std::shared_ptr<const Robot> make_robot(const std::vector<JointSpec>& joints, const std::vector<FootSpec>& feet,
                                        const std::vector<std::vector<int>>& legs,
                                        const std::vector<Camera>& cameras, const JointColumns& columns);

struct ShapeSpec;

/// A copy of `robot` with collision geometry: its shapes (each on a joint of the model, 0 the
/// ground frame) and the pairs of them whose distances are watched (collision.hpp).
std::shared_ptr<const Robot> with_collision(const Robot& robot, std::vector<ShapeSpec> shapes,
                                            std::vector<std::pair<int, int>> pairs);

/// The camera's orientation and optical centre in the ground frame, for its joint's frame at (R, p).
inline std::pair<Mat3, Vec3> camera_pose(const Camera& cam, const Mat3& R, const Vec3& p) {
  return {R * cam.R, p + R * cam.p};
}

/// The depth (m) of the ground-frame point X in the camera at `pose`: its optical-axis coordinate.
inline double depth_in(const std::pair<Mat3, Vec3>& pose, const Vec3& X) { return pose.first.col(2).dot(X - pose.second); }

/// The base's rotation from q = [p, quaternion (x, y, z, w), ...] (Pinocchio's XYZQUAT).
template <typename V>
Mat3 base_rotation(const V& q) {
  return Eigen::Quaterniond(q[6], q[3], q[4], q[5]).normalized().toRotationMatrix();
}

/// Raised for a target point behind a camera (the Python side turns it into CameraError).
struct CameraDepthError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

}  // namespace wbc
