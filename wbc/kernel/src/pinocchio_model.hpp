// The Pinocchio model behind Robot::model (robot.hpp), shared by the two units that include
// Pinocchio: robot_model.cpp builds it, kinematics.cpp computes with it.
#pragma once

#include "robot.hpp"

#include <pinocchio/multibody.hpp>

namespace wbc {

struct PinocchioModel {
  pinocchio::Model model;
  std::vector<FootSpec> feet;   // each foot: its joint and its point in that joint's frame
};

}  // namespace wbc
