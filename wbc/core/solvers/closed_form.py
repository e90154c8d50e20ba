"""The closed-form solver: eq. 14 (Hosoda, Kamado & Asada 1999), rank-robust, or the recursive
null-space form (docs/method.md states both). ::

    u = J_rtheta^-1 [ J_lr^+ K_l (l_d - l)
          + P { J_xr P }^+ { K_x (x_d - x) - J_xr J_lr^+ K_l (l_d - l) } ],  P = I - J_lr^+ J_lr

Task 1 (stance) fixes r-dot along the row space of J_lr; task 2 (vision) takes what it can of
the rest; J_rtheta^-1 is applied leg by leg, damped near a leg singularity. Both
pseudo-inverses cut at explicit relative rank tolerances, so that neither the coplanar-feet rank
drop of J_lr nor the rank deficiency of J_xr P can make a near-zero singular value explode.
Units: K_l, K_x in 1/s; l in m; x in px; r-dot in m/s; u in rad/s.

The kernel uses eq. 14 where the stack's structure allows it, read from its tasks' flags
(wbc/kernel/src/solvers.hpp, eq14_law): a stance task, then a vision task over every feature,
then optionally the least foot rates, each alone at weight 1, plus levels of inequalities
only, on a robot whose cameras ride on its base and whose legs share no joint (flat feet's
contact points share theirs). Any other stack of equality levels is solved by the recursive
null space. Inequalities
cannot be honoured in closed form: a stack with inequality tasks is refused unless the settings
say `ignore_inequalities=True`, and then their levels are left out of the solve and report what
they would be ("ignored"). The model's own limits still bound the command: it is scaled into
the velocity limits, then each joint clipped to the rate that reaches its position limit in one
period (wbc/kernel/src/solvers.hpp, confine).
"""

from __future__ import annotations

from dataclasses import dataclass

from ... import _kernel
from ...base.limits import check_number as check_setting


@dataclass(frozen=True)
class ClosedForm:
    """The closed-form solver's settings (frozen: a controller compiled with them never goes
    stale; `dataclasses.replace` gives changed ones).

    Args:
        rtol: the relative rank tolerance of eq. 14's vision term and of the null-space form.
        tol: an inequality within tol of its bound counts as active (the reports).
        leg_singular_rtol: a leg's inverse is damped below s_min / s_max = this.
        use_eq14: False always takes the recursive null space (for comparison).
        ignore_inequalities: True solves a stack with inequality tasks without them (they are
            reported, "ignored"); False (the default) refuses such a stack (wbc.core.solvers).
    """

    rtol: float = 1e-6
    tol: float = 1e-6
    leg_singular_rtol: float = 0.1
    use_eq14: bool = True
    ignore_inequalities: bool = False

    def __post_init__(self):
        check_setting("ClosedForm", "rtol", self.rtol, 0.0, 0.5)
        check_setting("ClosedForm", "tol", self.tol, 0.0, 1.0, open_low=False)
        check_setting("ClosedForm", "leg_singular_rtol", self.leg_singular_rtol, 0.0, 1.0, open_low=False)
        if not isinstance(self.ignore_inequalities, bool):
            from ...base.errors import InputError
            raise InputError(f"ClosedForm: ignore_inequalities = {self.ignore_inequalities!r}: expected True or False")

    def kernel_settings(self) -> dict:
        """The kernel controller's solver arguments (wbc.core.controller)."""
        return dict(solver=_kernel.SolverKind.ClosedForm, use_eq14=self.use_eq14, rtol=self.rtol, tol=self.tol,
                    leg_singular_rtol=self.leg_singular_rtol)

