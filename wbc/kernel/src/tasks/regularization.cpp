// The lowest level: min ||r-dot||^2 = ||J_rtheta u||^2 (space Feet, what eq. 14's
// pseudo-inverses pick) plus ||u_j||^2 over the joints j that move no foot (an arm carried on the
// body: without it a lower level would be free to swing the arm along any direction the levels
// above barely see), or min ||u||^2 (space Joints); space "auto" (the default) is the feet's on a
// robot standing on its feet and the joints' on any other (an arm).
#include "../task_type.hpp"

namespace wbc {
namespace {

enum class Space { Feet, Joints };

class Regularization : public Task {
 public:
  Regularization(std::string name, double, double weight, const Params& p)
      : Task(std::move(name), 1.0, weight), asked(p.text("space")),
        space(asked == "joints" ? Space::Joints : Space::Feet) {}
  std::string asked;   // "feet", "joints" or "auto"
  Space space;         // the space kept small (auto: resolved in prepare)
  std::vector<int> free_;   // Feet: the joint columns that move no foot
  const char* unit() const override {
    return space == Space::Joints ? "rad/s" : free_.empty() ? "m/s" : "m/s, rad/s";
  }
  void prepare(const Robot& robot, int, Needs&) override {
    if (asked == "feet" && robot.n_feet() == 0)
      throw std::invalid_argument("task '" + name + "' (regularization) with space = \"feet\" needs a robot "
                                  "standing on its feet; this one has none: expected space = \"joints\"");
    space = resolved(robot);
    free_ = free_columns(robot);
  }
  std::pair<int, int> counts(const Robot& robot, int) const override {
    return {resolved(robot) == Space::Feet ? 3 * robot.n_feet() + static_cast<int>(free_columns(robot).size())
                                           : robot.nj, 0};
  }
  /// The columns in no leg.
  static std::vector<int> free_columns(const Robot& robot) {
    std::vector<char> in_leg(robot.nj, 0);
    for (const auto& leg : robot.legs)
      for (int c : leg) in_leg[c] = 1;
    std::vector<int> out;
    for (int c = 0; c < robot.nj; ++c)
      if (!in_leg[c]) out.push_back(c);
    return out;
  }
  Space resolved(const Robot& robot) const {
    if (asked == "auto") return robot.n_feet() >= 3 ? Space::Feet : Space::Joints;
    return space;
  }
  Eq14Term eq14_term() const override {
    return {space == Space::Feet ? Eq14Role::FootRates : Eq14Role::None, 0.0, 0.0, nullptr};
  }

  void rows(Context& ctx, Rows& out) override {
    const int nj = ctx.robot->nj;
    if (space == Space::Feet) {
      const Eigen::Index n3 = ctx.snap->J_rtheta.rows(), nf = static_cast<Eigen::Index>(free_.size());
      out.A.setZero(n3 + nf, nj);
      out.A.topRows(n3) = ctx.snap->J_rtheta;
      for (Eigen::Index k = 0; k < nf; ++k) out.A(n3 + k, free_[k]) = 1.0;
      out.b.setZero(n3 + nf);
    } else {
      out.A.setIdentity(nj, nj);
      out.b.setZero(nj);
    }
  }

  bool report_at(Context&, const Vec& u, const Vec& rdot, double, RateReport& out) override {
    if (space == Space::Joints) {
      out.residual = u.norm();
      out.rows = static_cast<int>(u.size());
      return true;
    }
    double free2 = 0.0;
    for (int c : free_) free2 += u[c] * u[c];
    out.residual = std::sqrt(rdot.squaredNorm() + free2);
    out.rows = static_cast<int>(rdot.size() + free_.size());
    return true;
  }
};

}  // namespace

WBC_TASK_TYPE(declare_regularization) {
  return TaskType("regularization", "Regularization",
                  "The lowest level: min ||r-dot||^2 (space = \"feet\", what eq. 14's pseudo-inverses pick; "
                  "plus ||u_j||^2 over the joints that move no foot, an arm's) or min ||u||^2 (space = "
                  "\"joints\"); \"auto\" (the default): the feet's on a robot standing on its feet, the "
                  "joints' on any other.")
      .is_objective()
      .choice("space", "what is kept small: the feet's rates in the base frame, the joint rates, or auto (the "
              "feet's where the robot stands on feet, else the joints')", {"feet", "joints", "auto"}, "auto")
      .make<Regularization>();
}

}  // namespace wbc
