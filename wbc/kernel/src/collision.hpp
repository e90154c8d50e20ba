// The robot's collision geometry and the obstacles around it, and the distance between two of
// their shapes, computed by coal (collision.cpp, the one unit that includes coal). No coal type
// appears here: the shapes live behind CollisionWorld's pointer.
#pragma once

#include "linalg.hpp"

#include <memory>
#include <string>
#include <vector>

namespace wbc {

/// One shape fixed in joint `joint`'s frame at (R, t) (joint 0: the ground frame, an obstacle
/// or a part of a fixed base). `kind` and `size` (m): "sphere" (radius), "capsule" (radius,
/// half length along z), "cylinder" (radius, half length along z), "box" (half sides x, y, z),
/// "plane" (the half-space z <= 0 of its frame: the solid below the plane), "convex" (the convex
/// hull of `points` (k x 3), its faces `triangles` (f x 3 indices into points)).
struct ShapeSpec {
  std::string name;
  int joint = 0;
  Mat3 R = Mat3::Identity();
  Vec3 t = Vec3::Zero();
  std::string kind;
  Vec size;
  RowPoints points;
  Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor> triangles;
  bool obstacle = false;   // given by the scenario (else a part of the robot)
};

/// The distance between the shapes of pair `pair` at one state: d (m, negative when they
/// overlap: the penetration depth), the nearest points on each (ground frame, m) and the unit
/// normal n from the first to the second (p2 - p1 = d n).
struct PairDistance {
  int pair = -1;
  double distance = 0.0;
  Vec3 p1, p2, normal;
};

/// The shapes and the pairs of them whose distance is watched: (a, b) indices into the shapes,
/// never two shapes on the same joint. Immutable once made; `distances` may run from several
/// controllers at once.
class CollisionWorld {
 public:
  /// std::invalid_argument naming a bad shape (kind, size, points) or pair.
  CollisionWorld(std::vector<ShapeSpec> shapes, std::vector<std::pair<int, int>> pairs);
  ~CollisionWorld();

  const std::vector<ShapeSpec>& shapes() const { return specs_; }
  const std::vector<std::pair<int, int>>& pairs() const { return pairs_; }
  /// "a - b": the pair's shapes by name.
  std::string pair_name(int pair) const { return specs_[pairs_[pair].first].name + " - " + specs_[pairs_[pair].second].name; }
  /// Whether pair `pair` has an obstacle in it.
  bool has_obstacle(int pair) const { return specs_[pairs_[pair].first].obstacle || specs_[pairs_[pair].second].obstacle; }
  /// The joints that carry a shape of a watched pair, 0 excluded (ascending).
  std::vector<int> joints() const;

  /// The pairs among `which` (pair indices) whose distance is below `within` (m), given each
  /// joint's orientation and position in the ground frame (R[j], p[j]; joint 0: the ground
  /// frame itself), into `out` in the order of `which`. A broad phase first: a pair whose
  /// bounding spheres (or a sphere and a plane) are `within` apart or more costs no distance.
  void distances(const std::vector<int>& which, const std::vector<Mat3>& R, const std::vector<Vec3>& p, double within,
                 std::vector<PairDistance>& out) const;

 private:
  struct Coal;   // the coal geometries (collision.cpp)
  std::vector<ShapeSpec> specs_;
  std::vector<std::pair<int, int>> pairs_;
  std::unique_ptr<Coal> coal_;
};

}  // namespace wbc
