// The lowest level: min ||r-dot||^2 = ||J_rtheta u||^2 (space Feet, what eq. 14's
// pseudo-inverses pick) or min ||u||^2 (space Joints); space "auto" (the default) is the feet's on
// a robot standing on its feet and the joints' on any other (an arm).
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
  const char* unit() const override { return space == Space::Feet ? "m/s" : "rad/s"; }
  void prepare(const Robot& robot, int, Needs&) override {
    if (asked == "feet" && robot.n_feet() == 0)
      throw std::invalid_argument("task '" + name + "' (regularization) with space = \"feet\" needs a robot "
                                  "standing on its feet; this one has none: expected space = \"joints\"");
    space = resolved(robot);
  }
  std::pair<int, int> counts(const Robot& robot, int) const override {
    return {resolved(robot) == Space::Feet ? 3 * robot.n_feet() : robot.nj, 0};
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
      out.A = ctx.snap->J_rtheta;
      out.b.setZero(ctx.snap->J_rtheta.rows());
    } else {
      out.A.setIdentity(nj, nj);
      out.b.setZero(nj);
    }
  }

  bool report_at(Context&, const Vec& u, const Vec& rdot, double, RateReport& out) override {
    const Vec& v = space == Space::Feet ? rdot : u;
    out.residual = v.norm();
    out.rows = static_cast<int>(v.size());
    return true;
  }
};

}  // namespace

WBC_TASK_TYPE(declare_regularization) {
  return TaskType("regularization", "Regularization",
                  "The lowest level: min ||r-dot||^2 (space = \"feet\", what eq. 14's pseudo-inverses pick) or "
                  "min ||u||^2 (space = \"joints\"); \"auto\" (the default): the feet's on a robot standing on "
                  "its feet, the joints' on any other.")
      .is_objective()
      .choice("space", "what is kept small: the feet's rates in the base frame, the joint rates, or auto (the "
              "feet's where the robot stands on feet, else the joints')", {"feet", "joints", "auto"}, "auto")
      .make<Regularization>();
}

}  // namespace wbc
