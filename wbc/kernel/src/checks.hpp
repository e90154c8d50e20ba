// The kernel's boundary: what it refuses, and the errors it raises for it. Every value that
// reaches a command (the configuration, the target points, the references, every task's rows,
// a level QP's solution) is checked here once per step, so a command is finite or an exception
// names its cause; the checks are scans of a few hundred doubles (tens of ns).
#pragma once

#include "linalg.hpp"

#include <cmath>
#include <stdexcept>
#include <string>

namespace wbc {

/// A value handed to the kernel that it cannot use (wbc.base.errors.InputError in Python).
struct BadInput : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

/// A solve that could not give a finite command (wbc.base.errors.SolverError in Python).
struct SolveFailure : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// The largest coordinate (m) of a target point or a foothold: past it, squares overflow long
/// before any camera or foot could be there.
inline constexpr double kMaxCoordinate = 1e6;

inline std::string entry_text(const char* what, Eigen::Index i, double v) {
  return std::string(what) + "[" + std::to_string(i) + "] = " + std::to_string(v);
}

/// Every entry of v[0 .. n) finite, else BadInput naming the first that is not.
inline void require_finite(const double* v, Eigen::Index n, const char* what) {
  for (Eigen::Index i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) throw BadInput(entry_text(what, i, v[i]) + ": expected a finite number");
}

/// Every entry of v[0 .. n) within +-kMaxCoordinate (m), else BadInput naming the first that is not.
inline void require_coordinates(const double* v, Eigen::Index n, const char* what) {
  for (Eigen::Index i = 0; i < n; ++i)
    if (!(std::abs(v[i]) <= kMaxCoordinate))
      throw BadInput(entry_text(what, i, v[i]) + " m: expected a finite coordinate within +-1e6 m");
}

/// The largest feature (px) a measurement takes: no camera's pixel is that far (any real one is
/// within 1e5), and below it squares cannot overflow.
inline constexpr double kMaxPixel = 1e150;

/// The first of v[0 .. n) that is neither NaN (not measured) nor within +-kMaxPixel, or -1.
inline Eigen::Index first_bad_feature(const double* v, Eigen::Index n) {
  for (Eigen::Index i = 0; i < n; ++i)
    if (!(std::abs(v[i]) <= kMaxPixel) && !std::isnan(v[i])) return i;
  return -1;
}

/// Measured features: a number within +-kMaxPixel or NaN (not measured), never an infinity.
inline void require_features(const double* v, Eigen::Index n, const char* what) {
  const Eigen::Index i = first_bad_feature(v, n);
  if (i >= 0) throw BadInput(entry_text(what, i, v[i]) + " px: expected a number within +-1e150, or NaN for not measured");
}

struct Rows;

/// A task's rows usable by a solver: A, b, C finite, d a number or +inf (no bound); else
/// SolveFailure naming the task and the first bad entry.
void require_rows(const Rows& rows, const std::string& task);

}  // namespace wbc
