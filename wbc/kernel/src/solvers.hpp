// The stack solvers of wbc.solvers in C++: eq. 14 (closed form), the recursive null-space form,
// and the strict hierarchical QP (a cascade of exact active-set QPs, active_set.hpp). Each function mirrors its
// Python reference (wbc/solvers/closed_form.py, hqp.py); the docstrings there state the math.
#pragma once

#include "tasks.hpp"

#include "active_set.hpp"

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
  Certificate certificate;   // of the level's QP, where one ran (zeros otherwise)
  // the inequality rows violated beyond kMetRtol of the level's scale, most violated first:
  // (task index in the level, row of that task) (wbc.solvers.report.violated_rows)
  std::vector<std::pair<int, int>> conflicts;
  std::vector<std::pair<double, int>> gaps_;   // scratch: (gap, level row) of the violated rows
};

/// A level is met when its residual is at most kMetRtol of its scale ||b|| + ||A||_F ||u|| (the
/// size of what was asked and of what the rows carry, in their units), and its violation at
/// most kMetRtol of ||d|| + ||C||_F ||u|| (wbc.solvers.report.MET_RTOL).
constexpr double kMetRtol = 1e-8;

/// `residual`, `gap`: the level's buffers for A u - b and C u - d.
inline void report(const LevelSpec& level, const Rows& rows, const Vec& u, double tol, LevelOutcome& out,
                   Vec& residual, Vec& gap) {
  if (level.is_objective() && out.status == Solved) out.status = Minimised;
  out.equalities = static_cast<int>(rows.b.size());
  out.inequalities = static_cast<int>(rows.d.size());
  residual.noalias() = rows.A * u;
  residual -= rows.b;
  out.residual = std::hypot(residual.norm(), rows.unreachable);
  const double un = u.norm();
  const double eq_scale = std::hypot(rows.b.norm(), rows.unreachable) + rows.A.norm() * un;
  const double in_scale = rows.d.norm() + rows.C.norm() * un;
  double v2 = 0.0;
  int active = 0;
  if (rows.d.size()) {
    gap.noalias() = rows.C * u;
    gap -= rows.d;
    for (Eigen::Index i = 0; i < gap.size(); ++i) {
      if (gap[i] > 0) v2 += gap[i] * gap[i];
      if (gap[i] > -tol) ++active;
    }
  }
  out.violation = std::sqrt(v2);
  out.active = active;
  out.conflicts.clear();
  if (out.violation > kMetRtol * in_scale) {   // name the rows that conflict
    out.gaps_.clear();
    for (Eigen::Index i = 0; i < gap.size(); ++i)
      if (gap[i] > kMetRtol * in_scale) out.gaps_.emplace_back(gap[i], static_cast<int>(i));
    // most violated first, ties in row order (std::sort: stable_sort would take a heap buffer)
    std::sort(out.gaps_.begin(), out.gaps_.end(), [](const auto& a, const auto& b) {
      return a.first > b.first || (a.first == b.first && a.second < b.second);
    });
    for (const auto& [g, row] : out.gaps_) {
      int task = 0, first = 0;
      while (row >= first + rows.task_inequalities[task]) first += rows.task_inequalities[task++];
      out.conflicts.emplace_back(task, row - first);
    }
  }
  out.met = out.status == Minimised || (out.residual <= kMetRtol * eq_scale && out.violation <= kMetRtol * in_scale &&
                                        out.status == Solved);
}

/// Eq. 14's gains and tolerances (wbc.solvers.closed_form.ClosedFormLaw).
struct Eq14 {
  double K_l, K_x, stance_rtol, vision_rtol, leg_singular_rtol;
};

struct LawOutcome {
  int stance_rank = 0, vision_rank = 0;
  // the smallest singular value of the leg blocks B_i of J_rtheta (of B_i B_i^T: 0 for a leg of
  // fewer than 3 joints), a lower bound on ||a J_rtheta|| / ||a||: eq14_report's cheap scale
  double leg_smin = 0.0;
};

/// One leg's joint rates for its foot velocity r-dot (m/s) through its 3 x k block B, damped near
/// a singularity (wbc.linalg.damped_leg_inverses): s_max, s_min from the eigenvalues of the Gram
/// matrix (closed form for 3 x 3); damped where s_min < rtol s_max, with lambda = rtol s_max; then
/// B^T (B B^T + lambda^2 I)^-1 r-dot (k >= 3) or (B^T B + lambda^2 I)^-1 B^T r-dot (k < 3), the
/// reference's V diag(s / (s^2 + lambda^2)) U^T r-dot.
template <typename Block>
Eigen::Matrix<double, Block::ColsAtCompileTime, 1> leg_inverse(const Block& B, double rtol, const Vec3& rdot,
                                                               bool& is_damped, double& smin_out) {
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
  smin_out = k >= 3 ? smin : 0.0;   // for k < 3, smin is of B^T B: B B^T is singular
  const double lam2 = is_damped ? (rtol * smax) * (rtol * smax) : 0.0;
  if (k >= 3) {
    const Mat3 G = B * B.transpose() + lam2 * Mat3::Identity();
    return B.transpose() * G.llt().solve(rdot);
  }
  const Mat G = B.transpose() * B + lam2 * Mat::Identity(k, k);
  return G.llt().solve(B.transpose() * rdot);
}

/// The buffers of eq. 14 and of its reports, kept from step to step (no heap once warm).
struct Eq14Work {
  RankRevealing vision;   // the vision term's factorisation
  Vec e, rdot, err, y, b, kept, target, v, t1, t2, t3;
  Mat J, JQ, Ur, UrJ;
  std::vector<int> seen;
  std::vector<Mat3> grams;   // the legs' Gram matrices (eq14_report's scale, where needed)
};

/// Eq. 14: r-dot from the stance and vision terms, then u = J_rtheta^-1 r-dot leg by leg, damped
/// near a leg singularity. Writes u and the damped flags (one per leg).
///
/// The vision term N (J_xr N)^+ e, N a basis of J_lr's null space, is computed as
/// Q (J_xr Q)^+ e with Q an orthonormal basis of the rigid motions range(J_rp): the null space
/// is the rigid motions plus the flexes F orthogonal to them, and J_xr F = J_xp J_rp^+ F = 0, so
/// J_xr N = [J_xr Q, 0] in that basis and both give the same r-dot and the same rank.
inline LawOutcome eq14(const Robot& rob, const Eq14& law, Context& ctx, Eq14Work& w, Vec& u,
                       std::vector<char>& damped) {
  Snapshot& s = *ctx.snap;
  LawOutcome out;
  RankRevealing& lr = s.lr(law.stance_rtol);
  out.stance_rank = lr.rank;
  const int nl = static_cast<int>(s.l.size());
  Vec& e = w.e;
  e.resize(nl);
  for (int i = 0; i < nl; ++i) e[i] = law.K_l * (ctx.l_d[i] - s.l[i]);
  Vec& rdot = w.rdot;
  s.lr_solve(e, rdot);
  std::vector<int>& seen = w.seen;
  seen.clear();
  const int m = static_cast<int>(s.x.size());
  seen.reserve(m);
  for (int i = 0; i < m; ++i)
    if (std::isfinite(ctx.x[i])) seen.push_back(i);
  if (!seen.empty()) {
    const Mat& Q = s.rigid_basis();
    Mat& J = w.J;
    Vec& err = w.err;
    J.resize(seen.size(), s.J_xr.cols());
    err.resize(seen.size());
    for (std::size_t k = 0; k < seen.size(); ++k) {
      J.row(k) = s.J_xr.row(seen[k]);
      err[k] = law.K_x * (ctx.x_d[seen[k]] - ctx.x[seen[k]]);
    }
    err.noalias() -= J * rdot;
    w.JQ.noalias() = J * Q;
    w.vision.compute(w.JQ, law.vision_rtol, -1.0, false);
    out.vision_rank = w.vision.rank;
    w.vision.solve(err, w.y);
    rdot.noalias() += Q * w.y;
  }
  u.setZero(rob.nj);
  damped.assign(rob.legs.size(), 0);
  out.leg_smin = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < rob.legs.size(); ++i) {
    const auto& cols = rob.legs[i];
    const Eigen::Index k = static_cast<Eigen::Index>(cols.size());
    const Vec3 ri = rdot.segment<3>(3 * i);
    bool is_damped;
    double smin;
    if (k == 3) {   // a square leg block: fixed-size 3 x 3 algebra
      Mat3 B;
      for (int c = 0; c < 3; ++c) B.col(c) = s.J_rtheta.block<3, 1>(3 * i, cols[c]);
      const Vec3 ui = leg_inverse(B, law.leg_singular_rtol, ri, is_damped, smin);
      for (int c = 0; c < 3; ++c) u[cols[c]] = ui[c];
    } else {
      Mat B(3, k);
      for (Eigen::Index c = 0; c < k; ++c) B.col(c) = s.J_rtheta.block(3 * i, cols[c], 3, 1);
      const Vec ui = leg_inverse(B, law.leg_singular_rtol, ri, is_damped, smin);
      for (Eigen::Index c = 0; c < k; ++c) u[cols[c]] = ui[c];
    }
    damped[i] = is_damped;
    out.leg_smin = std::min(out.leg_smin, smin);
  }
  return out;
}

/// The report of one equality level of eq. 14's stack, without building its rows (the paper's
/// stack: stance distances / image points / regularization, one task of weight 1 per level):
/// the residual of the level's rows (task_rows) at u, by the same projections. rdot = J_rtheta u.
/// Returns false for a level it does not know (the caller then builds the rows).
/// The Gram matrices B_i B_i^T of the leg blocks of J_rtheta (block diagonal: foot i moves only
/// with its leg's joints), for squared_norm_through_legs.
inline void leg_grams(const Robot& rob, const Mat& J_rtheta, std::vector<Mat3>& grams) {
  grams.resize(rob.legs.size());
  for (std::size_t i = 0; i < rob.legs.size(); ++i) {
    grams[i].setZero();
    for (int c : rob.legs[i]) {
      const Vec3 col = J_rtheta.block<3, 1>(3 * i, c);
      grams[i].noalias() += col * col.transpose();
    }
  }
}

/// ||Ar J_rtheta||_F^2 for rows Ar in foot-velocity space: the sum over rows and legs of
/// a G_i a^T, a the row's three columns of leg i, without forming the product.
template <typename Rows>
inline double squared_norm_through_legs(const std::vector<Mat3>& grams, const Rows& Ar) {
  double total = 0.0;
  for (Eigen::Index r = 0; r < Ar.rows(); ++r)
    for (std::size_t i = 0; i < grams.size(); ++i) {
      const Vec3 a = Ar.row(r).template segment<3>(3 * i).transpose();
      total += a.dot(grams[i] * a);
    }
  return total;
}

inline bool eq14_report(const Robot& rob, const LevelSpec& level, Context& ctx, const Vec& u, const Vec& rdot,
                        double leg_smin, Eq14Work& w, LevelOutcome& out) {
  if (level.tasks.size() != 1 || level.tasks[0].weight != 1.0) return false;
  const TaskSpec& t = level.tasks[0];
  Snapshot& s = *ctx.snap;
  double residual = 0.0, b_norm = 0.0, A_norm = 0.0;   // the level's scale (see report)
  bool decided = false;   // met already decided by a cheaper sufficient test (see ImagePoints)
  int rows = 0;
  std::vector<Mat3>& grams = w.grams;
  switch (t.kind) {
    case TaskKind::StanceDistances: {
      const int nl = static_cast<int>(s.l.size()), cols = static_cast<int>(s.J_lr.cols());
      Vec& b = w.b;
      b.resize(nl);
      for (int i = 0; i < nl; ++i) b[i] = t.gain * (ctx.l_d[i] - s.l[i]);
      RankRevealing& lr = s.lr(t.param);
      Mat& Ur = w.Ur;
      lr.left(Ur);
      Vec& kept = w.kept;
      kept.noalias() = Ur.transpose() * b;
      // rows U_r^T J_lr J_rtheta u = U_r^T b, then the flexes F^T (J_rtheta u) = K_l F^T (r_hold - r),
      // F an orthonormal basis of the complement of J_lr's kept row space and the rigid motions
      w.t1.noalias() = s.J_lr * rdot;
      w.t2.noalias() = Ur.transpose() * w.t1;
      w.t2 -= kept;
      const double kept_res = w.t2.norm();
      const int nf = t.hold_flexes ? std::max(cols - lr.rank - 6, 0) : 0;
      double flex_res = 0.0, b2 = b.squaredNorm();
      const Mat& Q = s.rigid_basis();
      const Mat& Vr = nf ? s.lr_V() : Q;   // (Q: a placeholder, unused without flexes)
      if (nf) {   // ||F^T v||, F an orthonormal basis of the complement of [V_r, Q_rigid]
        Vec& target = w.target;
        hold_error(rob, ctx, target);
        target *= t.gain;
        Vec& v = w.v;
        v = rdot - target;
        w.t2.noalias() = Vr.transpose() * v;
        v.noalias() -= Vr * w.t2;
        w.t3.noalias() = Q.transpose() * v;
        v.noalias() -= Q * w.t3;
        flex_res = v.norm();
        // ||F^T target||^2 = ||target||^2 - ||V_r^T target||^2 - ||Q^T target||^2 (column by
        // column: no temporaries)
        double in_span = 0.0;
        for (Eigen::Index c = 0; c < Vr.cols(); ++c) {
          const double d = Vr.col(c).dot(target);
          in_span += d * d;
        }
        for (Eigen::Index c = 0; c < Q.cols(); ++c) {
          const double d = Q.col(c).dot(target);
          in_span += d * d;
        }
        b2 += std::max(target.squaredNorm() - in_span, 0.0);
      }
      rows = lr.rank + nf;
      w.t1 = b;
      w.t1.noalias() -= Ur * kept;
      residual = std::hypot(std::hypot(kept_res, flex_res), w.t1.norm());
      b_norm = std::sqrt(b2);
      // ||A||_F >= leg_smin ||[U_r^T J_lr; F^T]||_F, and ||U_r^T J_lr||_F^2 is ||J_lr||_F^2 less
      // its cut singular values, each below rtol ||J_lr||_F: a lower bound that decides "met"
      // without the product in the usual case; the exact norm only where it does not
      const double jl2 = s.J_lr.squaredNorm();
      const double low = leg_smin * std::sqrt(std::max(jl2 * (1.0 - (nl - lr.rank) * t.param * t.param), 0.0) + nf);
      decided = residual <= kMetRtol * (b_norm + low * u.norm());
      if (!decided) {
        leg_grams(rob, s.J_rtheta, grams);
        w.UrJ.noalias() = Ur.transpose() * s.J_lr;
        double A2 = squared_norm_through_legs(grams, w.UrJ);
        if (nf)   // ||F^T J||^2 = ||J||^2 - ||V_r^T J||^2 - ||Q^T J||^2 ([V_r, Q, F] is orthonormal)
          A2 += std::max(s.J_rtheta.squaredNorm() - squared_norm_through_legs(grams, Vr.transpose()) -
                             squared_norm_through_legs(grams, Q.transpose()), 0.0);
        A_norm = std::sqrt(A2);
      }
      break;
    }
    case TaskKind::ImagePoints: {
      double r2 = 0.0, b2 = 0.0, Au2 = 0.0;
      for (int i : t.features)
        if (std::isfinite(ctx.x[i])) {
          const double target = t.gain * (ctx.x_d[i] - ctx.x[i]);
          const double Au = s.J_xr.row(i).dot(rdot);
          r2 += (Au - target) * (Au - target);
          b2 += target * target;
          Au2 += Au * Au;
          ++rows;
        }
      residual = std::sqrt(r2);
      b_norm = std::sqrt(b2);
      // ||A||_F ||u|| >= ||A u||: a residual within kMetRtol of ||b|| + ||A u|| is met without
      // the Frobenius norm (the usual case: image rows are met to ~1e-12 of what they ask)
      decided = residual <= kMetRtol * (b_norm + std::sqrt(Au2));
      if (!decided) {
        leg_grams(rob, s.J_rtheta, grams);
        double A2 = 0.0;
        for (int i : t.features)
          if (std::isfinite(ctx.x[i])) A2 += squared_norm_through_legs(grams, s.J_xr.row(i));
        A_norm = std::sqrt(A2);
      }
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
  out.met = out.status == Minimised || decided || residual <= kMetRtol * (b_norm + A_norm * u.norm());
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

/// Settings of the strict hierarchical QP (wbc.solvers.hqp.HierarchicalQP).
struct HqpSettings {
  double rtol = 1e-6;   // the relative rank tolerance of a level's equality rows
};

/// The buffers of one HQP level, kept from step to step: at a level's usual sizes no heap.
struct LevelWork {
  Mat A, G, U, MV, UMV;      // level_qp's least-squares form
  Vec cc, h, x, t;
  Mat Z, AZ, CZ, CZl, Ca;    // the cascade: the null basis below this level, the level in it
  Vec c, da, dl, y;
  std::vector<Eigen::Index> keep;
  Vec residual, gap;         // the report's A u - b and C u - d
};

/// One level's QP in y (wbc.solvers.hqp): min 1/2 ||M y - c||^2 within M's rank (M factorised in
/// `rr`) + 1/2 ||w||^2 s.t. Ca y <= da, Cl y - w <= dl, solved exactly by the
/// active-set method `as` (warm-started from its last working set). In the least-squares form
/// of ActiveSetLS: x = (y, w), A = [U_r^T M V_r V_r^T, 0; 0, I], c = (U_r^T c, 0). Returns the
/// status (Solved, or Failed at the iteration cap with the message); y, and the certificate.
inline int level_qp(RankRevealing& rr, const Mat& M, const Vec& c, const Mat& Ca, const Vec& da, const Mat& Cl,
                    const Vec& dl, ActiveSetLS& as, LevelWork& w, Vec& y, Certificate& cert, std::string& message) {
  const Eigen::Index k = Ca.cols(), s = Cl.rows(), na = Ca.rows();
  rr.solve(c, y);   // the least-squares optimum, min-norm
  cert = Certificate();
  if (na == 0 && s == 0) return Solved;
  // if it meets every inequality with margin, it is the QP's solution (w = 0, the objective at
  // its unconstrained minimum, no row active)
  const double margin = 1e-7;
  bool inside = true;
  if (na) {
    w.t.noalias() = Ca * y;
    inside = (w.t.array() < (da.array() - margin)).all();
  }
  if (inside && s) {
    w.t.noalias() = Cl * y;
    inside = (w.t.array() < (dl.array() - margin)).all();
  }
  if (inside) return Solved;
  const Eigen::Index r = rr.rank, n = k + s, m = na + s;
  w.A.setZero(r + s, n);
  w.cc.setZero(r + s);
  if (r) {
    rr.left(w.U);
    w.MV.noalias() = M * rr.V;
    w.UMV.noalias() = w.U.transpose() * w.MV;
    w.A.topLeftCorner(r, k).noalias() = w.UMV * rr.V.transpose();
    w.cc.head(r).noalias() = w.U.transpose() * c;
  }
  w.A.bottomRightCorner(s, s).setIdentity();
  w.G.setZero(m, n);
  w.G.topLeftCorner(na, k) = Ca;
  w.G.bottomLeftCorner(s, k) = Cl;
  w.G.bottomRightCorner(s, s).setIdentity();
  w.G.bottomRightCorner(s, s) *= -1.0;
  w.h.resize(m);
  w.h.head(na) = da;
  w.h.tail(s) = dl;
  w.x.setZero(n);   // feasible: da >= 0 (the cascade floors it), w = max(0, -dl)
  w.x.tail(s) = (-dl).cwiseMax(0.0);
  as.solve(w.A, w.cc, w.G, w.h, as.working, w.x);
  y = w.x.head(k);
  cert = as.cert;
  if (!as.optimal) {
    message = "active set: iteration cap (" + std::to_string(as.iterations) + ") reached";
    return Failed;
  }
  return Solved;
}

/// The lexicographic cascade (wbc.solvers.hqp.HierarchicalQP.solve); u and one outcome per level.
/// `keptC`, `keptd`: the inequalities of the levels solved so far (buffers of the caller).
inline void hqp(const HqpSettings& set, const std::vector<LevelSpec>& levels, const std::vector<Rows>& rows,
                int nj, std::vector<RankRevealing>& work, std::vector<ActiveSetLS>& qps, std::vector<LevelWork>& lw,
                Mat& keptC, Vec& keptd, Vec& u, std::vector<LevelOutcome>& outcomes) {
  u.setZero(nj);
  Eigen::Index total = 0;   // every level's inequality rows, kept as the cascade goes down
  for (const Rows& r : rows) total += r.d.size();
  keptC.resize(total, nj);
  keptd.resize(total);
  Eigen::Index c0 = 0;      // the rows of keptC filled so far
  const Mat* Z = nullptr;   // the null basis of the levels above (nullptr: the identity, no products)
  for (std::size_t li = 0; li < levels.size(); ++li) {
    const Rows& r = rows[li];
    LevelOutcome& o = outcomes[li];
    LevelWork& w = lw[li];
    o.status = Solved;
    o.message.clear();
    const Eigen::Index k = Z ? Z->cols() : nj;
    if (k && (r.b.size() || r.d.size())) {
      // compress M = A Z at rtol * ||A||_F: its rank, least-squares optimum and null basis (no
      // null basis after the last level: nothing below uses it)
      const bool last = li + 1 == levels.size();
      if (Z) w.AZ.noalias() = r.A * *Z;
      const Mat& M = Z ? w.AZ : r.A;
      w.c = r.b;
      if (Z) w.c.noalias() -= r.A * u;   // u = 0 while Z is the identity
      RankRevealing& rr = work[li];
      rr.compute(M, set.rtol, r.A.norm(), !last);
      // the levels above's inequalities in y, rows this level cannot move dropped, floored at 0
      w.keep.clear();
      if (c0) {
        w.keep.reserve(c0);
        if (Z) w.CZ.noalias() = keptC.topRows(c0) * *Z;
        else w.CZ = keptC.topRows(c0);
        for (Eigen::Index i = 0; i < c0; ++i)
          if (w.CZ.row(i).norm() > 1e-9 * std::max(keptC.row(i).norm(), 1e-300)) w.keep.push_back(i);
      }
      w.Ca.resize(w.keep.size(), k);
      w.da.resize(w.keep.size());
      for (std::size_t j = 0; j < w.keep.size(); ++j) {
        w.Ca.row(j) = w.CZ.row(w.keep[j]);
        w.da[j] = std::max(keptd[w.keep[j]] - keptC.row(w.keep[j]).dot(u), 0.0);
      }
      if (Z) w.CZl.noalias() = r.C * *Z;
      const Mat& Cl = Z ? w.CZl : r.C;
      w.dl = r.d;
      if (Z) w.dl.noalias() -= r.C * u;
      o.status = level_qp(rr, M, w.c, w.Ca, w.da, Cl, w.dl, qps[li], w, w.y, o.certificate, o.message);
      if (Z) u.noalias() += *Z * w.y;
      else u += w.y;
      if (!last) {
        if (Z) w.Z.noalias() = *Z * rr.null;
        else w.Z = rr.null;
        Z = &w.Z;
      }
    }
    if (r.d.size()) {
      keptC.middleRows(c0, r.C.rows()) = r.C;
      w.t.noalias() = r.C * u;
      keptd.segment(c0, r.d.size()) = r.d.cwiseMax(w.t);
      c0 += r.d.size();
    }
  }
}

}  // namespace wbc
