// lo + margin <= theta + u dt <= hi - margin (rad), the model's limits; 2 nj rows.
#include "../task_type.hpp"

namespace wbc {
namespace {

class JointPositionLimits : public Task {
 public:
  JointPositionLimits(std::string name, double, double weight, const Params& p)
      : Task(std::move(name), 1.0, weight), margin(p.number("margin")) {}
  double margin;   // rad
  const char* unit() const override { return "rad/s"; }
  std::pair<int, int> counts(const Robot& robot, int) const override { return {0, 2 * robot.nj}; }
  std::string row_name(int i, const Robot& robot, int) const override { return joint_bound_name(name, i, robot); }

  void rows(Context& ctx, Rows& out) override {
    const Robot& rob = *ctx.robot;
    const int nj = rob.nj;
    box_rows(nj, out);
    for (int j = 0; j < nj; ++j) {   // a continuous joint's bounds are infinite: no bound
      const double theta = rob.position(ctx.q, j);
      out.d[j] = ((rob.upper[j] - margin) - theta) / ctx.dt;
      out.d[nj + j] = (theta - (rob.lower[j] + margin)) / ctx.dt;
    }
  }
};

}  // namespace

WBC_TASK_TYPE(declare_joint_position_limits) {
  return TaskType("joint_position_limits", "JointPositionLimits",
                  "lo + margin <= theta + u dt <= hi - margin (rad), the model's limits; 2 nj rows.")
      .is_constraint()
      .number("margin", "the distance kept from each limit", 0.0, 0.0, 3.141592653589793, "rad", false)
      .make<JointPositionLimits>();
}

}  // namespace wbc
