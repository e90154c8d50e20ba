// The height of the centre of mass: c-dot_z = J_com,z u = K (height - c_z), J_com through the
// closed chain (the base moves as the fixed feet allow). One row, in m/s.
#include "../bind.hpp"

namespace wbc {
namespace {

class ComHeight : public Task {
 public:
  ComHeight(std::string name, double gain, double weight, double height)
      : Task(std::move(name), gain, weight), height(height) {}
  double height;   // m, the centre of mass's target z in the ground frame
  const char* unit() const override { return "m/s"; }
  void prepare(const Robot& robot, int, Needs& needs) override { need_com(robot, needs); }

  void rows(Context& ctx, Rows& out) override {
    const Snapshot& s = *ctx.snap;
    out.A = s.J_com.row(2);
    out.b.resize(1);
    out.b[0] = gain * (height - s.com.z());
  }
};

}  // namespace

WBC_BIND_TASK(bind_com_height) {
  namespace nb = nanobind;
  using namespace nb::literals;
  nb::class_<ComHeight, Task>(m, "ComHeight")
      .def(nb::init<std::string, double, double, double>(), "name"_a, "gain"_a, "weight"_a, "height"_a)
      .def_rw("height", &ComHeight::height);
}

}  // namespace wbc
