// A posture: chosen joints servoed to target angles, u_j = K (theta_d,j - theta_j) (rad/s), one
// row per joint.
#include "../bind.hpp"

namespace wbc {
namespace {

class Posture : public Task {
 public:
  Posture(std::string name, double gain, double weight, std::vector<int> joints, Vec target)
      : Task(std::move(name), gain, weight), joints(std::move(joints)), target(std::move(target)) {}
  std::vector<int> joints;   // columns of u (0 .. nj - 1)
  Vec target;                // rad, one per joint of `joints`, settable
  const char* unit() const override { return "rad/s"; }

  void prepare(const Robot& robot, int, Needs&) override {
    if (joints.empty()) throw std::invalid_argument("task '" + name + "': no joints, expected at least one");
    for (int j : joints)
      if (j < 0 || j >= robot.nj)
        throw std::invalid_argument("task '" + name + "': joint column " + std::to_string(j) + ", expected 0 .. " +
                                    std::to_string(robot.nj - 1));
    if (target.size() != static_cast<Eigen::Index>(joints.size()))
      throw std::invalid_argument("task '" + name + "': " + std::to_string(target.size()) + " target angles, expected " +
                                  std::to_string(joints.size()) + " (one per joint)");
  }

  void rows(Context& ctx, Rows& out) override {
    const int k = static_cast<int>(joints.size());
    out.A.setZero(k, ctx.robot->nj);
    out.b.resize(k);
    for (int i = 0; i < k; ++i) {
      out.A(i, joints[i]) = 1.0;
      out.b[i] = gain * (target[i] - ctx.q[7 + joints[i]]);
    }
  }
};

}  // namespace

WBC_BIND_TASK(bind_posture) {
  namespace nb = nanobind;
  using namespace nb::literals;
  nb::class_<Posture, Task>(m, "Posture")
      .def(nb::init<std::string, double, double, std::vector<int>, Vec>(), "name"_a, "gain"_a, "weight"_a, "joints"_a,
           "target"_a)
      .def_rw("target", &Posture::target);
}

}  // namespace wbc
