"""On-line estimation of the image Jacobian, for a law whose camera model is wrong or missing.

Between two images dt apart the features change by dy = J_xp dp + c dt, dp the base's motion
between the two images' times (m, rad; ground frame, as J_xp's columns: px/s per
[p-dot; omega]) and c (px/s) the target's own image velocity. While the robot follows the
target, dp is a function of c — the robot moves *because* the target does — and no regression
of dy on dp can tell the two apart: an estimator fed with them learns that moving along the
target's direction does not change the image, and the law diverges. So:

- **second differences**: the estimate is fitted to d2y = dy_k - dy_{k-1} against
  d2p = dp_k - dp_{k-1}, in which a target of constant image velocity cancels exactly and a
  smooth one leaves c-dot dt^2;
- **excitation of its own**: for `exploration_s` after the start, the law adds small test
  motions of the body that keep the feet where they are (the feet's rates J_rp p-dot_e in the
  base frame, through the legs), one base direction at a time (orthogonal test movements, as
  uncalibrated visual servoing initialises a Jacobian): the base moves out by
  `exploration_amplitude` (m or rad) along one direction in one control period and back in the
  next, then along the next direction (x, y, z, then rotations about them; a cycle of twelve
  periods). The second differences of the base's path are -2a along one direction and a along
  two where test motions meet (plus what the law does meanwhile): six of them span every
  direction, and they are 8 to 15 times those of the following motion (at most 0.13 mm on the
  sway). We tried a rest between test motions, which puts every second difference along one
  direction (on a linear map Broyden is then exact after one cycle), and sines of six
  frequencies at once (the first version): in the loop both did worse (measured in the README);
- **a guard**: an update is skipped when |d2p| < `min_excitation` (m and rad: the following
  motion's second differences stay below it, so they never bias the estimate), and a feature's
  row is left out when its prediction error exceeds `gate_px` (an outlier, a feature lost) or
  it was not measured.

The estimators, on the regressor phi = d2p and the output d2y:

- **Broyden** (the rank-one secant update, in Jägersand's form):
  J <- J + alpha (d2y - J phi) phi^T / (phi^T phi), 0 < alpha <= 1 (`step`);
- **RLS**, exponentially weighted recursive least squares with forgetting 0 < rho <= 1: with
  g = P phi / (rho + phi^T P phi), J <- J + (d2y - J phi) g^T, P <- (P - g phi^T P) / rho
  (one P for every feature: they share the regressor).

Hosoda & Asada estimate the Jacobian on line with a moving target; their exact form is not
reproduced here (we have not checked it against their text): these are the two standard forms.

Starts (`start`): "model" (the law's own, calibrated-but-wrong J_xp at the first step),
"identity" (J_xp = `identity_scale` x the m x 6 identity), or "exploration" (J_xp = 0: no
knowledge, the exploration alone; the law's vision waits until the updates so far have excited
every base direction — the smallest eigenvalue of their sum of phi phi^T at least
(EXCITED_SHARE min_excitation)^2 — before it uses the estimate). The exploration lasts 1 s (fifteen test
motions at 33 ms) at 1 mm / 1 mrad unless the scenario says otherwise. The estimate replaces the
law's image Jacobian at every step (wbc.core.controller.Controller.set_image_jacobian) and is logged
with its error against the truth's.

Configured by a scenario's [estimation] table: `method` ("broyden" | "rls"), `start`,
`step`, `forgetting`, `min_excitation`, `gate_px`, `identity_scale`, `exploration_s`,
`exploration_amplitude`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..base import schema
from ..base.errors import InputError
from ..base.schema import choice, number, setting

# The estimate counts as excited when the smallest eigenvalue of sum phi phi^T reaches
# (EXCITED_SHARE min_excitation)^2. On the MuJoCo plant the servos turn part of each test
# motion into other directions: after the exploration from no model the weakest direction's
# information is 8.2e-7 (kinematic plant: 1.0e-5), short of min_excitation^2 = 1e-6, and vision
# never started; at half of it, it is excited at step 14 (step 13 on the kinematic plant).
EXCITED_SHARE = 0.5


METHODS = ("broyden", "rls")
MIN_FORGETTING = 0.5   # RLS divides its covariance by the forgetting factor every step: below this it overflows
STARTS = ("model", "identity", "exploration")
INITIAL_COVARIANCE = 1e10  # RLS's P at the start: a prior as strong as 1e-10 of excitation (m², rad²)
TEST_MOTION = 2           # control periods of one test motion: out, then back


@dataclass(frozen=True)
class Estimation:
    """A scenario's on-line image-Jacobian estimation (module doc); `method` None: the model's
    J_xp, never estimated."""

    method: str | None = setting(None, choice(*METHODS), "how J_xp is estimated (default: never, the model's)")
    start: str = setting("model", choice(*STARTS), "the estimate's start: the model's J_xp, a scaled identity, "
                         "or test motions from no model")
    step: float = setting(1.0, number(0.0, 1.0, open_low=True), "Broyden's step")
    forgetting: float = setting(1.0, number(MIN_FORGETTING, 1.0), "RLS's forgetting factor")
    min_excitation: float = setting(1e-3, number(0.0, 1.0, "m, rad"), "the motion an update needs")
    gate_px: float = setting(50.0, number(0.0, 1e6, "px", open_low=True), "an update's largest prediction error")
    identity_scale: float = setting(100.0, number(-1e6, 1e6, "px/m"), "the scaled identity's scale")
    exploration_s: float = setting(1.0, number(0.0, 60.0, "s"), "test motions from the start: fifteen at 33 ms")
    exploration_amplitude: float = setting(0.001, number(0.0, 0.1, "m, rad", open_low=True),
                                           "each test motion's size")

    def __post_init__(self):
        schema.check(self)

    @property
    def enabled(self) -> bool:
        return self.method is not None


def base_motion(q_prev: np.ndarray, q: np.ndarray) -> np.ndarray:
    """dp = [p - p_prev; log(R R_prev^T)] (6,): the base's motion from q_prev to q, m and rad,
    ground frame (the columns of J_xp)."""
    A, B = pin.XYZQUATToSE3(q_prev[:7]), pin.XYZQUATToSE3(q[:7])
    return np.concatenate((B.translation - A.translation, pin.log3(B.rotation @ A.rotation.T)))


class JacobianEstimator:
    """A linear map theta (m x n) estimated on line from (output, regressor) pairs by Broyden or
    RLS (module doc); here theta = J_xp, n = 6."""

    def __init__(self, theta: np.ndarray, method: str, step: float = 1.0, forgetting: float = 1.0,
                 min_excitation: float = Estimation.min_excitation, gate_px: float = 50.0):
        if method not in METHODS:
            raise InputError(f"estimation method {method!r}: expected one of {list(METHODS)}")
        self.theta = np.array(theta, dtype=float)
        self.method, self.step, self.rho = method, step, forgetting
        self.min_excitation, self.gate_px = min_excitation, gate_px
        self.P = INITIAL_COVARIANCE * np.eye(self.theta.shape[1])
        self.information = np.zeros((self.theta.shape[1],) * 2)   # sum of the updates' phi phi^T
        self.excited = False   # the updates so far have excited every direction of the regressor
        self.updates = self.skipped = 0

    def update(self, y: np.ndarray, phi: np.ndarray) -> bool:
        """One step from the output y (m,) (NaN: not measured) at the regressor phi (n,); False
        (and nothing changed) when it was guarded off."""
        if np.linalg.norm(phi) < self.min_excitation:
            self.skipped += 1
            return False
        err = y - self.theta @ phi
        rows = np.isfinite(err) & (np.abs(np.nan_to_num(err, nan=np.inf)) <= self.gate_px)
        if not rows.any():
            self.skipped += 1
            return False
        if self.method == "broyden":
            self.theta[rows] += self.step * np.outer(err[rows], phi) / (phi @ phi)
        else:
            Pphi = self.P @ phi
            gain = Pphi / (self.rho + phi @ Pphi)
            self.theta[rows] += np.outer(err[rows], gain)
            self.P = (self.P - np.outer(gain, Pphi)) / self.rho
            self.P = 0.5 * (self.P + self.P.T)
        self.information += np.outer(phi, phi)
        if not self.excited:   # the information's smallest eigenvalue positive, >= (share x guard)^2
            low = np.linalg.eigvalsh(self.information)[0]
            self.excited = bool(low > 0.0 and low >= (EXCITED_SHARE * self.min_excitation) ** 2)
        self.updates += 1
        return True


def relative_error(J: np.ndarray, J_true: np.ndarray) -> float:
    """||J - J_true||_F / ||J_true||_F."""
    return float(np.linalg.norm(J - J_true) / np.linalg.norm(J_true))


def exploration_twist(t: float, dt: float, duration: float, amplitude: float) -> np.ndarray:
    """The exploratory base velocity (6,) at t (s), m/s and rad/s: control period k = round(t/dt)
    moves base direction (k // 2) mod 6 by +amplitude (k even), then by -amplitude (k odd), m
    or rad, so that each test motion leaves the base where it found it; zero from the first test
    motion that would not end within `duration`."""
    k = int(np.floor(t / dt + 0.5))
    if not 0 <= k < TEST_MOTION * int(np.floor(duration / (TEST_MOTION * dt) + 1e-9)):
        return np.zeros(6)
    twist = np.zeros(6)
    twist[(k // TEST_MOTION) % 6] = (amplitude if k % TEST_MOTION == 0 else -amplitude) / dt
    return twist


class OnlineJacobian:
    """A run's estimation (wbc.lab.sim): fed at every control step with the measurement the law
    received (the image of L frames ago) and the configuration now; its estimate replaces the
    law's image Jacobian from the next step on."""

    def __init__(self, config: Estimation, J_model: np.ndarray, latency: int, dt: float):
        m = J_model.shape[0]
        J0 = {"model": J_model, "identity": config.identity_scale * np.eye(m, 6),
              "exploration": np.zeros((m, 6))}[config.start]
        self.config, self.latency, self.dt = config, latency, dt
        self.estimator = JacobianEstimator(J0, config.method, config.step, config.forgetting,
                                           config.min_excitation, config.gate_px)
        self.poses: list[np.ndarray] = []    # q at the last L + 3 steps
        self.images: list[np.ndarray] = []   # the last three measurements

    @property
    def J(self) -> np.ndarray:
        """The estimated J_xp (m x 6), px/s per (m/s, rad/s)."""
        return self.estimator.theta

    @property
    def J_law(self) -> np.ndarray:
        """What the law uses: the estimate, except from no model (start "exploration") before the
        updates have excited every base direction — zeros then, so that vision waits for an
        estimate of full rank."""
        if self.config.start == "exploration" and not self.estimator.excited:
            return np.zeros_like(self.estimator.theta)
        return self.estimator.theta

    def observe(self, y: np.ndarray, q: np.ndarray) -> None:
        """The measurement y (m,) px the law got at this step, of the image taken L steps ago,
        and the configuration q now: one update from the second difference of the last three
        measurements against that of the base's motion between their times."""
        L = self.latency
        self.poses.append(np.array(q, dtype=float))
        self.images.append(np.array(y, dtype=float))
        del self.poses[:-(L + 3)], self.images[:-3]
        if len(self.images) == 3 and len(self.poses) == L + 3:
            p0, p1, p2 = self.poses[0], self.poses[1], self.poses[2]   # at the three images' times
            d2p = base_motion(p1, p2) - base_motion(p0, p1)
            y0, y1, y2 = self.images
            self.estimator.update((y2 - y1) - (y1 - y0), d2p)

    def exploring(self, t: float) -> bool:
        return t < self.config.exploration_s

    def exploration_rates(self, t: float, J_rtheta: np.ndarray, J_rp: np.ndarray) -> np.ndarray:
        """The joint rates (nj,) rad/s of the exploratory body motion at t: the feet's rates
        r-dot = J_rp p-dot_e in the base frame that move the base by p-dot_e with the feet still,
        through the legs (least squares of J_rtheta u = r-dot)."""
        twist = exploration_twist(t, self.dt, self.config.exploration_s, self.config.exploration_amplitude)
        return np.linalg.lstsq(J_rtheta, J_rp @ twist, rcond=None)[0]
