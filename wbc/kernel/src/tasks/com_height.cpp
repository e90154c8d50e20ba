// The height of the centre of mass: c-dot_z = J_com,z u = K (height - c_z), J_com through the
// closed chain (the base moves as the fixed feet allow). One row, in m/s.
#include "../task_type.hpp"

namespace wbc {
namespace {

class ComHeight : public Task {
 public:
  ComHeight(std::string name, double gain, double weight, const Params& p)
      : Task(std::move(name), gain, weight), height(p.number("height")) {}
  double height;   // m, the centre of mass's target z in the ground frame
  const char* unit() const override { return "m/s"; }
  std::pair<int, int> counts(const Robot&, int) const override { return {1, 0}; }
  void set_target(const std::string& key, const Vec& v) override { height = scalar_target(key, v, "height"); }

  void rows(Context& ctx, Rows& out) override {
    const Snapshot& s = *ctx.snap;
    out.A = s.J_com.row(2);
    out.b.resize(1);
    out.b[0] = gain * (height - s.com.z());
  }
};

}  // namespace

WBC_TASK_TYPE(declare_com_height) {
  return TaskType("com_height", "ComHeight",
                  "The height of the centre of mass: c-dot_z = J_com,z u = K (height - c_z), with J_com through the "
                  "closed chain (the base moves as the fixed feet allow). gain = K (1/s), height in m (ground "
                  "frame). One row.")
      .with_gain(2.0)
      .needs_com()
      .number("height", "the centre of mass's target height (ground frame)", std::nullopt, 0.0, 10.0, "m")
      .required()
      .target()
      .make<ComHeight>();
}

}  // namespace wbc
