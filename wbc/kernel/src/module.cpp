// wbc._kernel: the compiled control step, bound with nanobind. The Python side (wbc/controller.py)
// builds the robot and the stack from wbc's own objects and reads the outputs as numpy views.
// Each task type binds itself (tasks/*.cpp, bind.hpp) after the Task base class bound here.
#include "bind.hpp"
#include "collision.hpp"
#include "controller.hpp"
#include "task_type.hpp"

#include <nanobind/eigen/dense.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/vector.h>
#include <nanobind/stl/map.h>

namespace nb = nanobind;
using namespace nb::literals;
using namespace wbc;

namespace wbc {
void bind_world(nb::module_& m);   // world_bind.cpp
}

namespace {

using In1 = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using In2 = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

void check(std::size_t got, std::size_t want, const char* what) {
  if (got != want)
    throw std::invalid_argument(std::string(what) + " has " + std::to_string(got) + " values, expected " +
                                std::to_string(want));
}

void needs_references(const Controller& c) {
  if (!c.has_references())
    throw std::invalid_argument("no references: call set_references(x_d, l_d, footholds, dt) before solve or step");
}

Eigen::Map<const Vec> vec(const In1& a) { return {a.data(), static_cast<Eigen::Index>(a.shape(0))}; }

Eigen::Map<const RowPoints> points(const In2& a, const char* what) {
  if (a.shape(1) != 3) throw std::invalid_argument(std::string(what) + " must have 3 columns");
  return {a.data(), static_cast<Eigen::Index>(a.shape(0)), 3};
}

template <typename T, typename V>
nb::ndarray<nb::numpy, T, nb::ndim<1>> view(V& v) {
  return {v.data(), {static_cast<std::size_t>(v.size())}, nb::handle()};
}

template <typename T, typename M>
nb::ndarray<nb::numpy, T, nb::ndim<2>> view2(M& v) {
  return {v.data(), {static_cast<std::size_t>(v.rows()), static_cast<std::size_t>(v.cols())}, nb::handle()};
}

/// Copies of a snapshot's arrays, by their names in snapshot.hpp (J_x: Jx()).
nb::dict snapshot_dict(Snapshot& s) {
  nb::dict d;
  d["R"] = Mat(s.R);
  d["p"] = Vec(s.p);
  d["r"] = Mat(s.r);
  d["J_rtheta"] = Mat(s.J_rtheta);
  d["l"] = Vec(s.l);
  d["J_lr"] = Mat(s.J_lr);
  d["J_rp"] = Mat(s.J_rp);
  d["J_rp_pinv"] = Mat(s.J_rp_pinv);
  d["x"] = Vec(s.x);
  d["depth"] = Vec(s.depth);
  d["J_xp"] = Mat(s.J_xp);
  d["J_xr"] = Mat(s.J_xr);
  d["J_xq"] = Mat(s.J_xq);
  d["J_x"] = Mat(s.Jx());
  d["com"] = Vec(s.com);
  d["J_com"] = Mat(s.J_com);
  return d;
}

/// A level QP solved by a Python callable (A, c, G, h, x0) -> x, or a str: the failure.
struct PythonQP : ExternalQP {
  explicit PythonQP(nb::callable f) : fn(std::move(f)) {}
  nb::callable fn;
  bool solve(const Mat& A, const Vec& c, const Mat& G, const Vec& h, Vec& x, std::string& message) override {
    nb::object got = fn(A, c, G, h, x);
    if (nb::isinstance<nb::str>(got)) {
      message = nb::cast<std::string>(got);
      return false;
    }
    Vec sol = nb::cast<Vec>(got);
    if (sol.size() != x.size())
      throw std::invalid_argument("a level QP's solution has " + std::to_string(sol.size()) + " values, expected " +
                                  std::to_string(x.size()));
    if (!sol.allFinite()) throw SolveFailure("the level QP solver returned non-finite values: expected a finite solution");
    x = sol;
    return true;
  }
};

}  // namespace

namespace {

const char* kind_name(ParamKind k) {
  switch (k) {
    case ParamKind::Number: return "number";
    case ParamKind::Bool: return "bool";
    case ParamKind::Choice: return "choice";
    case ParamKind::Axes: return "axes";
    case ParamKind::Cameras: return "cameras";
    case ParamKind::Points: return "points";
    case ParamKind::Joints: return "joints";
    case ParamKind::Angles: return "angles";
    case ParamKind::Vector3: return "vector3";
    case ParamKind::Frame: return "frame";
    case ParamKind::Quaternion: return "quaternion";
    case ParamKind::Rotation: return "rotation";
  }
  return "";
}

/// The task types' declarations as lists and dicts (wbc.core.tasks derives the classes).
nb::list declarations() {
  nb::list out;
  for (const TaskType& t : task_types()) {
    nb::list params;
    for (const Param& p : t.params) {
      nb::dict d;
      d["name"] = p.name, d["doc"] = p.doc, d["unit"] = p.unit, d["kind"] = kind_name(p.kind);
      d["lo"] = p.lo, d["hi"] = p.hi, d["open_low"] = p.open_low, d["choices"] = p.choices;
      d["required"] = p.required, d["target"] = p.target;
      if (p.kind == ParamKind::Number)
        d["default"] = p.number ? nb::cast(*p.number) : nb::none();
      else if (p.kind == ParamKind::Bool)
        d["default"] = p.flag;
      else if (p.kind == ParamKind::Choice || p.kind == ParamKind::Axes)
        d["default"] = p.text;
      else
        d["default"] = nb::none();
      params.append(d);
    }
    nb::dict d;
    d["kind"] = t.kind, d["class_name"] = t.class_name, d["doc"] = t.doc;
    d["gain"] = t.gain ? nb::cast(*t.gain) : nb::none();
    d["constraint"] = t.constraint, d["objective"] = t.objective, d["com"] = t.com;
    d["params"] = params, d["one_of"] = t.one_of, d["at_most_one"] = t.at_most_one;
    out.append(d);
  }
  return out;
}

}  // namespace

NB_MODULE(_kernel, m) {
  m.doc() = "wbc's compiled control step (see wbc/controller.py)";
  // a point behind a camera raises wbc's own CameraError, as wbc's Python code does
  // the kernel's refusals (checks.hpp) raise wbc's own InputError and SolverError; the classes
  // are kept for the life of the process (released, never decref'd after the interpreter ends)
  nb::module_ errors = nb::module_::import_("wbc.base.errors");
  static PyObject* camera_error = nb::object(errors.attr("CameraError")).release().ptr();
  static PyObject* input_error = nb::object(errors.attr("InputError")).release().ptr();
  static PyObject* solver_error = nb::object(errors.attr("SolverError")).release().ptr();
  nb::register_exception_translator([](const std::exception_ptr& p, void*) {
    try {
      std::rethrow_exception(p);
    } catch (const CameraDepthError& e) {
      PyErr_SetString(camera_error, e.what());
    } catch (const BadInput& e) {
      PyErr_SetString(input_error, e.what());
    } catch (const SolveFailure& e) {
      PyErr_SetString(solver_error, e.what());
    }
  });

  nb::enum_<JointType>(m, "JointType")
      .value("FreeFlyer", JointType::FreeFlyer)
      .value("RX", JointType::RX)
      .value("RY", JointType::RY)
      .value("RZ", JointType::RZ)
      .value("RevoluteUnaligned", JointType::RevoluteUnaligned)
      .value("RUBX", JointType::RUBX)
      .value("RUBY", JointType::RUBY)
      .value("RUBZ", JointType::RUBZ)
      .value("RevoluteUnboundedUnaligned", JointType::RevoluteUnboundedUnaligned)
      .value("PX", JointType::PX)
      .value("PY", JointType::PY)
      .value("PZ", JointType::PZ)
      .value("PrismaticUnaligned", JointType::PrismaticUnaligned);
  nb::class_<JointSpec>(m, "Joint")
      .def(nb::init<>())
      .def("__init__",
           [](JointSpec* j, int parent, JointType type, const Vec3& axis, const Mat3& R, const Vec3& t, double mass,
              const Vec3& lever, const Mat3& inertia) { new (j) JointSpec{parent, type, axis, R, t, mass, lever, inertia}; },
           "parent"_a, "type"_a, "axis"_a, "rotation"_a, "translation"_a, "mass"_a, "lever"_a, "inertia"_a);
  nb::class_<ShapeSpec>(m, "Shape", "A collision shape on a joint (collision.hpp)")
      .def("__init__",
           [](ShapeSpec* s, std::string name, int joint, const Mat3& R, const Vec3& t, std::string kind, const Vec& size,
              const RowPoints& points, const Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>& triangles,
              bool obstacle) {
             new (s) ShapeSpec{std::move(name), joint, R, t, std::move(kind), size, points, triangles, obstacle};
           },
           "name"_a, "joint"_a, "rotation"_a, "translation"_a, "kind"_a, "size"_a, "points"_a, "triangles"_a,
           "obstacle"_a)
      .def_ro("name", &ShapeSpec::name)
      .def_ro("joint", &ShapeSpec::joint)
      .def_ro("kind", &ShapeSpec::kind)
      .def_ro("obstacle", &ShapeSpec::obstacle);
  m.def("with_collision", &with_collision, "robot"_a, "shapes"_a, "pairs"_a,
        "A copy of the robot with collision shapes and the pairs of them whose distances are watched.");
  nb::class_<FootSpec>(m, "Foot").def(
      "__init__", [](FootSpec* f, int joint, const Vec3& t) { new (f) FootSpec{joint, t}; }, "joint"_a, "translation"_a);
  nb::class_<Camera>(m, "Camera")
      .def("__init__",
           [](Camera* c, const Mat3& R, const Vec3& p, double fx, double fy, double cx, double cy, double w, double h,
              std::string name, int joint) { new (c) Camera{R, p, fx, fy, cx, cy, w, h, std::move(name), joint}; },
           "rotation"_a, "position"_a, "fx"_a, "fy"_a, "cx"_a, "cy"_a, "width"_a, "height"_a, "name"_a, "joint"_a = 1);
  nb::class_<Robot>(m, "Robot")
      .def_prop_ro("n_joints", [](const Robot& r) { return r.nj; })
      .def_prop_ro("n_feet", [](const Robot& r) { return r.n_feet(); })
      .def_prop_ro("nq", [](const Robot& r) { return r.nq; })
      .def_prop_ro("floating", [](const Robot& r) { return r.floating; })
      .def_prop_ro("mass", [](const Robot& r) { return r.mass; })
      .def_prop_ro("collision_pairs",
                   [](const Robot& r) {
                     std::vector<std::string> out;
                     if (r.collision)
                       for (int k = 0; k < static_cast<int>(r.collision->pairs().size()); ++k)
                         out.push_back(r.collision->pair_name(k));
                     return out;
                   },
                   "each watched collision pair's name, 'a - b'");
  m.def("make_robot",
        [](const std::vector<JointSpec>& joints, const std::vector<FootSpec>& feet,
           const std::vector<std::vector<int>>& legs, const std::vector<Camera>& cameras,
           std::vector<std::string> joint_names, const Vec& lower, const Vec& upper, const Vec& velocity,
           const Vec& neutral) {
          return make_robot(joints, feet, legs, cameras, JointColumns{std::move(joint_names), lower, upper, velocity, neutral});
        },
        "joints"_a, "feet"_a, "legs"_a, "cameras"_a, "joint_names"_a, "lower"_a, "upper"_a, "velocity"_a, "neutral"_a);

  nb::class_<Task>(m, "Task", "A task type's compiled rows (task.hpp); wbc.core.tasks builds them.",
                   nb::is_weak_referenceable())
      .def_ro("name", &Task::name)
      .def_ro("gain", &Task::gain)
      .def_ro("weight", &Task::weight)
      .def_prop_ro("is_constraint", &Task::is_constraint)
      .def_prop_ro("is_objective", &Task::is_objective)
      .def_prop_ro("unit", &Task::unit)
      .def("counts",
           [](const Task& t, const Robot& robot, int n_features) {
             t.require(robot);
             return t.counts(robot, n_features);
           },
           "robot"_a, "n_features"_a, "(equality rows, inequality rows); ValueError for a robot the task cannot serve")
      .def("row_name", &Task::row_name, "i"_a, "robot"_a, "n_features"_a)
      .def("watched", &Task::watched, "robot"_a, "what it watches beyond its rows' count, by name (collision pairs)")
      .def("set_target", &Task::set_target, "key"_a, "value"_a);
  bind_tasks(m);
  m.def("task_types", &declarations, "Every task type's declaration (task_type.hpp), as plain data.");
  m.def("make_task",
        [](const std::string& kind, std::string name, double gain, double weight, std::map<std::string, double> numbers,
           std::map<std::string, bool> flags, std::map<std::string, std::string> texts,
           std::map<std::string, std::vector<int>> indices, std::map<std::string, Vec> vectors,
           const std::map<std::string, std::tuple<int, Mat3, Vec3>>& frames) {
          Params p{std::move(numbers), std::move(flags), std::move(texts), std::move(indices), std::move(vectors), {}};
          for (const auto& [key, f] : frames) p.frames[key] = FrameRef{std::get<0>(f), std::get<1>(f), std::get<2>(f)};
          return task_type(kind).factory(std::move(name), gain, weight, p);
        },
        "kind"_a, "name"_a, "gain"_a, "weight"_a, "numbers"_a, "flags"_a, "texts"_a, "indices"_a, "vectors"_a,
        "frames"_a, "A task of type `kind` from its checked, resolved parameters (wbc.core.tasks).");

  nb::enum_<SolverKind>(m, "SolverKind").value("ClosedForm", SolverKind::ClosedForm).value("Hqp", SolverKind::Hqp);
  nb::enum_<Form>(m, "Form")
      .value("Eq14", Form::Eq14)
      .value("RecursiveNullSpace", Form::RecursiveNullSpace)
      .value("Hqp", Form::Hqp);
  nb::enum_<LevelStatus>(m, "LevelStatus")
      .value("Solved", Solved)
      .value("Ignored", Ignored)
      .value("Minimised", Minimised)
      .value("Failed", Failed);

  nb::class_<StepOutputs>(m, "StepOutputs", "One step's outputs, copied (controller.hpp)")
      // views of the object's own copies (a view is cheaper to make than a converted copy); a
      // lazily filled object is filled on the first read of anything but u
      .def_prop_ro("u", [](StepOutputs& o) { return view<double>(o.u); }, nb::rv_policy::reference_internal)
      .def_prop_ro("xdot", [](StepOutputs& o) { o.ensure(); return view<double>(o.xdot); }, nb::rv_policy::reference_internal)
      .def_prop_ro("residual", [](StepOutputs& o) { o.ensure(); return o.residual; })
      .def_prop_ro("violation", [](StepOutputs& o) { o.ensure(); return o.violation; })
      .def_prop_ro("active", [](StepOutputs& o) { o.ensure(); return o.active; })
      .def_prop_ro("status", [](StepOutputs& o) { o.ensure(); return o.status; })
      .def_prop_ro("equalities", [](StepOutputs& o) { o.ensure(); return o.equalities; })
      .def_prop_ro("inequalities", [](StepOutputs& o) { o.ensure(); return o.inequalities; })
      .def_prop_ro("met", [](StepOutputs& o) { o.ensure(); return o.met; })
      .def_prop_ro("damped", [](StepOutputs& o) { o.ensure(); return o.damped; })
      .def_prop_ro("certificate", [](StepOutputs& o) { o.ensure(); return o.certificate; })
      .def_prop_ro("messages", [](StepOutputs& o) { o.ensure(); return o.messages; })
      .def_prop_ro("conflicts", [](StepOutputs& o) { o.ensure(); return o.conflicts; })
      .def_prop_ro("conflict_names", [](StepOutputs& o) { o.ensure(); return o.conflict_names; })
      .def_prop_ro("proximity", [](StepOutputs& o) { o.ensure(); return o.proximity; });

  nb::class_<Controller>(m, "Controller")
      .def("__init__",
           [](Controller* self, std::shared_ptr<const Robot> robot, const std::vector<std::vector<TaskPtr>>& levels,
              SolverKind solver, int n_points, bool use_eq14, double rtol, double tol, double leg_singular_rtol,
              std::optional<nb::callable> level_qp) {
             std::vector<Level> lv;
             for (const auto& tasks : levels) lv.push_back(Level{tasks});
             ControllerSettings set{solver, use_eq14, rtol, tol, leg_singular_rtol, nullptr};
             if (level_qp) set.external = std::make_shared<PythonQP>(*level_qp);
             new (self) Controller(std::move(robot), std::move(lv), set, n_points);
           },
           "robot"_a, "levels"_a, "solver"_a, "n_points"_a, "use_eq14"_a, "rtol"_a, "tol"_a, "leg_singular_rtol"_a,
           "level_qp"_a = nb::none())
      .def_prop_ro("form", &Controller::form)
      .def("sense",
           [](Controller& c, const In1& q, const In2& pts) {
             auto& k = c.kinematics();
             check(q.shape(0), k.robot().nq, "q");
             check(pts.shape(0), k.n_points(), "points");
             c.sense(vec(q), points(pts, "points"));
           })
      .def("set_references",
           [](Controller& c, const In1& x_d, const In1& l_d, const In2& holds, double dt) {
             auto& k = c.kinematics();
             check(x_d.shape(0), k.n_features(), "x_d");
             check(l_d.shape(0), k.robot().pairs.size(), "l_d");
             check(holds.shape(0), k.robot().n_feet(), "footholds");
             c.set_references(x_d.data(), l_d.data(), points(holds, "footholds").data(), dt);
           })
      .def("solve",
           [](Controller& c, const In1& x) {
             needs_references(c);
             check(x.shape(0), c.kinematics().n_features(), "x");
             c.solve(x.data());
           })
      .def("step",
           [](Controller& c, const In1& q, const In2& pts, const In1& x) {
             auto& k = c.kinematics();
             check(q.shape(0), k.robot().nq, "q");
             check(pts.shape(0), k.n_points(), "points");
             check(x.shape(0), k.n_features(), "x");
             needs_references(c);
             c.step(vec(q), points(pts, "points"), x.data());
           })
      .def("advance",
           [](Controller& c, const In1& q, const In2& pts, const In1& x, const In2& holds) {
             auto& k = c.kinematics();
             check(q.shape(0), k.robot().nq, "q");
             check(pts.shape(0), k.n_points(), "points");
             check(x.shape(0), k.n_features(), "x");
             check(holds.shape(0), k.robot().n_feet(), "footholds");
             needs_references(c);
             c.set_footholds(points(holds, "footholds").data());
             c.step(vec(q), points(pts, "points"), x.data());
             return c.lazy_outputs();
           },
           "q"_a, "points"_a, "x"_a, "footholds"_a,
           "set_footholds, then step: one control step with the state's footholds; its outputs, "
           "copied when read or before the next step (lazy_outputs)")
      .def("confine",
           [](Controller& c, const In1& u) {
             check(u.shape(0), static_cast<std::size_t>(c.u.size()), "u");
             Vec v = Eigen::Map<const Vec>(u.data(), static_cast<Eigen::Index>(u.shape(0)));
             require_finite(v.data(), v.size(), "u");
             c.confine_to_box(v);
             return v;
           },
           "u"_a,
           "u (rad/s) brought into the model's box of the last solve (solvers.hpp, confine): for a "
           "command added to the law's after it (an estimator's test motions)")
      .def("set_image_jacobian",
           [](Controller& c, std::optional<In2> J) {
             if (!J) return c.set_image_jacobian(Mat());
             check(J->shape(0), c.kinematics().n_features(), "J_xp rows");
             check(J->shape(1), 6, "J_xp columns");
             const Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>> m(
                 J->data(), static_cast<Eigen::Index>(J->shape(0)), 6);
             if (!m.allFinite()) throw std::invalid_argument("J_xp has non-finite entries");
             c.set_image_jacobian(m);
           },
           "J_xp"_a.none())
      .def("level_rows",
           [](Controller& c, int level, const In1& x) {
             needs_references(c);
             check(x.shape(0), c.kinematics().n_features(), "x");
             if (level < 0 || level >= static_cast<int>(c.levels().size()))
               throw std::invalid_argument("level " + std::to_string(level) + ": expected 0 .. " +
                                           std::to_string(c.levels().size() - 1));
             const Rows& r = c.level_rows_at(level, x.data());
             return std::make_tuple(Mat(r.A), Vec(r.b), Mat(r.C), Vec(r.d), r.unreachable);
           },
           "level"_a, "x"_a)
      .def("outputs", &Controller::outputs)
      .def("message", &Controller::message)
      .def("conflicts", &Controller::conflicts)
      .def("snapshot", [](Controller& c) { return snapshot_dict(c.kinematics().snapshot()); })
      .def_prop_ro("u", [](Controller& c) { return view<double>(c.u); }, nb::rv_policy::reference_internal)
      .def_prop_ro("xdot", [](Controller& c) { return view<double>(c.xdot); }, nb::rv_policy::reference_internal)
      .def_prop_ro("l", [](Controller& c) { return view<double>(c.l); }, nb::rv_policy::reference_internal)
      .def_prop_ro("x_model", [](Controller& c) { return view<double>(c.x_model); }, nb::rv_policy::reference_internal)
      .def_prop_ro("residual", [](Controller& c) { return view<double>(c.residual); }, nb::rv_policy::reference_internal)
      .def_prop_ro("violation", [](Controller& c) { return view<double>(c.violation); }, nb::rv_policy::reference_internal)
      .def_prop_ro("active", [](Controller& c) { return view<int>(c.active); }, nb::rv_policy::reference_internal)
      .def_prop_ro("status", [](Controller& c) { return view<int>(c.status); }, nb::rv_policy::reference_internal)
      .def_prop_ro("equalities", [](Controller& c) { return view<int>(c.equalities); }, nb::rv_policy::reference_internal)
      .def_prop_ro("inequalities", [](Controller& c) { return view<int>(c.inequalities); }, nb::rv_policy::reference_internal)
      .def_prop_ro("met", [](Controller& c) { return view<bool>(c.met); }, nb::rv_policy::reference_internal)
      .def_prop_ro("damped", [](Controller& c) { return view<bool>(c.damped); }, nb::rv_policy::reference_internal)
      .def_prop_ro("limited", [](Controller& c) { return view<bool>(c.limited); }, nb::rv_policy::reference_internal)
      .def_prop_ro("certificate", [](Controller& c) { return view2<double>(c.certificate); }, nb::rv_policy::reference_internal)
      .def_prop_ro("ranks", [](const Controller& c) { return std::make_tuple(c.stance_rank, c.vision_rank); });

  nb::class_<Kinematics>(m, "Kinematics")
      .def("__init__",
           [](Kinematics* k, std::shared_ptr<const Robot> robot, int n_points, bool com) {
             Needs needs;
             needs.com = com;
             new (k) Kinematics(std::move(robot), n_points, needs);
           },
           "robot"_a, "n_points"_a, "com"_a = false)
      .def("snapshot",
           [](Kinematics& k, const In1& q, const In2& pts) {
             check(q.shape(0), k.robot().nq, "q");
             check(pts.shape(0), k.n_points(), "points");
             return snapshot_dict(k.compute(vec(q), points(pts, "points")));
           },
           "q"_a, "points"_a)
      .def("project",
           [](const Kinematics& k, const In1& q, const In2& pts) {
             check(q.shape(0), k.robot().nq, "q");
             Vec x;
             k.project(vec(q), points(pts, "points"), x);
             return x;
           },
           "q"_a, "points"_a)
      .def("triangulate",
           [](const Kinematics& k, const In1& q, const In1& x, double min_parallax, double min_depth) {
             check(q.shape(0), k.robot().nq, "q");
             RowPoints world, base;
             Mat depth;
             Eigen::VectorXi status;
             k.triangulate(vec(q), vec(x), min_parallax, min_depth, world, base, depth, status);
             return nb::make_tuple(world, base, depth, status);
           },
           "q"_a, "x"_a, "min_parallax"_a, "min_depth"_a)
      .def("collision_distances",
           [](Kinematics& k, const In1& q, double within) {
             check(q.shape(0), k.robot().nq, "q");
             require_finite(q.data(), q.shape(0), "q");
             Vec out;
             k.collision_distances(vec(q), within, out);
             return out;
           },
           "q"_a, "within"_a = std::numeric_limits<double>::infinity(),
           "each watched collision pair's distance at q (m; NaN: `within` m or more)")
      .def("depths",
           [](const Kinematics& k, const In1& q, const In2& pts) {
             check(q.shape(0), k.robot().nq, "q");
             Mat out;
             k.depths(vec(q), points(pts, "points"), out);
             return out;
           },
           "q"_a, "points"_a, "each point's depth (cameras x p, m) in each camera at q")
      .def("feet_in_base",
           [](Kinematics& k, const In1& joints) {
             check(joints.shape(0), k.robot().nq - k.robot().joints_q(), "joints");
             Mat r(k.robot().n_feet(), 3);
             k.feet_in_base(vec(joints), r);
             return r;
           },
           "joints"_a, "the feet (n, 3) in the base frame from the joints' coordinates (q after the base)");

  nb::class_<Chain>(m, "Chain")
      .def(nb::init<std::shared_ptr<const Robot>>())
      .def("fit",
           [](Chain& ch, const In1& q, const In2& holds) {
             check(q.shape(0), ch.q.size(), "q");
             check(holds.shape(0), ch.feet.rows(), "footholds");
             ch.q = vec(q);
             ch.fit(points(holds, "footholds"));
           },
           "q"_a, "footholds"_a)
      .def("step",
           [](Chain& ch, const In1& q, const In1& u, double dt, const In2& holds) {
             check(q.shape(0), ch.q.size(), "q");
             check(u.shape(0), ch.at_limit.size(), "u");
             check(holds.shape(0), ch.feet.rows(), "footholds");
             ch.step(vec(q), vec(u), dt, points(holds, "footholds"));
           })
      .def("advance",
           [](Chain& ch, nb::ndarray<double, nb::ndim<1>, nb::c_contig, nb::device::cpu> q, const In1& u, double dt,
              const In2& holds) {
             check(q.shape(0), ch.q.size(), "q");
             check(u.shape(0), ch.at_limit.size(), "u");
             check(holds.shape(0), ch.feet.rows(), "footholds");
             Eigen::Map<Vec> qm(q.data(), static_cast<Eigen::Index>(q.shape(0)));
             ch.step(qm, vec(u), dt, points(holds, "footholds"));
             qm = ch.q;
           },
           "q"_a.noconvert(), "u"_a, "dt"_a, "footholds"_a,
           "step, with q_next written back into q (in place: an array of doubles, never converted)")
      .def_prop_ro("q", [](Chain& c) { return view<double>(c.q); }, nb::rv_policy::reference_internal)
      .def_prop_ro("feet", [](Chain& c) { return view2<double>(c.feet); }, nb::rv_policy::reference_internal)
      .def_prop_ro("at_limit", [](Chain& c) { return view<bool>(c.at_limit); }, nb::rv_policy::reference_internal);

  bind_world(m);
}
