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

/// Measured features: a number or NaN (not measured), never an infinity.
inline void require_features(const double* v, Eigen::Index n, const char* what) {
  for (Eigen::Index i = 0; i < n; ++i)
    if (std::isinf(v[i])) throw BadInput(entry_text(what, i, v[i]) + " px: expected a number, or NaN for not measured");
}

struct Rows;

/// A task's rows usable by a solver: A, b, C finite, d a number or +inf (no bound); else
/// SolveFailure naming the task and the first bad entry.
void require_rows(const Rows& rows, const std::string& task);

}  // namespace wbc
