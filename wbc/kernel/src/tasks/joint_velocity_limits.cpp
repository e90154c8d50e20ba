// |u_j| <= bound_j (rad/s) for every joint; 2 nj rows.
#include "../task_type.hpp"

namespace wbc {
namespace {

class JointVelocityLimits : public Task {
 public:
  JointVelocityLimits(std::string name, double, double weight, const Params& p)
      : Task(std::move(name), 1.0, weight), limit(p.maybe_number("limit")), scale(p.number("scale")) {}
  std::optional<double> limit;   // rad/s for every joint; none: scale x the model's limits
  double scale;
  Vec bound;                     // rad/s, one per joint (prepare)
  const char* unit() const override { return "rad/s"; }

  void prepare(const Robot& robot, int, Needs&) override {
    bound = limit ? Vec::Constant(robot.nj, *limit) : Vec(scale * robot.velocity);
  }
  std::pair<int, int> counts(const Robot& robot, int) const override { return {0, 2 * robot.nj}; }
  std::string row_name(int i, const Robot& robot, int) const override { return joint_bound_name(name, i, robot); }

  void rows(Context& ctx, Rows& out) override {
    box_rows(ctx.robot->nj, out);
    out.d << bound, bound;
  }
};

}  // namespace

WBC_TASK_TYPE(declare_joint_velocity_limits) {
  return TaskType("joint_velocity_limits", "JointVelocityLimits",
                  "|u_j| <= limit (rad/s) for every joint; limit = None takes scale x the model's limits.")
      .is_constraint()
      .number("limit", "every joint's bound (default: scale x the model's limits)", std::nullopt, 0.0, 1e4, "rad/s")
      .number("scale", "the share of the model's velocity limits", 1.0, 0.0, 1e3)
      .make<JointVelocityLimits>();
}

}  // namespace wbc
