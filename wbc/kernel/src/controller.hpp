// A compiled control step (snapshot + every task's rows + solve) and the closed-chain step of
// wbc.lab.sim, with their outputs in buffers allocated once (Python reads them as numpy views).
#pragma once

#include "checks.hpp"
#include "kinematics.hpp"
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

/// The solver a controller is built for: the closed form (eq. 14 where the stack's flags allow
/// it and `use_eq14`, else the recursive null space) or the strict HQP.
enum class SolverKind { ClosedForm, Hqp };

/// The form a controller's solve takes (decided once, from the solver and the stack's flags).
enum class Form { Eq14, RecursiveNullSpace, Hqp };

struct ControllerSettings {
  SolverKind solver = SolverKind::Hqp;
  bool use_eq14 = true;             // ClosedForm: eq. 14 where the stack allows it
  double rtol = 1e-6;               // rank tolerance: eq. 14's vision term, the null space, the HQP
  double tol = 1e-6;                // an inequality within tol of its bound counts as active
  double leg_singular_rtol = 0.1;   // eq. 14: a leg's inverse is damped below this s_min / s_max
  std::shared_ptr<ExternalQP> external;   // Hqp: the levels' QP solver (none: the active-set method)
};

class Controller;

/// One step's outputs, copied out of the controller (they stay valid after its next step):
/// what wbc.core.solvers.report.StackSolution reads, its level reports only when asked for.
/// One made by Controller::lazy_outputs holds u and is filled from the controller's buffers on
/// first read (`ensure`), or by the controller before its next solve overwrites them.
struct StepOutputs {
  Vec u, xdot, residual, violation;
  Eigen::VectorXi active, status, equalities, inequalities;
  Eigen::Array<bool, Eigen::Dynamic, 1> met, damped;
  Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor> certificate;
  std::vector<std::string> messages;                          // per level: a failed QP's message
  std::vector<std::vector<std::pair<int, int>>> conflicts;    // per level: (task, row) left violated
  std::vector<std::vector<std::string>> conflict_names;       // per level: what each of those rows bounds
  std::vector<std::vector<std::pair<std::string, double>>> proximity;   // per level: watched pairs, distance (m)
  const Controller* source = nullptr;                         // not filled yet: the controller that holds them
  inline void ensure();
};

class Controller {
 public:
  /// `levels`: the stack, highest priority first; n_points target points per camera. Each task
  /// is prepared for the robot (Task::prepare: std::invalid_argument for a bad parameter).
  Controller(std::shared_ptr<const Robot> robot, std::vector<Level> levels, ControllerSettings settings, int n_points);

  /// The kinematics at configuration q with target points (p x 3, ground frame, m): the
  /// snapshot, the model's features x_model (px) and the distances l (m).
  void sense(const Eigen::Ref<const Vec>& q, const Eigen::Ref<const RowPoints>& points) {
    const InUse busy(busy_);
    require_finite(q.data(), q.size(), "q");
    require_coordinates(points.data(), points.size(), "points");
    q_ = q;
    Snapshot& s = kin_.compute(q, points);
    l = s.l;
    x_model = s.x;
    if (J_xp_given_.size()) {   // an estimate instead of the model's image Jacobian
      s.J_xp = J_xp_given_;
      s.J_xr.noalias() = s.J_xp * s.J_rp_pinv;
    }
  }

  /// An image Jacobian J_xp (m x 6: px/s per base velocity [p-dot; omega] in the ground frame,
  /// m/s and rad/s) that replaces the model's from the next sense on, J_xr = J_xp J_rp^+ with
  /// it (an on-line estimate); an empty matrix goes back to the model's. Refused where a camera
  /// rides on a link: its features move with the joints too, which J_xp does not hold.
  void set_image_jacobian(const Eigen::Ref<const Mat>& J) {
    for (const Camera& c : rob_->cameras)
      if (J.size() && c.on_link())
        throw std::invalid_argument("an estimated image Jacobian J_xp (per base velocity) cannot stand for camera '" +
                                    c.name + "', which rides on a link (its image moves with the joints too): "
                                    "expected cameras on the base");
    J_xp_given_ = J;
  }

  /// What the law servoes to, kept until changed: x_d desired features (px), l_d desired
  /// distances (m), holds the footholds (n x 3 row-major, ground frame, m), dt the period (s).
  void set_references(const double* x_d, const double* l_d, const double* holds, double dt) {
    const InUse busy(busy_);
    require_finite(x_d, x_model.size(), "x_d");
    require_finite(l_d, l.size(), "l_d");
    require_coordinates(holds, 3 * rob_->n_feet(), "footholds");
    if (!(dt > 0 && std::isfinite(dt))) throw BadInput("dt = " + std::to_string(dt) + " s: expected a positive period");
    x_d_ = Eigen::Map<const Vec>(x_d, x_model.size());
    l_d_ = Eigen::Map<const Vec>(l_d, l.size());
    holds_ = Eigen::Map<const Vec>(holds, 3 * rob_->n_feet());
    dt_ = dt;
  }

  // not copied: its solvers hold warm starts and buffers of their own
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;
  ~Controller() { detach(); }

  bool has_references() const { return dt_ > 0; }

  /// The footholds alone (n x 3 row-major, ground frame, m): the references' part a State
  /// carries, set at every step; x_d, l_d and dt stay as set_references left them.
  void set_footholds(const double* holds) {
    require_coordinates(holds, 3 * rob_->n_feet(), "footholds");
    holds_ = Eigen::Map<const Vec>(holds, 3 * rob_->n_feet());
  }

  /// The last step's outputs, copied.
  StepOutputs outputs() const {
    StepOutputs o{u, xdot, residual, violation, active, status, equalities, inequalities, met, damped, certificate,
                  {}, {}, {}, {}};
    const std::size_t L = outcomes_.size();
    o.messages.reserve(L);
    o.conflicts.reserve(L);
    o.conflict_names.resize(L);
    o.proximity.resize(L);
    for (std::size_t i = 0; i < L; ++i) {   // names from the tasks as this step left them
      const auto& oc = outcomes_[i];
      const auto& tasks = levels_spec_[i].tasks;
      o.messages.push_back(oc.message);
      o.conflicts.push_back(oc.conflicts);
      for (const auto& [t, row] : oc.conflicts)
        o.conflict_names[i].push_back(tasks[t]->row_name(row, *rob_, static_cast<int>(x_model.size())));
      for (const auto& t : tasks) t->proximity(*rob_, o.proximity[i]);
    }
    return o;
  }

  /// The last step's outputs for a caller that may keep them, without copying what it may not
  /// read: u now, the rest on first read (StepOutputs::ensure) or, while the caller holds them,
  /// before the next solve; an object no caller holds any more is reused.
  std::shared_ptr<StepOutputs> lazy_outputs() {
    if (!lazy_ || lazy_.use_count() > 1) lazy_ = std::make_shared<StepOutputs>();
    lazy_->u = u;
    lazy_->source = this;
    return lazy_;
  }

  /// Marks a controller busy for the length of a call: a second caller while it is (another
  /// thread entering during a Python task's callback) is refused, never served half a step.
  struct InUse {
    explicit InUse(bool& flag) : flag_(flag) {
      if (flag_) throw BadInput("this controller is in use by another call (another thread?): expected one caller at a time");
      flag_ = true;
    }
    ~InUse() { flag_ = false; }
    bool& flag_;
  };

  /// sense, then solve: one full control step for features x measured at q.
  void step(const Eigen::Ref<const Vec>& q, const Eigen::Ref<const RowPoints>& points, const double* x) {
    sense(q, points);
    solve(x);
  }

  /// Every task's rows and the solve at the sensed state, for the features x the law uses (px,
  /// NaN: not measured) and the references of set_references.
  void solve(const double* x);

  /// The rows of level `level` at the sensed state for features x (px): what solve() builds
  /// (for tests and for solvers outside the kernel). Valid until the next call.
  const Rows& level_rows_at(int level, const double* x) {
    Context ctx{&kin_.snapshot(), rob_.get(), x, x_d_.data(), l_d_.data(), holds_.data(), q_.data(), dt_};
    level_rows(levels_spec_.at(level), ctx, rows_[level], work_);
    return rows_[level];
  }

  /// u brought into the model's box of the last solve (solvers.hpp, confine), for a command
  /// that adds to the law's after it.
  void confine_to_box(Vec& u) const {
    if (box_lo_.size() != u.size()) throw BadInput("confine: no solve yet: expected a step first");
    confine(*rob_, box_lo_, box_hi_, u);
  }

  const std::string& message(int level) const { return outcomes_.at(level).message; }
  /// The level's conflicting inequality rows of the last step: (task in the level, its row).
  const std::vector<std::pair<int, int>>& conflicts(int level) const { return outcomes_.at(level).conflicts; }
  Kinematics& kinematics() { return kin_; }
  Form form() const { return form_; }
  const std::vector<Level>& levels() const { return levels_spec_; }

  // outputs of the last step
  Vec u, xdot, l, x_model, residual, violation;
  Eigen::VectorXi active, status, equalities, inequalities;
  Eigen::Array<bool, Eigen::Dynamic, 1> met, damped;
  // per joint: its command at a bound of the model's box (its velocity limit, or the rate that
  // reaches a position limit in one period: solvers.hpp, model_box)
  Eigen::Array<bool, Eigen::Dynamic, 1> limited;
  // per level: the QP's certificate (stationarity, violation, smallest multiplier,
  // complementarity, gradient scale), zeros where no QP ran
  Eigen::Matrix<double, Eigen::Dynamic, 5, Eigen::RowMajor> certificate;
  int stance_rank = -1, vision_rank = -1;

 private:
  std::shared_ptr<const Robot> rob_;
  std::vector<Level> levels_spec_;
  ControllerSettings settings_;
  Form form_ = Form::Hqp;
  Eq14 law_{};                           // Form::Eq14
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
  Vec box_lo_, box_hi_;                  // the model's box on u at this step (model_box)
  double dt_ = 0.0;
  Mat J_xp_given_;                       // set_image_jacobian (empty: the model's)
  bool busy_ = false;                    // a call is under way (InUse)
  std::shared_ptr<StepOutputs> lazy_;    // the last lazy_outputs (filled by detach if still held)

  /// Before the buffers change (a solve, the end): the outputs a caller holds are filled.
  void detach() {
    if (lazy_ && lazy_->source) {
      if (lazy_.use_count() > 1) *lazy_ = outputs();   // (outputs() leaves source null: filled)
      lazy_->source = nullptr;
    }
  }
};

inline void StepOutputs::ensure() {
  if (source) *this = source->outputs();
}

/// The closed-chain step of wbc.State.integrate: each joint moves by u dt (a bounded one stopped at
/// its limits; a continuous one's (cos, sin) rotated, as Pinocchio's integrate does), then a
/// floating base's pose is the Kabsch fit of the feet (from the joints) onto the footholds.
class Chain {
 public:
  explicit Chain(std::shared_ptr<const Robot> robot)
      : rob_(std::move(robot)), kin_(rob_, 0), r_(rob_->n_feet(), 3) {
    q.setZero(rob_->nq);
    feet.setZero(rob_->n_feet(), 3);
    at_limit.setZero(rob_->nj);
  }

  /// q_next into `q`, the feet in the ground frame into `feet`, the joints stopped into at_limit.
  void step(const Eigen::Ref<const Vec>& q_in, const Eigen::Ref<const Vec>& u, double dt,
            const Eigen::Ref<const RowPoints>& holds) {
    const int nj = rob_->nj;
    require_finite(q_in.data(), q_in.size(), "q");
    require_finite(u.data(), u.size(), "u");
    if (!(dt > 0 && std::isfinite(dt))) throw BadInput("dt = " + std::to_string(dt) + " s: expected a positive period");
    require_coordinates(holds.data(), holds.size(), "footholds");
    q = q_in;
    for (int j = 0; j < nj; ++j) {
      const int i = rob_->column_q[j];
      if (rob_->continuous[j]) {   // Pinocchio's integrate of a continuous joint, its renormalisation too
        const double c = std::cos(u[j] * dt), s = std::sin(u[j] * dt);
        const double ca = q_in[i], sa = q_in[i + 1];
        q[i] = c * ca - s * sa;
        q[i + 1] = s * ca + c * sa;
        const double scale = (3.0 - (q[i] * q[i] + q[i + 1] * q[i + 1])) / 2.0;
        q[i] *= scale;
        q[i + 1] *= scale;
        at_limit[j] = false;
        continue;
      }
      const double th = q_in[i] + u[j] * dt;
      at_limit[j] = th < rob_->lower[j] || th > rob_->upper[j];
      q[i] = std::min(std::max(th, rob_->lower[j]), rob_->upper[j]);
    }
    fit(holds);
  }

  /// The base of `q` refitted onto the footholds (R, p = argmin sum ||p + R r_i - f_i||^2); a
  /// fixed base has no feet and nothing to fit.
  void fit(const Eigen::Ref<const RowPoints>& holds) {
    if (!rob_->floating) return;
    kin_.feet_in_base(q.tail(rob_->nq - 7), r_);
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
