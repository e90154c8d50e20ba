// The position and/or orientation of any frame of the robot, servoed to a settable target,
// through the closed chain: J_p u = K (p_d - p) (3 rows, m/s) and J_w u = K log(R_d R^T)
// (3 rows, rad/s: the rotation vector, ground frame, that takes R to R_d).
#include "../task_type.hpp"

namespace wbc {
namespace {

class FrameTask : public Task {
 public:
  FrameTask(std::string name, double gain, double weight, const Params& p)
      : Task(std::move(name), gain, weight), frame(p.frame("frame")), position(p.maybe_vector("position").has_value()),
        orientation(p.maybe_vector("rpy").has_value()),
        target_position(p.maybe_vector("position").value_or(Vec::Zero(3))),
        target_rotation(rpy_rotation(p.maybe_vector("rpy").value_or(Vec::Zero(3)))) {}
  FrameRef frame;            // the frame: its joint and placement there
  bool position, orientation;   // which parts are servoed
  Vec3 target_position;      // m, ground frame
  Mat3 target_rotation;      // the frame's axes as columns, ground frame
  const char* unit() const override { return position && orientation ? "m/s, rad/s" : position ? "m/s" : "rad/s"; }

  void prepare(const Robot&, int, Needs& needs) override {
    if (!position && !orientation)
      throw std::invalid_argument("task '" + name + "': neither position nor orientation, expected at least one");
    slot_ = needs.add_frame(frame);
  }
  std::pair<int, int> counts(const Robot&, int) const override { return {3 * (position + orientation), 0}; }
  void set_target(const std::string& key, const Vec& v) override {
    if (v.size() != 3 || (key != "position" && key != "rpy")) Task::set_target(key, v);
    if (key == "position")
      target_position = v;
    else
      target_rotation = rpy_rotation(v);
  }

  void rows(Context& ctx, Rows& out) override {
    const FrameState& f = ctx.snap->frames[slot_];
    const int nj = ctx.robot->nj, k = 3 * (position + orientation);
    out.A.resize(k, nj);
    out.b.resize(k);
    int r = 0;
    if (position) {
      out.A.topRows(3) = f.J.topRows(3);
      out.b.head(3) = gain * (target_position - f.p);
      r = 3;
    }
    if (orientation) {
      const Eigen::AngleAxisd err(target_rotation * f.R.transpose());
      out.A.middleRows(r, 3) = f.J.bottomRows(3);
      out.b.segment(r, 3) = gain * err.angle() * err.axis();
    }
  }

 private:
  int slot_ = -1;
};

}  // namespace

WBC_TASK_TYPE(declare_frame_task) {
  return TaskType("frame_task", "FrameTask",
                  "The position and/or orientation of any frame of the robot, servoed to a target through the "
                  "closed chain: J_p u = K (p_d - p) (3 rows, m/s) for `position` = p_d (m, ground frame) and "
                  "J_w u = K log(R_d R^T) (3 rows, rad/s, ground frame) for `rpy` = R_d as roll, pitch, yaw (rad, "
                  "R_d = Rz(yaw) Ry(pitch) Rx(roll)); None leaves that part free. `set_target` moves the target "
                  "between steps, in every controller built from this task.")
      .names("frame", "the name of a frame of the model", ParamKind::Frame)
      .required()
      .with_gain(5.0)
      .vector("position", "the frame's target position (ground frame)", ParamKind::Vector3, 100.0, "m")
      .target()
      .vector("rpy", "the frame's target orientation: roll, pitch, yaw", ParamKind::Vector3, 2 * 3.141592653589793,
              "rad")
      .target()
      .at_least_one_of({"position", "rpy"})
      .make<FrameTask>();
}

}  // namespace wbc
