// The lowest level: min ||r-dot||^2 = ||J_rtheta u||^2 (space Feet, what eq. 14's
// pseudo-inverses pick) or min ||u||^2 (space Joints).
#include "../bind.hpp"

namespace wbc {
namespace {

enum class Space { Feet, Joints };

class Regularization : public Task {
 public:
  Regularization(std::string name, double weight, Space space) : Task(std::move(name), 1.0, weight), space(space) {}
  Space space;
  bool is_objective() const override { return true; }
  const char* unit() const override { return space == Space::Feet ? "m/s" : "rad/s"; }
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

WBC_BIND_TASK(bind_regularization) {
  namespace nb = nanobind;
  using namespace nb::literals;
  nb::enum_<Space>(m, "RegularizationSpace").value("Feet", Space::Feet).value("Joints", Space::Joints);
  nb::class_<Regularization, Task>(m, "Regularization")
      .def(nb::init<std::string, double, Space>(), "name"_a, "weight"_a, "space"_a)
      .def_ro("space", &Regularization::space);
}

}  // namespace wbc
