// The stack solvers: eq. 14 (closed form), the recursive null-space form, and the strict
// hierarchical QP (a cascade of exact active-set QPs, active_set.hpp). They read the levels'
// rows (task.hpp) and the tasks' flags, never their types. docs/method.md states the math;
// tests/oracles.py and tests/hqp_oracle.py hold the numpy oracles they are tested against;
// wbc/solvers/ the solvers' settings.
#pragma once

#include "task.hpp"

#include "active_set.hpp"

#include <algorithm>
#include <string>

namespace wbc {

/// A^+ keeping singular values s > rtol * scale (scale < 0: s_max), and its rank
/// (the oracle's rank_pinv).
int rank_pinv(const Mat& A, double rtol, double scale, Mat& pinv);

/// The per-level outcome (wbc.core.solvers.report.LevelReport, in numbers).
enum LevelStatus { Solved = 0, Ignored = 1, Minimised = 2, Failed = 3 };

struct LevelOutcome {
  double residual = 0.0, violation = 0.0;
  int equalities = 0, inequalities = 0, active = 0;
  bool met = false;
  int status = Solved;
  std::string message;   // the QP's failure, if any
  Certificate certificate;   // of the level's QP, where one ran (zeros otherwise)
  // the inequality rows violated beyond kMetRtol of the level's scale, most violated first:
  // (task index in the level, row of that task)
  std::vector<std::pair<int, int>> conflicts;
  std::vector<std::pair<double, int>> gaps_;   // scratch: (gap, level row) of the violated rows
};

/// `residual`, `gap`: the level's buffers for A u - b and C u - d.
void report(const Level& level, const Rows& rows, const Vec& u, double tol, LevelOutcome& out, Vec& residual,
            Vec& gap);

/// The report of an equality level at u without its rows, from its tasks' Task::report_at
/// (rdot = J_rtheta u): false where the level is not a single task of weight 1 that offers one.
bool rate_report(const Level& level, Context& ctx, const Vec& u, const Vec& rdot, double leg_smin,
                 LevelOutcome& out);

/// Eq. 14's gains and tolerances: from the tasks' Eq14Term and the ClosedForm settings.
struct Eq14 {
  double K_l, K_x, stance_rtol, vision_rtol, leg_singular_rtol;
};

struct LawOutcome {
  int stance_rank = 0, vision_rank = 0;
  // the smallest singular value of the leg blocks B_i of J_rtheta (of B_i B_i^T: 0 for a leg of
  // fewer than 3 joints), a lower bound on ||a J_rtheta|| / ||a||: the scale of Task::report_at
  double leg_smin = 0.0;
};

/// The buffers of eq. 14 and of its reports, kept from step to step (no heap once warm).
struct Eq14Work {
  RankRevealing vision;   // the vision term's factorisation
  Vec e, rdot, err, y;
  Mat J, JQ;
  std::vector<int> seen;
};

/// Eq. 14: r-dot from the stance and vision terms, then u = J_rtheta^-1 r-dot leg by leg, damped
/// near a leg singularity. Writes u and the damped flags (one per leg).
///
/// The vision term N (J_xr N)^+ e, N a basis of J_lr's null space, is computed as
/// Q (J_xr Q)^+ e with Q an orthonormal basis of the rigid motions range(J_rp): the null space
/// is the rigid motions plus the flexes F orthogonal to them, and J_xr F = J_xp J_rp^+ F = 0, so
/// J_xr N = [J_xr Q, 0] in that basis and both give the same r-dot and the same rank.
LawOutcome eq14(const Eq14& law, Context& ctx, Eq14Work& w, Vec& u, std::vector<char>& damped);

/// Whether eq. 14 solves this stack, read from its tasks' flags (Task::eq14_term): its levels
/// without inequalities are exactly [Stance] / [Vision over all n_features features] and
/// optionally [FootRates], each one task of weight 1 (eq. 14's pseudo-inverses already pick the
/// least foot rates); levels of inequalities only are allowed (eq. 14 cannot honour them, they
/// are reported). Fills the law's gains and cuts from the terms.
bool eq14_law(const std::vector<Level>& levels, int n_features, double vision_rtol, double leg_singular_rtol,
              Eq14& law);

/// The recursive null-space solution of equality levels (Siciliano & Slotine 1991).
void recursive_null_space(const std::vector<Rows>& rows, double rtol, Vec& u);

/// A level's QP handed to another solver than the active-set method (wbc.core.solvers.hqp's
/// proxsuite and qpsolvers backends): min 1/2 ||A x - c||^2 s.t. G x <= h from the feasible x,
/// which it overwrites with the solution; false (with a message) if it found none.
struct ExternalQP {
  virtual ~ExternalQP() = default;
  virtual bool solve(const Mat& A, const Vec& c, const Mat& G, const Vec& h, Vec& x, std::string& message) = 0;
};

/// Settings of the strict hierarchical QP (wbc.core.solvers.hqp.HierarchicalQP).
struct HqpSettings {
  double rtol = 1e-6;               // the relative rank tolerance of a level's equality rows
  ExternalQP* external = nullptr;   // the levels' QP solver (nullptr: the active-set method)
};

/// The buffers of one HQP level, kept from step to step: at a level's usual sizes no heap.
struct LevelWork {
  Mat A, G, U, MV, UMV;      // level_qp's least-squares form
  Vec cc, h, x, t, ta;
  Mat Z, AZ, CZ, CZl, Ca;    // the cascade: the null basis below this level, the level in it
  Vec c, da, dl, y;
  std::vector<Eigen::Index> keep;
  std::vector<Eigen::Index> slack;   // level_qp: the level's own rows given a slack
  Vec residual, gap;         // the report's A u - b and C u - d
};

/// One level's QP in y (wbc.core.solvers.hqp): min 1/2 ||M y - c||^2 within M's rank (M factorised in
/// `rr`) + 1/2 ||w||^2 s.t. Ca y <= da, Cl y - w <= dl, solved exactly by the
/// active-set method `as` (warm-started from its last working set), or by `external` if given.
/// In the least-squares form of ActiveSetLS: x = (y, w), A = [U_r^T M V_r V_r^T, 0; 0, I],
/// c = (U_r^T c, 0); w only for the rows that need one at the optimum (level_qp: the others are
/// held hard, which their zero multipliers prove optimal). Returns the status (Solved, or Failed at the iteration cap or where the
/// external solver found nothing, with the message); y, and the certificate (the active set's).
int level_qp(RankRevealing& rr, const Mat& M, const Vec& c, const Mat& Ca, const Vec& da, const Mat& Cl, const Vec& dl,
             ActiveSetLS& as, LevelWork& w, Vec& y, Certificate& cert, std::string& message,
             ExternalQP* external = nullptr);

/// The lexicographic cascade (wbc.core.solvers.hqp.HierarchicalQP.solve); u and one outcome per level.
/// `lo`, `hi`: the model's box lo <= u <= hi (model_box), above every level: the cascade starts
/// from u = clamp(0, lo, hi) with the box's finite rows kept, so no level leaves it.
/// `keptC`, `keptd`: the inequalities of the levels solved so far (buffers of the caller).
void hqp(const HqpSettings& set, const std::vector<Level>& levels, const std::vector<Rows>& rows, const Vec& lo,
         const Vec& hi, std::vector<RankRevealing>& work, std::vector<ActiveSetLS>& qps, std::vector<LevelWork>& lw,
         Mat& keptC, Vec& keptd, Vec& u, std::vector<LevelOutcome>& outcomes);

/// The model's box on the command at joint positions theta (rad) for the period dt (s): every
/// joint's rate within its velocity limit v_j, and its position after dt within its limits,
///
///     lo_j = clamp((lower_j - theta_j) / dt, -v_j, v_j),  hi_j = clamp((upper_j - theta_j) / dt, -v_j, v_j),
///
/// (a continuous joint: -v_j, v_j). lo_j <= hi_j always; a joint past a limit gets a box that
/// excludes 0 and brings it back, at most at v_j.
void model_box(const Robot& robot, const double* q, double dt, Vec& lo, Vec& hi);

/// The closed form's command brought into the model's box: scaled by the largest s in (0, 1]
/// with |s u_j| <= v_j for every joint (the task motion's direction kept), then each joint
/// clipped into [lo_j, hi_j] (a position limit stops that joint alone, as the joint's own stop
/// would).
void confine(const Robot& robot, const Vec& lo, const Vec& hi, Vec& u);

}  // namespace wbc
