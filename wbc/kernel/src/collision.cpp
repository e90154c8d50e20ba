// The shapes of collision.hpp as coal geometries, and their distances through coal's GJK/EPA
// (signed: the penetration depth where two shapes overlap).
#include "collision.hpp"

#include <coal/distance.h>
#include <coal/shape/convex.h>
#include <coal/shape/geometric_shapes.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <stdexcept>

namespace wbc {

struct CollisionWorld::Coal {
  std::vector<std::shared_ptr<coal::CollisionGeometry>> geometry;
  std::vector<Vec3> centre;      // each shape's bounding-sphere centre in its own frame, m
  std::vector<double> radius;    // and radius (infinite: a plane)
  std::vector<char> plane;       // each shape a plane (a half-space) or not
  coal::DistanceRequest request;
};

namespace {

std::shared_ptr<coal::CollisionGeometry> make_geometry(const ShapeSpec& s) {
  const auto bad = [&](const std::string& why) {
    return std::invalid_argument("collision shape '" + s.name + "' (" + s.kind + "): " + why);
  };
  const auto sizes = [&](Eigen::Index n, const char* what) {
    if (s.size.size() != n) throw bad(std::to_string(s.size.size()) + " sizes, expected " + what);
    for (Eigen::Index i = 0; i < n; ++i)
      if (!(s.size[i] > 0 && std::isfinite(s.size[i])))
        throw bad("size " + std::to_string(s.size[i]) + " m, expected positive finite sizes");
  };
  if (s.kind == "sphere") return sizes(1, "1 (radius)"), std::make_shared<coal::Sphere>(s.size[0]);
  if (s.kind == "capsule")
    return sizes(2, "2 (radius, half length)"), std::make_shared<coal::Capsule>(s.size[0], 2 * s.size[1]);
  if (s.kind == "cylinder")
    return sizes(2, "2 (radius, half length)"), std::make_shared<coal::Cylinder>(s.size[0], 2 * s.size[1]);
  if (s.kind == "box") return sizes(3, "3 (half sides)"), std::make_shared<coal::Box>(2 * s.size[0], 2 * s.size[1], 2 * s.size[2]);
  if (s.kind == "plane") {
    if (s.size.size() != 0) throw bad("a plane takes no size");
    return std::make_shared<coal::Halfspace>(coal::Vec3s(0, 0, 1), 0.0);
  }
  if (s.kind == "convex") {
    const Eigen::Index k = s.points.rows(), f = s.triangles.rows();
    if (k < 4 || f < 4) throw bad(std::to_string(k) + " points and " + std::to_string(f) + " faces, expected a solid (4 and 4 at least)");
    if (!s.points.allFinite()) throw bad("a point is not finite");
    if (s.triangles.minCoeff() < 0 || s.triangles.maxCoeff() >= k)
      throw bad("a face indexes a point outside 0 .. " + std::to_string(k - 1));
    auto pts = std::make_shared<std::vector<coal::Vec3s>>();
    for (Eigen::Index i = 0; i < k; ++i) pts->emplace_back(s.points.row(i).transpose());
    auto tris = std::make_shared<std::vector<coal::Triangle>>();
    for (Eigen::Index i = 0; i < f; ++i)
      tris->emplace_back(static_cast<coal::Triangle::index_type>(s.triangles(i, 0)),
                         static_cast<coal::Triangle::index_type>(s.triangles(i, 1)),
                         static_cast<coal::Triangle::index_type>(s.triangles(i, 2)));
    return std::make_shared<coal::Convex<coal::Triangle>>(pts, static_cast<unsigned>(k), tris, static_cast<unsigned>(f));
  }
  throw bad("unknown kind, expected sphere, capsule, cylinder, box, plane or convex");
}

}  // namespace

CollisionWorld::CollisionWorld(std::vector<ShapeSpec> shapes, std::vector<std::pair<int, int>> pairs)
    : specs_(std::move(shapes)), pairs_(std::move(pairs)), coal_(std::make_unique<Coal>()) {
  for (const ShapeSpec& s : specs_) {
    if (s.joint < 0) throw std::invalid_argument("collision shape '" + s.name + "': joint " + std::to_string(s.joint) + ", expected 0 or more");
    if (!s.R.allFinite() || !s.t.allFinite() || (s.R.transpose() * s.R - Mat3::Identity()).norm() > 1e-9)
      throw std::invalid_argument("collision shape '" + s.name + "': its placement is not a finite rigid motion");
    auto g = make_geometry(s);
    g->computeLocalAABB();
    coal_->geometry.push_back(g);
    const bool plane = s.kind == "plane";
    coal_->centre.push_back(plane ? Vec3::Zero() : Vec3(g->aabb_center));
    coal_->radius.push_back(plane ? std::numeric_limits<double>::infinity() : g->aabb_radius);
    coal_->plane.push_back(plane);
  }
  const int n = static_cast<int>(specs_.size());
  for (std::size_t k = 0; k < pairs_.size(); ++k) {
    const auto [a, b] = pairs_[k];
    if (a < 0 || b < 0 || a >= n || b >= n)
      throw std::invalid_argument("collision pair (" + std::to_string(a) + ", " + std::to_string(b) +
                                  "): expected shape indices 0 .. " + std::to_string(n - 1));
    if (specs_[a].joint == specs_[b].joint)
      throw std::invalid_argument("collision pair " + pair_name(static_cast<int>(k)) +
                                  ": both shapes on one joint, which never moves them apart");
    if (coal_->plane[a] && coal_->plane[b])
      throw std::invalid_argument("collision pair of two planes (" + specs_[a].name + ", " + specs_[b].name + ")");
  }
}

CollisionWorld::~CollisionWorld() = default;

std::vector<int> CollisionWorld::joints() const {
  std::set<int> js;
  for (const auto& [a, b] : pairs_)
    for (int s : {a, b})
      if (specs_[s].joint > 0) js.insert(specs_[s].joint);
  return {js.begin(), js.end()};
}

void CollisionWorld::distances(const std::vector<int>& which, const std::vector<Mat3>& R, const std::vector<Vec3>& p,
                               double within, std::vector<PairDistance>& out) const {
  out.clear();
  const auto pose = [&](int s) {
    const ShapeSpec& sp = specs_[s];
    return std::make_pair(Mat3(R[sp.joint] * sp.R), Vec3(p[sp.joint] + R[sp.joint] * sp.t));
  };
  for (int k : which) {
    const auto [a, b] = pairs_[k];
    const auto [Ra, ta] = pose(a);
    const auto [Rb, tb] = pose(b);
    // broad phase: a lower bound on the distance from the bounding spheres (a plane: its normal)
    const Vec3 ca = Ra * coal_->centre[a] + ta, cb = Rb * coal_->centre[b] + tb;
    double bound;
    if (coal_->plane[a])
      bound = Ra.col(2).dot(cb - ta) - coal_->radius[b];
    else if (coal_->plane[b])
      bound = Rb.col(2).dot(ca - tb) - coal_->radius[a];
    else
      bound = (cb - ca).norm() - coal_->radius[a] - coal_->radius[b];
    if (bound >= within) continue;
    coal::DistanceResult res;
    const double d = coal::distance(coal_->geometry[a].get(), coal::Transform3s(Ra, ta), coal_->geometry[b].get(),
                                    coal::Transform3s(Rb, tb), coal_->request, res);
    if (!(d < within)) continue;
    PairDistance pd;
    pd.pair = k;
    pd.distance = d;
    pd.p1 = res.nearest_points[0];
    pd.p2 = res.nearest_points[1];
    pd.normal = res.normal;
    if (!pd.normal.allFinite() || pd.normal.norm() < 0.5)
      throw std::runtime_error("collision pair " + pair_name(k) + ": coal gave no normal at distance " + std::to_string(d) + " m");
    out.push_back(pd);
  }
}

}  // namespace wbc
