// The centre of mass, after one step, projects inside the support polygon of the feet shrunk by
// `margin` (m): N (c_xy + J_com,xy u dt) >= h + margin, J_com through the closed chain; one row
// per edge of the polygon (the convex hull of the footholds' xy).
#include "../bind.hpp"
#include "../task_type.hpp"

#include <nanobind/stl/pair.h>

namespace wbc {
namespace {

/// The convex hull of points (k x 2) as inward unit normals N (e x 2) and offsets h: c is inside
/// iff N c >= h. Gift wrapping (k is small); of points on one line only the two ends are
/// vertices (collinearity relative to the points' spread).
void support_polygon(const Eigen::Matrix<double, Eigen::Dynamic, 2>& pts, Eigen::Matrix<double, Eigen::Dynamic, 2>& N,
                     Vec& h, std::vector<int>& hull) {
  const int k = static_cast<int>(pts.rows());
  const double spread = std::max((pts.colwise().maxCoeff() - pts.colwise().minCoeff()).maxCoeff(), 1e-9);
  const double eps = 1e-12 * spread * spread;
  int start = 0;
  for (int i = 1; i < k; ++i)
    if (pts(i, 0) < pts(start, 0) || (pts(i, 0) == pts(start, 0) && pts(i, 1) < pts(start, 1))) start = i;
  hull.clear();
  int cur = start;
  while (true) {
    hull.push_back(cur);
    int cand = (cur + 1) % k;
    for (int j = 0; j < k; ++j) {
      const Eigen::RowVector2d a = pts.row(cand) - pts.row(cur), b = pts.row(j) - pts.row(cur);
      const double cross = a[0] * b[1] - a[1] * b[0];
      // j right of cur -> cand wraps tighter; on the same line, the farther one is the vertex
      if (cross < -eps || (std::abs(cross) <= eps && b.squaredNorm() > a.squaredNorm())) cand = j;
    }
    cur = cand;
    if (cur == start || static_cast<int>(hull.size()) > k) break;
  }
  const int e = static_cast<int>(hull.size());
  N.resize(e, 2);
  h.resize(e);
  for (int i = 0; i < e; ++i) {
    const Eigen::RowVector2d v = pts.row(hull[i]), edge = pts.row(hull[(i + 1) % e]) - v;
    Eigen::RowVector2d n(-edge[1], edge[0]);   // counter-clockwise hull: the left normal is inward
    n.normalize();
    N.row(i) = n;
    h[i] = n.dot(v);
  }
}

class StaticBalance : public Task {
 public:
  StaticBalance(std::string name, double, double weight, const Params& p)
      : Task(std::move(name), 1.0, weight), margin(p.number("margin")) {}
  double margin;   // m
  const char* unit() const override { return "m"; }
  std::pair<int, int> counts(const Robot& robot, int) const override { return {0, robot.n_feet()}; }

  void rows(Context& ctx, Rows& out) override {
    const Snapshot& s = *ctx.snap;
    const int n = ctx.robot->n_feet();
    pts_.resize(n, 2);
    for (int k = 0; k < n; ++k) pts_.row(k) << ctx.holds[3 * k], ctx.holds[3 * k + 1];
    support_polygon(pts_, N_, h_, hull_);
    out.C.noalias() = -(N_ * s.J_com.topRows(2)) * ctx.dt;
    out.d.noalias() = N_ * s.com.head<2>();
    out.d -= h_;
    out.d.array() -= margin;
  }

 private:
  Eigen::Matrix<double, Eigen::Dynamic, 2> pts_, N_;
  Vec h_;
  std::vector<int> hull_;
};

}  // namespace

WBC_TASK_TYPE(declare_static_balance) {
  return TaskType("static_balance", "StaticBalance",
                  "The centre of mass, after one step, projects inside the support polygon of the feet shrunk by "
                  "`margin` (m): N (c_xy + J_com,xy u dt) >= h + margin, with J_com through the closed chain "
                  "(wbc.core.kinematics). One row per edge of the polygon.")
      .is_constraint()
      .needs_com()
      .number("margin", "how far inside the support polygon", 0.02, 0.0, 10.0, "m", false)
      .needs_feet()
      .make<StaticBalance>();
}

WBC_BIND_TASK(bind_support_polygon) {
  namespace nb = nanobind;
  using namespace nb::literals;
  // the polygon itself, for the viewer (wbc.app.scene): (N (e, 2), h (e,)) of points (k, 2)
  m.def("support_polygon", [](const Eigen::Matrix<double, Eigen::Dynamic, 2>& pts) {
    if (pts.rows() < 3) throw std::invalid_argument("a support polygon needs at least 3 points");
    Eigen::Matrix<double, Eigen::Dynamic, 2> N;
    Vec h;
    std::vector<int> hull;
    support_polygon(pts, N, h, hull);
    return std::make_pair(N, h);
  }, "points"_a);
}

}  // namespace wbc
