// Task 2, image-based visual servoing through the closed loop (eq. 13):
// x-dot = J_xr J_rtheta u = K_x (x_d - x) for the chosen features (+ J_xq u where a camera rides
// on a link: Snapshot::Jx); a feature not measured at this step (NaN) gives no row.
#include "../task_type.hpp"

namespace wbc {
namespace {

class ImagePoints : public Task {
 public:
  ImagePoints(std::string name, double gain, double weight, const Params& p)
      : Task(std::move(name), gain, weight), cameras(p.maybe_indices("cameras")), points(p.maybe_indices("points")) {}
  std::optional<std::vector<int>> cameras, points;   // none: every camera, every point
  std::vector<int> features;   // indices into x (camera, then point, then (u, v)), set by prepare

  const char* unit() const override { return "px/s"; }
  void prepare(const Robot& robot, int n_features, Needs&) override { features = chosen(robot, n_features); }
  std::pair<int, int> counts(const Robot& robot, int n_features) const override {
    return {static_cast<int>(chosen(robot, n_features).size()), 0};
  }

  /// The chosen cameras' and points' features among n_features (camera, then point, then u, v).
  std::vector<int> chosen(const Robot& robot, int n_features) const {
    const int n_cams = static_cast<int>(robot.cameras.size()), n_points = n_features / (2 * n_cams);
    std::vector<int> cams, pts, out;
    for (int c = 0; c < n_cams; ++c) cams.push_back(c);
    for (int k = 0; k < n_points; ++k) pts.push_back(k);
    if (cameras) cams = *cameras;
    if (points) pts = *points;
    for (int c : cams)
      if (c < 0 || c >= n_cams)
        throw std::invalid_argument("task '" + name + "': camera " + std::to_string(c) + ", expected 0 .. " +
                                    std::to_string(n_cams - 1));
    for (int k : pts)
      if (k < 0 || k >= n_points)
        throw std::invalid_argument("task '" + name + "': point " + std::to_string(k) + " does not exist, expected 0 .. " +
                                    std::to_string(n_points - 1));
    for (int c : cams)
      for (int k : pts)
        for (int uv = 0; uv < 2; ++uv) out.push_back(2 * (c * n_points + k) + uv);
    return out;
  }
  Eq14Term eq14_term() const override { return {Eq14Role::Vision, gain, 0.0, &features}; }

  void rows(Context& ctx, Rows& out) override {
    Snapshot& s = *ctx.snap;
    seen_.clear();
    seen_.reserve(features.size());
    for (int i : features)
      if (std::isfinite(ctx.x[i])) seen_.push_back(i);
    out.A.resize(seen_.size(), ctx.robot->nj);
    out.b.resize(seen_.size());
    const Mat& Jx = s.Jx();
    for (std::size_t k = 0; k < seen_.size(); ++k) {
      out.A.row(k) = Jx.row(seen_[k]);
      out.b[k] = gain * (ctx.x_d[seen_[k]] - ctx.x[seen_[k]]);
    }
  }

  bool report_at(Context& ctx, const Vec&, const Vec& rdot, double, RateReport& out) override {
    if (ctx.robot->link_cameras()) return false;   // x-dot is not J_xr r-dot alone: the rows' report
    Snapshot& s = *ctx.snap;
    double r2 = 0.0, b2 = 0.0, Au2 = 0.0;
    out.rows = 0;
    for (int i : features)
      if (std::isfinite(ctx.x[i])) {
        const double t = gain * (ctx.x_d[i] - ctx.x[i]);
        const double Au = s.J_xr.row(i).dot(rdot);
        r2 += (Au - t) * (Au - t);
        b2 += t * t;
        Au2 += Au * Au;
        ++out.rows;
      }
    out.residual = std::sqrt(r2);
    out.b_norm = std::sqrt(b2);
    // ||A||_F ||u|| >= ||A u||: a residual within kMetRtol of ||b|| + ||A u|| is met without
    // the Frobenius norm (the usual case: image rows are met to ~1e-12 of what they ask)
    out.decided = out.residual <= kMetRtol * (out.b_norm + std::sqrt(Au2));
    if (!out.decided) {
      const auto& grams = s.grams(ctx.robot->legs);
      double A2 = 0.0;
      for (int i : features)
        if (std::isfinite(ctx.x[i])) A2 += squared_norm_through_legs(grams, s.J_xr.row(i));
      out.A_norm = std::sqrt(A2);
    }
    return true;
  }

 private:
  std::vector<int> seen_;

};

}  // namespace

WBC_TASK_TYPE(declare_image_points) {
  return TaskType("image_points", "ImagePoints",
                  "Task 2, image-based visual servoing through the closed loop (eq. 13): x-dot = J_xr r-dot = K_x "
                  "(x_d - x) for the chosen cameras (names) and points (0-based); None means all. A camera on "
                  "a link (an arm's wrist) adds its joints' part, x-dot = J_xr r-dot + J_xq u. gain = K_x "
                  "(1/s). Features missing from the measurement (NaN: dropped, out of the image, rejected by the "
                  "gate, target lost) give no rows at that step.")
      .with_gain(10.0)
      .names("cameras", "the cameras servoed", ParamKind::Cameras)
      .names("points", "the target points servoed", ParamKind::Points)
      .needs_cameras().needs_floating_base()
      .make<ImagePoints>();
}

}  // namespace wbc
