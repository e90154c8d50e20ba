// The task rows of wbc.tasks in C++: each task turns the snapshot into equalities A u = b and
// inequalities C u <= d in joint-rate space u (rad/s). Same formulas as the Python reference;
// where the reference picks an orthonormal basis (SVD, QR), this code may pick another basis of
// the same subspace, which changes no solution and no residual (rows differ by an orthogonal
// transform).
#pragma once

#include "kinematics.hpp"

#include <limits>

namespace wbc {

enum class TaskKind {
  StanceDistances = 0,
  ImagePoints = 1,
  FixedFeet = 2,
  JointPositionLimits = 3,
  JointVelocityLimits = 4,
  FieldOfView = 5,
  RegularizationFeet = 6,
  RegularizationJoints = 7,
};

struct TaskSpec {
  TaskKind kind;
  double gain = 1.0;
  double weight = 1.0;
  double param = 0.0;         // stance: rank_rtol; limits / field of view: margin
  bool hold_flexes = true;    // stance
  std::vector<int> features;  // image points: indices into x
  Vec bound;                  // velocity limits, rad/s (nj)
  bool is_objective() const {
    return kind == TaskKind::RegularizationFeet || kind == TaskKind::RegularizationJoints;
  }
};

struct LevelSpec {
  std::vector<TaskSpec> tasks;
  bool is_objective() const {
    for (const auto& t : tasks)
      if (!t.is_objective()) return false;
    return true;
  }
};

/// A u = b, C u <= d, and the norm of the right-hand side no u can reach (wbc.tasks.Rows);
/// `task_inequalities`: how many rows of C each of the level's tasks gave, in order.
struct Rows {
  Mat A, C;
  Vec b, d;
  double unreachable = 0.0;
  std::vector<int> task_inequalities;
};

/// What a task may read at one step (wbc.tasks.TaskContext).
struct Context {
  Snapshot* snap;
  const double* x;       // measured features the law uses, px (NaN: not measured)
  const double* x_d;     // desired features, px
  const double* l_d;     // desired distances, m
  const double* holds;   // footholds (n x 3, row-major), ground frame, m
  const double* q;       // configuration (nq)
  double dt;
};

inline void append_rows(Rows& out, const Mat& A, const Vec& b) {
  const Eigen::Index r0 = out.A.rows();
  out.A.conservativeResize(r0 + A.rows(), A.cols());
  out.b.conservativeResize(r0 + b.size());
  out.A.bottomRows(A.rows()) = A;
  out.b.tail(b.size()) = b;
}

/// r_hold - r flattened (3n): the footholds seen from the base, less the feet.
inline void hold_error(const Robot& rob, const Context& ctx, Vec& e) {
  const Snapshot& s = *ctx.snap;
  const int n = rob.n_feet();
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

/// The rows of one task (see wbc/tasks.py for each formula).
inline void task_rows(const Robot& rob, const TaskSpec& t, Context& ctx, Rows& out) {
  Snapshot& s = *ctx.snap;
  const int nj = rob.nj;
  out.A.resize(0, nj);
  out.b.resize(0);
  out.C.resize(0, nj);
  out.d.resize(0);
  out.unreachable = 0.0;
  switch (t.kind) {
    case TaskKind::StanceDistances: {
      const int nl = static_cast<int>(s.l.size());
      Vec b(nl);
      for (int i = 0; i < nl; ++i) b[i] = t.gain * (ctx.l_d[i] - s.l[i]);
      RankRevealing& lr = s.lr(t.param);
      const int r = lr.rank;
      Mat Ur;   // the kept row space of J_lr (its left singular subspace)
      lr.left(Ur);
      const Vec kept = Ur.transpose() * b;
      const int cols = static_cast<int>(s.J_lr.cols());
      const int nf = t.hold_flexes ? std::max(cols - r - 6, 0) : 0;
      out.A.resize(r + nf, nj);
      out.b.resize(r + nf);
      out.A.topRows(r).noalias() = Ur.transpose() * s.Jl();
      out.b.head(r) = kept;
      if (nf) {
        // the flexes: the directions that are neither in J_lr's kept row space nor rigid motions
        // (which change no distance: J_lr J_rp = 0), i.e. the reference's cut directions less
        // their rigid-motion part
        const Mat F = s.flex_basis();
        out.A.bottomRows(nf).noalias() = F.transpose() * s.J_rtheta;
        Vec e;
        hold_error(rob, ctx, e);
        out.b.tail(nf) = t.gain * (F.transpose() * e);
      }
      out.unreachable = (b - Ur * kept).norm();   // the part of b outside the kept row space
      break;
    }
    case TaskKind::ImagePoints: {
      std::vector<int> seen;
      seen.reserve(t.features.size());
      for (int i : t.features)
        if (std::isfinite(ctx.x[i])) seen.push_back(i);
      out.A.resize(seen.size(), nj);
      out.b.resize(seen.size());
      const Mat& Jx = s.Jx();
      for (std::size_t k = 0; k < seen.size(); ++k) {
        out.A.row(k) = Jx.row(seen[k]);
        out.b[k] = t.gain * (ctx.x_d[seen[k]] - ctx.x[seen[k]]);
      }
      break;
    }
    case TaskKind::FixedFeet: {
      const auto Q = s.rigid().rightCols(s.J_rp.rows() - 6);
      out.A = Q.transpose() * s.J_rtheta;
      Vec e;
      hold_error(rob, ctx, e);
      out.b = t.gain * (Q.transpose() * e);
      break;
    }
    case TaskKind::JointPositionLimits: {
      box_rows(nj, out);
      for (int j = 0; j < nj; ++j) {
        const double theta = ctx.q[7 + j];
        out.d[j] = ((rob.upper[j] - t.param) - theta) / ctx.dt;
        out.d[nj + j] = (theta - (rob.lower[j] + t.param)) / ctx.dt;
      }
      break;
    }
    case TaskKind::JointVelocityLimits: {
      box_rows(nj, out);
      out.d << t.bound, t.bound;
      break;
    }
    case TaskKind::FieldOfView: {
      const int m = static_cast<int>(s.x.size());
      const int p = m / (2 * static_cast<int>(rob.cameras.size()));
      out.C.resize(2 * m, nj);
      out.C.topRows(m) = s.Jx() * ctx.dt;
      out.C.bottomRows(m) = -out.C.topRows(m);
      out.d.resize(2 * m);
      for (int i = 0; i < m; ++i) {
        const Camera& cam = rob.cameras[i / (2 * p)];
        const double size = (i % 2 == 0) ? cam.width : cam.height;
        out.d[i] = size - t.param - s.x[i];
        out.d[m + i] = s.x[i] - t.param;
      }
      break;
    }
    case TaskKind::RegularizationFeet:
      out.A = s.J_rtheta;
      out.b.setZero(s.J_rtheta.rows());
      break;
    case TaskKind::RegularizationJoints:
      out.A = Mat::Identity(nj, nj);
      out.b.setZero(nj);
      break;
  }
}

/// The level's rows, each task's scaled by sqrt(weight) (wbc.stack.Level.rows).
inline void level_rows(const Robot& rob, const LevelSpec& level, Context& ctx, Rows& out, Rows& work) {
  if (level.tasks.size() == 1 && level.tasks[0].weight == 1.0) {
    task_rows(rob, level.tasks[0], ctx, out);
    out.task_inequalities.assign(1, static_cast<int>(out.d.size()));
    return;
  }
  out.task_inequalities.clear();
  const int nj = rob.nj;
  out.A.resize(0, nj);
  out.b.resize(0);
  out.C.resize(0, nj);
  out.d.resize(0);
  double unreachable2 = 0.0;
  for (const auto& t : level.tasks) {
    task_rows(rob, t, ctx, work);
    const double w = std::sqrt(t.weight);
    append_rows(out, w * work.A, w * work.b);
    const Eigen::Index c0 = out.C.rows();
    out.C.conservativeResize(c0 + work.C.rows(), nj);
    out.d.conservativeResize(c0 + work.d.size());
    out.C.bottomRows(work.C.rows()) = w * work.C;
    out.d.tail(work.d.size()) = w * work.d;
    out.task_inequalities.push_back(static_cast<int>(work.d.size()));
    unreachable2 += (work.unreachable * w) * (work.unreachable * w);
  }
  out.unreachable = std::sqrt(unreachable2);
}

}  // namespace wbc
