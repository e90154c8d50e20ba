// Task 2, image-based visual servoing through the closed loop (eq. 13):
// x-dot = J_xr J_rtheta u = K_x (x_d - x) for the chosen features; a feature not measured at
// this step (NaN) gives no row.
#include "../bind.hpp"

namespace wbc {
namespace {

class ImagePoints : public Task {
 public:
  ImagePoints(std::string name, double gain, double weight, std::vector<int> features)
      : Task(std::move(name), gain, weight), features(std::move(features)) {}
  std::vector<int> features;   // indices into x (camera, then point, then (u, v))

  const char* unit() const override { return "px/s"; }
  void prepare(const Robot&, int n_features, Needs&) override {
    for (int i : features)
      if (i < 0 || i >= n_features)
        throw std::invalid_argument("task '" + name + "': feature " + std::to_string(i) + ", expected 0 .. " +
                                    std::to_string(n_features - 1));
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

WBC_BIND_TASK(bind_image_points) {
  namespace nb = nanobind;
  using namespace nb::literals;
  nb::class_<ImagePoints, Task>(m, "ImagePoints")
      .def(nb::init<std::string, double, double, std::vector<int>>(), "name"_a, "gain"_a, "weight"_a, "features"_a)
      .def_ro("features", &ImagePoints::features);
}

}  // namespace wbc
