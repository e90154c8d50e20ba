// A task type stated once: its file in tasks/ declares (WBC_TASK_TYPE) its TOML type name, its
// Python class name and doc, its flags, and each parameter's kind, default, range, unit and doc.
// From that declaration wbc.core.tasks derives the Python class (signature, docstring, checks,
// set_target), the TOML reader and `wbc stack` reads it; the class itself is built from the
// parameters' values (Params), computes its rows, row counts and the names of its rows.
// docs/adding-a-task.md walks through adding one.
#pragma once

#include "checks.hpp"
#include "task.hpp"

#include <array>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <tuple>
#include <vector>

namespace wbc {

/// What a parameter holds, and how Python hands it over (wbc.core.tasks): Number (double;
/// optional when its default is none), Bool, Choice (one of `choices`), Axes (distinct letters of
/// `choices[0]`), Cameras / Joints (names, handed over as their indices on the robot; none:
/// every one), Points (point indices; none: every point), Angles (any number of numbers within
/// +-hi), Vector3 (three numbers within +-hi), Frame (a frame's name, handed over as the frame),
/// Quaternion (x, y, z, w of unit norm), Rotation (a 3 x 3 rotation matrix, handed over row by
/// row as 9 numbers).
enum class ParamKind { Number, Bool, Choice, Axes, Cameras, Points, Joints, Angles, Vector3, Frame, Quaternion, Rotation };

struct Param {
  std::string name, doc, unit;
  ParamKind kind = ParamKind::Number;
  double lo = 0.0, hi = 0.0;   // Number: (lo, hi] (open_low) or [lo, hi]; Angles, Vector3: +-hi
  bool open_low = true;
  std::optional<double> number;   // a Number's default (none: None)
  bool flag = false;              // a Bool's default
  std::string text;               // a Choice's or Axes' default
  std::vector<std::string> choices;
  bool required = false;   // the user must give it
  bool target = false;     // settable between steps (set_target); from Python only finite
};

/// A task's parameter values: checked against the declaration and resolved on the robot by
/// wbc.core.tasks; a value left out is a parameter given as None.
struct Params {
  std::map<std::string, double> numbers;
  std::map<std::string, bool> flags;
  std::map<std::string, std::string> texts;
  std::map<std::string, std::vector<int>> indices;
  std::map<std::string, Vec> vectors;
  std::map<std::string, FrameRef> frames;

  double number(const std::string& k) const { return at(numbers, k); }
  bool flag(const std::string& k) const { return at(flags, k); }
  const std::string& text(const std::string& k) const { return at(texts, k); }
  const FrameRef& frame(const std::string& k) const { return at(frames, k); }
  std::optional<double> maybe_number(const std::string& k) const { return maybe(numbers, k); }
  std::optional<std::vector<int>> maybe_indices(const std::string& k) const { return maybe(indices, k); }
  std::optional<Vec> maybe_vector(const std::string& k) const { return maybe(vectors, k); }

 private:
  template <class M>
  static const typename M::mapped_type& at(const M& m, const std::string& k) {
    auto it = m.find(k);
    if (it == m.end()) throw BadInput("parameter '" + k + "' is missing");
    return it->second;
  }
  template <class M>
  static std::optional<typename M::mapped_type> maybe(const M& m, const std::string& k) {
    auto it = m.find(k);
    return it == m.end() ? std::nullopt : std::optional<typename M::mapped_type>(it->second);
  }
};

/// A task type's declaration (built in its file by chained calls, the last parameter's
/// `required()` / `target()` applying to it).
struct TaskType {
  using Factory = std::function<TaskPtr(std::string name, double gain, double weight, const Params&)>;

  std::string kind, class_name, doc;
  std::optional<double> gain;   // the gain's default (1/s); none: the type servoes no error
  bool constraint = false, objective = false, com = false;
  Requires requires_;   // what the robot must have (feet, cameras, a floating base)
  std::vector<Param> params;
  std::vector<std::vector<std::string>> one_of;        // groups of parameters of which one must be given
  std::vector<std::vector<std::string>> at_most_one;   // groups of which at most one may be given
  Factory factory;

  TaskType(std::string kind, std::string class_name, std::string doc)
      : kind(std::move(kind)), class_name(std::move(class_name)), doc(std::move(doc)) {}

  TaskType& with_gain(double d) { gain = d; return *this; }
  TaskType& is_constraint() { constraint = true; return *this; }
  TaskType& is_objective() { objective = true; return *this; }
  TaskType& needs_com() { com = true; return *this; }
  /// The robot must stand on feet (at least three: the closed chain), have cameras, or a floating base.
  TaskType& needs_feet() { requires_.feet = true; return *this; }
  TaskType& needs_cameras() { requires_.cameras = true; return *this; }
  TaskType& needs_floating_base() { requires_.floating = true; return *this; }
  TaskType& number(std::string n, std::string d, std::optional<double> def, double lo, double hi, std::string unit = "",
                   bool open_low = true) {
    Param p = base(std::move(n), std::move(d), ParamKind::Number, std::move(unit));
    p.number = def, p.lo = lo, p.hi = hi, p.open_low = open_low;
    return add(std::move(p));
  }
  TaskType& boolean(std::string n, std::string d, bool def) {
    Param p = base(std::move(n), std::move(d), ParamKind::Bool);
    p.flag = def;
    return add(std::move(p));
  }
  TaskType& choice(std::string n, std::string d, std::vector<std::string> options, std::string def) {
    Param p = base(std::move(n), std::move(d), ParamKind::Choice);
    p.choices = std::move(options), p.text = std::move(def);
    return add(std::move(p));
  }
  TaskType& axes(std::string n, std::string d, std::string letters, std::string def) {
    Param p = base(std::move(n), std::move(d), ParamKind::Axes);
    p.choices = {std::move(letters)}, p.text = std::move(def);
    return add(std::move(p));
  }
  TaskType& names(std::string n, std::string d, ParamKind kind) { return add(base(std::move(n), std::move(d), kind)); }
  TaskType& vector(std::string n, std::string d, ParamKind kind, double bound, std::string unit) {
    Param p = base(std::move(n), std::move(d), kind, std::move(unit));
    p.lo = -bound, p.hi = bound;
    return add(std::move(p));
  }
  TaskType& required() { params.back().required = true; return *this; }
  TaskType& target() { params.back().target = true; return *this; }
  TaskType& at_least_one_of(std::vector<std::string> group) { one_of.push_back(std::move(group)); return *this; }
  TaskType& at_most_one_of(std::vector<std::string> group) { at_most_one.push_back(std::move(group)); return *this; }
  /// An orientation target: `rpy` (roll, pitch, yaw), `quaternion` or `rotation`, at most one of
  /// them (rotation_from reads it), each settable.
  TaskType& orientation(const std::string& of) {
    vector("rpy", of + " as roll, pitch, yaw", ParamKind::Vector3, 2 * 3.141592653589793, "rad").target();
    vector("quaternion", of + " as a unit quaternion x, y, z, w", ParamKind::Quaternion, 1.0, "").target();
    vector("rotation", of + " as a rotation matrix (its rows)", ParamKind::Rotation, 1.0, "").target();
    return at_most_one_of({"rpy", "quaternion", "rotation"});
  }
  /// A pose target (PoseServo), given in `frame`: `position` (m, settable), an orientation, and
  /// the axes of `frame` each part servoes (`position_axes`, `orientation_axes`); at least one part.
  TaskType& pose(const std::string& frame) {
    vector("position", "the target position, in " + frame, ParamKind::Vector3, 100.0, "m").target();
    orientation("the target orientation, in " + frame + ",");
    axes("position_axes", "the axes of " + frame + " along which the position is servoed", "xyz", "xyz");
    axes("orientation_axes", "the axes of " + frame + " about which the orientation is servoed", "xyz", "xyz");
    choice("error", "separate: p_d - p and log3(R_d R^T); log6: the twist log6(M_d M^-1) that takes the pose "
                    "to its target (a screw motion; position and orientation both needed)",
           {"separate", "log6"}, "separate");
    return at_least_one_of({"position", "rpy", "quaternion", "rotation"});
  }
  template <class T>
  TaskType& make() {
    factory = [flags = std::array<bool, 3>{constraint, objective, com}, req = requires_, kind = kind](
                  std::string n, double g, double w, const Params& p) -> TaskPtr {
      auto t = std::make_shared<T>(std::move(n), g, w, p);
      t->constraint = flags[0], t->objective = flags[1], t->com = flags[2];
      t->requires_ = req;
      t->kind = kind;
      return t;
    };
    return *this;
  }

 private:
  static Param base(std::string n, std::string d, ParamKind kind, std::string unit = "") {
    Param p;
    p.name = std::move(n), p.doc = std::move(d), p.kind = kind, p.unit = std::move(unit);
    return p;
  }
  TaskType& add(Param p) {
    params.push_back(std::move(p));
    return *this;
  }
};

/// The rotation that target `key` gives: "rpy" (3 numbers, R = Rz(yaw) Ry(pitch) Rx(roll)),
/// "quaternion" (x, y, z, w: normalised) or "rotation" (9 numbers, row by row: the nearest
/// rotation); std::invalid_argument for another key or size.
inline Mat3 rotation_from(const std::string& key, const Vec& v) {
  if (key == "rpy" && v.size() == 3) return rpy_rotation(v);
  if (key == "quaternion" && v.size() == 4) return Eigen::Quaterniond(v[3], v[0], v[1], v[2]).normalized().toRotationMatrix();
  if (key == "rotation" && v.size() == 9) {
    const Mat3 m = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(v.data());
    return Eigen::Quaterniond(m).normalized().toRotationMatrix();
  }
  throw std::invalid_argument("an orientation target '" + key + "' of " + std::to_string(v.size()) +
                              " numbers: expected rpy (3), quaternion (4) or rotation (9)");
}

/// The orientation target among the parameters (TaskType::orientation), if one is given.
inline std::optional<Mat3> orientation_target(const Params& p) {
  for (const char* key : {"rpy", "quaternion", "rotation"})
    if (auto v = p.maybe_vector(key)) return rotation_from(key, *v);
  return std::nullopt;
}

/// A task that servoes a pose (TaskType::pose): its target and the axes of each part, its row
/// counts, unit and set_target; a type gives the rows (pose_rows) of its own frames.
class PoseServo : public Task {
 public:
  PoseServo(std::string name, double gain, double weight, const Params& p)
      : Task(std::move(name), gain, weight), target_position(p.maybe_vector("position").value_or(Vec::Zero(3))),
        target_rotation(orientation_target(p).value_or(Mat3::Identity())), screw(p.text("error") == "log6") {
    if (p.maybe_vector("position")) position_axes = axes_of(p.text("position_axes"));
    if (orientation_target(p)) orientation_axes = axes_of(p.text("orientation_axes"));
    if (screw && (position_axes.empty() || orientation_axes.empty()))
      throw std::invalid_argument("task '" + this->name + "': error = \"log6\" needs a position and an orientation target");
  }
  std::vector<int> position_axes, orientation_axes;   // the axes servoed in each part (none: free)
  Vec3 target_position;   // m
  Mat3 target_rotation;   // the target's axes as columns
  bool screw;             // the error is log6(M_d M^-1), the rows the pose's spatial twist

  /// The rows at the pose (R, p) whose velocity is J_p u (of p) and J_w u (angular), in the
  /// target's frame: J_p u = K (p_d - p), J_w u = K log3(R_d R^T); or, with `screw`, the spatial
  /// twist (J_p + [p]x J_w, J_w) u = K log6(M_d M^-1), M_d M^-1 = (R_d R^T, p_d - R_d R^T p).
  /// The axes chosen in each part only.
  void servo_rows(const Mat& J_p, const Mat& J_w, const Vec3& p, const Mat3& R, int nj, Rows& out) const {
    const Mat3 R_err = target_rotation * R.transpose();
    Vec3 e_p = target_position - p, e_w = log3(R_err);
    const Mat* Jp = &J_p;
    Mat spatial;
    if (screw) {
      std::tie(e_p, e_w) = log6(R_err, target_position - R_err * p);
      spatial = J_p + skew(p) * J_w;
      Jp = &spatial;
    }
    out.A.resize(static_cast<Eigen::Index>(position_axes.size() + orientation_axes.size()), nj);
    out.b.resize(out.A.rows());
    int r = 0;
    for (int a : position_axes) out.A.row(r) = Jp->row(a), out.b[r++] = gain * e_p[a];
    for (int a : orientation_axes) out.A.row(r) = J_w.row(a), out.b[r++] = gain * e_w[a];
  }

  const char* unit() const override {
    return position_axes.empty() ? "rad/s" : orientation_axes.empty() ? "m/s" : "m/s, rad/s";
  }
  std::pair<int, int> counts(const Robot&, int) const override {
    return {static_cast<int>(position_axes.size() + orientation_axes.size()), 0};
  }
  void set_target(const std::string& key, const Vec& v) override {
    if (key == "position" && v.size() == 3)
      target_position = v;
    else
      target_rotation = rotation_from(key, v);
  }
};

using TaskTypeFn = TaskType (*)();

/// Registers a declaration (called from static initialisers); returns the number registered.
int register_task_type(TaskTypeFn declare);
/// Every registered type, in registration order (declared on first use).
const std::vector<TaskType>& task_types();
/// The type named `kind`, or BadInput.
const TaskType& task_type(const std::string& kind);

}  // namespace wbc

#define WBC_TASK_TYPE(fn) \
  static ::wbc::TaskType fn(); \
  [[maybe_unused]] static const int fn##_registered = ::wbc::register_task_type(&fn); \
  static ::wbc::TaskType fn()
