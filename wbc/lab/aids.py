"""What the image task gets beyond feedback, around any control loop: the target's motion fed
forward and the image Jacobian estimated on line.

Both act on one compiled controller (wbc.Controller) at every control step, each optional:

- **feed-forward** (wbc.lab.feedforward): the features the law receives are fused by the
  target-motion filter and predicted across the latency, and the image task's reference
  becomes x_d - v / K_x, v (px/s) the target's estimated image velocity, K_x (1/s) the image
  task's gain; after the solve the filter is told the image rate J_xr J_rtheta u the law
  predicted for its command;
- **estimation** (wbc.lab.estimation): the estimator observes every measurement with the
  configuration at that step; while it explores, the command gets the exploration's test
  motion of the body (rad/s, the feet kept) added; after the solve the estimate replaces the
  controller's image Jacobian J_xp for the next step. The feed-forward waits for the
  exploration's end (fed the test motions, it would feed them back).

In a loop of one's own, `step` does it all around Controller.step::

    aids = ImageAids(controller, x_d, dt, feedforward=FeedForward(enabled=True),
                     estimation=Estimation(method="rls"), J_model=J_xp_of_the_model)
    solution = aids.step(t, state, measurement)     # solution.u includes any test motion
    state.integrate(solution.u, dt)

wbc.lab.sim uses `prepare` and `finish` around the compiled calls, with its own sensing.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..base.errors import InputError
from ..base.limits import DT_RANGE, MAX_LATENCY, MAX_NOISE_PX, check_number
from .estimation import Estimation, OnlineJacobian
from .feedforward import FeedForward, TargetMotionFilter, check_feedforward, measurement_sigma


class ImageAids:
    """Feed-forward and image-Jacobian estimation for `controller` (a wbc.Controller), see the
    module doc.

    Args:
        controller: the compiled controller whose image task they serve.
        x_d: the desired features (m,) px, the reference the feed-forward shifts.
        dt: the control period, s.
        latency: frames between an image and the step that receives it.
        feedforward: the feed-forward's settings (off by default).
        estimation: the estimation's settings (off by default).
        J_model: the law's own J_xp (m x 6) px/s per (m/s, rad/s) at the start; needed by an
            estimation that starts from the model.
        noise_px: the camera's noise (px, standard deviation), from which, with `round_pixels`,
            the filter's measurement noise sigma_y comes when `feedforward` does not give one
            (wbc.lab.feedforward.measurement_sigma).
        round_pixels: whether the camera gives whole pixels (rounding adds 1/12 px^2 to sigma_y^2).
    """

    def __init__(self, controller, x_d: np.ndarray, dt: float, latency: int = 0,
                 feedforward: FeedForward = FeedForward(), estimation: Estimation = Estimation(),
                 J_model: np.ndarray | None = None, noise_px: float = 0.0, round_pixels: bool = False):
        self.controller = controller
        self.x_d = np.array(x_d, dtype=float).ravel()
        m = self.x_d.size
        if not np.all(np.isfinite(self.x_d)) or (controller.n_points is not None and m != controller.x_model.size):
            want = "" if controller.n_points is None else f"{controller.x_model.size} "
            raise InputError(f"ImageAids: x_d of {m} values: expected {want}finite desired features in px")
        dt = check_number("ImageAids", "dt", dt, *DT_RANGE, open_low=False)
        if isinstance(latency, bool) or not isinstance(latency, int) or not 0 <= latency <= MAX_LATENCY:
            raise InputError(f"ImageAids: latency = {latency!r}: expected an integer number of frames in "
                             f"0 .. {MAX_LATENCY}")
        check_number("ImageAids", "noise_px", noise_px, 0.0, MAX_NOISE_PX, open_low=False)
        self.filter = self.gain = None
        if feedforward.enabled:
            self.gain = check_feedforward(controller.stack, feedforward)
            self.filter = TargetMotionFilter(m, dt, latency, feedforward.acceleration_px_s2,
                                             measurement_sigma(feedforward, noise_px, round_pixels))
        self.estimation = None
        if estimation.enabled:
            on_link = [c.name for c in controller.robot.cameras if c.on_link]
            if on_link:
                raise InputError(f"ImageAids: image-Jacobian estimation with camera '{on_link[0]}' on a link: "
                                 "the estimate is J_xp, the image's rate per base velocity, and this image "
                                 "moves with the joints too: expected cameras on the base")
            if J_model is None:
                if estimation.start == "model":
                    raise InputError("ImageAids: an estimation from the model needs J_model, the law's "
                                     f"J_xp: expected an array of shape ({m}, 6)")
                J_model = np.zeros((m, 6))
            J_model = np.asarray(J_model, dtype=float)
            if J_model.shape != (m, 6):
                raise InputError(f"ImageAids: J_model has shape {J_model.shape}: expected ({m}, 6), px/s per "
                                 "(m/s, rad/s)")
            self.estimation = OnlineJacobian(estimation, J_model, latency, dt)
            self._use_estimate()
        self.exploring = False
        self.velocity: np.ndarray | None = None   # the last step's fed-forward image velocity, px/s
        # the reference `step` last gave the controller, and the controller's copy of it
        self._reference = self._given = None
        self._aided = self.filter is not None or self.estimation is not None

    @property
    def J_law(self) -> np.ndarray | None:
        """The image Jacobian (m x 6) the controller uses now, or None: the model's own."""
        return None if self.estimation is None else self._J

    def _use_estimate(self) -> None:
        self._J = np.ascontiguousarray(self.estimation.J_law)
        self.controller.set_image_jacobian(self._J)

    def prepare(self, t: float, x: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Before the solve at t (s): the features x (m,) px the law receives (the image of
        `latency` frames ago, NaN: missing) and the configuration q now. Returns the features
        to solve with and the image task's reference (x_d shifted by the feed-forward), px."""
        self.exploring = self.estimation is not None and self.estimation.exploring(t)
        if self.estimation is not None:
            self.estimation.observe(x, q)
        self.velocity = None
        if self.filter is None or self.exploring:
            return x, self.x_d
        x_now, self.velocity = self.filter.estimate(x)
        return x_now, self.x_d - self.velocity / self.gain

    def finish(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """After the solve at t (s): the command u (nj,) rad/s and its predicted feature rates
        xdot (m,) px/s, the exploration's test motion added while it explores (copies of the
        controller's; the sum brought back into the model's limits as the law's own command is:
        wbc/kernel/src/solvers.hpp, confine); the filter told xdot, the controller given the
        estimate for the next step."""
        ctl = self.controller
        u, xdot = ctl.u.copy(), ctl.xdot.copy()
        if self.exploring:   # small body motions, the feet kept
            snap = ctl.snapshot()
            u_e = self.estimation.exploration_rates(t, snap["J_rtheta"], snap["J_rp"])
            total = ctl.kernel.confine(u + u_e)
            u, xdot = total, xdot + snap["J_xr"] @ (snap["J_rtheta"] @ (total - u))
        if self.filter is not None:
            self.filter.commanded(xdot)
        if self.estimation is not None:
            self._use_estimate()
        return u, xdot

    def step(self, t: float, state, measurement):
        """One step of the controller at `state` (wbc.State) for `measurement`
        (wbc.Measurement, its features those the law receives) at t (s), aided: a StackSolution
        whose u and xdot include the exploration's test motion (its level reports are the
        law's). The controller's x_d is set to this step's reference (the aids keep the
        unshifted one)."""
        ctl = self.controller
        x = measurement.features
        if x is None:
            raise InputError("ImageAids.step: the measurement has no features: expected the measured ones (px)")
        if not self._aided:   # nothing to shift, add to u, nor to tell: the law's step at x_d
            self._give(self.x_d)
            return ctl.step(state, measurement)
        x_used, x_d = self.prepare(t, x, state.q)
        self._give(x_d)
        solution = ctl.step(state, measurement if x_used is x else replace(measurement, features=x_used))
        u, xdot = self.finish(t)
        return solution.with_command(u, xdot)

    def _give(self, x_d: np.ndarray) -> None:
        """The controller's reference set to x_d where it is new (the feed-forward's), or where
        another was set on the controller since."""
        if x_d is not self._reference or self.controller.x_d is not self._given:
            self.controller.x_d = self._reference = x_d
            self._given = self.controller.x_d
