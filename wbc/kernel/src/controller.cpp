// The controller's construction (its form, from the solver and the tasks' flags) and its solve.
#include "controller.hpp"

namespace wbc {

namespace {

/// Prepares every task for the robot and gathers what they read from the snapshot.
Needs prepare(const std::vector<Level>& levels, const Robot& robot, int n_points) {
  Needs needs;
  const int m = 2 * n_points * static_cast<int>(robot.cameras.size());
  for (const Level& lvl : levels) {
    if (lvl.tasks.empty()) throw std::invalid_argument("a level without tasks: expected at least one task");
    for (const auto& t : lvl.tasks) {
      if (!t) throw std::invalid_argument("a level holds None: expected tasks");
      t->prepare_for(robot, m, needs);
    }
  }
  return needs;
}

}  // namespace

Controller::Controller(std::shared_ptr<const Robot> robot, std::vector<Level> levels, ControllerSettings settings,
                       int n_points)
    : rob_(std::move(robot)), levels_spec_(std::move(levels)), settings_(settings),
      kin_(rob_, n_points, prepare(levels_spec_, *rob_, n_points)) {
  const int L = static_cast<int>(levels_spec_.size()), m = kin_.n_features();
  if (settings_.solver == SolverKind::Hqp)
    form_ = Form::Hqp;
  // eq. 14's vision moves the base alone, and it inverts each leg on its own
  else if (settings_.use_eq14 && !rob_->link_cameras() && !rob_->shared_legs &&
           eq14_law(levels_spec_, m, settings_.rtol, settings_.leg_singular_rtol, law_))
    form_ = Form::Eq14;
  else
    form_ = Form::RecursiveNullSpace;
  u.setZero(rob_->nj);
  xdot.setZero(m);
  l.setZero(rob_->pairs.size());
  x_model.setZero(m);
  residual.setZero(L);
  violation.setZero(L);
  active.setZero(L);
  status.setZero(L);
  equalities.setZero(L);
  inequalities.setZero(L);
  met.setZero(L);
  damped.setZero(rob_->legs.size());
  limited.setZero(rob_->nj);
  rows_.resize(L);
  outcomes_.resize(L);
  factors_.resize(L);
  qps_.resize(L);
  levels_.resize(L);
  certificate.setZero(L, 5);
  built_.assign(L, 1);
  set_.rtol = settings_.rtol;
  set_.external = settings_.external.get();
}

void Controller::solve(const double* x) {
  const InUse busy(busy_);
  require_features(x, x_model.size(), "x");
  detach();
  Snapshot& s = kin_.snapshot();
  Context ctx{&s, rob_.get(), x, x_d_.data(), l_d_.data(), holds_.data(), q_.data(), dt_};
  const bool eq = form_ == Form::Eq14;
  const std::size_t L = levels_spec_.size();
  // eq. 14 works on the snapshot directly: only the levels it ignores (inequalities) need rows
  for (std::size_t i = 0; i < L; ++i) {
    built_[i] = !eq || levels_spec_[i].has_inequalities();
    if (built_[i]) level_rows(levels_spec_[i], ctx, rows_[i], work_);
  }
  // the solve and the reports: no heap once warm (tests/test_allocations.py counts it)
  const AllocProbe probe;
  damped_.assign(rob_->legs.size(), 0);
  stance_rank = vision_rank = -1;
  // the model's own limits bound every command of every form (solvers.hpp, model_box)
  model_box(*rob_, q_.data(), dt_, box_lo_, box_hi_);
  switch (form_) {
    case Form::Eq14: {
      const LawOutcome o = eq14(law_, ctx, eq14_, u, damped_);
      stance_rank = o.stance_rank;
      vision_rank = o.vision_rank;
      leg_smin_ = o.leg_smin;
      confine(*rob_, box_lo_, box_hi_, u);
      break;
    }
    case Form::RecursiveNullSpace:
      recursive_null_space(rows_, settings_.rtol, u);
      confine(*rob_, box_lo_, box_hi_, u);
      break;
    case Form::Hqp:
      hqp(set_, levels_spec_, rows_, box_lo_, box_hi_, factors_, qps_, levels_, keptC_, keptd_, u, outcomes_);
      // the QP meets a bound to its rounding (~1e-16 of it, either side): the command sent is
      // within the box exactly (a larger excursion would be a solver's error, which the tests'
      // oracle cascade would see)
      u = u.cwiseMax(box_lo_).cwiseMin(box_hi_);
      break;
  }
  for (Eigen::Index j = 0; j < u.size(); ++j) {   // the joints the box holds at a bound
    const double eps = settings_.tol * std::max(1.0, rob_->velocity[j]);
    limited[j] = u[j] >= box_hi_[j] - eps || u[j] <= box_lo_[j] + eps;
  }
  rdot_.noalias() = s.J_rtheta * u;
  for (std::size_t i = 0; i < L; ++i) {
    LevelOutcome& oc = outcomes_[i];
    if (!built_[i] && !rate_report(levels_spec_[i], ctx, u, rdot_, leg_smin_, oc)) {
      level_rows(levels_spec_[i], ctx, rows_[i], work_);
      built_[i] = true;
    }
    if (built_[i]) {
      if (form_ != Form::Hqp) oc.status = rows_[i].d.size() ? Ignored : Solved;
      report(levels_spec_[i], rows_[i], u, settings_.tol, oc, levels_[i].residual, levels_[i].gap);
    }
    residual[i] = oc.residual;
    violation[i] = oc.violation;
    active[i] = oc.active;
    status[i] = oc.status;
    met[i] = oc.met;
    equalities[i] = oc.equalities;
    inequalities[i] = oc.inequalities;
    const Certificate& ce = oc.certificate;
    certificate.row(i) << ce.stationarity, ce.violation, ce.dual_min, ce.complementarity, ce.scale;
  }
  for (std::size_t i = 0; i < damped_.size(); ++i) damped[i] = damped_[i];
  if (rob_->link_cameras()) xdot.noalias() = s.Jx() * u;
  else xdot.noalias() = s.J_xr * rdot_;
  // the last guard: every input and row was checked, so this names what is left (the snapshot)
  for (Eigen::Index j = 0; j < u.size(); ++j)
    if (!std::isfinite(u[j]))
      throw SolveFailure("the command " + entry_text("u", j, u[j]) + " rad/s is not finite (the kinematics at q: " +
                         (s.J_rtheta.allFinite() && s.J_xr.allFinite() ? "finite" : "non-finite") +
                         "): expected a finite command");
}

}  // namespace wbc
