"""Thruster bank: PWM valve timing and first-order force lag, integrated exactly.

Model (paper section VI.A, Table 2). A PWM period starts at t0 with on-time t_on per
thruster. On-times below ``min_on_time`` open nothing (dead zone); above the period
they are clipped to it. The valve opens at ``t0 + valve_delay`` and closes at
``t0 + t_on + valve_delay``. The force obeys ``df/dt = (f_max u - f) / tau`` with
``tau = tau_rise`` while the valve is open (u = 1) and ``tau_fall`` while it is closed,
whose solution on a segment of constant u is exact:
``f(s) = F + (f0 - F) exp(-s / tau)`` with integral ``F s + (f0 - F) tau (1 - exp(-s/tau))``.
The plant applies, over each integration step, the exact mean force of that step, so
the impulse delivered is exact whatever the step. The lag runs compiled
(thruster_kernel.py), a tick's run of steps per call.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Config
from .thruster_kernel import (bank_active, lag_advance, on_times_for_impulses, pulse_impulses,
                              schedule_pulses, thruster_fext, warm_up)


@dataclass(frozen=True)
class ThrusterParams:
    """Frozen thruster parameters (config/actuators.yaml ``actuators.thrusters``).

    position_b : (N, 3) thruster locations in B [m]; direction_b : (N, 3) unit force
    directions in B. Times in s, force in N.
    """

    names: tuple[str, ...]
    position_b: np.ndarray
    direction_b: np.ndarray
    f_max: float
    pwm_period: float
    valve_delay: float
    min_on_time: float
    tau_rise: float
    tau_fall: float

    @property
    def count(self) -> int:
        return len(self.names)

    @classmethod
    def from_config(cls, cfg: Config) -> "ThrusterParams":
        s = cfg.section("actuators").section("thrusters")
        units = s.section("units")
        names = tuple(sorted(units.keys()))
        if not names:
            raise units.error("", "no thrusters defined")
        pos, dirs = [], []
        for n in names:
            u = units.section(n)
            u.check_keys(["position_b", "direction_b"])
            pos.append(u.vector("position_b", 3))
            d = u.vector("direction_b", 3)
            if abs(np.linalg.norm(d) - 1.0) > 1e-9:
                raise u.error("direction_b", f"must be a unit vector, got norm {np.linalg.norm(d)}")
            dirs.append(d)
        period = s.float("pwm_period", positive=True)
        delay = s.float("valve_delay", nonneg=True)
        if delay >= period:
            raise s.error("valve_delay", "must be shorter than pwm_period")
        return cls(names=names, position_b=np.array(pos), direction_b=np.array(dirs),
                   f_max=s.float("f_max", positive=True), pwm_period=period, valve_delay=delay,
                   min_on_time=s.float("min_on_time", nonneg=True),
                   tau_rise=s.float("tau_rise", positive=True),
                   tau_fall=s.float("tau_fall", positive=True))

    def wrench_matrix(self) -> np.ndarray:
        """(6, N): base force and torque about B (both in B) per unit thruster force."""
        return np.vstack([self.direction_b.T, np.cross(self.position_b, self.direction_b).T])

    def effective_on_time(self, on_time: np.ndarray) -> np.ndarray:
        """On-times after the dead zone and the period clip [s]."""
        t = np.clip(np.asarray(on_time, float), 0.0, self.pwm_period)
        return np.where(t < self.min_on_time, 0.0, t)

    def pulse_impulse(self, on_time: float) -> float:
        """Analytic impulse of one isolated pulse of on_time [N s] (rise, then full decay;
        after the dead zone and the period clip): :meth:`pulse_impulses` of one."""
        return float(self.pulse_impulses(np.array([on_time]))[0])

    def on_time_for_impulse(self, impulse: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`pulse_impulse` (Newton on a monotonic function, 8 steps per
        thruster, compiled: thruster_kernel.py): the on-time whose pulse, with the valve's
        rise and fall lag, delivers ``impulse`` [N s]. Impulses beyond one full period are
        clipped to the period."""
        J = np.array(impulse, dtype=float).ravel()      # (a copy: a read-only array is another type for numba)
        out = np.empty_like(J)
        on_times_for_impulses(J, self.f_max, self.tau_rise, self.tau_fall, self.pwm_period, out)
        return out.reshape(np.shape(impulse))

    def pulse_impulses(self, on_time: np.ndarray) -> np.ndarray:
        """The analytic impulse of an isolated pulse [N s] for each on-time [s]: the dead
        zone and the period clip, then f_max t - f_max tau_rise (1 - e) + f_max (1 - e)
        tau_fall with e = exp(-t / tau_rise); 0 for an on-time <= 0 (compiled:
        thruster_kernel.py)."""
        on = np.array(on_time, dtype=float).ravel()
        out = np.empty_like(on)
        pulse_impulses(on, self.f_max, self.tau_rise, self.tau_fall, self.pwm_period, self.min_on_time, out)
        return out.reshape(np.shape(on_time))


class ThrusterBank:
    """Mutable thruster state: force per thruster [N] and the scheduled valve windows.

    The lag runs compiled (thruster_kernel.py), a run of plant steps per call; the
    windows are kept in arrays for it: thruster i's pending (open, close) pairs [s] are
    ``_win[i, _first[i]:_end[i]]``."""

    _EPS_F = 1e-14   # below this force [N] and with no window pending a thruster is idle
    _CAP = 8         # windows kept per thruster (a PWM period adds one; two are pending at most)

    def __init__(self, params: ThrusterParams):
        self.p = params
        n = params.count
        self.force = np.zeros(n)
        self._win = np.zeros((n, self._CAP, 2))
        self._first = np.zeros(n, np.int64)
        self._end = np.zeros(n, np.int64)
        self._active = False
        self._mean = np.zeros((1, n))     # advance_wrenches' mean forces per step [N]
        warm_up()           # compile or load the kernels now, not at the first pulse

    @property
    def windows(self) -> list[list[tuple[float, float]]]:
        """Per thruster, its pending valve windows (open, close) [s], sorted (a copy)."""
        return [[(float(a), float(b)) for a, b in self._win[i, self._first[i]:self._end[i]]]
                for i in range(self.p.count)]

    def command(self, t0: float, on_time: np.ndarray) -> None:
        """Start a PWM period at t0 [s] with the given on-times [s] (after the dead zone
        and the period clip, :meth:`ThrusterParams.effective_on_time`): each firing
        thruster's valve window opens valve_delay later (compiled: thruster_kernel)."""
        p = self.p
        # (a copy: the kernel's float64 type, whatever the caller's array; e.g. read-only)
        on = np.array(on_time, dtype=float)
        if on.shape != (p.count,):
            raise ValueError(f"thruster_on_time: expected {p.count} values, got {on.size}")
        full = schedule_pulses(on, float(t0), float(p.valve_delay), float(p.pwm_period), float(p.min_on_time),
                               self._win, self._first, self._end)
        if full >= 0:
            raise RuntimeError(f"thruster {p.names[full]}: {self._CAP} valve windows pending "
                               "(the plant is not advancing)")
        self._update_active()

    def advance(self, t_ns: int, h: float, n: int = 1, step_ns: int = 0) -> tuple[np.ndarray, int]:
        """Advance the lag over ``n`` steps of ``h`` [s], the j-th from ``t_ns + j step_ns``
        [ns]. Returns each step's exact mean force per thruster (n, N) [N] and the number
        of steps taken while the bank was active: the rest are at rest (zero rows), as
        :attr:`active` then is."""
        p = self.p
        mean = np.empty((n, p.count))
        taken = lag_advance(self.force, self._win, self._first, self._end, int(t_ns), int(step_ns), float(h),
                            int(n), p.f_max, p.tau_rise, p.tau_fall, self._EPS_F, mean)
        self._update_active()
        return mean, taken

    def advance_wrenches(self, t_ns: int, h: float, n: int, step_ns: int, dir_T: np.ndarray,
                         mom_T: np.ndarray, base_joint: int, fext: np.ndarray) -> None:
        """:meth:`advance` over ``n`` steps and each step's mean thrust as a wrench on
        the base joint, in one compiled call (thruster_kernel.thruster_fext): ``fext``
        (>= n, njoints, 6) gets, in its first n blocks, zeros but
        ``fext[j, base_joint] = [dir_T f_j, mom_T f_j]`` (force and torque about B, in B;
        dir_T, mom_T (3, N) per unit thruster force) for the steps taken while the bank
        was active (:meth:`advance`'s ``taken``)."""
        if not (fext.ndim == 3 and fext.shape[0] >= n and fext.shape[2] == 6 and 0 <= base_joint < fext.shape[1]):
            raise ValueError(f"ThrusterBank.advance_wrenches: fext of shape {fext.shape} for {n} steps "
                             f"and base joint {base_joint}")
        if self._mean.shape[0] < n:
            self._mean = np.zeros((n, self.p.count))
        p = self.p
        self._active = thruster_fext(self.force, self._win, self._first, self._end, int(t_ns), int(step_ns),
                                     float(h), int(n), p.f_max, p.tau_rise, p.tau_fall, self._EPS_F,
                                     self._mean, dir_T, mom_T, int(base_joint), fext)

    @property
    def active(self) -> bool:
        """False when every valve is closed with nothing scheduled and no force left."""
        return self._active

    def _update_active(self) -> None:
        self._active = bank_active(self.force, self._first, self._end, self._EPS_F)
