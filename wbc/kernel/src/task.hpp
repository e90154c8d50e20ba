// The unit of a stack: a task turns the step's context into equalities A u = b (a least-squares
// objective at its level) and/or inequalities C u <= d in joint-rate space u (rad/s). Each task
// type is one class (tasks/*.cpp) that declares itself (task_type.hpp: wbc.core.tasks derives
// its Python class from the declaration); the solvers read only its rows and its flags
// (is_constraint, is_objective, eq14_term). docs/adding-a-task.md walks through adding one.
#pragma once

#include "snapshot.hpp"

#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

namespace wbc {

/// A u = b, C u <= d, and the norm of the right-hand side no u can reach (a task that hands
/// over a compressed, rank-safe form of its equations); `task_inequalities`: how many rows of C
/// each of the level's tasks gave, in order.
struct Rows {
  Mat A, C;
  Vec b, d;
  double unreachable = 0.0;
  std::vector<int> task_inequalities;

  /// No rows, nj columns.
  void clear(int nj) {
    A.resize(0, nj);
    b.resize(0);
    C.resize(0, nj);
    d.resize(0);
    unreachable = 0.0;
  }
};

/// What a task may read at one step.
struct Context {
  Snapshot* snap;
  const Robot* robot;
  const double* x;       // measured features the law uses, px (NaN: not measured)
  const double* x_d;     // desired features, px
  const double* l_d;     // desired distances, m
  const double* holds;   // footholds (n x 3, row-major), ground frame, m
  const double* q;       // configuration (nq)
  double dt;             // control period, s
};

/// The part a task can play in eq. 14's closed form (the solver is eq. 14 only where the stack's
/// levels are exactly [Stance] / [Vision over every feature] / optionally [FootRates], each a
/// single task of weight 1, plus inequality-only levels it cannot honour).
enum class Eq14Role { None, Stance, Vision, FootRates };

struct Eq14Term {
  Eq14Role role = Eq14Role::None;
  double gain = 0.0;                          // K_l or K_x, 1/s
  double rtol = 0.0;                          // Stance: the rank cut of J_lr
  const std::vector<int>* features = nullptr;   // Vision: the features it servoes
};

/// A level is met when its residual is at most kMetRtol of its scale ||b|| + ||A||_F ||u|| (the
/// size of what was asked and of what the rows carry, in their units), and its violation at
/// most kMetRtol of ||d|| + ||C||_F ||u||.
constexpr double kMetRtol = 1e-8;

/// A task's residual at a solution u without building its rows (the closed form's report):
/// the residual ||A u - b|| (with the unreachable part), and the level's scale ||b||, ||A||_F;
/// `decided`: met already proven by a cheaper sufficient test (then A_norm may be left 0).
struct RateReport {
  double residual = 0.0, b_norm = 0.0, A_norm = 0.0;
  int rows = 0;
  bool decided = false;
};

/// What a task type needs of the robot (task_type.hpp's needs_feet, needs_cameras, needs_floating_base).
struct Requires {
  bool feet = false, cameras = false, floating = false;
};

class Task {
 public:
  Task(std::string name, double gain, double weight) : name(std::move(name)), gain(gain), weight(weight) {}
  virtual ~Task() = default;

  std::string name;
  double gain;     // 1/s, where the task servoes an error
  double weight;   // its share of its level's cost, w ||A u - b||^2
  /// Its type's flags (task_type.hpp: the declaration's, set where the task is made): inequality
  /// rows only (limits, field of view, balance); a pure cost to minimise (regularization), never
  /// 'met'; reads the centre of mass and J_com.
  bool constraint = false, objective = false, com = false;
  Requires requires_;   // checked against the robot before prepare
  std::string kind;     // its type's TOML name (for messages)

  /// The rows at this step into `out` (sized by the task; nj columns).
  virtual void rows(Context& ctx, Rows& out) = 0;
  bool is_constraint() const { return constraint; }
  bool is_objective() const { return objective; }
  /// The unit of b (or d): what the rows servo.
  virtual const char* unit() const = 0;
  /// Once, when a controller is built for `robot` with n_features features: checks the task's
  /// parameters against them (std::invalid_argument naming the bad value) and asks the
  /// kinematics for what it reads beyond the usual snapshot (the centre of mass, frames).
  virtual void prepare(const Robot& /*robot*/, int /*n_features*/, Needs& /*needs*/) {}
  /// prepare, the centre of mass asked for first where the task reads it (`com`).
  void prepare_for(const Robot& robot, int n_features, Needs& needs) {
    require(robot);
    if (requires_.cameras && n_features == 0)
      throw std::invalid_argument("task '" + name + "' (" + kind + ") needs target points in its cameras' images; "
                                  "this controller has none (n_points = 0)");
    if (com) need_com(robot, needs);
    prepare(robot, n_features, needs);
  }
  /// std::invalid_argument unless the robot has what the task's type needs (`requires_`).
  void require(const Robot& robot) const {
    const auto refuse = [&](const std::string& want) {
      throw std::invalid_argument("task '" + name + "' (" + kind + ") needs " + want);
    };
    if (requires_.feet && robot.n_feet() < 3)
      refuse("a robot standing on its feet (at least 3); this one has " + std::to_string(robot.n_feet()));
    if (requires_.cameras && robot.cameras.empty()) refuse("a robot with cameras; this one has none");
    if (requires_.floating && !robot.floating) refuse("a floating base; this robot's base is fixed");
  }
  /// Its part in eq. 14, if any.
  virtual Eq14Term eq14_term() const { return {}; }
  /// (equality rows, inequality rows) for `robot` with n_features features, before any rank
  /// compression (`wbc stack`, the reports).
  virtual std::pair<int, int> counts(const Robot& robot, int n_features) const = 0;
  /// What inequality row i bounds, for a report of the rows that conflict.
  virtual std::string row_name(int i, const Robot& /*robot*/, int /*n_features*/) const {
    return name + " row " + std::to_string(i);
  }
  /// What it watches beyond its rows' count, by name (collision_avoidance: its pairs), for `wbc stack`.
  virtual std::vector<std::string> watched(const Robot& /*robot*/) const { return {}; }
  /// The pairs of shapes it watched at the last step and their distances (m), appended to `out`
  /// (the level reports; collision_avoidance).
  virtual void proximity(const Robot& /*robot*/, std::vector<std::pair<std::string, double>>& /*out*/) const {}
  /// A new value of its target parameter `key` (declared target()), from the next step on;
  /// std::invalid_argument naming a value of the wrong size.
  virtual void set_target(const std::string& key, const Vec& /*value*/) {
    throw std::invalid_argument("task '" + name + "': '" + key + "' is not a target of its type");
  }
  /// The report at u (rdot = J_rtheta u; leg_smin: a lower bound on ||a J_rtheta|| / ||a||)
  /// without the rows, where the task offers one (the closed form's report); false otherwise.
  virtual bool report_at(Context&, const Vec& /*u*/, const Vec& /*rdot*/, double /*leg_smin*/, RateReport&) {
    return false;
  }

 protected:
  /// For set_target: `v` as the one number of the target `want`; another key or size is refused.
  double scalar_target(const std::string& key, const Vec& v, const char* want) {
    if (key != want) Task::set_target(key, v);
    if (v.size() != 1)
      throw std::invalid_argument("task '" + name + "': " + want + " takes one number, got " + std::to_string(v.size()));
    return v[0];
  }
  /// For prepare: asks for the centre of mass and J_com, which a model without inertias has not.
  void need_com(const Robot& robot, Needs& needs) const {
    if (!(robot.mass > 0))
      throw std::invalid_argument("task '" + name + "': the robot's model has no mass, expected inertias");
    needs.com = true;
  }
};

using TaskPtr = std::shared_ptr<Task>;

/// Tasks sharing one priority level.
struct Level {
  std::vector<TaskPtr> tasks;
  bool is_objective() const {
    for (const auto& t : tasks)
      if (!t->is_objective()) return false;
    return true;
  }
  bool has_inequalities() const {
    for (const auto& t : tasks)
      if (t->is_constraint()) return true;
    return false;
  }
};

/// r_hold - r flattened (3n): the footholds seen from the base, less the feet.
inline void hold_error(const Context& ctx, Vec& e) {
  const Snapshot& s = *ctx.snap;
  const int n = ctx.robot->n_feet();
  e.resize(3 * n);
  for (int k = 0; k < n; ++k) {
    const Vec3 f(ctx.holds[3 * k], ctx.holds[3 * k + 1], ctx.holds[3 * k + 2]);
    e.segment<3>(3 * k) = s.R.transpose() * (f - s.p) - s.r.row(k).transpose();
  }
}

/// C = [I; -I] (2 nj x nj), with d sized to match: the rows of a bound on every joint, u <= d_hi
/// and -u <= d_lo (the joint position and velocity limits).
inline void box_rows(int nj, Rows& out) {
  out.C.resize(2 * nj, nj);
  out.C.topRows(nj).setIdentity();
  out.C.bottomRows(nj) = -Mat::Identity(nj, nj);
  out.d.resize(2 * nj);
}

/// R = Rz(yaw) Ry(pitch) Rx(roll) of rpy = (roll, pitch, yaw), rad (Pinocchio's rpyToMatrix).
inline Mat3 rpy_rotation(const Vec& rpy) {
  return (Eigen::AngleAxisd(rpy[2], Vec3::UnitZ()) * Eigen::AngleAxisd(rpy[1], Vec3::UnitY()) *
          Eigen::AngleAxisd(rpy[0], Vec3::UnitX())).toRotationMatrix();
}

/// The axes named by letters of "xyz" (x: 0, y: 1, z: 2).
inline std::vector<int> axes_of(const std::string& letters) {
  std::vector<int> out;
  for (char c : letters) out.push_back(c - 'x');
  return out;
}

/// The rotation vector log3(R) (rad): the axis times the angle that takes the identity to R.
inline Vec3 log3(const Mat3& R) {
  const Eigen::AngleAxisd a(R);
  return a.angle() * a.axis();
}

/// log6 of the rigid motion (R, t): the twist (v, w) with exp6 = (R, t), w = log3(R) and
/// v = V(w)^-1 t, V^-1 = I - [w]x / 2 + c [w]x^2, c = (1 - (theta / 2) cot(theta / 2)) / theta^2
/// (written with the half angle, which keeps its rounding at ~1e-16 of t; its series below
/// 1e-3 rad); Pinocchio's log6.
inline std::pair<Vec3, Vec3> log6(const Mat3& R, const Vec3& t) {
  const Vec3 w = log3(R);
  const double theta = w.norm(), t2 = theta * theta;
  const double c = theta < 1e-3 ? 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
                                 : (1.0 - 0.5 * theta / std::tan(0.5 * theta)) / t2;
  const Mat3 W = skew(w);
  return {t - 0.5 * (W * t) + c * (W * (W * t)), w};
}

/// The name of row i of box_rows: its joint's upper bound for i < nj, its lower bound after.
inline std::string joint_bound_name(const std::string& task, int i, const Robot& robot) {
  const int nj = robot.nj;
  return task + ": " + robot.joint_names[i % nj] + (i < nj ? " upper" : " lower") + " bound";
}

/// ||Ar J_rtheta||_F^2 for rows Ar in foot-velocity space, from the legs' Gram matrices G_i
/// (Snapshot::grams): the sum over rows and legs of a G_i a^T, a the row's three columns of leg
/// i, without forming the product.
template <typename Rows_>
inline double squared_norm_through_legs(const std::vector<Mat3>& grams, const Rows_& Ar) {
  double total = 0.0;
  for (Eigen::Index r = 0; r < Ar.rows(); ++r)
    for (std::size_t i = 0; i < grams.size(); ++i) {
      const Vec3 a = Ar.row(r).template segment<3>(3 * i).transpose();
      total += a.dot(grams[i] * a);
    }
  return total;
}

/// The level's rows, each task's scaled by sqrt(weight): cost sum_t w_t ||A_t u - b_t||^2.
void level_rows(const Level& level, Context& ctx, Rows& out, Rows& work);

}  // namespace wbc
