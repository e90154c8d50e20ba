"""Moving-target feed-forward: the target's own image motion, estimated and predicted across the latency.

The image moves for two reasons: the robot moves (the rate J_xr J_rtheta u the law predicts,
`xdot`, known) and the target moves (unknown). With feedback alone, the image error of a
target moving at image velocity v settles at v / K_x and the latency adds v L dt on top. The
feed-forward removes both, feature by feature:

- **estimate**: a Kalman filter per feature coordinate with state (x, v), the feature at the
  time its measurement was taken and the rate of its target-induced motion (px, px/s). From
  one measurement time to the next (dt), x <- x + dt (v + xdot_robot) and v <- v (a constant-
  velocity target), with process noise Q = sigma_a^2 G G^T, G = [dt^2/2, dt] (sigma_a, px/s^2:
  how fast the target's image velocity may change); a measurement y = x + noise (sigma_y, px) is
  fused when there is one (a missing feature is only predicted);
- **predict across the latency**: the law at step k sees the image of step k - L; the feature
  now is x_now = y + dt sum_{j=k-L}^{k-1} xdot_j + L dt v (the last measurement, or the
  filter's estimate where it is missing, moved by the robot's commanded image motion since
  and the target's estimated one);
- **feed forward**: the image task's rows become J_xr J_rtheta u = K_x (x_d - x_now) - v, i.e.
  the reference x_d - v / K_x, which is how both solvers receive it (`set_references`): the
  stance servo's null space is untouched.

Configured by a scenario's [feedforward] table: `enabled = true`, `acceleration_px_s2` (sigma_a,
default 100), `measurement_px` (sigma_y, default the sensing model's noise with rounding,
sqrt(noise^2 + 1/12), at least 0.1 px).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base import schema
from ..base.errors import InputError
from ..base.schema import number, setting

MIN_MEASUREMENT_PX = 0.1
MAX_ACCELERATION = 1e7      # px/s^2
MAX_MEASUREMENT = 1e4       # px
UNSEEN_VARIANCE = 1e8       # (px/s)^2, the velocity's variance before a second measurement


@dataclass(frozen=True)
class FeedForward:
    """A scenario's moving-target feed-forward (module doc); off unless `enabled`.
    `measurement_px` None: from the sensing model."""

    enabled: bool = setting(False, bool, "the target's image velocity estimated and fed forward")
    acceleration_px_s2: float = setting(100.0, number(0.0, MAX_ACCELERATION, "px/s^2", open_low=True),
                                        "the target's image acceleration the estimator allows")
    measurement_px: float | None = setting(None, number(0.0, MAX_MEASUREMENT, "px", open_low=True),
                                           "a feature's measurement noise (default: from [sensing])")

    def __post_init__(self):
        schema.check(self)


def measurement_sigma(config: FeedForward, noise_px: float, round_pixels: bool) -> float:
    """sigma_y (px): the configured one, or the sensing model's noise with rounding's 1/12 px^2."""
    if config.measurement_px is not None:
        return config.measurement_px
    return max(float(np.sqrt(noise_px ** 2 + (1.0 / 12.0 if round_pixels else 0.0))), MIN_MEASUREMENT_PX)


class TargetMotionFilter:
    """The per-feature Kalman filters and the latency prediction of the module doc, for m
    features, period dt (s), `latency` frames. Call `estimate(y)` once per control step with the
    features the law receives (px, NaN: missing), then `commanded(xdot)` with the image rate the
    law predicted for its command (px/s)."""

    def __init__(self, m: int, dt: float, latency: int, acceleration_px_s2: float, measurement_px: float):
        self.dt, self.latency = float(dt), int(latency)
        self.F = np.array([[1.0, dt], [0.0, 1.0]])
        G = np.array([dt * dt / 2.0, dt])
        self.Q = acceleration_px_s2 ** 2 * np.outer(G, G)
        self.R = measurement_px ** 2
        self.s = np.zeros((m, 2))            # (x, v) per feature
        self.P = np.zeros((m, 2, 2))
        self.started = np.zeros(m, bool)
        self.history = [np.zeros(m) for _ in range(self.latency + 1)]   # xdot of steps k-L-1 .. k-1

    @property
    def velocity(self) -> np.ndarray:
        """The estimated target-induced image velocity v (m,) px/s (0 before a feature was seen)."""
        return np.where(self.started, self.s[:, 1], 0.0)

    def estimate(self, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Fuse the measurement y (m,) px of the image L frames ago; (x_now, v): the features
        predicted for now (NaN for a feature never seen) and the feed-forward velocity, px/s."""
        dt, L = self.dt, self.latency
        s, P = self.s, self.P
        s[:] = s @ self.F.T
        s[:, 0] += dt * self.history[0]             # the robot's image motion between the two measurements
        P[:] = self.F @ P @ self.F.T + self.Q
        seen = np.isfinite(y)
        new = seen & ~self.started
        s[new, 0], s[new, 1] = y[new], 0.0
        P[new] = np.diag([self.R, UNSEEN_VARIANCE])
        self.started |= new
        fuse = seen & ~new
        gain = P[fuse, :, 0] / (P[fuse, 0, 0] + self.R)[:, None]
        s[fuse] += gain * (y[fuse] - s[fuse, 0])[:, None]
        P[fuse] -= gain[:, :, None] * P[fuse, 0, None, :]
        own = dt * np.sum(self.history[1:], axis=0) if L else 0.0
        last = np.where(seen, y, s[:, 0])
        v = self.velocity
        x_now = np.where(self.started, last + own + L * dt * v, np.nan)
        return x_now, v

    def commanded(self, xdot: np.ndarray) -> None:
        """The image rate (m,) px/s the law predicted for the command of this step."""
        self.history = [*self.history[1:], np.array(xdot, dtype=float)]


def check_feedforward(stack, config: FeedForward) -> float:
    """K_x (1/s) of the stack's one image task, which the feed-forward divides by; an InputError
    when feed-forward is on and the stack has no image task or image tasks of different gains."""
    gains = {t.gain for t in stack.tasks if t.kind == "image_points"}
    if len(gains) != 1:
        raise InputError(f"[feedforward] enabled: the stack has {len(gains)} image_points gain(s) "
                         f"{sorted(gains)}: expected one image_points task (or all of one gain)")
    return gains.pop()
