// wbc._kernel: the compiled control step, bound with nanobind. The Python side (wbc/fast.py)
// builds the robot and the stack from wbc's own objects and reads the outputs as numpy views.
#include "controller.hpp"

#include <nanobind/eigen/dense.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

namespace nb = nanobind;
using namespace wbc;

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

// joint kinds as wbc/fast.py numbers them
pinocchio::JointIndex add_joint(pinocchio::Model& model, int parent, int kind, const Vec3& axis,
                                const pinocchio::SE3& placement, const std::string& name) {
  switch (kind) {
    case 0: return model.addJoint(parent, pinocchio::JointModelFreeFlyer(), placement, name);
    case 1: return model.addJoint(parent, pinocchio::JointModelRX(), placement, name);
    case 2: return model.addJoint(parent, pinocchio::JointModelRY(), placement, name);
    case 3: return model.addJoint(parent, pinocchio::JointModelRZ(), placement, name);
    case 4: return model.addJoint(parent, pinocchio::JointModelRevoluteUnaligned(axis), placement, name);
    default: throw std::invalid_argument("joint kind " + std::to_string(kind) + ": expected 0 .. 4");
  }
}

using JointIn = std::tuple<int, int, Vec3, Mat3, Vec3>;        // parent, kind, axis, rotation, translation
using FootIn = std::tuple<int, Mat3, Vec3>;                     // parent joint, rotation, translation
using CameraIn = std::tuple<Mat3, Vec3, double, double, double, double, double, double>;

std::shared_ptr<const Robot> make_robot(const std::vector<JointIn>& joints, const std::vector<FootIn>& feet,
                                        const std::vector<std::vector<int>>& legs,
                                        const std::vector<CameraIn>& cameras, const Vec& lower, const Vec& upper) {
  auto rob = std::make_shared<Robot>();
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const auto& [parent, kind, axis, R, t] = joints[i];
    add_joint(rob->model, parent, kind, axis, pinocchio::SE3(R, t), "joint" + std::to_string(i + 1));
  }
  for (std::size_t k = 0; k < feet.size(); ++k) {
    const auto& [parent, R, t] = feet[k];
    rob->feet.push_back(rob->model.addFrame(
        pinocchio::Frame("foot" + std::to_string(k), parent, pinocchio::SE3(R, t), pinocchio::OP_FRAME)));
  }
  rob->legs = legs;
  for (const auto& [R, p, fx, fy, cx, cy, w, h] : cameras) rob->cameras.push_back({R, p, fx, fy, cx, cy, w, h});
  rob->finish();
  check(lower.size(), rob->nj, "joint_lower");
  check(upper.size(), rob->nj, "joint_upper");
  rob->lower = lower;
  rob->upper = upper;
  return rob;
}

TaskSpec make_task(int kind, double gain, double weight, double param, bool hold_flexes,
                   const std::vector<int>& features, const Vec& bound) {
  if (kind < 0 || kind > 7) throw std::invalid_argument("task kind " + std::to_string(kind) + ": expected 0 .. 7");
  TaskSpec t;
  t.kind = static_cast<TaskKind>(kind);
  t.gain = gain;
  t.weight = weight;
  t.param = param;
  t.hold_flexes = hold_flexes;
  t.features = features;
  t.bound = bound;
  return t;
}

}  // namespace

NB_MODULE(_kernel, m) {
  m.doc() = "wbc's compiled control step (see wbc/fast.py)";
  // a point behind a camera raises wbc's own CameraError, as the Python reference does
  static nb::object camera_error = nb::module_::import_("wbc.errors").attr("CameraError");
  nb::register_exception_translator([](const std::exception_ptr& p, void*) {
    try {
      std::rethrow_exception(p);
    } catch (const CameraDepthError& e) {
      PyErr_SetString(camera_error.ptr(), e.what());
    }
  });

  nb::class_<Robot>(m, "Robot")
      .def_prop_ro("n_joints", [](const Robot& r) { return r.nj; })
      .def_prop_ro("n_feet", [](const Robot& r) { return r.n_feet(); })
      .def_prop_ro("nq", [](const Robot& r) { return r.model.nq; });
  m.def("make_robot", &make_robot);

  nb::class_<TaskSpec>(m, "TaskSpec");
  m.def("make_task", &make_task);

  nb::class_<Controller>(m, "Controller")
      .def("__init__",
           [](Controller* self, std::shared_ptr<const Robot> robot, int solver,
              const std::vector<std::vector<TaskSpec>>& levels, const std::vector<double>& law, double rtol,
              double tol, int n_points) {
             ControllerSpec spec;
             if (solver < 0 || solver > 2) throw std::invalid_argument("solver kind: expected 0 .. 2");
             spec.solver = static_cast<SolverKind>(solver);
             for (const auto& tasks : levels) spec.levels.push_back(LevelSpec{tasks});
             if (spec.solver == SolverKind::Eq14) {
               check(law.size(), 5, "law");
               spec.law = Eq14{law[0], law[1], law[2], law[3], law[4]};
             }
             spec.rtol = rtol;
             spec.tol = tol;
             new (self) Controller(std::move(robot), std::move(spec), n_points);
           })
      .def("sense",
           [](Controller& c, const In1& q, const In2& pts) {
             auto& k = c.kinematics();
             check(q.shape(0), k.robot().model.nq, "q");
             check(pts.shape(0), k.n_points(), "points");
             c.sense(vec(q), points(pts, "points"));
           })
      .def("set_references",
           [](Controller& c, const In1& x_d, const In1& l_d, const In2& holds, double dt) {
             auto& k = c.kinematics();
             check(x_d.shape(0), k.n_features(), "x_d");
             check(l_d.shape(0), k.robot().pairs.size(), "l_d");
             check(holds.shape(0), k.robot().n_feet(), "footholds");
             if (!(dt > 0)) throw std::invalid_argument("dt = " + std::to_string(dt) + " s, expected a positive period");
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
             check(q.shape(0), k.robot().model.nq, "q");
             check(pts.shape(0), k.n_points(), "points");
             check(x.shape(0), k.n_features(), "x");
             needs_references(c);
             c.step(vec(q), points(pts, "points"), x.data());
           })
      .def("message", &Controller::message)
      .def("conflicts", &Controller::conflicts)
      .def("snapshot",
           [](Controller& c) {
             const Snapshot& s = c.kinematics().snapshot();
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
             return d;
           })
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
      .def_prop_ro("certificate", [](Controller& c) { return view2<double>(c.certificate); }, nb::rv_policy::reference_internal)
      .def_prop_ro("ranks", [](const Controller& c) { return std::make_tuple(c.stance_rank, c.vision_rank); });

  // One level of the HQP for the Python reference path (wbc.solvers.hqp): the same solver as the
  // kernel's cascade. (M, c, Ca, da, Cl, dl, rtol, scale, warm) -> (y, status message or "",
  // certificate (5,), the working set).
  m.def("level_qp",
        [](const Mat& M, const Vec& c, const Mat& Ca, const Vec& da, const Mat& Cl, const Vec& dl, double rtol,
           double scale, const std::vector<int>& warm) {
          check(c.size(), M.rows(), "c");
          check(da.size(), Ca.rows(), "da");
          check(dl.size(), Cl.rows(), "dl");
          if (Ca.cols() != M.cols() || Cl.cols() != M.cols()) throw std::invalid_argument("level_qp: column counts differ");
          RankRevealing rr;
          rr.compute(M, rtol, scale, false);
          ActiveSetLS as;
          as.working = warm;
          LevelWork work;
          Vec y;
          Certificate cert;
          std::string message;
          const int status = level_qp(rr, M, c, Ca, da, Cl, dl, as, work, y, cert, message);
          Vec ce(5);
          ce << cert.stationarity, cert.violation, cert.dual_min, cert.complementarity, cert.scale;
          return std::make_tuple(y, status == Solved ? std::string() : message, ce, as.working);
        });

  nb::class_<Chain>(m, "Chain")
      .def(nb::init<std::shared_ptr<const Robot>>())
      .def("step",
           [](Chain& ch, const In1& q, const In1& u, double dt, const In2& holds) {
             check(q.shape(0), ch.q.size(), "q");
             check(u.shape(0), ch.at_limit.size(), "u");
             check(holds.shape(0), ch.feet.rows(), "footholds");
             ch.step(vec(q), vec(u), dt, points(holds, "footholds"));
           })
      .def_prop_ro("q", [](Chain& c) { return view<double>(c.q); }, nb::rv_policy::reference_internal)
      .def_prop_ro("feet", [](Chain& c) { return view2<double>(c.feet); }, nb::rv_policy::reference_internal)
      .def_prop_ro("at_limit", [](Chain& c) { return view<bool>(c.at_limit); }, nb::rv_policy::reference_internal);
}
