// The position of the centre of mass: J_com,axes u = K (c_d - c)_axes (m/s), J_com through the
// closed chain; the axes chosen among x, y, z of the ground frame (e.g. x, y: over the feet).
#include "../task_type.hpp"

namespace wbc {
namespace {

class ComPosition : public Task {
 public:
  ComPosition(std::string name, double gain, double weight, const Params& p)
      : Task(std::move(name), gain, weight), target(p.maybe_vector("position").value_or(Vec::Zero(3))) {
    for (char a : p.text("axes")) axes.push_back(a - 'x');
  }
  std::vector<int> axes;   // 0: x, 1: y, 2: z (ground frame)
  Vec3 target;             // m, ground frame, settable
  const char* unit() const override { return "m/s"; }

  void prepare(const Robot&, int, Needs&) override {
    if (axes.empty()) throw std::invalid_argument("task '" + name + "': no axes, expected some of x, y, z");
    for (int a : axes)
      if (a < 0 || a > 2) throw std::invalid_argument("task '" + name + "': axis " + std::to_string(a) + ", expected 0 .. 2");
  }
  std::pair<int, int> counts(const Robot&, int) const override { return {static_cast<int>(axes.size()), 0}; }
  void set_target(const std::string& key, const Vec& v) override {
    if (key != "position" || v.size() != 3) Task::set_target(key, v);
    target = v;
  }

  void rows(Context& ctx, Rows& out) override {
    const Snapshot& s = *ctx.snap;
    const int k = static_cast<int>(axes.size());
    out.A.resize(k, ctx.robot->nj);
    out.b.resize(k);
    for (int i = 0; i < k; ++i) {
      out.A.row(i) = s.J_com.row(axes[i]);
      out.b[i] = gain * (target[axes[i]] - s.com[axes[i]]);
    }
  }
};

}  // namespace

WBC_TASK_TYPE(declare_com_position) {
  return TaskType("com_position", "ComPosition",
                  "The centre of mass servoed to `position` (m, ground frame) along `axes` (\"xy\": over the "
                  "support, \"xyz\", any of x, y, z): J_com,axes u = K (c_d - c)_axes, J_com through the closed "
                  "chain. `set_target` moves it between steps. One row per axis.")
      .with_gain(2.0)
      .needs_com()
      .vector("position", "the centre of mass's target (ground frame)", ParamKind::Vector3, 100.0, "m")
      .required()
      .target()
      .axes("axes", "the axes servoed, some of x, y, z once each", "xyz", "xy")
      .make<ComPosition>();
}

}  // namespace wbc
