// The position of the centre of mass: J_com,axes u = K (c_d - c)_axes (m/s), J_com through the
// closed chain; the axes chosen among x, y, z of the ground frame (e.g. x, y: over the feet).
#include "../bind.hpp"

namespace wbc {
namespace {

class ComPosition : public Task {
 public:
  ComPosition(std::string name, double gain, double weight, std::vector<int> axes, const Vec3& target)
      : Task(std::move(name), gain, weight), axes(std::move(axes)), target(target) {}
  std::vector<int> axes;   // 0: x, 1: y, 2: z (ground frame)
  Vec3 target;             // m, ground frame, settable
  const char* unit() const override { return "m/s"; }

  void prepare(const Robot& robot, int, Needs& needs) override {
    need_com(robot, needs);
    if (axes.empty()) throw std::invalid_argument("task '" + name + "': no axes, expected some of x, y, z");
    for (int a : axes)
      if (a < 0 || a > 2) throw std::invalid_argument("task '" + name + "': axis " + std::to_string(a) + ", expected 0 .. 2");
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

WBC_BIND_TASK(bind_com_position) {
  namespace nb = nanobind;
  using namespace nb::literals;
  nb::class_<ComPosition, Task>(m, "ComPosition")
      .def(nb::init<std::string, double, double, std::vector<int>, const Vec3&>(), "name"_a, "gain"_a, "weight"_a,
           "axes"_a, "target"_a)
      .def_rw("target", &ComPosition::target);
}

}  // namespace wbc
