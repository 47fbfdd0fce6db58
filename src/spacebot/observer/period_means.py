"""The mean external force over each whole thruster PWM period, from a residual stream
(beyond the paper): the isolator's f_ext_t rows (isolation.py) and the observer's force
detection (residuals.py) both use it."""
from __future__ import annotations

import numpy as np

from ..timing import TimeParams


class PeriodMeans:
    """The mean external force over each whole thruster PWM period, from f_ext_t (beyond
    the paper).

    The translational residual (eq. 20a) is fed the thrusters' commanded force, and their
    real force follows it only as PWM pulses delayed by the valves (8 ms) and smoothed by
    their lag: per sample f_ext_t is 1.3-3.6 N off the true force during the isolation
    sweep's contacts. Over a whole PWM period the allocator gives the commanded impulse
    (its lag compensation), so the period's mean of the residual's innovation cancels the
    deviation (0.01-0.2 N off with sensor noise off). What remains is the velocity
    estimate's error: small while the filter dead-reckons on the accelerometer (0.15-0.8
    N RMS per axis with noise, mostly a bias: the accelerometer's, not yet estimated),
    but a camera update (3 Hz) steps v_b by ~1 mm/s, 1-5 N over a period for a 150 kg
    base, so a period holding a camera tick (TimeParams.is_slow_sample) is dropped. The
    innovation is recovered exactly from the residual stream, as the observer's filter is
    exact (eq. 21): ``x_k = (r_k - a r_{k-1}) / (1 - a)``, ``a = exp(-K dt)``; a period
    whose ticks are not all consecutive (dropped or repeated samples) is dropped too.
    Any stack of residual components can be fed, each with its gain K (the isolator also
    takes m_ext_c and tau* along, for the residual's rise: Isolator._add_with_period_mean).

    Tick k's innovation is the mean over (t_{k-1}, t_k]; period j (started at tick j N
    by the allocator, N = ``pwm_ticks``) holds ticks j N + 1 .. j N + N."""

    def __init__(self, gain, time: TimeParams, pwm_ticks: int):
        self.time, self.n = time, int(pwm_ticks)
        self.a = np.exp(-np.asarray(gain, float) * time.tick)   # per component
        self.prev: tuple[int, np.ndarray] | None = None     # (tick, r) of the last sample
        self.period = None             # PWM period being summed
        self.sum = np.zeros(self.a.shape)
        self.count = 0
        self.clean = False

    def add(self, t_ns: int, r: np.ndarray) -> np.ndarray | None:
        """Feed one residual sample (f_ext_t, T frame [N], or any stack of residual
        components filtered by ``gain``); returns the period's mean innovation (the mean
        external force [N], T) when this sample completes a clean period, else None."""
        tick_ns = self.time.tick_ns
        k, rem = divmod(int(t_ns), tick_ns)
        prev, self.prev = self.prev, (k, np.asarray(r, float))
        if rem or prev is None or k != prev[0] + 1:
            self.period = None            # not the next tick: the period in progress is lost
            return None
        x = (self.prev[1] - self.a * prev[1]) / (1.0 - self.a)
        j = (k - 1) // self.n
        if j != self.period:
            self.period, self.count, self.clean = j, 0, True
            self.sum = np.zeros(self.a.shape)
        self.sum += x
        self.count += 1
        if self.time.is_slow_sample(k):
            self.clean = False
        if k % self.n == 0 and self.clean and self.count == self.n:
            return self.sum / self.n
        return None
