// The modern contact formulation, for comparison: the feet do not move in the world. With the
// base twist eliminated, r-dot lies in range(J_rp); with Q a basis of its complement (3n - 6
// columns): Q^T J_rtheta u = K_f Q^T (r_hold - r).
#include "../task_type.hpp"

namespace wbc {
namespace {

class FixedFeet : public Task {
 public:
  FixedFeet(std::string name, double gain, double weight, const Params&) : Task(std::move(name), gain, weight) {}
  const char* unit() const override { return "m/s"; }
  std::pair<int, int> counts(const Robot& robot, int) const override { return {3 * robot.n_feet() - 6, 0}; }

  void rows(Context& ctx, Rows& out) override {
    Snapshot& s = *ctx.snap;
    const auto Q = s.rigid().rightCols(s.J_rp.rows() - 6);
    out.A.noalias() = Q.transpose() * s.J_rtheta;
    hold_error(ctx, e_);
    out.b.noalias() = gain * (Q.transpose() * e_);
  }

 private:
  Vec e_;
};

}  // namespace

WBC_TASK_TYPE(declare_fixed_feet) {
  return TaskType("fixed_feet", "FixedFeet",
                  "The modern contact formulation, for comparison: the feet do not move in the world.\n\n"
                  "With the base twist eliminated, the feet are fixed iff r-dot = J_rp p-dot for some p-dot, i.e. "
                  "r-dot lies in range(J_rp). With Q an orthonormal basis of its complement (3n - 6 columns): "
                  "Q^T J_rtheta u = K_f Q^T (r_hold - r), r_hold_i = R^T (f_i - p) the footholds seen from the "
                  "base. Unlike the distances, this also forbids the flexes of coplanar feet.")
      .with_gain(5.0)
      .needs_feet()
      .make<FixedFeet>();
}

}  // namespace wbc
