"""The isolator's output (``/isolator/contact``), in a module of its own so that the
nodes that only read it (mode switcher, controller, conversions) need not import the
isolator and its compiled kernels."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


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
    fix the point."""

    valid: bool
    link: str = ""
    point_link: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    point_world: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    force_world: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    residual_norm: float = float("nan")
    candidates: list = field(default_factory=list)
    f_hat_t: np.ndarray | None = None        # eq. (59) input, T [N]
    tau_hat_ext: np.ndarray | None = None    # eq. (61) [N m]
    note: str = ""
    point_sigma: float = float("nan")        # [m]
