// A posture: chosen joints servoed to target angles, u_j = K (theta_d,j - theta_j) (rad/s), one
// row per joint.
#include "../task_type.hpp"

namespace wbc {
namespace {

class Posture : public Task {
 public:
  Posture(std::string name, double gain, double weight, const Params& p)
      : Task(std::move(name), gain, weight), chosen(p.maybe_indices("joints")), given(p.maybe_vector("target")) {}
  std::optional<std::vector<int>> chosen;   // columns of u (0 .. nj - 1); none: every joint
  std::optional<Vec> given;                 // rad; none: the neutral posture
  std::vector<int> joints;                  // the columns servoed (prepare)
  Vec target;                               // rad, one per joint of `joints`, settable
  const char* unit() const override { return "rad/s"; }

  void prepare(const Robot& robot, int, Needs&) override {
    joints = columns(robot);
    if (joints.empty()) throw std::invalid_argument("task '" + name + "': no joints, expected at least one");
    for (int j : joints)
      if (j < 0 || j >= robot.nj)
        throw std::invalid_argument("task '" + name + "': joint column " + std::to_string(j) + ", expected 0 .. " +
                                    std::to_string(robot.nj - 1));
    target = given ? *given : Vec(robot.neutral(joints));
    if (target.size() != static_cast<Eigen::Index>(joints.size()))
      throw std::invalid_argument("task '" + name + "': " + std::to_string(target.size()) + " target angles, expected " +
                                  std::to_string(joints.size()) + " (one per joint)");
  }

  std::pair<int, int> counts(const Robot& robot, int) const override {
    return {static_cast<int>(columns(robot).size()), 0};
  }
  void set_target(const std::string& key, const Vec& v) override {
    if (key != "target") Task::set_target(key, v);
    if (v.size() != static_cast<Eigen::Index>(joints.size()))
      throw std::invalid_argument("task '" + name + "': " + std::to_string(v.size()) + " target angles, expected " +
                                  std::to_string(joints.size()));
    target = v;
  }

  std::vector<int> columns(const Robot& robot) const {
    if (chosen) return *chosen;
    std::vector<int> all(robot.nj);
    for (int j = 0; j < robot.nj; ++j) all[j] = j;
    return all;
  }

  void rows(Context& ctx, Rows& out) override {
    const int k = static_cast<int>(joints.size());
    out.A.setZero(k, ctx.robot->nj);
    out.b.resize(k);
    for (int i = 0; i < k; ++i) {
      out.A(i, joints[i]) = 1.0;
      const double error = target[i] - ctx.robot->position(ctx.q, joints[i]);   // a continuous joint's, wrapped
      out.b[i] = gain * (ctx.robot->continuous[joints[i]] ? std::remainder(error, 2.0 * M_PI) : error);
    }
  }
};

}  // namespace

WBC_TASK_TYPE(declare_posture) {
  return TaskType("posture", "Posture",
                  "Joint angles servoed to a posture: u_j = K (theta_d,j - theta_j) (rad/s) for the chosen `joints` "
                  "(names; None: every joint) towards `target` (rad, one per joint; None: the robot's neutral "
                  "posture). `set_target` moves it between steps. One row per joint.")
      .with_gain(2.0)
      .names("joints", "the joints servoed", ParamKind::Joints)
      .vector("target", "the target angles, one per joint", ParamKind::Angles, 2 * 3.141592653589793, "rad")
      .target()
      .make<Posture>();
}

}  // namespace wbc
