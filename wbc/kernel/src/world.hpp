// The simulated world's per-step work (wbc.lab.sim, wbc.lab.sensing): the camera's measurement of
// a true image and its latency, the law's outlier gate, and the run of the kinematic plant with
// projected cameras, steps at a time, writing each step into the run's log.
#pragma once

#include "controller.hpp"
#include "pixels.hpp"

#include <vector>

namespace wbc {

/// What a camera delivers (wbc.lab.sensing): the true image x (2 per feature point, px) plus the
/// caller's random offset (outliers and noise, px), rounded to whole pixels if `round`; a point
/// outside its image (u not in [0, width), v not in [0, height)) or marked missing is NaN. The
/// measurements are queued: `take` returns the one `latency` images older than the latest.
class Sensing {
 public:
  /// `size`: (width, height) of each feature point's camera, px, point by point (m values).
  Sensing(const Vec& size, bool round, int latency);

  /// The measurement of x_true (offset, missing: null for none), into `out`.
  void measure(const double* x_true, const double* offset, const bool* missing, Vec& out) const;
  /// measure, queued; returns the measurement `latency` images old (or the first one, before that).
  const Vec& take(const double* x_true, const double* offset, const bool* missing);

  int size() const { return static_cast<int>(size_.size()); }

 private:
  Vec size_;
  bool round_;
  std::vector<Vec> ring_;   // the last latency + 1 measurements, oldest at head_
  int head_ = 0, count_ = 0;
};

/// The law's outlier gate (wbc.lab.sensing): a measured point farther than `gate` px from its
/// reference is dropped (NaN); the reference is the point's last accepted measurement moved by
/// the predicted image motion since; a point missing for more than `reacquire` images is
/// accepted as it comes. gate <= 0: every measurement accepted.
class Gate {
 public:
  Gate(int m, double gate, int reacquire);
  /// Every reference moved by the image motion dx (m, px) predicted for the last step.
  void predict(const double* dx);
  /// The gated copy of x (m, px) into `out`.
  void accept(const Vec& x, Vec& out);
  long rejected = 0;

 private:
  double gate_;
  int reacquire_;
  Vec reference_;
  Eigen::VectorXi age_;
};

/// The log's arrays a run writes (row-major, K rows; owned by the caller). Row k of slip and
/// at_limit is written by step k - 1 (row 0 by the caller).
struct RunLog {
  int K = 0;
  const double* targets = nullptr;   // K x p x 3, the true target points (the caller's, before the run)
  const bool* due = nullptr;         // K: the camera takes an image at step k
  double *q = nullptr, *u = nullptr, *x_image = nullptr, *x = nullptr, *law_points = nullptr, *l = nullptr,
         *slip = nullptr, *level_residual = nullptr, *level_violation = nullptr, *step_seconds = nullptr,
         *depth = nullptr, *depth_true = nullptr, *feet_true = nullptr, *base_true = nullptr,
         *base_estimate = nullptr;
  bool *level_met = nullptr, *damped = nullptr, *at_limit = nullptr, *saturated = nullptr;
  std::int64_t *level_active = nullptr, *valid = nullptr;
};

/// The world of the kinematic plant (wbc.lab.sim): its true configuration q (nq), footholds
/// (n x 3), the footholds the law believes in, the feet at the start, the feet free to slide
/// (n) and the feet now (n x 3) — the caller's arrays, changed in place.
struct KinematicWorld {
  double *q = nullptr, *footholds = nullptr, *believed = nullptr, *feet = nullptr;
  const double* original = nullptr;
  const bool* sliding = nullptr;
};

/// Runs of the kinematic plant seen through projected cameras, with exact encoders: the control
/// loop of wbc.lab.sim.Simulation with its world, compiled. Step k at t = k dt: the camera's
/// image of the targets from the true q (when due), its measurement queued and gated; the law
/// at q (its odometry: the chain it fits is the world's) with the points from its pixels; the
/// command, clipped to the velocity limits, integrates the chain (theta += u dt, the base fitted
/// onto the footholds); a sliding foot's foothold follows it.
class KinematicRun {
 public:
  /// `vlimit`: the joints' velocity limits (rad/s; empty: no saturation). A non-finite command
  /// cannot reach the world: the law's solve refuses it (SolveFailure naming the entry).
  KinematicRun(Controller& law, PixelPoints& pixels, std::shared_ptr<const Robot> truth, Sensing& sensing,
               Gate& gate, double dt, const Vec& vlimit, RunLog log, KinematicWorld world);

  /// Steps k0 .. k1 - 1; `offsets` ((k1 - k0) x m px) and `missing` ((k1 - k0) x m / 2) the
  /// camera's random part for the images of those steps (null: none). The world's arrays are
  /// read at the start (q, footholds, feet) and written back as the steps go.
  void run(int k0, int k1, const double* offsets, const bool* missing);

  int features() const { return sensing_.size(); }
  int done = 0;   // steps recorded so far
  Eigen::Array<bool, Eigen::Dynamic, 1> at_limit;   // the joints the last step stopped at a limit

 private:
  Controller& law_;
  PixelPoints& pixels_;
  std::shared_ptr<const Robot> truth_;
  Kinematics kin_;
  Chain chain_;
  Sensing& sensing_;
  Gate& gate_;
  double dt_;
  Vec vlimit_;
  RunLog log_;
  KinematicWorld world_;
  Vec image_, used_, uc_, dx_;
  Mat true_depth_;
};

}  // namespace wbc
