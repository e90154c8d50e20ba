// How each task type's file binds its class to Python: a function registered at load time
// (WBC_BIND_TASK), run by module.cpp after the Task base class is bound. A new task type
// therefore touches no shared binding code.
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
