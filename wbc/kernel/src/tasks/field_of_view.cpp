// Every feature stays inside the image, `margin` px from its border, over the next step:
// margin <= x + J_xr J_rtheta u dt <= (width | height) - margin; 2 rows per feature.
#include "../bind.hpp"

namespace wbc {
namespace {

class FieldOfView : public Task {
 public:
  FieldOfView(std::string name, double weight, double margin) : Task(std::move(name), 1.0, weight), margin(margin) {}
  double margin;   // px
  bool is_constraint() const override { return true; }
  const char* unit() const override { return "px"; }

  void rows(Context& ctx, Rows& out) override {
    Snapshot& s = *ctx.snap;
    const Robot& rob = *ctx.robot;
    const int m = static_cast<int>(s.x.size());
    const int p = m / (2 * static_cast<int>(rob.cameras.size()));
    out.C.resize(2 * m, rob.nj);
    out.C.topRows(m) = s.Jx() * ctx.dt;
    out.C.bottomRows(m) = -out.C.topRows(m);
    out.d.resize(2 * m);
    for (int i = 0; i < m; ++i) {
      const Camera& cam = rob.cameras[i / (2 * p)];
      const double size = (i % 2 == 0) ? cam.width : cam.height;
      out.d[i] = size - margin - s.x[i];
      out.d[m + i] = s.x[i] - margin;
    }
  }
};

}  // namespace

WBC_BIND_TASK(bind_field_of_view) {
  namespace nb = nanobind;
  using namespace nb::literals;
  nb::class_<FieldOfView, Task>(m, "FieldOfView")
      .def(nb::init<std::string, double, double>(), "name"_a, "weight"_a, "margin"_a)
      .def_ro("margin", &FieldOfView::margin);
}

}  // namespace wbc
