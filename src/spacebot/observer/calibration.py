"""Detection-threshold calibration from contact-free residuals (issue 4, beyond the paper).

The paper leaves the thresholds of eq. (22) as "a trade-off". Here they come from
recordings in which nothing touched the robot, by a documented rule:

    threshold_i = max(margin * max_t |r_i(t)|,  n_sigma * sigma_i)

for every detection component r_i of [m_ext_c (3), tau_ext_star (n)], with the maximum and
the standard deviation sigma_i taken over all samples of all calibration recordings after
the observer's start-up transient (``skip_s``). The first term covers the model error and
actuator non-idealities that move with the robot (not Gaussian, so a sigma rule alone
under-covers them); the second keeps a threshold meaningful when a component is quiet.

What the thresholds imply, reported with them:

* false alarms, empirically: leave-one-recording-out -- thresholds from the other
  recordings, alarm onsets counted on the left-out one (needs >= 2 recordings);
* false alarms, extrapolated: if r_i were Gaussian with sigma_i and correlation time 1/K
  (the observer's first-order filter, eq. 21), exceedances occur at about
  2 Q(thr_i / sigma_i) K per second per component (Q: the normal tail), summed over i;
* the smallest detectable force at a link: at steady state a force f at point p of the
  link makes the residual J_tilde_p*^T [f; 0] (eqs. 24-25), so the alarm fires once
  |f| >= 1 / max_i (|(J_tilde_p*^T)_i u| / thr_i) for a direction u. Reported over points
  of the link's collision surface with the inward normal as u (worst, median, best), and
  for a given point and force (e.g. the paper's VI.C.1 contact).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CalibrationRule:
    margin: float = 1.5       # times the largest contact-free |r_i|
    n_sigma: float = 6.0      # floor: times the contact-free std of r_i
    skip_s: float = 0.5       # observer start-up transient left out [s]


def component_names(n_arm: int) -> list[str]:
    return [f"m_ext_c.{a}" for a in "xyz"] + [f"tau_ext_star.{i + 1}" for i in range(n_arm)]


def thresholds_from(residuals: list[np.ndarray], rule: CalibrationRule) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(thresholds, sigma, max_abs) over recordings of (T, 3 + n) residual samples."""
    r = np.concatenate(residuals, axis=0)
    if r.shape[0] < 2:
        raise ValueError("calibration needs at least 2 residual samples after the start-up transient")
    max_abs = np.abs(r).max(axis=0)
    sigma = r.std(axis=0)
    return np.maximum(rule.margin * max_abs, rule.n_sigma * sigma), sigma, max_abs


def alarm_onsets(r: np.ndarray, thresholds: np.ndarray, hold_samples: int) -> int:
    """Alarm activations of eq. (22) with the observer's clear hold (in samples)."""
    exceeded = (np.abs(r) >= thresholds).any(axis=1)
    onsets, active, below = 0, False, 0
    for e in exceeded:
        if e:
            below = 0
            if not active:
                active, onsets = True, onsets + 1
        elif active:
            below += 1
            if below >= hold_samples:
                active = False
    return onsets


def leave_one_out(residuals: list[np.ndarray], rule: CalibrationRule, hold_samples: int) -> list[int]:
    """Alarm onsets on each recording with thresholds from all the others."""
    out = []
    for i in range(len(residuals)):
        thr, _, _ = thresholds_from(residuals[:i] + residuals[i + 1:], rule)
        out.append(alarm_onsets(residuals[i], thr, hold_samples))
    return out


def gaussian_rate_per_hour(thresholds: np.ndarray, sigma: np.ndarray, gain: float) -> float:
    """Extrapolated false-alarm rate [1/h] (module docstring), Gaussian residuals."""
    from scipy.stats import norm
    s = np.maximum(sigma, 1e-300)
    return float(np.sum(2.0 * norm.sf(thresholds / s)) * gain * 3600.0)


def min_detectable_force(A_f: np.ndarray, u: np.ndarray, thresholds: np.ndarray) -> float:
    """Smallest |f| along unit u whose steady residual A_f u |f| reaches a threshold [N].
    A_f: the force columns (3 + n, 3) of J_tilde_p*^T at the point."""
    ratio = np.abs(A_f @ u) / thresholds
    return float(1.0 / ratio.max()) if ratio.max() > 0 else float("inf")


def surface_samples(geo, n: int, rng: np.random.Generator, caps: bool = True) -> list[tuple[np.ndarray, np.ndarray]]:
    """n points of a link's collision surface (uniform in area) with inward normals, link frame.
    ``geo``: observer.isolation.Geometry (cylinder along z or box). ``caps=False`` keeps
    a cylinder's lateral surface only (an arm link's end caps are the joints it shares
    with its neighbours: no outside object can touch them)."""
    out = []
    if geo.kind == "cylinder":
        r, L = geo.radius, geo.length
        a_side, a_cap = 2 * np.pi * r * L, (np.pi * r * r if caps else 0.0)
        for _ in range(n):
            x = rng.uniform(0.0, a_side + 2 * a_cap)
            if x < a_side:
                th, z = rng.uniform(0, 2 * np.pi), rng.uniform(-L / 2, L / 2)
                nrm = np.array([np.cos(th), np.sin(th), 0.0])
                p = np.array([r * nrm[0], r * nrm[1], z])
            else:
                s = 1.0 if x < a_side + a_cap else -1.0
                rad, th = r * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
                p = np.array([rad * np.cos(th), rad * np.sin(th), s * L / 2])
                nrm = np.array([0.0, 0.0, s])
            out.append((geo.center + p, -nrm))
        return out
    h = geo.half
    areas = np.array([h[1] * h[2], h[0] * h[2], h[0] * h[1]]).repeat(2)
    for _ in range(n):
        f = rng.choice(6, p=areas / areas.sum())
        ax, s = f // 2, (1.0 if f % 2 == 0 else -1.0)
        p = rng.uniform(-h, h)
        p[ax] = s * h[ax]
        nrm = np.zeros(3)
        nrm[ax] = s
        out.append((geo.center + p, -nrm))
    return out
