// The pose of a frame B relative to a frame A of the robot (an end effector in the body's frame,
// a foot seen from another, a hand from the head), servoed to a settable target through the
// closed chain, in A's axes: with d = p_B - p_A, the position p_AB = R_A^T d and the orientation
// R_AB = R_A^T R_B,
//   J_p u = K (p_d - p_AB),        J_p = R_A^T (J_vB - J_vA + [d]x J_wA)      (m/s)
//   J_w u = K log3(R_d R_AB^T),    J_w = R_A^T (J_wB - J_wA)                  (rad/s)
// the rows of the axes asked for (A's x, y, z) in each part.
#include "../task_type.hpp"

namespace wbc {
namespace {

class RelativePose : public Task {
 public:
  RelativePose(std::string name, double gain, double weight, const Params& p)
      : Task(std::move(name), gain, weight), frame(p.frame("frame")), reference(p.frame("reference")),
        target_position(p.maybe_vector("position").value_or(Vec::Zero(3))),
        target_rotation(rpy_rotation(p.maybe_vector("rpy").value_or(Vec::Zero(3)))) {
    if (p.maybe_vector("position")) position_axes = axes_of(p.text("position_axes"));
    if (p.maybe_vector("rpy")) orientation_axes = axes_of(p.text("orientation_axes"));
  }
  FrameRef frame, reference;              // B and A: joints and placements there
  std::vector<int> position_axes, orientation_axes;   // A's axes servoed in each part (none: free)
  Vec3 target_position;                   // m, B's origin in A's frame
  Mat3 target_rotation;                   // B's axes in A's frame
  const char* unit() const override {
    return !position_axes.empty() && !orientation_axes.empty() ? "m/s, rad/s" : !position_axes.empty() ? "m/s" : "rad/s";
  }

  void prepare(const Robot&, int, Needs& needs) override {
    slot_b_ = needs.add_frame(frame);
    slot_a_ = needs.add_frame(reference);
  }
  std::pair<int, int> counts(const Robot&, int) const override {
    return {static_cast<int>(position_axes.size() + orientation_axes.size()), 0};
  }
  void set_target(const std::string& key, const Vec& v) override {
    if (v.size() != 3 || (key != "position" && key != "rpy")) Task::set_target(key, v);
    if (key == "position")
      target_position = v;
    else
      target_rotation = rpy_rotation(v);
  }

  void rows(Context& ctx, Rows& out) override {
    const FrameState& b = ctx.snap->frames[slot_b_];
    const FrameState& a = ctx.snap->frames[slot_a_];
    const int nj = ctx.robot->nj;
    const Mat3 RaT = a.R.transpose();
    const Vec3 d = b.p - a.p;
    const int k = static_cast<int>(position_axes.size() + orientation_axes.size());
    out.A.resize(k, nj);
    out.b.resize(k);
    int r = 0;
    if (!position_axes.empty()) {
      Jp_.noalias() = RaT * (b.J.topRows(3) - a.J.topRows(3) + skew(d) * a.J.bottomRows(3));
      const Vec3 e = target_position - RaT * d;
      for (int axis : position_axes) out.A.row(r) = Jp_.row(axis), out.b[r++] = gain * e[axis];
    }
    if (!orientation_axes.empty()) {
      Jw_.noalias() = RaT * (b.J.bottomRows(3) - a.J.bottomRows(3));
      const Eigen::AngleAxisd err(target_rotation * (RaT * b.R).transpose());
      const Vec3 e = err.angle() * err.axis();
      for (int axis : orientation_axes) out.A.row(r) = Jw_.row(axis), out.b[r++] = gain * e[axis];
    }
  }

 private:
  static std::vector<int> axes_of(const std::string& letters) {
    std::vector<int> out;
    for (char c : letters) out.push_back(c - 'x');
    return out;
  }
  int slot_a_ = -1, slot_b_ = -1;
  Mat Jp_, Jw_;
};

}  // namespace

WBC_TASK_TYPE(declare_relative_pose) {
  return TaskType("relative_pose", "RelativePose",
                  "The pose of `frame` (B) relative to `reference` (A), two frames of the robot, servoed to a "
                  "target through the closed chain, in A's axes: its position p_AB = R_A^T (p_B - p_A) to "
                  "`position` (m) and its orientation R_AB = R_A^T R_B to `rpy` (roll, pitch, yaw of B in A, "
                  "rad; R_d = Rz(yaw) Ry(pitch) Rx(roll)), J_p u = K (p_d - p_AB) and J_w u = K log3(R_d "
                  "R_AB^T); `position_axes` and `orientation_axes` (some of x, y, z: A's axes) choose the rows "
                  "of each part, None leaves a part free. `set_target` moves the target between steps.")
      .names("frame", "the frame whose pose is servoed (B)", ParamKind::Frame)
      .required()
      .names("reference", "the frame it is seen from (A)", ParamKind::Frame)
      .required()
      .with_gain(5.0)
      .vector("position", "B's target position in A's frame", ParamKind::Vector3, 100.0, "m")
      .target()
      .vector("rpy", "B's target orientation in A's frame: roll, pitch, yaw", ParamKind::Vector3,
              2 * 3.141592653589793, "rad")
      .target()
      .axes("position_axes", "A's axes along which the position is servoed", "xyz", "xyz")
      .axes("orientation_axes", "A's axes about which the orientation is servoed", "xyz", "xyz")
      .at_least_one_of({"position", "rpy"})
      .make<RelativePose>();
}

}  // namespace wbc
