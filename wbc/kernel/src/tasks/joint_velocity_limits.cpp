// |u_j| <= bound_j (rad/s) for every joint; 2 nj rows.
#include "../bind.hpp"

namespace wbc {
namespace {

class JointVelocityLimits : public Task {
 public:
  JointVelocityLimits(std::string name, double weight, Vec bound)
      : Task(std::move(name), 1.0, weight), bound(std::move(bound)) {}
  Vec bound;   // rad/s, one per joint
  bool is_constraint() const override { return true; }
  const char* unit() const override { return "rad/s"; }

  void prepare(const Robot& robot, int, Needs&) override {
    if (bound.size() != robot.nj)
      throw std::invalid_argument("task '" + name + "': bound has " + std::to_string(bound.size()) +
                                  " values, expected one per joint (" + std::to_string(robot.nj) + ")");
  }

  void rows(Context& ctx, Rows& out) override {
    box_rows(ctx.robot->nj, out);
    out.d << bound, bound;
  }
};

}  // namespace

WBC_BIND_TASK(bind_joint_velocity_limits) {
  namespace nb = nanobind;
  using namespace nb::literals;
  nb::class_<JointVelocityLimits, Task>(m, "JointVelocityLimits")
      .def(nb::init<std::string, double, Vec>(), "name"_a, "weight"_a, "bound"_a)
      .def_ro("bound", &JointVelocityLimits::bound);
}

}  // namespace wbc
