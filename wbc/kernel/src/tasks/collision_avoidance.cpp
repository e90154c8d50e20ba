// Collision avoidance as inequalities, the velocity damper of Faverjon & Tournassoud: for each
// watched pair of shapes closer than the influence distance d_i, d-dot >= -xi (d - d_s) /
// (d_i - d_s), with d-dot = n^T (v_2 - v_1) the rate of their distance (n the unit normal from
// the first shape's nearest point to the second's, v_k the velocity of shape k's nearest point
// through the closed chain). In u: -n^T (J_2 - J_1) u <= xi (d - d_s) / (d_i - d_s), m/s. A pair
// at d_s may not close; one inside d_s is pushed apart. Pairs at d_i or more give no row.
#include "../collision.hpp"
#include "../task_type.hpp"

namespace wbc {
namespace {

class CollisionAvoidance : public Task {
 public:
  CollisionAvoidance(std::string name, double, double weight, const Params& p)
      : Task(std::move(name), 1.0, weight), influence(p.number("influence")), safety(p.number("safety")),
        damping(p.number("damping")), which(p.text("pairs")) {
    if (!(safety < influence))
      throw std::invalid_argument("task '" + this->name + "': safety " + std::to_string(safety) +
                                  " m, expected less than the influence distance " + std::to_string(influence) + " m");
  }
  double influence, safety, damping;   // d_i, d_s (m), xi (m/s)
  std::string which;                   // "all", "self" or "obstacles"

  const char* unit() const override { return "m/s"; }
  std::pair<int, int> counts(const Robot& robot, int) const override {
    return {0, static_cast<int>(selected(robot).size())};
  }
  /// Row i of the last step: the pair it keeps apart (a row beyond them: its index).
  std::string row_name(int i, const Robot& robot, int) const override {
    if (robot.collision && i >= 0 && i < static_cast<int>(found_.size()))
      return name + ": " + robot.collision->pair_name(found_[i].pair);
    return Task::row_name(i, robot, 0);
  }
  std::vector<std::string> watched(const Robot& robot) const override {
    std::vector<std::string> out;
    for (int k : selected(robot)) out.push_back(robot.collision->pair_name(k));
    return out;
  }
  void proximity(const Robot& robot, std::vector<std::pair<std::string, double>>& out) const override {
    for (const PairDistance& f : found_) out.emplace_back(robot.collision->pair_name(f.pair), f.distance);
  }

  void prepare(const Robot& robot, int, Needs& needs) override {
    if (!robot.collision)
      throw std::invalid_argument("task '" + name + "' (collision_avoidance) needs the robot's collision geometry; "
                                  "this robot has none (a URDF's <collision> shapes, or obstacles)");
    which_ = selected(robot);
    if (which_.empty())
      throw std::invalid_argument("task '" + name + "': no " + (which == "all" ? "" : which + " ") +
                                  "collision pair on this robot, expected at least one");
    const auto joints = robot.collision->joints();
    const int top = joints.empty() ? 0 : joints.back();
    slot_.assign(top + 1, -1);
    R_.assign(top + 1, Mat3::Identity());
    p_.assign(top + 1, Vec3::Zero());
    for (int j : joints) slot_[j] = needs.add_frame(FrameRef{j, Mat3::Identity(), Vec3::Zero()});
  }

  void rows(Context& ctx, Rows& out) override {
    const Robot& rob = *ctx.robot;
    const Snapshot& s = *ctx.snap;
    for (std::size_t j = 1; j < slot_.size(); ++j)
      if (slot_[j] >= 0) R_[j] = s.frames[slot_[j]].R, p_[j] = s.frames[slot_[j]].p;
    rob.collision->distances(which_, R_, p_, influence, found_);
    const int nj = rob.nj;
    out.A.resize(0, nj);
    out.b.resize(0);
    out.C.setZero(static_cast<Eigen::Index>(found_.size()), nj);
    out.d.resize(out.C.rows());
    const auto& shapes = rob.collision->shapes();
    for (std::size_t r = 0; r < found_.size(); ++r) {
      const PairDistance& f = found_[r];
      const auto [a, b] = rob.collision->pairs()[f.pair];
      row_.setZero(nj);
      add_rate(shapes[b].joint, f.p2, f.normal, s);    // n^T v_2 ...
      add_rate(shapes[a].joint, f.p1, -f.normal, s);   // ... - n^T v_1
      out.C.row(r) = -row_;
      out.d[r] = damping * (f.distance - safety) / (influence - safety);
    }
  }

 private:
  std::vector<int> which_, slot_;   // the watched pairs; each joint's frame in the snapshot
  std::vector<Mat3> R_;
  std::vector<Vec3> p_;
  std::vector<PairDistance> found_;   // the last step's pairs within the influence distance
  Eigen::RowVectorXd row_;

  std::vector<int> selected(const Robot& robot) const {
    std::vector<int> out;
    if (!robot.collision) return out;
    for (int k = 0; k < static_cast<int>(robot.collision->pairs().size()); ++k) {
      const bool obstacle = robot.collision->has_obstacle(k);
      if (which == "all" || (which == "obstacles") == obstacle) out.push_back(k);
    }
    return out;
  }
  /// row_ += n^T J_x: the rate along n of point x (ground frame) fixed to joint j's body, from the
  /// joint frame's J = [J_v; J_w] at its origin o: v_x = J_v u + w x (x - o), so n^T v_x =
  /// (n^T J_v + ((x - o) x n)^T J_w) u. Joint 0 (the ground) does not move.
  void add_rate(int j, const Vec3& x, const Vec3& n, const Snapshot& s) {
    if (j == 0) return;
    const FrameState& f = s.frames[slot_[j]];
    const Vec3 m = (x - f.p).cross(n);
    row_.noalias() += n.transpose() * f.J.topRows<3>();
    row_.noalias() += m.transpose() * f.J.bottomRows<3>();
  }
};

}  // namespace

WBC_TASK_TYPE(declare_collision_avoidance) {
  return TaskType("collision_avoidance", "CollisionAvoidance",
                  "Collision avoidance as inequalities (the velocity damper): each watched pair of shapes closer "
                  "than `influence` d_i gets the row d-dot >= -damping (d - d_s) / (d_i - d_s), d-dot = n^T (v_2 - "
                  "v_1) the rate of their distance d through the closed chain (m/s), d_s = `safety`; farther pairs "
                  "give no row. The pairs are the robot's (its collision shapes, less the pairs its SRDF disables) "
                  "and those with the obstacles (robot.with_obstacles): `pairs` = all, self or obstacles. The level "
                  "reports name each pair within d_i and its distance.")
      .is_constraint()
      .number("influence", "the distance d_i below which a pair gets a row", 0.05, 0.0, 10.0, "m")
      .number("safety", "the distance d_s a pair is kept at (less than influence)", 0.01, 0.0, 10.0, "m", false)
      .number("damping", "xi, the closing speed allowed at the influence distance", 0.5, 0.0, 100.0, "m/s")
      .choice("pairs", "which pairs: all, self (the robot's own) or obstacles (the robot against them)",
              {"all", "self", "obstacles"}, "all")
      .make<CollisionAvoidance>();
}

}  // namespace wbc
