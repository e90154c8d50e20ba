// The height of the base: p-dot_z = (J_rp^+ J_rtheta)_z u = K (height - p_z), through the closed
// chain (the base moves as the fixed feet allow: (p-dot, omega) = J_rp^+ r-dot, ground frame).
// One row, in m/s.
#include "../task_type.hpp"

namespace wbc {
namespace {

class BaseHeight : public Task {
 public:
  BaseHeight(std::string name, double gain, double weight, const Params& p)
      : Task(std::move(name), gain, weight), height(p.number("height")) {}
  double height;   // m, the base's target z in the ground frame, settable
  const char* unit() const override { return "m/s"; }
  std::pair<int, int> counts(const Robot&, int) const override { return {1, 0}; }
  void set_target(const std::string& key, const Vec& v) override { height = scalar_target(key, v, "height"); }

  void rows(Context& ctx, Rows& out) override {
    const Snapshot& s = *ctx.snap;
    out.A.noalias() = s.J_rp_pinv.row(2) * s.J_rtheta;
    out.b.resize(1);
    out.b[0] = gain * (height - s.p.z());
  }
};

}  // namespace

WBC_TASK_TYPE(declare_base_height) {
  return TaskType("base_height", "BaseHeight",
                  "The height of the base: p-dot_z = K (height - p_z) through the closed chain (the base moves as "
                  "the fixed feet allow, (p-dot, omega) = J_rp^+ J_rtheta u). gain = K (1/s), height in m "
                  "(ground frame). One row; `set_target` moves it between steps.")
      .with_gain(2.0)
      .number("height", "the base's target height (ground frame)", std::nullopt, 0.0, 10.0, "m")
      .required()
      .target()
      .needs_floating_base()
      .make<BaseHeight>();
}

}  // namespace wbc
