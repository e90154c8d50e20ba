// A level's rows, the registry of the task types' declarations (task_type.hpp) and of the
// Python task's binding (bind.hpp).
#include "bind.hpp"
#include "checks.hpp"
#include "task_type.hpp"

namespace wbc {

void require_rows(const Rows& r, const std::string& task) {
  auto bad = [&](const char* what, Eigen::Index i, double v) {
    throw SolveFailure("task '" + task + "' gave " + entry_text(what, i, v) +
                       ": expected finite rows (A, b, C finite; d finite or +inf)");
  };
  for (Eigen::Index i = 0; i < r.A.size(); ++i)
    if (!std::isfinite(r.A.data()[i])) bad("A", i, r.A.data()[i]);
  for (Eigen::Index i = 0; i < r.b.size(); ++i)
    if (!std::isfinite(r.b[i])) bad("b", i, r.b[i]);
  for (Eigen::Index i = 0; i < r.C.size(); ++i)
    if (!std::isfinite(r.C.data()[i])) bad("C", i, r.C.data()[i]);
  for (Eigen::Index i = 0; i < r.d.size(); ++i)
    if (std::isnan(r.d[i]) || r.d[i] == -std::numeric_limits<double>::infinity()) bad("d", i, r.d[i]);
}

void level_rows(const Level& level, Context& ctx, Rows& out, Rows& work) {
  const int nj = ctx.robot->nj;
  if (level.tasks.size() == 1 && level.tasks[0]->weight == 1.0) {
    out.clear(nj);
    level.tasks[0]->rows(ctx, out);
    require_rows(out, level.tasks[0]->name);
    out.task_inequalities.assign(1, static_cast<int>(out.d.size()));
    return;
  }
  out.task_inequalities.clear();
  out.clear(nj);
  double unreachable2 = 0.0;
  for (const auto& t : level.tasks) {
    work.clear(nj);
    t->rows(ctx, work);
    require_rows(work, t->name);
    const double w = std::sqrt(t->weight);
    const Eigen::Index r0 = out.A.rows(), c0 = out.C.rows();
    out.A.conservativeResize(r0 + work.A.rows(), nj);
    out.b.conservativeResize(r0 + work.b.size());
    out.A.bottomRows(work.A.rows()) = w * work.A;
    out.b.tail(work.b.size()) = w * work.b;
    out.C.conservativeResize(c0 + work.C.rows(), nj);
    out.d.conservativeResize(c0 + work.d.size());
    out.C.bottomRows(work.C.rows()) = w * work.C;
    out.d.tail(work.d.size()) = w * work.d;
    out.task_inequalities.push_back(static_cast<int>(work.d.size()));
    unreachable2 += (work.unreachable * w) * (work.unreachable * w);
  }
  out.unreachable = std::sqrt(unreachable2);
}

namespace {
/// The functions of kind F registered from the task files' static initialisers (a
/// function-local static: safe from any of them).
template <class F>
std::vector<F>& registered() {
  static std::vector<F> all;
  return all;
}

template <class F>
int add(F f) {
  registered<F>().push_back(f);
  return static_cast<int>(registered<F>().size());
}
}  // namespace

int register_task_binder(TaskBinder binder) { return add(binder); }
int register_task_type(TaskTypeFn declare) { return add(declare); }

void bind_tasks(nanobind::module_& m) {
  for (TaskBinder b : registered<TaskBinder>()) b(m);
}

const std::vector<TaskType>& task_types() {
  static const std::vector<TaskType> all = [] {
    std::vector<TaskType> out;
    for (TaskTypeFn declare : registered<TaskTypeFn>()) out.push_back(declare());
    return out;
  }();
  return all;
}

const TaskType& task_type(const std::string& kind) {
  for (const TaskType& t : task_types())
    if (t.kind == kind) return t;
  throw BadInput("unknown task type '" + kind + "'");
}

}  // namespace wbc
