// The stack solvers of wbc.solvers in C++: eq. 14 (closed form), the recursive null-space form,
// and the strict hierarchical QP (a cascade of proxsuite dense QPs). Each function mirrors its
// Python reference (wbc/solvers/closed_form.py, hqp.py); the docstrings there state the math.
#pragma once

#include "tasks.hpp"

#include <proxsuite/proxqp/dense/dense.hpp>

#include <algorithm>
#include <string>

namespace wbc {

/// A^+ keeping singular values s > rtol * scale (scale < 0: s_max), and its rank
/// (wbc.linalg.rank_pinv).
inline int rank_pinv(const Mat& A, double rtol, double scale, Mat& pinv) {
  pinv.setZero(A.cols(), A.rows());
  if (A.rows() == 0 || A.cols() == 0) return 0;
  Eigen::JacobiSVD<Mat> svd(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Vec& s = svd.singularValues();
  const double ref = scale < 0 ? s[0] : scale;
  int r = 0;
  if (ref > 0)
    while (r < s.size() && s[r] > rtol * ref) ++r;
  pinv.noalias() = svd.matrixV().leftCols(r) * s.head(r).cwiseInverse().asDiagonal() *
                   svd.matrixU().leftCols(r).transpose();
  return r;
}

/// The per-level outcome (wbc.solvers.report.LevelReport, in numbers).
enum LevelStatus { Solved = 0, Ignored = 1, Minimised = 2, Failed = 3 };

struct LevelOutcome {
  double residual = 0.0, violation = 0.0;
  int equalities = 0, inequalities = 0, active = 0;
  bool met = false;
  int status = Solved;
  std::string message;   // the QP's failure, if any
};

inline void report(const LevelSpec& level, const Rows& rows, const Vec& u, double tol, LevelOutcome& out) {
  if (level.is_objective() && out.status == Solved) out.status = Minimised;
  out.equalities = static_cast<int>(rows.b.size());
  out.inequalities = static_cast<int>(rows.d.size());
  out.residual = std::hypot((rows.A * u - rows.b).norm(), rows.unreachable);
  double v2 = 0.0;
  int active = 0;
  if (rows.d.size()) {
    const Vec gap = rows.C * u - rows.d;
    for (Eigen::Index i = 0; i < gap.size(); ++i) {
      if (gap[i] > 0) v2 += gap[i] * gap[i];
      if (gap[i] > -tol) ++active;
    }
  }
  out.violation = std::sqrt(v2);
  out.active = active;
  out.met = out.status == Minimised || (out.residual <= tol && out.violation <= tol && out.status == Solved);
}

/// Eq. 14's gains and tolerances (wbc.solvers.closed_form.ClosedFormLaw).
struct Eq14 {
  double K_l, K_x, stance_rtol, vision_rtol, leg_singular_rtol;
};

struct LawOutcome {
  int stance_rank = 0, vision_rank = 0;
};

/// One leg's joint rates for its foot velocity r-dot (m/s) through its 3 x k block B, damped near
/// a singularity (wbc.linalg.damped_leg_inverses): s_max, s_min from the eigenvalues of the Gram
/// matrix (closed form for 3 x 3); damped where s_min < rtol s_max, with lambda = rtol s_max; then
/// B^T (B B^T + lambda^2 I)^-1 r-dot (k >= 3) or (B^T B + lambda^2 I)^-1 B^T r-dot (k < 3), the
/// reference's V diag(s / (s^2 + lambda^2)) U^T r-dot.
template <typename Block>
Eigen::Matrix<double, Block::ColsAtCompileTime, 1> leg_inverse(const Block& B, double rtol, const Vec3& rdot,
                                                               bool& is_damped) {
  const Eigen::Index k = B.cols();
  double smax, smin;
  if (k >= 3) {
    Eigen::SelfAdjointEigenSolver<Mat3> es;
    es.computeDirect(Mat3(B * B.transpose()), Eigen::EigenvaluesOnly);
    smax = std::sqrt(std::max(es.eigenvalues()[2], 0.0));
    smin = std::sqrt(std::max(es.eigenvalues()[0], 0.0));
  } else {
    Eigen::SelfAdjointEigenSolver<Mat> es(B.transpose() * B, Eigen::EigenvaluesOnly);
    smax = std::sqrt(std::max(es.eigenvalues()[k - 1], 0.0));
    smin = std::sqrt(std::max(es.eigenvalues()[0], 0.0));
  }
  is_damped = smin < rtol * smax;
  const double lam2 = is_damped ? (rtol * smax) * (rtol * smax) : 0.0;
  if (k >= 3) {
    const Mat3 G = B * B.transpose() + lam2 * Mat3::Identity();
    return B.transpose() * G.llt().solve(rdot);
  }
  const Mat G = B.transpose() * B + lam2 * Mat::Identity(k, k);
  return G.llt().solve(B.transpose() * rdot);
}

/// Eq. 14: r-dot from the stance and vision terms, then u = J_rtheta^-1 r-dot leg by leg, damped
/// near a leg singularity. Writes u and the damped flags (one per leg).
///
/// The vision term N (J_xr N)^+ e, N a basis of J_lr's null space, is computed as
/// Q (J_xr Q)^+ e with Q an orthonormal basis of the rigid motions range(J_rp): the null space
/// is the rigid motions plus the flexes F orthogonal to them, and J_xr F = J_xp J_rp^+ F = 0, so
/// J_xr N = [J_xr Q, 0] in that basis and both give the same r-dot and the same rank.
inline LawOutcome eq14(const Robot& rob, const Eq14& law, Context& ctx, RankRevealing& vision, Vec& u,
                       std::vector<char>& damped) {
  Snapshot& s = *ctx.snap;
  LawOutcome out;
  RankRevealing& lr = s.lr(law.stance_rtol);
  out.stance_rank = lr.rank;
  const int nl = static_cast<int>(s.l.size());
  Vec e(nl);
  for (int i = 0; i < nl; ++i) e[i] = law.K_l * (ctx.l_d[i] - s.l[i]);
  Vec rdot = s.lr_solve(e);
  std::vector<int> seen;
  const int m = static_cast<int>(s.x.size());
  for (int i = 0; i < m; ++i)
    if (std::isfinite(ctx.x[i])) seen.push_back(i);
  if (!seen.empty()) {
    const Mat& Q = s.rigid_basis();
    Mat J(seen.size(), s.J_xr.cols());
    Vec err(seen.size());
    for (std::size_t k = 0; k < seen.size(); ++k) {
      J.row(k) = s.J_xr.row(seen[k]);
      err[k] = law.K_x * (ctx.x_d[seen[k]] - ctx.x[seen[k]]);
    }
    err.noalias() -= J * rdot;
    vision.compute(J * Q, law.vision_rtol, -1.0, false);
    out.vision_rank = vision.rank;
    rdot.noalias() += Q * vision.solve(err);
  }
  u.setZero(rob.nj);
  damped.assign(rob.legs.size(), 0);
  for (std::size_t i = 0; i < rob.legs.size(); ++i) {
    const auto& cols = rob.legs[i];
    const Eigen::Index k = static_cast<Eigen::Index>(cols.size());
    const Vec3 ri = rdot.segment<3>(3 * i);
    bool is_damped;
    if (k == 3) {   // a square leg block: fixed-size 3 x 3 algebra
      Mat3 B;
      for (int c = 0; c < 3; ++c) B.col(c) = s.J_rtheta.block<3, 1>(3 * i, cols[c]);
      const Vec3 ui = leg_inverse(B, law.leg_singular_rtol, ri, is_damped);
      for (int c = 0; c < 3; ++c) u[cols[c]] = ui[c];
    } else {
      Mat B(3, k);
      for (Eigen::Index c = 0; c < k; ++c) B.col(c) = s.J_rtheta.block(3 * i, cols[c], 3, 1);
      const Vec ui = leg_inverse(B, law.leg_singular_rtol, ri, is_damped);
      for (Eigen::Index c = 0; c < k; ++c) u[cols[c]] = ui[c];
    }
    damped[i] = is_damped;
  }
  return out;
}

/// The report of one equality level of eq. 14's stack, without building its rows (the paper's
/// stack: stance distances / image points / regularization, one task of weight 1 per level):
/// the residual of the level's rows (task_rows) at u, by the same projections. rdot = J_rtheta u.
/// Returns false for a level it does not know (the caller then builds the rows).
inline bool eq14_report(const Robot& rob, const LevelSpec& level, Context& ctx, const Vec& u, const Vec& rdot,
                        double tol, LevelOutcome& out) {
  if (level.tasks.size() != 1 || level.tasks[0].weight != 1.0) return false;
  const TaskSpec& t = level.tasks[0];
  Snapshot& s = *ctx.snap;
  double residual = 0.0;
  int rows = 0;
  switch (t.kind) {
    case TaskKind::StanceDistances: {
      const int nl = static_cast<int>(s.l.size()), cols = static_cast<int>(s.J_lr.cols());
      Vec b(nl);
      for (int i = 0; i < nl; ++i) b[i] = t.gain * (ctx.l_d[i] - s.l[i]);
      RankRevealing& lr = s.lr(t.param);
      const Mat Ur = lr.left();
      const Vec kept = Ur.transpose() * b;
      // rows U_r^T J_lr J_rtheta u = U_r^T b, then the flexes F^T (J_rtheta u) = K_l F^T (r_hold - r),
      // F an orthonormal basis of the complement of J_lr's kept row space and the rigid motions
      const double kept_res = (Ur.transpose() * (s.J_lr * rdot) - kept).norm();
      const int nf = t.hold_flexes ? std::max(cols - lr.rank - 6, 0) : 0;
      double flex_res = 0.0;
      if (nf) {   // ||F^T w||, F an orthonormal basis of the complement of [V_r, Q_rigid]
        const Mat& Q = s.rigid_basis();
        const Mat Vr = s.lr_V();
        Vec w = rdot - t.gain * hold_error(rob, ctx);
        w -= Vr * (Vr.transpose() * w);
        w -= Q * (Q.transpose() * w);
        flex_res = w.norm();
      }
      rows = lr.rank + nf;
      residual = std::hypot(std::hypot(kept_res, flex_res), (b - Ur * kept).norm());
      break;
    }
    case TaskKind::ImagePoints: {
      double r2 = 0.0;
      for (int i : t.features)
        if (std::isfinite(ctx.x[i])) {
          const double e = s.J_xr.row(i).dot(rdot) - t.gain * (ctx.x_d[i] - ctx.x[i]);
          r2 += e * e;
          ++rows;
        }
      residual = std::sqrt(r2);
      break;
    }
    case TaskKind::RegularizationFeet:
      residual = rdot.norm();
      rows = static_cast<int>(rdot.size());
      break;
    case TaskKind::RegularizationJoints:
      residual = u.norm();
      rows = static_cast<int>(u.size());
      break;
    default:
      return false;
  }
  out.status = level.is_objective() ? Minimised : Solved;
  out.equalities = rows;
  out.inequalities = 0;
  out.residual = residual;
  out.violation = 0.0;
  out.active = 0;
  out.met = out.status == Minimised || residual <= tol;
  return true;
}

/// Whether a level has inequality rows (limits, field of view).
inline bool has_inequalities(const LevelSpec& level) {
  for (const auto& t : level.tasks)
    if (t.kind == TaskKind::JointPositionLimits || t.kind == TaskKind::JointVelocityLimits ||
        t.kind == TaskKind::FieldOfView)
      return true;
  return false;
}

/// The recursive null-space solution of equality levels (Siciliano & Slotine 1991).
inline void recursive_null_space(const std::vector<Rows>& rows, double rtol, Vec& u) {
  const int nj = static_cast<int>(u.size());
  u.setZero();
  Mat P = Mat::Identity(nj, nj), pinv;
  for (const Rows& r : rows) {
    if (!r.b.size()) continue;
    const Mat AP = r.A * P;
    rank_pinv(AP, rtol, r.A.norm(), pinv);
    u += pinv * (r.b - r.A * u);
    P -= pinv * AP;
  }
}

constexpr double kInf = 1e20;

/// proxsuite's status by its name, as the Python bindings print it.
inline const char* status_name(proxsuite::proxqp::QPSolverOutput s) {
  using O = proxsuite::proxqp::QPSolverOutput;
  switch (s) {
    case O::PROXQP_SOLVED: return "PROXQP_SOLVED";
    case O::PROXQP_MAX_ITER_REACHED: return "PROXQP_MAX_ITER_REACHED";
    case O::PROXQP_PRIMAL_INFEASIBLE: return "PROXQP_PRIMAL_INFEASIBLE";
    case O::PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE: return "PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE";
    case O::PROXQP_DUAL_INFEASIBLE: return "PROXQP_DUAL_INFEASIBLE";
    default: return "PROXQP_NOT_RUN";
  }
}

/// The rows of C active at the iterate (within active_tol of their bound, with a positive
/// multiplier), most active first, each kept only if linearly independent of those kept before
/// (wbc.solvers.hqp.independent_active_rows).
inline std::vector<Eigen::Index> independent_active_rows(const Mat& C, const Vec& gap, const Vec& dual,
                                                         double active_tol) {
  std::vector<Eigen::Index> order(gap.size());
  for (Eigen::Index i = 0; i < gap.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](Eigen::Index a, Eigen::Index b) { return gap[a] > gap[b]; });
  std::vector<Eigen::Index> kept;
  std::vector<Vec> basis;
  for (const Eigen::Index i : order) {
    if (gap[i] < -active_tol) break;
    if (!(dual[i] > 1e-9)) continue;
    Vec row = C.row(i).transpose();
    for (const Vec& b : basis) row -= b.dot(C.row(i).transpose()) * b;
    const double norm = row.norm();
    if (norm > 1e-9 * std::max(C.row(i).norm(), 1e-300)) {
      kept.push_back(i);
      basis.push_back(row / norm);
    }
  }
  return kept;
}

/// min ||A x - b|| over x >= 0 (Lawson & Hanson's active-set NNLS, as scipy.optimize.nnls);
/// returns the residual norm.
inline double nnls_residual(const Mat& A, const Vec& b) {
  const Eigen::Index n = A.cols();
  Vec x = Vec::Zero(n);
  std::vector<char> passive(n, 0);
  for (int outer = 0; outer < 3 * static_cast<int>(n) + 3; ++outer) {
    const Vec w = A.transpose() * (b - A * x);
    Eigen::Index j = -1;
    double best = 1e-14 * std::max(1.0, b.norm());
    for (Eigen::Index i = 0; i < n; ++i)
      if (!passive[i] && w[i] > best) { best = w[i]; j = i; }
    if (j < 0) break;
    passive[j] = 1;
    for (int inner = 0; inner < 3 * static_cast<int>(n) + 3; ++inner) {
      std::vector<Eigen::Index> idx;
      for (Eigen::Index i = 0; i < n; ++i)
        if (passive[i]) idx.push_back(i);
      Mat AP(A.rows(), idx.size());
      for (std::size_t c = 0; c < idx.size(); ++c) AP.col(c) = A.col(idx[c]);
      const Vec zp = AP.completeOrthogonalDecomposition().solve(b);
      if ((zp.array() > 0).all()) {
        x.setZero();
        for (std::size_t c = 0; c < idx.size(); ++c) x[idx[c]] = zp[c];
        break;
      }
      double alpha = 1.0;   // step towards zp until a passive variable reaches 0
      for (std::size_t c = 0; c < idx.size(); ++c)
        if (zp[c] <= 0) alpha = std::min(alpha, x[idx[c]] / (x[idx[c]] - zp[c]));
      for (std::size_t c = 0; c < idx.size(); ++c) {
        x[idx[c]] += alpha * (zp[c] - x[idx[c]]);
        if (x[idx[c]] <= 1e-15) { x[idx[c]] = 0.0; passive[idx[c]] = 0; }
      }
    }
  }
  return (A * x - b).norm();
}

/// (z, lam) of min 1/2 z^T H z + g^T z s.t. A z = b (wbc.solvers.hqp.kkt_point), A the rows `act`.
inline Vec kkt_point(const Mat& H, const Vec& g, const Mat& C, const Vec& upper,
                     const std::vector<Eigen::Index>& act) {
  const Eigen::Index n = H.rows(), a = static_cast<Eigen::Index>(act.size());
  Mat K = Mat::Zero(n + a, n + a);
  Vec rhs(n + a);
  K.topLeftCorner(n, n) = H;
  rhs.head(n) = -g;
  for (Eigen::Index k = 0; k < a; ++k) {
    K.block(n + k, 0, 1, n) = C.row(act[k]);
    K.block(0, n + k, n, 1) = C.row(act[k]).transpose();
    rhs[n + k] = upper[act[k]];
  }
  return K.completeOrthogonalDecomposition().solve(rhs);   // min-norm least squares
}

/// Whether z is optimal: H z + g is minus a nonnegative combination of the rows active at z, to
/// 1e-9 of its norm (wbc.solvers.hqp.kkt_certified).
inline bool kkt_certified(const Mat& H, const Vec& g, const Mat& C, const Vec& upper, const Vec& z,
                          double active_tol) {
  const Vec grad = H * z + g;
  const Vec gap = C * z - upper;
  std::vector<Eigen::Index> near;
  for (Eigen::Index i = 0; i < gap.size(); ++i)
    if (gap[i] >= -active_tol) near.push_back(i);
  double residual = grad.norm();
  if (!near.empty()) {
    Mat At(z.size(), near.size());
    for (std::size_t c = 0; c < near.size(); ++c) At.col(c) = C.row(near[c]).transpose();
    residual = nnls_residual(At, -grad);
  }
  return residual <= 1e-9 * std::max(1.0, grad.norm());
}

/// Refine an iterative QP solution z (multipliers `dual`) on its active set, certified optimal
/// (wbc.solvers.hqp.polish).
inline Vec polish(const Mat& H, const Vec& g, const Mat& C, const Vec& upper, const Vec& z, const Vec& dual,
                  double active_tol = 1e-7) {
  const Eigen::Index n = H.rows();
  std::vector<Eigen::Index> act = independent_active_rows(C, C * z - upper, dual, active_tol);
  const std::size_t tries = act.size() + 1;
  for (std::size_t t = 0; t < tries; ++t) {
    const Vec sol = kkt_point(H, g, C, upper, act);
    const Vec zp = sol.head(n);
    const Eigen::Index a = static_cast<Eigen::Index>(act.size());
    Eigen::Index worst = 0;
    const double lam_min = a ? sol.tail(a).minCoeff(&worst) : 0.0;
    if (((C * zp).array() <= (upper.array() + active_tol)).all() &&
        (lam_min >= -1e-9 || kkt_certified(H, g, C, upper, zp, active_tol)))
      return zp;
    if (lam_min >= -1e-9) return z;
    act.erase(act.begin() + worst);
  }
  return z;
}

/// Settings of the strict hierarchical QP (wbc.solvers.hqp.HierarchicalQP).
struct HqpSettings {
  double rtol = 1e-6, tol = 1e-6, eps_abs = 1e-9;
  int max_iter = 1000;
};

/// min 1/2 ||M y - c||^2 (within M's rank) + 1/2 ||w||^2 s.t. Ca y <= da, Cl y - w <= dl: one
/// level's QP in y, M factorised in `rr`. Returns the status (Solved or Failed, with the message).
inline int level_qp(const HqpSettings& set, const RankRevealing& rr, const Vec& c, const Mat& Ca, const Vec& da,
                    const Mat& Cl, const Vec& dl, Vec& y, std::string& message) {
  const Eigen::Index k = Ca.cols(), s = Cl.rows(), na = Ca.rows();
  y = rr.solve(c);   // the least-squares optimum, min-norm
  if (na == 0 && s == 0) return Solved;
  // if it meets every inequality with margin, no QP is needed (w = 0 and the objective is at
  // its unconstrained minimum); the QP and its polish would return the same point
  const double margin = 1e-7;
  if ((na == 0 || ((Ca * y).array() < (da.array() - margin)).all()) &&
      (s == 0 || ((Cl * y).array() < (dl.array() - margin)).all()))
    return Solved;
  const Eigen::Index n = k + s, m = na + s;
  Mat Hy;
  Vec gy;
  rr.objective(c, Hy, gy);
  Mat H = Mat::Zero(n, n);
  H.topLeftCorner(k, k) = Hy;
  H.bottomRightCorner(s, s).setIdentity();
  Vec g = Vec::Zero(n);
  g.head(k) = gy;
  Mat C = Mat::Zero(m, n);
  C.topLeftCorner(na, k) = Ca;
  C.bottomLeftCorner(s, k) = Cl;
  C.bottomRightCorner(s, s) = -Mat::Identity(s, s);
  Vec upper(m);
  upper << da, dl;
  const double alpha = std::max(1.0, H.cwiseAbs().maxCoeff());
  H /= alpha;
  g /= alpha;
  proxsuite::proxqp::dense::QP<double> qp(n, 0, m);
  qp.settings.eps_abs = set.eps_abs;
  qp.settings.eps_rel = 0.0;
  qp.settings.max_iter = set.max_iter;
  qp.settings.verbose = false;
  // feasible (y = 0, w = 0) and bounded below by construction: infeasibility tests can only
  // misfire (wbc.solvers.hqp)
  qp.settings.eps_primal_inf = qp.settings.eps_dual_inf = 1e-14;
  const Vec lower = Vec::Constant(m, -kInf);
  qp.init(H, g, proxsuite::nullopt, proxsuite::nullopt, C, lower, upper);
  qp.solve();
  const Vec z = qp.results.x;
  bool ok = qp.results.info.status == proxsuite::proxqp::QPSolverOutput::PROXQP_SOLVED;
  if (!ok && ((C * z).array() <= (upper.array() + set.tol)).all()) ok = true;   // short of accuracy, feasible
  if (!ok) {
    y.setZero(k);
    message = std::string("proxsuite: ") + status_name(qp.results.info.status);
    return Failed;
  }
  y = polish(H, g, C, upper, z, qp.results.z).head(k);
  return Solved;
}

/// The lexicographic cascade (wbc.solvers.hqp.HierarchicalQP.solve); u and one outcome per level.
inline void hqp(const HqpSettings& set, const std::vector<LevelSpec>& levels, const std::vector<Rows>& rows,
                int nj, std::vector<RankRevealing>& work, Vec& u, std::vector<LevelOutcome>& outcomes) {
  u.setZero(nj);
  Mat Z = Mat::Identity(nj, nj);
  Mat keptC(0, nj);
  Vec keptd(0);
  for (std::size_t li = 0; li < levels.size(); ++li) {
    const Rows& r = rows[li];
    LevelOutcome& o = outcomes[li];
    o.status = Solved;
    o.message.clear();
    const Eigen::Index k = Z.cols();
    if (k && (r.b.size() || r.d.size())) {
      // compress M = A Z at rtol * ||A||_F: its rank, least-squares optimum and null basis
      const Mat M = r.A * Z;
      const Vec c = r.b - r.A * u;
      RankRevealing& rr = work[li];
      rr.compute(M, set.rtol, r.A.norm(), true);
      // the levels above's inequalities in y, rows this level cannot move dropped, floored at 0
      Mat Ca;
      Vec da;
      if (keptC.rows()) {
        const Mat CZ = keptC * Z;
        std::vector<Eigen::Index> keep;
        for (Eigen::Index i = 0; i < CZ.rows(); ++i)
          if (CZ.row(i).norm() > 1e-9 * std::max(keptC.row(i).norm(), 1e-300)) keep.push_back(i);
        Ca.resize(keep.size(), k);
        da.resize(keep.size());
        for (std::size_t j = 0; j < keep.size(); ++j) {
          Ca.row(j) = CZ.row(keep[j]);
          da[j] = std::max(keptd[keep[j]] - keptC.row(keep[j]).dot(u), 0.0);
        }
      } else {
        Ca.resize(0, k);
        da.resize(0);
      }
      const Mat Cl = r.C * Z;
      const Vec dl = r.d - r.C * u;
      Vec y;
      o.status = level_qp(set, rr, c, Ca, da, Cl, dl, y, o.message);
      u += Z * y;
      Z = Z * rr.null;
    }
    if (r.d.size()) {
      const Eigen::Index c0 = keptC.rows();
      keptC.conservativeResize(c0 + r.C.rows(), nj);
      keptd.conservativeResize(c0 + r.d.size());
      keptC.bottomRows(r.C.rows()) = r.C;
      keptd.tail(r.d.size()) = r.d.cwiseMax(r.C * u);
    }
  }
}

}  // namespace wbc
