// The stack solvers (solvers.hpp states each).
#include "solvers.hpp"

#include <algorithm>
#include <limits>

namespace wbc {

namespace {

/// One leg's joint rates for its foot velocity r-dot (m/s) through its 3 x k block B, damped near
/// a singularity (the oracle's damped_leg_inverses): s_max, s_min from the eigenvalues of the Gram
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

}  // namespace

int rank_pinv(const Mat& A, double rtol, double scale, Mat& pinv) {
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
void report(const Level& level, const Rows& rows, const Vec& u, double tol, LevelOutcome& out,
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
LawOutcome eq14(const Eq14& law, Context& ctx, Eq14Work& w, Vec& u, std::vector<char>& damped) {
  const Robot& rob = *ctx.robot;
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
bool rate_report(const Level& level, Context& ctx, const Vec& u, const Vec& rdot, double leg_smin,
                 LevelOutcome& out) {
  if (level.tasks.size() != 1 || level.tasks[0]->weight != 1.0) return false;
  RateReport r;
  if (!level.tasks[0]->report_at(ctx, u, rdot, leg_smin, r)) return false;
  out.status = level.is_objective() ? Minimised : Solved;
  out.equalities = r.rows;
  out.inequalities = 0;
  out.residual = r.residual;
  out.violation = 0.0;
  out.active = 0;
  out.met = out.status == Minimised || r.decided || r.residual <= kMetRtol * (r.b_norm + r.A_norm * u.norm());
  out.conflicts.clear();
  return true;
}

bool eq14_law(const std::vector<Level>& levels, int n_features, double vision_rtol, double leg_singular_rtol,
              Eq14& law) {
  std::vector<Eq14Term> terms;
  for (const Level& lvl : levels) {
    bool constraints_only = true;
    for (const auto& t : lvl.tasks) constraints_only = constraints_only && t->is_constraint();
    if (constraints_only) continue;
    if (lvl.tasks.size() != 1 || lvl.tasks[0]->weight != 1.0) return false;
    terms.push_back(lvl.tasks[0]->eq14_term());
  }
  if (terms.size() < 2 || terms.size() > 3 || terms[0].role != Eq14Role::Stance || terms[1].role != Eq14Role::Vision)
    return false;
  if (terms.size() == 3 && terms[2].role != Eq14Role::FootRates) return false;
  const std::vector<int>& f = *terms[1].features;   // every feature, in order
  if (static_cast<int>(f.size()) != n_features) return false;
  for (int i = 0; i < n_features; ++i)
    if (f[i] != i) return false;
  law = Eq14{terms[0].gain, terms[1].gain, terms[0].rtol, vision_rtol, leg_singular_rtol};
  return true;
}

void recursive_null_space(const std::vector<Rows>& rows, double rtol, Vec& u) {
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
int level_qp(RankRevealing& rr, const Mat& M, const Vec& c, const Mat& Ca, const Vec& da, const Mat& Cl, const Vec& dl,
             ActiveSetLS& as, LevelWork& w, Vec& y, Certificate& cert, std::string& message, ExternalQP* external) {
  const Eigen::Index k = Ca.cols(), s = Cl.rows(), na = Ca.rows();
  rr.solve(c, y);   // the least-squares optimum, min-norm
  cert = Certificate();
  if (na == 0 && s == 0) return Solved;
  // if it meets every inequality with margin, it is the QP's solution (w = 0, the objective at
  // its unconstrained minimum, no row active). A level without equalities to serve (rank 0: its
  // cost is its rows' violation alone) is solved by y = 0 wherever y = 0 meets them, on their
  // bounds too: its cost is 0 there, the least it can be (the rows at their bounds stay for the
  // levels below, as kept rows)
  const auto meets = [&](const Vec& t, const Vec& d) {
    return rr.rank == 0 ? (t.array() <= d.array()).all() : (t.array() < (d.array() - 1e-7)).all();
  };
  bool inside = true;
  if (na) {   // (a buffer of its own: w.t holds the level's rows, of another size)
    w.ta.noalias() = Ca * y;
    inside = meets(w.ta, da);
  }
  if (inside && s) {
    w.t.noalias() = Cl * y;
    inside = meets(w.t, dl);
  }
  if (inside) return Solved;
  const Eigen::Index r = rr.rank, m = na + s;
  if (r) {
    rr.left(w.U);
    w.MV.noalias() = M * rr.V;
    w.UMV.noalias() = w.U.transpose() * w.MV;
  }
  w.h.resize(m);
  w.h.head(na) = da;
  w.h.tail(s) = dl;
  // the level's own rows that get a slack: every one for an external solver; for the active set,
  // those y = 0 violates (so that y = 0 with w = max(0, -dl) is feasible), then any row held
  // hard whose multiplier says the optimum would rather violate it (a slack's multiplier is its
  // w: a hard row with lambda > 0 has w = 0 < lambda, not optimal): the optimum of every row
  // with a slack, found in k + (rows with a slack) variables instead of k + s
  w.slack.clear();
  for (Eigen::Index i = 0; i < s; ++i)
    if (external || dl[i] < 0) w.slack.push_back(i);
  for (;;) {
    const Eigen::Index v = static_cast<Eigen::Index>(w.slack.size()), n = k + v;
    w.A.setZero(r + v, n);
    w.cc.setZero(r + v);
    if (r) {
      w.A.topLeftCorner(r, k).noalias() = w.UMV * rr.V.transpose();
      w.cc.head(r).noalias() = w.U.transpose() * c;
    }
    w.A.bottomRightCorner(v, v).setIdentity();
    w.G.setZero(m, n);
    w.G.topLeftCorner(na, k) = Ca;
    w.G.bottomLeftCorner(s, k) = Cl;
    w.x.setZero(n);   // feasible: da >= 0 (the cascade floors it), the rows without a slack have dl >= 0
    for (Eigen::Index j = 0; j < v; ++j) {
      w.G(na + w.slack[j], k + j) = -1.0;
      w.x[k + j] = std::max(-dl[w.slack[j]], 0.0);
    }
    if (external) {
      if (!external->solve(w.A, w.cc, w.G, w.h, w.x, message)) return Failed;
      y = w.x.head(k);
      return Solved;
    }
    as.solve(w.A, w.cc, w.G, w.h, as.working, w.x);
    y = w.x.head(k);
    cert = as.cert;
    if (!as.optimal) {
      message = "active set: iteration cap (" + std::to_string(as.iterations) + ") reached";
      return Failed;
    }
    const double tol = 1e-10 * std::max(1.0, as.lambda.lpNorm<Eigen::Infinity>());
    const std::size_t before = w.slack.size();
    for (Eigen::Index i = 0; i < s; ++i)
      if (as.lambda[na + i] > tol && std::find(w.slack.begin(), w.slack.end(), i) == w.slack.end())
        w.slack.push_back(i);
    if (w.slack.size() == before) return Solved;
    std::sort(w.slack.begin(), w.slack.end());
  }
}

void model_box(const Robot& robot, const double* q, double dt, Vec& lo, Vec& hi) {
  const int nj = robot.nj;
  lo.resize(nj);
  hi.resize(nj);
  for (int j = 0; j < nj; ++j) {
    const double v = robot.velocity[j];
    if (robot.continuous[j]) {
      lo[j] = -v;
      hi[j] = v;
      continue;
    }
    const double theta = robot.position(q, j);
    lo[j] = std::clamp((robot.lower[j] - theta) / dt, -v, v);
    hi[j] = std::clamp((robot.upper[j] - theta) / dt, -v, v);
  }
}

void confine(const Robot& robot, const Vec& lo, const Vec& hi, Vec& u) {
  double s = 1.0;
  for (Eigen::Index j = 0; j < u.size(); ++j)
    if (std::abs(u[j]) > robot.velocity[j]) s = std::min(s, robot.velocity[j] / std::abs(u[j]));
  if (s < 1.0) u *= s;
  for (Eigen::Index j = 0; j < u.size(); ++j) u[j] = std::clamp(u[j], lo[j], hi[j]);
}

void hqp(const HqpSettings& set, const std::vector<Level>& levels, const std::vector<Rows>& rows, const Vec& lo,
         const Vec& hi, std::vector<RankRevealing>& work, std::vector<ActiveSetLS>& qps, std::vector<LevelWork>& lw,
         Mat& keptC, Vec& keptd, Vec& u, std::vector<LevelOutcome>& outcomes) {
  const Eigen::Index nj = lo.size();
  // the model's box first: its least-violation point is u = clamp(0, lo, hi) (lo <= hi: no
  // violation), and its finite rows are kept above every level
  u = lo.cwiseMax(0.0).cwiseMin(hi);
  bool moved = (u.array() != 0.0).any();   // u = 0 while false (the products with u skipped)
  Eigen::Index box = 0;
  for (Eigen::Index j = 0; j < nj; ++j) box += std::isfinite(hi[j]) + std::isfinite(lo[j]);
  Eigen::Index total = box;   // and every level's inequality rows, kept as the cascade goes down
  for (const Rows& r : rows) total += r.d.size();
  keptC.resize(total, nj);
  keptd.resize(total);
  keptC.topRows(box).setZero();
  Eigen::Index c0 = 0;      // the rows of keptC filled so far
  for (Eigen::Index j = 0; j < nj; ++j) {
    if (std::isfinite(hi[j])) {
      keptC(c0, j) = 1.0;
      keptd[c0++] = hi[j];
    }
    if (std::isfinite(lo[j])) {
      keptC(c0, j) = -1.0;
      keptd[c0++] = -lo[j];
    }
  }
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
      if (moved) w.c.noalias() -= r.A * u;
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
      if (moved) w.dl.noalias() -= r.C * u;
      o.status = level_qp(rr, M, w.c, w.Ca, w.da, Cl, w.dl, qps[li], w, w.y, o.certificate, o.message, set.external);
      if (Z) u.noalias() += *Z * w.y;
      else u += w.y;
      moved = true;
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
