// A compiled control step (snapshot + every task's rows + solve) and the closed-chain step of
// wbc.sim, with their outputs in buffers allocated once (Python reads them as numpy views).
#pragma once

#include "solvers.hpp"

#include <memory>

// A probe for tests/test_allocations.py: where a heap-counting library is preloaded (it defines
// this symbol), the step switches its count on and off; elsewhere the weak symbol is null and
// the probe costs one test of a pointer.
extern "C" __attribute__((weak)) void wbc_alloc_probe(int on);

namespace wbc {

/// Counts the heap allocations of a scope under the test probe (wbc_alloc_probe).
struct AllocProbe {
  AllocProbe() { if (wbc_alloc_probe) wbc_alloc_probe(1); }
  ~AllocProbe() { if (wbc_alloc_probe) wbc_alloc_probe(0); }
};

enum class SolverKind { Eq14 = 0, RecursiveNullSpace = 1, Hqp = 2 };

struct ControllerSpec {
  SolverKind solver;
  std::vector<LevelSpec> levels;
  Eq14 law{};            // SolverKind::Eq14
  double rtol = 1e-6;    // recursive null space / HQP rank tolerance
  double tol = 1e-6;     // a level is met when residual and violation are below this
};

class Controller {
 public:
  Controller(std::shared_ptr<const Robot> robot, ControllerSpec spec, int n_points)
      : rob_(std::move(robot)), spec_(std::move(spec)), kin_(*rob_, n_points) {
    const int L = static_cast<int>(spec_.levels.size()), m = kin_.n_features();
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
    rows_.resize(L);
    outcomes_.resize(L);
    factors_.resize(L);
    qps_.resize(L);
    levels_.resize(L);
    certificate.setZero(L, 5);
    built_.assign(L, 1);
    set_.rtol = spec_.rtol;
  }

  /// The kinematics at configuration q with target points (p x 3, ground frame, m): the
  /// snapshot, the model's features x_model (px) and the distances l (m).
  void sense(const Eigen::Ref<const Vec>& q, const Eigen::Ref<const RowPoints>& points) {
    q_ = q;
    Snapshot& s = kin_.compute(q, points);
    l = s.l;
    x_model = s.x;
  }

  /// What the law servoes to, kept until changed: x_d desired features (px), l_d desired
  /// distances (m), holds the footholds (n x 3 row-major, ground frame, m), dt the period (s).
  void set_references(const double* x_d, const double* l_d, const double* holds, double dt) {
    x_d_ = Eigen::Map<const Vec>(x_d, x_model.size());
    l_d_ = Eigen::Map<const Vec>(l_d, l.size());
    holds_ = Eigen::Map<const Vec>(holds, 3 * rob_->n_feet());
    dt_ = dt;
  }

  // not copied: its solvers hold warm starts and buffers of their own
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;

  bool has_references() const { return dt_ > 0; }

  /// sense, then solve: one full control step for features x measured at q.
  void step(const Eigen::Ref<const Vec>& q, const Eigen::Ref<const RowPoints>& points, const double* x) {
    sense(q, points);
    solve(x);
  }

  /// Every task's rows and the solve at the sensed state, for the features x the law uses (px,
  /// NaN: not measured) and the references of set_references.
  void solve(const double* x) {
    Snapshot& s = kin_.snapshot();
    Context ctx{&s, x, x_d_.data(), l_d_.data(), holds_.data(), q_.data(), dt_};
    const bool eq = spec_.solver == SolverKind::Eq14;
    // eq. 14 works on the snapshot directly: only the levels it ignores (inequalities) need rows
    for (std::size_t i = 0; i < spec_.levels.size(); ++i) {
      built_[i] = !eq || has_inequalities(spec_.levels[i]);
      if (built_[i]) level_rows(*rob_, spec_.levels[i], ctx, rows_[i], work_);
    }
    // the solve and the reports: no heap once warm (tests/test_allocations.py counts it)
    const AllocProbe probe;
    damped_.assign(rob_->legs.size(), 0);
    stance_rank = vision_rank = -1;
    switch (spec_.solver) {
      case SolverKind::Eq14: {
        const LawOutcome o = eq14(*rob_, spec_.law, ctx, eq14_, u, damped_);
        stance_rank = o.stance_rank;
        vision_rank = o.vision_rank;
        leg_smin_ = o.leg_smin;
        break;
      }
      case SolverKind::RecursiveNullSpace:
        recursive_null_space(rows_, spec_.rtol, u);
        break;
      case SolverKind::Hqp:
        hqp(set_, spec_.levels, rows_, rob_->nj, factors_, qps_, levels_, keptC_, keptd_, u, outcomes_);
        break;
    }
    rdot_.noalias() = s.J_rtheta * u;
    for (std::size_t i = 0; i < spec_.levels.size(); ++i) {
      LevelOutcome& oc = outcomes_[i];
      if (!built_[i] && !eq14_report(*rob_, spec_.levels[i], ctx, u, rdot_, leg_smin_, eq14_, oc)) {
        level_rows(*rob_, spec_.levels[i], ctx, rows_[i], work_);
        built_[i] = true;
      }
      if (built_[i]) {
        if (spec_.solver != SolverKind::Hqp) oc.status = rows_[i].d.size() ? Ignored : Solved;
        report(spec_.levels[i], rows_[i], u, spec_.tol, oc, levels_[i].residual, levels_[i].gap);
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
    xdot.noalias() = s.J_xr * rdot_;
  }

  const std::string& message(int level) const { return outcomes_.at(level).message; }
  /// The level's conflicting inequality rows of the last step: (task in the level, its row).
  const std::vector<std::pair<int, int>>& conflicts(int level) const { return outcomes_.at(level).conflicts; }
  Kinematics& kinematics() { return kin_; }

  // outputs of the last step
  Vec u, xdot, l, x_model, residual, violation;
  Eigen::VectorXi active, status, equalities, inequalities;
  Eigen::Array<bool, Eigen::Dynamic, 1> met, damped;
  // per level: the QP's certificate (stationarity, violation, smallest multiplier,
  // complementarity, gradient scale), zeros where no QP ran
  Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor> certificate;
  int stance_rank = -1, vision_rank = -1;

 private:
  std::shared_ptr<const Robot> rob_;
  ControllerSpec spec_;
  Kinematics kin_;
  HqpSettings set_;
  std::vector<Rows> rows_;
  Rows work_;
  std::vector<LevelOutcome> outcomes_;
  std::vector<RankRevealing> factors_;   // one per level (HQP), reused step to step
  std::vector<ActiveSetLS> qps_;         // one per level (HQP): warm-started from the last step
  std::vector<LevelWork> levels_;        // one per level (HQP): its buffers
  Mat keptC_;                            // the HQP's inequalities of the levels solved so far
  Vec keptd_;
  Eq14Work eq14_;                        // eq. 14's buffers (and its vision term's factorisation)
  std::vector<char> built_;              // which levels' rows this step built
  Vec rdot_;                             // J_rtheta u
  double leg_smin_ = 0.0;                // eq. 14's smallest leg singular value (eq14_report)
  std::vector<char> damped_;
  Vec q_, x_d_, l_d_, holds_;
  double dt_ = 0.0;
};

/// The closed-chain step of wbc.sim.ClosedChain: theta += u dt (stopped at the joint limits),
/// then the base pose is the Kabsch fit of the feet (from the joint angles) onto the footholds.
class Chain {
 public:
  explicit Chain(std::shared_ptr<const Robot> robot)
      : rob_(std::move(robot)), kin_(*rob_, 0), r_(rob_->n_feet(), 3) {
    q.setZero(rob_->model.nq);
    feet.setZero(rob_->n_feet(), 3);
    at_limit.setZero(rob_->nj);
  }

  /// q_next into `q`, the feet in the ground frame into `feet`, the joints stopped into at_limit.
  void step(const Eigen::Ref<const Vec>& q_in, const Eigen::Ref<const Vec>& u, double dt,
            const Eigen::Ref<const RowPoints>& holds) {
    const int nj = rob_->nj;
    q = q_in;
    for (int j = 0; j < nj; ++j) {
      double th = q_in[7 + j] + u[j] * dt;
      at_limit[j] = th < rob_->lower[j] || th > rob_->upper[j];
      q[7 + j] = std::min(std::max(th, rob_->lower[j]), rob_->upper[j]);
    }
    fit(holds);
  }

  /// The base of `q` refitted onto the footholds (R, p = argmin sum ||p + R r_i - f_i||^2).
  void fit(const Eigen::Ref<const RowPoints>& holds) {
    kin_.feet_in_base(q.tail(rob_->nj), r_);
    const Eigen::RowVector3d rc = r_.colwise().mean(), fc = holds.colwise().mean();
    const Mat3 H = (r_.rowwise() - rc).transpose() * (holds.rowwise() - fc);
    Eigen::JacobiSVD<Mat3> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Mat3 V = svd.matrixV(), U = svd.matrixU();
    const double d = (V * U.transpose()).determinant() < 0 ? -1.0 : 1.0;
    const Mat3 R = V * Eigen::Vector3d(1.0, 1.0, d).asDiagonal() * U.transpose();
    const Vec3 p = fc.transpose() - R * rc.transpose();
    const Eigen::Quaterniond quat(R);
    q.head<3>() = p;
    q.segment<4>(3) = quat.coeffs();   // x, y, z, w: Pinocchio's XYZQUAT
    feet = (r_ * R.transpose()).rowwise() + p.transpose();
  }

  Vec q;
  RowPoints feet;
  Eigen::Array<bool, Eigen::Dynamic, 1> at_limit;

 private:
  std::shared_ptr<const Robot> rob_;
  Kinematics kin_;
  Mat r_;
};

}  // namespace wbc
