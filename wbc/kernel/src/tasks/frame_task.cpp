// The position and/or orientation of any frame of the robot, servoed to a settable target,
// through the closed chain: J_p u = K (p_d - p) (m/s) and J_w u = K log3(R_d R^T) (rad/s: the
// rotation vector, ground frame, that takes R to R_d), the rows of the ground frame's axes asked
// for in each part.
#include "../task_type.hpp"

namespace wbc {
namespace {

class FrameTask : public PoseServo {
 public:
  FrameTask(std::string name, double gain, double weight, const Params& p)
      : PoseServo(std::move(name), gain, weight, p), frame(p.frame("frame")) {}
  FrameRef frame;   // the frame: its joint and placement there (its target: in the ground frame)

  void prepare(const Robot&, int, Needs& needs) override {
    if (position_axes.empty() && orientation_axes.empty())
      throw std::invalid_argument("task '" + name + "': neither position nor orientation, expected at least one");
    slot_ = needs.add_frame(frame);
  }
  void rows(Context& ctx, Rows& out) override {
    const FrameState& f = ctx.snap->frames[slot_];
    Jp_ = f.J.topRows(3), Jw_ = f.J.bottomRows(3);
    servo_rows(Jp_, Jw_, f.p, f.R, ctx.robot->nj, out);
  }

 private:
  int slot_ = -1;
  Mat Jp_, Jw_;
};

}  // namespace

WBC_TASK_TYPE(declare_frame_task) {
  return TaskType("frame_task", "FrameTask",
                  "The position and/or orientation of any frame of the robot, servoed to a target through the "
                  "closed chain: J_p u = K (p_d - p) (m/s) for `position` = p_d (m, ground frame) and J_w u = K "
                  "log3(R_d R^T) (rad/s, ground frame) for an orientation R_d given as `rpy` (roll, pitch, yaw, "
                  "rad: R_d = Rz(yaw) Ry(pitch) Rx(roll)), `quaternion` (x, y, z, w) or `rotation` (a 3 x 3 "
                  "matrix); None leaves that part free. `position_axes` and `orientation_axes` (some of x, y, "
                  "z: the ground frame's axes) choose the rows of each part; `error = \"log6\"` servoes the twist "
                  "log6(M_d M^-1) with the frame's spatial twist instead (both parts given). `set_target` "
                  "moves the target between steps, in every controller built from this task.")
      .names("frame", "the name of a frame of the model", ParamKind::Frame)
      .required()
      .with_gain(5.0)
      .pose("the ground frame")
      .make<FrameTask>();
}

}  // namespace wbc
