"""The isolator's output (``/isolator/contact``), in a module of its own so that the
nodes that only read it (mode switcher, controller, conversions) need not import the
isolator and its compiled kernels."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


# the defaults' values, copied per estimate (``ndarray.copy`` of a constant: ~0.2 us
# against np.full's ~1 us; every quiet tick makes an invalid estimate)
_NAN3 = np.full(3, np.nan)
_NAN33 = np.full((3, 3), np.nan)
_NAN3.setflags(write=False)          # (their copies are writable)
_NAN33.setflags(write=False)


@dataclass
class ContactEstimate:
    """The isolated contact (eqs. 25-31); ``valid`` False while no alarm is active.

    point_link [m] in the link frame, point_world [m] and force_world [N] in T;
    residual_norm: this sample's whitened eq. (30) delta at the point and the reported
    force (with force_estimate sample_and_period_mean, that force also fits f_ext_t's
    period mean, so the delta is at least the sample-only one); candidates:
    (link, delta) per candidate link; f_hat_t (eq. 59 input, T [N]); tau_hat_ext
    (eq. 61) [N m]; note: e.g. a rank-deficient map; point_sigma [m]: the point's 1-sigma
    RMS uncertainty along the link surface from the episode likelihood
    (:meth:`Isolator.point_sigma`), NaN without an episode (per-sample isolation, or no
    link with a point where the fitted force pushes in yet), inf where the data cannot
    fix the point; force_covariance (3 x 3, T [N^2]): force_world's covariance from the
    least squares that gives it (the whitened rows' inverse normal matrix, the point
    taken as known: Isolator._force_at), NaN where there is none; force_period_means:
    the f_ext_t PWM-period means in the episode's evidence so far (f_ext_t_rows:
    period_mean; 0 before the first and without them: the link and the force then rest
    on m_ext_c and tau* alone, which confuse a short lever arm near the base with a
    longer one, and the mode switcher can wait for one, escape_period_mean_wait);
    force_period_means_kept: whether the isolator keeps such period means at all
    (:attr:`Isolator.keeps_period_means`; False: force_period_means is 0 for the
    whole episode, and the mode switcher, which reads it here rather than from a config
    of its own, does not wait for one)."""

    valid: bool
    link: str = ""
    point_link: np.ndarray = field(default_factory=_NAN3.copy)
    point_world: np.ndarray = field(default_factory=_NAN3.copy)
    force_world: np.ndarray = field(default_factory=_NAN3.copy)
    residual_norm: float = float("nan")
    candidates: list = field(default_factory=list)
    f_hat_t: np.ndarray | None = None        # eq. (59) input, T [N]
    tau_hat_ext: np.ndarray | None = None    # eq. (61) [N m]
    note: str = ""
    point_sigma: float = float("nan")        # [m]
    force_covariance: np.ndarray = field(default_factory=_NAN33.copy)   # [N^2], T
    force_period_means: int = 0
    force_period_means_kept: bool = False

    @property
    def period_means_for_latch(self) -> int | None:
        """force_period_means as the escape latch takes it (ModeSwitcher.latch_due):
        None, so no wait for a period mean, when the estimate is not valid or its
        isolator keeps none (then the count is 0 for ever)."""
        return self.force_period_means if self.valid and self.force_period_means_kept else None
