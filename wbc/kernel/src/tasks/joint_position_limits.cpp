// lo + margin <= theta + u dt <= hi - margin (rad), the model's limits; 2 nj rows.
#include "../bind.hpp"

namespace wbc {
namespace {

class JointPositionLimits : public Task {
 public:
  JointPositionLimits(std::string name, double weight, double margin)
      : Task(std::move(name), 1.0, weight), margin(margin) {}
  double margin;   // rad
  bool is_constraint() const override { return true; }
  const char* unit() const override { return "rad/s"; }

  void rows(Context& ctx, Rows& out) override {
    const Robot& rob = *ctx.robot;
    const int nj = rob.nj;
    box_rows(nj, out);
    for (int j = 0; j < nj; ++j) {
      const double theta = ctx.q[7 + j];
      out.d[j] = ((rob.upper[j] - margin) - theta) / ctx.dt;
      out.d[nj + j] = (theta - (rob.lower[j] + margin)) / ctx.dt;
    }
  }
};

}  // namespace

WBC_BIND_TASK(bind_joint_position_limits) {
  namespace nb = nanobind;
  using namespace nb::literals;
  nb::class_<JointPositionLimits, Task>(m, "JointPositionLimits")
      .def(nb::init<std::string, double, double>(), "name"_a, "weight"_a, "margin"_a)
      .def_ro("margin", &JointPositionLimits::margin);
}

}  // namespace wbc
