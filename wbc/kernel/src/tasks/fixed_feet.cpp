// The modern contact formulation, for comparison: the feet do not move in the world. With the
// base twist eliminated, r-dot lies in range(J_rp); with Q a basis of its complement (3n - 6
// columns): Q^T J_rtheta u = K_f Q^T (r_hold - r).
#include "../bind.hpp"

namespace wbc {
namespace {

class FixedFeet : public Task {
 public:
  using Task::Task;
  const char* unit() const override { return "m/s"; }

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

WBC_BIND_TASK(bind_fixed_feet) {
  namespace nb = nanobind;
  using namespace nb::literals;
  nb::class_<FixedFeet, Task>(m, "FixedFeet")
      .def(nb::init<std::string, double, double>(), "name"_a, "gain"_a, "weight"_a);
}

}  // namespace wbc
