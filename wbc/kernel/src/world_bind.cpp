// The bindings of the law's points from pixels and of the simulated world (pixels.hpp,
// world.hpp), called by module.cpp after the Controller is bound.
#include "world.hpp"

#include <nanobind/nanobind.h>
#include <nanobind/eigen/dense.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>

#include <optional>

namespace nb = nanobind;
using namespace nb::literals;

namespace wbc {

namespace {

template <typename T>
using Array = nb::ndarray<T, nb::c_contig, nb::device::cpu>;
using In1 = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using In2 = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

/// The array `key` of `d`, of `size` elements (rows x per row), without conversion (it is written in place).
template <typename T>
T* entry(const nb::dict& d, const char* key, std::size_t size) {
  if (!d.contains(key)) throw BadInput(std::string("the run's arrays lack '") + key + "'");
  Array<T> a;
  if (!nb::try_cast(d[key], a, false))
    throw BadInput(std::string("the run's array '") + key + "' is not a C-ordered array of the expected type");
  if (a.size() != size)
    throw BadInput(std::string("the run's array '") + key + "' has " + std::to_string(a.size()) + " values, expected " +
                   std::to_string(size));
  return a.data();
}

/// A KinematicRun that keeps the caller's arrays alive.
struct BoundRun : KinematicRun {
  BoundRun(Controller& law, PixelPoints& pixels, std::shared_ptr<const Robot> truth, Sensing& sensing, Gate& gate,
           double dt, const Vec& vlimit, RunLog log, KinematicWorld world, nb::dict log_arrays,
           nb::dict world_arrays)
      : KinematicRun(law, pixels, std::move(truth), sensing, gate, dt, vlimit, log, world),
        log_arrays(std::move(log_arrays)), world_arrays(std::move(world_arrays)) {}
  nb::dict log_arrays, world_arrays;
};

Eigen::Map<const Vec> vec(const In1& a) { return {a.data(), static_cast<Eigen::Index>(a.shape(0))}; }

const double* rows_of(const std::optional<In2>& a, std::size_t rows, std::size_t cols, const char* what) {
  if (!a) return nullptr;
  if (a->shape(0) != rows || a->shape(1) != cols)
    throw BadInput(std::string(what) + ": expected " + std::to_string(rows) + " x " + std::to_string(cols) + " values");
  return a->data();
}

}  // namespace

void bind_world(nb::module_& m) {
  m.attr("MIN_PARALLAX_RAD") = kMinParallax;
  m.attr("MIN_DEPTH_M") = kMinDepth;
  m.attr("MAX_PIXEL") = kMaxPixel;
  m.def("check_measurement",
        [](std::optional<In1> x, std::optional<In2> points) -> Eigen::Index {
          if (points && points->shape(1) != 3) return -2;
          return x ? first_bad_feature(x->data(), static_cast<Eigen::Index>(x->shape(0))) : -1;
        },
        "features"_a.noconvert().none(), "points"_a.noconvert().none(),
        "for arrays of doubles in C order (else TypeError): -2 for points without 3 columns, else the "
        "first feature neither NaN nor within +-MAX_PIXEL px, or -1");
  nb::enum_<DepthPolicy>(m, "DepthPolicy")
      .value("Triangulated", DepthPolicy::Triangulated)
      .value("Desired", DepthPolicy::Desired)
      .value("Fixed", DepthPolicy::Fixed);

  nb::class_<PixelPoints>(m, "PixelPoints")
      .def("__init__",
           [](PixelPoints* self, std::shared_ptr<const Robot> robot, int n_points, DepthPolicy policy, double fixed,
              std::optional<Mat> depth_d) { new (self) PixelPoints(robot, n_points, policy, fixed, depth_d.value_or(Mat())); },
           "robot"_a, "n_points"_a, "policy"_a, "fixed"_a = 0.0, "depth_d"_a.none() = nb::none())
      .def("compute",
           [](PixelPoints& px, const In1& q, const In1& x) { return RowPoints(px.compute(vec(q), vec(x))); },
           "q"_a, "x"_a, "the points (p, 3) m from the features x (px, NaN: not measured) at q")
      .def_prop_ro("depth", [](const PixelPoints& px) { return Mat(px.depth); })
      .def_prop_ro("fallbacks", [](const PixelPoints& px) {
        return nb::make_tuple(px.fallbacks[OneCamera], px.fallbacks[Parallel], px.fallbacks[Behind]);
      });

  nb::class_<Sensing>(m, "Sensing")
      .def(nb::init<const Vec&, bool, int>(), "size"_a, "round"_a, "latency"_a)
      .def("measure",
           [](const Sensing& s, const In1& x, std::optional<In1> offset, std::optional<Array<const bool>> missing) {
             if (static_cast<int>(x.shape(0)) != s.size()) throw BadInput("x: expected " + std::to_string(s.size()) + " px");
             Vec out;
             s.measure(x.data(), offset ? offset->data() : nullptr, missing ? missing->data() : nullptr, out);
             return out;
           },
           "x_true"_a, "offset"_a.none() = nb::none(), "missing"_a.none() = nb::none())
      .def("take",
           [](Sensing& s, const In1& x, std::optional<In1> offset, std::optional<Array<const bool>> missing) {
             if (static_cast<int>(x.shape(0)) != s.size()) throw BadInput("x: expected " + std::to_string(s.size()) + " px");
             if ((offset && static_cast<int>(offset->shape(0)) != s.size()) ||
                 (missing && static_cast<int>(missing->size()) != s.size() / 2))
               throw BadInput("offset or missing: expected one per feature, one per point");
             return Vec(s.take(x.data(), offset ? offset->data() : nullptr, missing ? missing->data() : nullptr));
           },
           "x_true"_a, "offset"_a.none() = nb::none(), "missing"_a.none() = nb::none());

  nb::class_<Gate>(m, "Gate")
      .def(nb::init<int, double, int>(), "m"_a, "gate"_a, "reacquire"_a)
      .def("predict", [](Gate& g, const In1& dx) { g.predict(dx.data()); }, "dx"_a)
      .def("accept",
           [](Gate& g, const In1& x) {
             Vec out;
             g.accept(Vec(vec(x)), out);
             return out;
           },
           "x"_a)
      .def_ro("rejected", &Gate::rejected);

  nb::class_<BoundRun>(m, "KinematicRun")
      .def("__init__",
           [](BoundRun* self, Controller& law, PixelPoints& pixels, std::shared_ptr<const Robot> truth, Sensing& sensing,
              Gate& gate, double dt, std::optional<Vec> vlimit, nb::dict log, nb::dict world) {
             const Robot& r = *truth;
             const int K = nb::cast<int>(log["K"]);
             const std::size_t nq = r.nq, nj = r.nj, n = r.n_feet(), m = sensing.size(), L = law.residual.size();
             const std::size_t p = law.kinematics().n_points(), nc = r.cameras.size(), nl = law.l.size();
             RunLog g;
             g.K = K;
             g.targets = entry<double>(log, "targets", K * p * 3);
             g.due = entry<bool>(log, "due", K);
             g.q = entry<double>(log, "q", K * nq), g.u = entry<double>(log, "u", K * nj);
             g.x_image = entry<double>(log, "x_image", K * m), g.x = entry<double>(log, "x", K * m);
             g.law_points = entry<double>(log, "law_points", K * p * 3), g.l = entry<double>(log, "l", K * nl);
             g.slip = entry<double>(log, "slip", K * n * 3);
             g.level_residual = entry<double>(log, "level_residual", K * L);
             g.level_violation = entry<double>(log, "level_violation", K * L);
             g.step_seconds = entry<double>(log, "step_seconds", K);
             g.depth = entry<double>(log, "depth", K * nc * p), g.depth_true = entry<double>(log, "depth_true", K * nc * p);
             g.feet_true = entry<double>(log, "feet_true", K * n * 3);
             g.base_true = entry<double>(log, "base_true", K * 7), g.base_estimate = entry<double>(log, "base_estimate", K * 7);
             g.level_met = entry<bool>(log, "level_met", K * L), g.damped = entry<bool>(log, "damped", K * n);
             g.at_limit = entry<bool>(log, "at_limit", K * nj), g.saturated = entry<bool>(log, "saturated", K * nj);
             g.level_active = entry<std::int64_t>(log, "level_active", K * L);
             g.valid = entry<std::int64_t>(log, "valid", K);
             KinematicWorld w;
             w.q = entry<double>(world, "q", nq), w.footholds = entry<double>(world, "footholds", n * 3);
             w.believed = entry<double>(world, "believed", n * 3), w.feet = entry<double>(world, "feet", n * 3);
             w.original = entry<double>(world, "original", n * 3), w.sliding = entry<bool>(world, "sliding", n);
             if (law.kinematics().n_features() != static_cast<int>(m))
               throw BadInput("the sensing's features do not match the law's");
             new (self) BoundRun(law, pixels, truth, sensing, gate, dt, vlimit.value_or(Vec()), g, w,
                                 log, world);
           },
           "law"_a, "pixels"_a, "truth"_a, "sensing"_a, "gate"_a, "dt"_a, "vlimit"_a.none(), "log"_a,
           "world"_a, nb::keep_alive<1, 2>(), nb::keep_alive<1, 3>(), nb::keep_alive<1, 5>(), nb::keep_alive<1, 6>())
      .def("run",
           [](BoundRun& r, int k0, int k1, std::optional<In2> offsets, std::optional<Array<const bool>> missing) {
             if (k1 < k0) throw BadInput("steps " + std::to_string(k0) + " .. " + std::to_string(k1) + ": expected k0 <= k1");
             const std::size_t rows = k1 - k0, m = r.features();
             if (missing && missing->size() != rows * (m / 2))
               throw BadInput("missing: expected " + std::to_string(rows) + " x " + std::to_string(m / 2) + " values");
             r.run(k0, k1, rows_of(offsets, rows, m, "offsets"), missing ? missing->data() : nullptr);
           },
           "k0"_a, "k1"_a, "offsets"_a.none() = nb::none(), "missing"_a.none() = nb::none(),
           "steps k0 .. k1 - 1 (world.hpp), with the camera's random offsets (px) and missing points of their images")
      .def_prop_ro("done", [](const BoundRun& r) { return r.done; })
      .def_prop_ro("at_limit", [](const BoundRun& r) { return Eigen::Array<bool, Eigen::Dynamic, 1>(r.at_limit); });
}

}  // namespace wbc
