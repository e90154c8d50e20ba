// The position and/or orientation of any frame of the robot, servoed to a settable target,
// through the closed chain: J_p u = K (p_d - p) (3 rows, m/s) and J_w u = K log(R_d R^T)
// (3 rows, rad/s: the rotation vector, ground frame, that takes R to R_d).
#include "../bind.hpp"

namespace wbc {
namespace {

class FrameTask : public Task {
 public:
  FrameTask(std::string name, double gain, double weight, int joint, const Mat3& R, const Vec3& t, bool position,
            bool orientation, const Vec3& target_position, const Mat3& target_rotation)
      : Task(std::move(name), gain, weight), frame{joint, R, t}, position(position), orientation(orientation),
        target_position(target_position), target_rotation(target_rotation) {}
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

WBC_BIND_TASK(bind_frame_task) {
  namespace nb = nanobind;
  using namespace nb::literals;
  nb::class_<FrameTask, Task>(m, "FrameTask")
      .def(nb::init<std::string, double, double, int, const Mat3&, const Vec3&, bool, bool, const Vec3&, const Mat3&>(),
           "name"_a, "gain"_a, "weight"_a, "joint"_a, "rotation"_a, "translation"_a, "position"_a, "orientation"_a,
           "target_position"_a, "target_rotation"_a)
      .def_rw("target_position", &FrameTask::target_position)
      .def_rw("target_rotation", &FrameTask::target_rotation);
}

}  // namespace wbc
