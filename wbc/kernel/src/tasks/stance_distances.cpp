// Task 1, the stance servo (eq. 5): l-dot = J_lr J_rtheta u = K_l (l_d - l), rank-safe, with
// the flexes of coplanar feet held (wbc.core.tasks.StanceDistances states the math).
#include "../task_type.hpp"

namespace wbc {
namespace {

class StanceDistances : public Task {
 public:
  StanceDistances(std::string name, double gain, double weight, const Params& p)
      : Task(std::move(name), gain, weight), rank_rtol(p.number("rank_rtol")), hold_flexes(p.flag("hold_flexes")) {}
  double rank_rtol;   // J_lr's singular values s_i <= rank_rtol s_max are cut
  bool hold_flexes;   // also hold the flexes: F^T J_rtheta u = K_l F^T (r_hold - r)

  const char* unit() const override { return "m/s"; }
  std::pair<int, int> counts(const Robot& robot, int) const override {
    const int n = robot.n_feet();
    return {n * (n - 1) / 2, 0};
  }
  Eq14Term eq14_term() const override { return {Eq14Role::Stance, gain, rank_rtol, nullptr}; }

  void rows(Context& ctx, Rows& out) override {
    Snapshot& s = *ctx.snap;
    const int nj = ctx.robot->nj;
    target(ctx);
    RankRevealing& lr = s.lr(rank_rtol);
    const int r = lr.rank;
    lr.left(Ur_);   // the kept row space of J_lr (its left singular subspace)
    kept_.noalias() = Ur_.transpose() * b_;
    const int cols = static_cast<int>(s.J_lr.cols());
    const int nf = hold_flexes ? std::max(cols - r - 6, 0) : 0;
    out.A.resize(r + nf, nj);
    out.b.resize(r + nf);
    out.A.topRows(r).noalias() = Ur_.transpose() * s.Jl();
    out.b.head(r) = kept_;
    if (nf) {
      // the flexes: the directions that are neither in J_lr's kept row space nor rigid motions
      // (which change no distance: J_lr J_rp = 0)
      const Mat F = s.flex_basis();
      out.A.bottomRows(nf).noalias() = F.transpose() * s.J_rtheta;
      hold_error(ctx, e_);
      out.b.tail(nf) = gain * (F.transpose() * e_);
    }
    out.unreachable = (b_ - Ur_ * kept_).norm();   // the part of b outside the kept row space
  }

  bool report_at(Context& ctx, const Vec& u, const Vec& rdot, double leg_smin, RateReport& out) override {
    Snapshot& s = *ctx.snap;
    const int nl = static_cast<int>(s.l.size()), cols = static_cast<int>(s.J_lr.cols());
    target(ctx);
    RankRevealing& lr = s.lr(rank_rtol);
    lr.left(Ur_);
    kept_.noalias() = Ur_.transpose() * b_;
    // rows U_r^T J_lr J_rtheta u = U_r^T b, then the flexes F^T (J_rtheta u) = K_l F^T (r_hold - r),
    // F an orthonormal basis of the complement of J_lr's kept row space and the rigid motions
    t1_.noalias() = s.J_lr * rdot;
    t2_.noalias() = Ur_.transpose() * t1_;
    t2_ -= kept_;
    const double kept_res = t2_.norm();
    const int nf = hold_flexes ? std::max(cols - lr.rank - 6, 0) : 0;
    double flex_res = 0.0, b2 = b_.squaredNorm();
    const Mat& Q = s.rigid_basis();
    const Mat& Vr = nf ? s.lr_V() : Q;   // (Q: a placeholder, unused without flexes)
    if (nf) {   // ||F^T v||, F an orthonormal basis of the complement of [V_r, Q_rigid]
      hold_error(ctx, target_);
      target_ *= gain;
      v_ = rdot - target_;
      t2_.noalias() = Vr.transpose() * v_;
      v_.noalias() -= Vr * t2_;
      t3_.noalias() = Q.transpose() * v_;
      v_.noalias() -= Q * t3_;
      flex_res = v_.norm();
      // ||F^T target||^2 = ||target||^2 - ||V_r^T target||^2 - ||Q^T target||^2 (column by
      // column: no temporaries)
      double in_span = 0.0;
      for (Eigen::Index c = 0; c < Vr.cols(); ++c) {
        const double d = Vr.col(c).dot(target_);
        in_span += d * d;
      }
      for (Eigen::Index c = 0; c < Q.cols(); ++c) {
        const double d = Q.col(c).dot(target_);
        in_span += d * d;
      }
      b2 += std::max(target_.squaredNorm() - in_span, 0.0);
    }
    out.rows = lr.rank + nf;
    t1_ = b_;
    t1_.noalias() -= Ur_ * kept_;
    out.residual = std::hypot(std::hypot(kept_res, flex_res), t1_.norm());
    out.b_norm = std::sqrt(b2);
    // ||A||_F >= leg_smin ||[U_r^T J_lr; F^T]||_F, and ||U_r^T J_lr||_F^2 is ||J_lr||_F^2 less
    // its cut singular values, each below rtol ||J_lr||_F: a lower bound that decides "met"
    // without the product in the usual case; the exact norm only where it does not
    const double jl2 = s.J_lr.squaredNorm();
    const double low =
        leg_smin * std::sqrt(std::max(jl2 * (1.0 - (nl - lr.rank) * rank_rtol * rank_rtol), 0.0) + nf);
    out.decided = out.residual <= kMetRtol * (out.b_norm + low * u.norm());
    if (!out.decided) {
      const auto& grams = s.grams(ctx.robot->legs);
      UrJ_.noalias() = Ur_.transpose() * s.J_lr;
      double A2 = squared_norm_through_legs(grams, UrJ_);
      if (nf)   // ||F^T J||^2 = ||J||^2 - ||V_r^T J||^2 - ||Q^T J||^2 ([V_r, Q, F] is orthonormal)
        A2 += std::max(s.J_rtheta.squaredNorm() - squared_norm_through_legs(grams, Vr.transpose()) -
                           squared_norm_through_legs(grams, Q.transpose()),
                       0.0);
      out.A_norm = std::sqrt(A2);
    }
    return true;
  }

 private:
  Vec b_, kept_, e_, t1_, t2_, t3_, target_, v_;
  Mat Ur_, UrJ_;

  /// b = K_l (l_d - l)
  void target(const Context& ctx) {
    const Snapshot& s = *ctx.snap;
    const int nl = static_cast<int>(s.l.size());
    b_.resize(nl);
    for (int i = 0; i < nl; ++i) b_[i] = gain * (ctx.l_d[i] - s.l[i]);
  }
};

}  // namespace

WBC_TASK_TYPE(declare_stance_distances) {
  return TaskType("stance_distances", "StanceDistances", R"(Task 1, the stance servo (eq. 5): l-dot = J_lr J_rtheta u = K_l (l_d - l). gain = K_l (1/s).

Rank-safe: J_lr = U S V^T is cut at s_i > rank_rtol * s_max (default 1e-3), the same cut as
the closed form's, and the task solves U_r^T J_lr J_rtheta u = U_r^T K_l (l_d - l): the
out-of-plane flexes of coplanar feet (J_lr of rank 2n - 3, docs/method.md) and the rounding
noise along them are never inverted. With 6 feet the 15 rates are not all reachable: the
part of K_l (l_d - l) outside the kept row space is reported as unreachable, and the level
as met only in the least-squares sense.

The flexes change no distance, so the paper's law leaves them free; vision cannot see them
(J_xr = J_xp J_rp^+) and eq. 14's minimum norm sets them to zero. A lower level that gains
from them through an active bound or a CoM row would lift a foot or push it into the
ground. With hold_flexes (the default) the task also holds them: the cut directions of
J_lr, less their rigid-motion part, give n - 3 rows F^T J_rtheta u = K_l F^T (r_hold - r)
(r_hold: the footholds seen from the base). Without bounds this changes no solution (the
flexes are zero anyway); with bounds it keeps the feet on the ground.)")
      .with_gain(5.0)
      .number("rank_rtol", "J_lr's relative rank cut", 1e-3, 0.0, 0.5)
      .boolean("hold_flexes", "also hold the flexes of coplanar feet", true)
      .needs_feet()
      .make<StanceDistances>();
}

}  // namespace wbc
