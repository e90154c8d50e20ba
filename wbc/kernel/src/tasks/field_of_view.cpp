// Every feature stays inside the image, `margin` px from its border, over the next step:
// margin <= x + J_x u dt <= (width | height) - margin, J_x = J_xr J_rtheta (+ J_xq for a camera
// on a link: Snapshot::Jx); 2 rows per feature.
#include "../task_type.hpp"

namespace wbc {
namespace {

class FieldOfView : public Task {
 public:
  FieldOfView(std::string name, double, double weight, const Params& p)
      : Task(std::move(name), 1.0, weight), margin(p.number("margin")) {}
  double margin;   // px
  const char* unit() const override { return "px"; }
  std::pair<int, int> counts(const Robot&, int n_features) const override { return {0, 2 * n_features}; }
  std::string row_name(int i, const Robot& robot, int n_features) const override {
    const int f = i % n_features, per_camera = n_features / static_cast<int>(robot.cameras.size());
    return name + ": camera " + robot.cameras[f / per_camera].name + ", point " + std::to_string((f % per_camera) / 2) +
           ", " + "uv"[f % 2] + (i < n_features ? " far" : " near") + " border";
  }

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

WBC_TASK_TYPE(declare_field_of_view) {
  return TaskType("field_of_view", "FieldOfView",
                  "Every feature stays inside the image, `margin` px from its border, over the next step: margin "
                  "<= x + J_x u dt <= (width | height) - margin, with x the model's features at the current state "
                  "and J_x = J_xr J_rtheta (+ J_xq, a camera on a link). 2 rows per feature.")
      .is_constraint()
      .number("margin", "the distance kept from the image's border", 5.0, 0.0, 1e4, "px", false)
      .needs_cameras().needs_floating_base()
      .make<FieldOfView>();
}

}  // namespace wbc
