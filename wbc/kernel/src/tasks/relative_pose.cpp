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

class RelativePose : public PoseServo {
 public:
  RelativePose(std::string name, double gain, double weight, const Params& p)
      : PoseServo(std::move(name), gain, weight, p), frame(p.frame("frame")), reference(p.frame("reference")) {}
  FrameRef frame, reference;   // B and A: joints and placements there (the target: B's pose in A's frame)

  void prepare(const Robot&, int, Needs& needs) override {
    slot_b_ = needs.add_frame(frame);
    slot_a_ = needs.add_frame(reference);
  }
  void rows(Context& ctx, Rows& out) override {
    const FrameState& b = ctx.snap->frames[slot_b_];
    const FrameState& a = ctx.snap->frames[slot_a_];
    const Mat3 RaT = a.R.transpose();
    const Vec3 d = b.p - a.p;
    Jp_.noalias() = RaT * (b.J.topRows(3) - a.J.topRows(3) + skew(d) * a.J.bottomRows(3));
    Jw_.noalias() = RaT * (b.J.bottomRows(3) - a.J.bottomRows(3));
    servo_rows(Jp_, Jw_, RaT * d, RaT * b.R, ctx.robot->nj, out);
  }

 private:
  int slot_a_ = -1, slot_b_ = -1;
  Mat Jp_, Jw_;
};

}  // namespace

WBC_TASK_TYPE(declare_relative_pose) {
  return TaskType("relative_pose", "RelativePose",
                  "The pose of `frame` (B) relative to `reference` (A), two frames of the robot, servoed to a "
                  "target through the closed chain, in A's axes: its position p_AB = R_A^T (p_B - p_A) to "
                  "`position` (m) and its orientation R_AB = R_A^T R_B to R_d, given as `rpy` (roll, pitch, yaw "
                  "of B in A, rad; R_d = Rz(yaw) Ry(pitch) Rx(roll)), `quaternion` (x, y, z, w) or `rotation` (a "
                  "3 x 3 matrix): J_p u = K (p_d - p_AB) and J_w u = K log3(R_d R_AB^T); `position_axes` and "
                  "`orientation_axes` (some of x, y, z: A's axes) choose the rows of each part, None leaves a "
                  "part free; `error = \"log6\"` servoes the twist log6(M_d M_AB^-1) in A instead (both parts "
                  "given). `set_target` moves the target between steps.")
      .names("frame", "the frame whose pose is servoed (B)", ParamKind::Frame)
      .required()
      .names("reference", "the frame it is seen from (A)", ParamKind::Frame)
      .required()
      .with_gain(5.0)
      .pose("the reference's frame (A)")
      .make<RelativePose>();
}

}  // namespace wbc
