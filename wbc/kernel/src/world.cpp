// The simulated world's per-step work (world.hpp).
#include "world.hpp"

#include <chrono>
#include <limits>

namespace wbc {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}

Sensing::Sensing(const Vec& size, bool round, int latency) : size_(size), round_(round) {
  if (latency < 0) throw BadInput("latency = " + std::to_string(latency) + ": expected 0 or more frames");
  ring_.assign(latency + 1, Vec::Zero(size.size()));
}

void Sensing::measure(const double* x_true, const double* offset, const bool* missing, Vec& out) const {
  const int m = size();
  out.resize(m);
  for (int i = 0; i < m; i += 2) {
    const double u = x_true[i], v = x_true[i + 1];
    const bool outside = u < 0 || u >= size_[i] || v < 0 || v >= size_[i + 1];
    if (outside || (missing && missing[i / 2])) {
      out[i] = out[i + 1] = kNaN;
      continue;
    }
    out[i] = offset ? u + offset[i] : u;
    out[i + 1] = offset ? v + offset[i + 1] : v;
    if (round_) {
      out[i] = std::nearbyint(out[i]);   // half to even, as numpy's round
      out[i + 1] = std::nearbyint(out[i + 1]);
    }
  }
}

const Vec& Sensing::take(const double* x_true, const double* offset, const bool* missing) {
  const int capacity = static_cast<int>(ring_.size());
  if (count_ < capacity) {
    measure(x_true, offset, missing, ring_[count_++]);
  } else {   // the oldest is dropped: its slot takes the newest
    measure(x_true, offset, missing, ring_[head_]);
    head_ = (head_ + 1) % capacity;
  }
  return ring_[head_];
}

Gate::Gate(int m, double gate, int reacquire)
    : gate_(gate), reacquire_(reacquire), reference_(Vec::Constant(m, kNaN)), age_(Eigen::VectorXi::Zero(m / 2)) {}

void Gate::predict(const double* dx) { reference_ += Eigen::Map<const Vec>(dx, reference_.size()); }

void Gate::accept(const Vec& x, Vec& out) {
  out = x;
  if (!(gate_ > 0)) return;
  for (int i = 0; i < static_cast<int>(age_.size()); ++i) {
    const double du = out[2 * i] - reference_[2 * i], dv = out[2 * i + 1] - reference_[2 * i + 1];
    const bool seen = std::isfinite(out[2 * i]);
    const bool fresh = !std::isfinite(reference_[2 * i]) || age_[i] > reacquire_;
    if (seen && !fresh && std::hypot(du, dv) > gate_) {
      out[2 * i] = out[2 * i + 1] = kNaN;
      ++rejected;
      ++age_[i];
    } else if (seen) {
      reference_.segment<2>(2 * i) = out.segment<2>(2 * i);
      age_[i] = 0;
    } else {
      ++age_[i];
    }
  }
}

KinematicRun::KinematicRun(Controller& law, PixelPoints& pixels, std::shared_ptr<const Robot> truth,
                           Sensing& sensing, Gate& gate, double dt, const Vec& vlimit, RunLog log,
                           KinematicWorld world)
    : law_(law), pixels_(pixels), truth_(truth), kin_(truth, law.kinematics().n_points()), chain_(truth),
      sensing_(sensing), gate_(gate), dt_(dt), vlimit_(vlimit), log_(log),
      world_(world) {
  if (!(dt > 0 && std::isfinite(dt))) throw BadInput("dt = " + std::to_string(dt) + " s: expected a positive period");
  at_limit.setZero(truth_->nj);
  true_depth_.resize(truth_->cameras.size(), kin_.n_points());
}

void KinematicRun::run(int k0, int k1, const double* offsets, const bool* missing) {
  const Robot& rob = *truth_;
  const int nq = rob.nq, nj = rob.nj, n = rob.n_feet(), p = kin_.n_points(), m = sensing_.size();
  const int L = static_cast<int>(law_.residual.size()), nl = static_cast<int>(law_.l.size());
  const int nc = static_cast<int>(rob.cameras.size());
  if (k0 < 0 || k1 > log_.K || k0 > k1) throw BadInput("steps " + std::to_string(k0) + " .. " + std::to_string(k1) +
                                                        ": expected within 0 .. " + std::to_string(log_.K));
  Eigen::Map<Vec> q(world_.q, nq);
  Eigen::Map<RowPoints> holds(world_.footholds, n, 3), believed(world_.believed, n, 3), feet(world_.feet, n, 3);
  const Eigen::Map<const RowPoints> original(world_.original, n, 3);
  bool sliding = false;
  for (int i = 0; i < n; ++i) sliding = sliding || world_.sliding[i];
  for (int k = k0; k < k1; ++k) {
    const Eigen::Map<const RowPoints> targets(log_.targets + static_cast<std::ptrdiff_t>(k) * p * 3, p, 3);
    if (log_.due[k]) {   // a new image, measured and gated
      kin_.project(q, targets, image_);
      const std::ptrdiff_t row = k - k0;
      gate_.accept(sensing_.take(image_.data(), offsets ? offsets + row * m : nullptr,
                                 missing ? missing + row * (m / 2) : nullptr),
                   used_);
    }
    const auto tic = std::chrono::steady_clock::now();
    const RowPoints& points = pixels_.compute(q, used_);   // the law's odometry is the world's fit: q
    law_.sense(q, points);
    if (sliding) law_.set_footholds(believed.data());
    law_.solve(used_.data());
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - tic).count();
    // the step's record
    const auto put = [k](double* log, const auto& v, int width) {
      std::copy(v.data(), v.data() + width, log + static_cast<std::ptrdiff_t>(k) * width);
    };
    put(log_.q, q, nq);
    put(log_.u, law_.u, nj);
    put(log_.x_image, image_, m);
    put(log_.x, used_, m);
    put(log_.law_points, points, 3 * p);
    put(log_.l, law_.l, nl);
    put(log_.level_residual, law_.residual, L);
    put(log_.level_violation, law_.violation, L);
    put(log_.feet_true, feet, 3 * n);
    put(log_.base_true, q, 7);
    put(log_.base_estimate, q, 7);
    log_.step_seconds[k] = seconds;
    kin_.depths(q, targets, true_depth_);
    for (int c = 0; c < nc; ++c)   // (cameras, p) row-major
      for (int j = 0; j < p; ++j) {
        const std::ptrdiff_t at = (static_cast<std::ptrdiff_t>(k) * nc + c) * p + j;
        log_.depth[at] = pixels_.depth(c, j);
        log_.depth_true[at] = true_depth_(c, j);
      }
    for (int i = 0; i < L; ++i) {
      log_.level_met[k * L + i] = law_.met[i];
      log_.level_active[k * L + i] = law_.active[i];
    }
    for (int i = 0; i < n; ++i) log_.damped[k * n + i] = law_.damped[i];
    log_.valid[k] = used_.array().isFinite().count();   // the features the law used
    uc_ = law_.u;
    for (int j = 0; j < nj; ++j) {
      const bool over = vlimit_.size() && std::abs(uc_[j]) > vlimit_[j];
      log_.saturated[k * nj + j] = over;
      if (over) uc_[j] = std::min(std::max(uc_[j], -vlimit_[j]), vlimit_[j]);
    }
    done = k + 1;
    if (k + 1 >= log_.K) break;
    // the world moves: the gate predicts the commanded image motion, the chain integrates
    dx_ = law_.xdot * dt_;
    gate_.predict(dx_.data());
    chain_.step(q, uc_, dt_, holds);
    q = chain_.q;
    at_limit = chain_.at_limit;
    feet = chain_.feet;
    for (int i = 0; i < n; ++i)
      if (world_.sliding[i]) holds.row(i) = feet.row(i);
    believed = holds;
    Eigen::Map<RowPoints>(log_.slip + static_cast<std::ptrdiff_t>(k + 1) * 3 * n, n, 3) = feet - original;
    for (int j = 0; j < nj; ++j) log_.at_limit[(k + 1) * nj + j] = at_limit[j];
  }
}

}  // namespace wbc
