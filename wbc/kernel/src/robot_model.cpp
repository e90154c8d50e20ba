// The kernel's robot from wbc.core.kinematics's joint list: its Pinocchio model (joints, bodies'
// inertias, feet frames) and the rest of Robot (legs, cameras, limits). In a unit of its own,
// apart from kinematics.cpp's algorithms, so that no unit compiles all of Pinocchio's templates.
#include "collision.hpp"
#include "pinocchio_model.hpp"

#include <string>

namespace wbc {

namespace {

pinocchio::JointIndex add_joint(pinocchio::Model& model, const JointSpec& j, const std::string& name) {
  const pinocchio::SE3 placement(j.R, j.t);
  switch (j.type) {
    case JointType::FreeFlyer: return model.addJoint(j.parent, pinocchio::JointModelFreeFlyer(), placement, name);
    case JointType::RX: return model.addJoint(j.parent, pinocchio::JointModelRX(), placement, name);
    case JointType::RY: return model.addJoint(j.parent, pinocchio::JointModelRY(), placement, name);
    case JointType::RZ: return model.addJoint(j.parent, pinocchio::JointModelRZ(), placement, name);
    case JointType::RevoluteUnaligned:
      return model.addJoint(j.parent, pinocchio::JointModelRevoluteUnaligned(j.axis), placement, name);
    case JointType::RUBX: return model.addJoint(j.parent, pinocchio::JointModelRUBX(), placement, name);
    case JointType::RUBY: return model.addJoint(j.parent, pinocchio::JointModelRUBY(), placement, name);
    case JointType::RUBZ: return model.addJoint(j.parent, pinocchio::JointModelRUBZ(), placement, name);
    case JointType::RevoluteUnboundedUnaligned:
      return model.addJoint(j.parent, pinocchio::JointModelRevoluteUnboundedUnaligned(j.axis), placement, name);
    case JointType::PX: return model.addJoint(j.parent, pinocchio::JointModelPX(), placement, name);
    case JointType::PY: return model.addJoint(j.parent, pinocchio::JointModelPY(), placement, name);
    case JointType::PZ: return model.addJoint(j.parent, pinocchio::JointModelPZ(), placement, name);
    case JointType::PrismaticUnaligned:
      return model.addJoint(j.parent, pinocchio::JointModelPrismaticUnaligned(j.axis), placement, name);
  }
  throw std::invalid_argument("unknown joint type");
}

void check_size(Eigen::Index got, Eigen::Index want, const char* what) {
  if (got != want)
    throw std::invalid_argument(std::string(what) + " has " + std::to_string(got) + " values, expected " +
                                std::to_string(want));
}

}  // namespace


std::shared_ptr<const Robot> make_robot(const std::vector<JointSpec>& joints, const std::vector<FootSpec>& feet,
                                        const std::vector<std::vector<int>>& legs,
                                        const std::vector<Camera>& cameras, const JointColumns& columns) {
  if (joints.empty()) throw std::invalid_argument("a robot needs at least one joint");
  const bool floating = joints[0].type == JointType::FreeFlyer;
  if (floating && feet.size() < 3)
    throw std::invalid_argument("a floating base stands on its feet: expected at least 3, got " +
                                std::to_string(feet.size()) + " (or a fixed base)");
  if (!floating && !(cameras.empty() && feet.empty()))
    throw std::invalid_argument("feet and cameras are a floating base's (a fixed base stands on none, and its "
                                "cameras would never move)");
  if (feet.size() != legs.size())
    throw std::invalid_argument("feet and legs differ in number: " + std::to_string(feet.size()) + " and " +
                                std::to_string(legs.size()));
  auto pm = std::make_shared<PinocchioModel>();
  pinocchio::Model& model = pm->model;
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const JointSpec& j = joints[i];
    if (j.parent < 0 || j.parent > static_cast<int>(i))
      throw std::invalid_argument("joint " + std::to_string(i + 1) + ": parent " + std::to_string(j.parent) +
                                  ", expected an earlier joint (0 .. " + std::to_string(i) + ")");
    if (i > 0 && j.type == JointType::FreeFlyer)
      throw std::invalid_argument("joint " + std::to_string(i + 1) + ": only joint 1 may be a free flyer");
    const auto id = add_joint(model, j, "joint" + std::to_string(i + 1));
    model.appendBodyToJoint(id, pinocchio::Inertia(j.mass, j.lever, j.inertia), pinocchio::SE3::Identity());
  }
  for (std::size_t k = 0; k < feet.size(); ++k) {
    const FootSpec& f = feet[k];
    if (f.joint < 1 || f.joint > static_cast<int>(joints.size()))
      throw std::invalid_argument("foot " + std::to_string(k) + ": joint " + std::to_string(f.joint) +
                                  ", expected 1 .. " + std::to_string(joints.size()));
    pm->feet.push_back(f);
  }
  auto rob = std::make_shared<Robot>();
  rob->nq = model.nq;
  rob->floating = floating;
  rob->nj = model.nv - (floating ? 6 : 0);
  for (int i = floating ? 2 : 1; i < model.njoints; ++i) {   // one column per one-DOF joint
    const auto& jm = model.joints[i];
    if (jm.nv() != 1)
      throw std::invalid_argument("joint " + std::to_string(i) + ": " + std::to_string(jm.nv()) +
                                  " velocities, expected one-DOF joints after the base");
    rob->column_q.push_back(jm.idx_q());
    rob->continuous.push_back(jm.nq() == 2);
  }
  rob->legs = legs;
  std::vector<char> used(rob->nj, 0);
  for (const auto& cols : legs)
    for (int c : cols) {
      if (c < 0 || c >= rob->nj)
        throw std::invalid_argument("leg joint column " + std::to_string(c) + ": expected 0 .. " +
                                    std::to_string(rob->nj - 1));
      rob->shared_legs = rob->shared_legs || used[c];
      used[c] = 1;
    }
  for (const Camera& c : cameras)
    if (c.joint < 1 || c.joint >= model.njoints)
      throw std::invalid_argument("camera '" + c.name + "': joint " + std::to_string(c.joint) + ", expected 1 .. " +
                                  std::to_string(model.njoints - 1));
  rob->cameras = cameras;
  check_size(columns.lower.size(), rob->nj, "joint_lower");
  check_size(columns.upper.size(), rob->nj, "joint_upper");
  check_size(columns.velocity.size(), rob->nj, "velocity_limit");
  check_size(columns.neutral.size(), rob->nj, "neutral");
  check_size(static_cast<Eigen::Index>(columns.names.size()), rob->nj, "joint_names");
  rob->lower = columns.lower;
  rob->upper = columns.upper;
  rob->velocity = columns.velocity;
  rob->neutral = columns.neutral;
  rob->joint_names = columns.names;
  for (int i = 1; i < model.njoints; ++i) rob->mass += model.inertias[i].mass();
  const int n = static_cast<int>(feet.size());
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) rob->pairs.emplace_back(i, j);
  rob->model = std::move(pm);
  return rob;
}

std::shared_ptr<const Robot> with_collision(const Robot& robot, std::vector<ShapeSpec> shapes,
                                            std::vector<std::pair<int, int>> pairs) {
  const int njoints = robot.model->model.njoints;
  for (const ShapeSpec& s : shapes)
    if (s.joint < 0 || s.joint >= njoints)
      throw std::invalid_argument("collision shape '" + s.name + "': joint " + std::to_string(s.joint) +
                                  ", expected 0 .. " + std::to_string(njoints - 1));
  auto out = std::make_shared<Robot>(robot);
  out->collision = std::make_shared<const CollisionWorld>(std::move(shapes), std::move(pairs));
  return out;
}

}  // namespace wbc
