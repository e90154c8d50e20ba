// A task whose rows come from Python: a callable given the step's context (StepView, whose
// `snap` carries snapshot.hpp's arrays by their names) returns (A, b, C, d), any pair empty. It runs inside
// the compiled solvers; its cost is the callback's (a few to tens of microseconds of numpy).
#include "../bind.hpp"

#include <nanobind/stl/tuple.h>

namespace wbc {
namespace {

namespace nb = nanobind;

/// The step's context as Python reads it (copies of the kernel's arrays), valid during its
/// task's call only: `call` counts the calls, and a view kept past its own raises.
struct StepView {
  Context* ctx_;
  std::shared_ptr<long> call;
  long mine;
  const Context& ctx() const {
    if (*call != mine) throw std::runtime_error("a task's StepView is valid only during the call it was given to");
    return *ctx_;
  }
};
struct SnapView : StepView {};

class PythonTask : public Task {
 public:
  PythonTask(std::string name, double gain, double weight, nb::callable rows, bool constraint, bool objective,
             bool needs_com, std::string unit)
      : Task(std::move(name), gain, weight), callback(std::move(rows)), unit_(std::move(unit)) {
    this->constraint = constraint, this->objective = objective, this->com = needs_com;
  }
  nb::callable callback;

  /// Its row counts are its Python builder's (wbc.core.tasks.PythonTask.n_rows).
  std::pair<int, int> counts(const Robot&, int) const override { return {0, 0}; }
  const char* unit() const override { return unit_.c_str(); }
  void rows(Context& ctx, Rows& out) override {
    const StepView view{&ctx, call_, ++*call_};
    struct Expire {   // the view expires when the call ends, by return or by exception
      long& call;
      ~Expire() { ++call; }
    } expire{*call_};
    nb::object got = callback(view);
    auto [A, b, C, d] = nb::cast<std::tuple<Mat, Vec, Mat, Vec>>(got);
    const int nj = ctx.robot->nj;
    if (A.cols() != nj || C.cols() != nj || A.rows() != b.size() || C.rows() != d.size())
      throw std::invalid_argument("task '" + name + "': rows of shapes A " + std::to_string(A.rows()) + "x" +
                                  std::to_string(A.cols()) + ", b " + std::to_string(b.size()) + ", C " +
                                  std::to_string(C.rows()) + "x" + std::to_string(C.cols()) + ", d " +
                                  std::to_string(d.size()) + ", expected " + std::to_string(nj) +
                                  " columns and one b (d) per row of A (C)");
    out.A = std::move(A);
    out.b = std::move(b);
    out.C = std::move(C);
    out.d = std::move(d);
  }

 private:
  std::string unit_;
  std::shared_ptr<long> call_ = std::make_shared<long>(0);
};

}  // namespace

WBC_BIND_TASK(bind_python_task) {
  using namespace nb::literals;
  nb::class_<SnapView>(m, "SnapView", "The step's snapshot: copies of the kernel's arrays, named as in snapshot.hpp.")
      .def_prop_ro("q", [](const SnapView& v) { return Vec(Eigen::Map<const Vec>(v.ctx().q, v.ctx().robot->nq)); })
      .def_prop_ro("R", [](const SnapView& v) { return Mat3(v.ctx().snap->R); })
      .def_prop_ro("p", [](const SnapView& v) { return Vec3(v.ctx().snap->p); })
      .def_prop_ro("r", [](const SnapView& v) { return Mat(v.ctx().snap->r); })
      .def_prop_ro("J_rtheta", [](const SnapView& v) { return Mat(v.ctx().snap->J_rtheta); })
      .def_prop_ro("l", [](const SnapView& v) { return Vec(v.ctx().snap->l); })
      .def_prop_ro("J_lr", [](const SnapView& v) { return Mat(v.ctx().snap->J_lr); })
      .def_prop_ro("J_rp", [](const SnapView& v) { return Mat(v.ctx().snap->J_rp); })
      .def_prop_ro("J_rp_pinv", [](const SnapView& v) { return Mat(v.ctx().snap->J_rp_pinv); })
      .def_prop_ro("x", [](const SnapView& v) { return Vec(v.ctx().snap->x); })
      .def_prop_ro("depth", [](const SnapView& v) { return Vec(v.ctx().snap->depth); })
      .def_prop_ro("J_xp", [](const SnapView& v) { return Mat(v.ctx().snap->J_xp); })
      .def_prop_ro("J_xr", [](const SnapView& v) { return Mat(v.ctx().snap->J_xr); })
      .def_prop_ro("J_xq", [](const SnapView& v) { return Mat(v.ctx().snap->J_xq); })
      .def_prop_ro("J_x", [](const SnapView& v) { return Mat(v.ctx().snap->Jx()); })
      .def_prop_ro("com", [](const SnapView& v) { return Vec3(v.ctx().snap->com); })
      .def_prop_ro("J_com", [](const SnapView& v) { return Mat(v.ctx().snap->J_com); });
  nb::class_<StepView>(m, "StepView", "What a Python task reads at one step (wbc.core.tasks.PythonTask).")
      .def_prop_ro("snap", [](const StepView& v) { return SnapView{v}; })
      .def_prop_ro("x", [](const StepView& v) {
        return Vec(Eigen::Map<const Vec>(v.ctx().x, v.ctx().snap->x.size()));
      })
      .def_prop_ro("x_d", [](const StepView& v) {
        return Vec(Eigen::Map<const Vec>(v.ctx().x_d, v.ctx().snap->x.size()));
      })
      .def_prop_ro("l_d", [](const StepView& v) {
        return Vec(Eigen::Map<const Vec>(v.ctx().l_d, v.ctx().snap->l.size()));
      })
      .def_prop_ro("footholds", [](const StepView& v) {
        return Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>(
            Eigen::Map<const RowPoints>(v.ctx().holds, v.ctx().robot->n_feet(), 3));
      })
      .def_prop_ro("dt", [](const StepView& v) { return v.ctx().dt; });
  nb::class_<PythonTask, Task>(m, "PythonTask")
      .def(nb::init<std::string, double, double, nb::callable, bool, bool, bool, std::string>(), "name"_a, "gain"_a,
           "weight"_a, "rows"_a, "constraint"_a, "objective"_a, "needs_com"_a, "unit"_a);
}

}  // namespace wbc
