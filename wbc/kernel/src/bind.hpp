// Bindings a task file adds beyond its declaration (task_type.hpp), run by module.cpp after the
// Task base class is bound: the Python task (python_task.cpp), the support polygon the viewer
// draws (static_balance.cpp). A function registered at load time (WBC_BIND_TASK), so such a file
// touches no shared binding code either.
#pragma once

#include "task.hpp"

#include <nanobind/nanobind.h>
#include <nanobind/eigen/dense.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

namespace wbc {

using TaskBinder = void (*)(nanobind::module_&);

/// Registers a binder (called from static initialisers); returns the number registered.
int register_task_binder(TaskBinder binder);
/// Runs every registered binder.
void bind_tasks(nanobind::module_& m);

}  // namespace wbc

#define WBC_BIND_TASK(fn) \
  static void fn(nanobind::module_& m); \
  [[maybe_unused]] static const int fn##_registered = ::wbc::register_task_binder(&fn); \
  static void fn(nanobind::module_& m)
