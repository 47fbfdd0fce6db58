"""Thruster bank: PWM valve timing and first-order force lag, integrated exactly.

Model (paper section VI.A, Table 2). A PWM period starts at t0 with on-time t_on per
thruster. On-times below ``min_on_time`` open nothing (dead zone); above the period
they are clipped to it. The valve opens at ``t0 + valve_delay`` and closes at
``t0 + t_on + valve_delay``. The force obeys ``df/dt = (f_max u - f) / tau`` with
``tau = tau_rise`` while the valve is open (u = 1) and ``tau_fall`` while it is closed,
whose solution on a segment of constant u is exact:
``f(s) = F + (f0 - F) exp(-s / tau)`` with integral ``F s + (f0 - F) tau (1 - exp(-s/tau))``.
The plant applies, over each integration step, the exact mean force of that step, so
the impulse delivered is exact whatever the step.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import Config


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
        """Analytic impulse of one isolated pulse of on_time [N s] (rise, then full decay)."""
        t = float(self.effective_on_time(np.array([on_time]))[0])
        if t == 0.0:
            return 0.0
        e = math.exp(-t / self.tau_rise)
        f_end = self.f_max * (1.0 - e)
        return self.f_max * t - self.f_max * self.tau_rise * (1.0 - e) + f_end * self.tau_fall


    def on_time_for_impulse(self, impulse: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`pulse_impulse` (vectorised Newton on a monotonic function):
        the on-time whose pulse, with the valve's rise and fall lag, delivers ``impulse``
        [N s]. Impulses beyond one full period are clipped to the period."""
        J = np.asarray(impulse, float)
        t = J / self.f_max
        for _ in range(8):
            e = np.exp(-np.maximum(t, 0.0) / self.tau_rise)
            g = self.f_max * (t - self.tau_rise * (1 - e) + (1 - e) * self.tau_fall) - J
            dg = self.f_max * (1 - e + e * self.tau_fall / self.tau_rise)
            t = t - g / np.maximum(dg, 1e-12)
        return np.clip(t, 0.0, self.pwm_period)


class ThrusterBank:
    """Mutable thruster state: force per thruster [N] and the scheduled valve windows."""

    _EPS_F = 1e-14   # below this force [N] and with no window pending a thruster is idle

    def __init__(self, params: ThrusterParams):
        self.p = params
        self.force = np.zeros(params.count)
        # per thruster: list of (open_time, close_time) [s], sorted
        self.windows: list[list[tuple[float, float]]] = [[] for _ in range(params.count)]
        self._active = False

    def command(self, t0: float, on_time: np.ndarray) -> None:
        """Start a PWM period at t0 [s] with the given on-times [s]."""
        on = self.p.effective_on_time(on_time)
        if on.shape != (self.p.count,):
            raise ValueError(f"thruster_on_time: expected {self.p.count} values, got {on.size}")
        for i, t_on in enumerate(on):
            if t_on > 0.0:
                w = self.windows[i]
                start, end = t0 + self.p.valve_delay, t0 + self.p.valve_delay + t_on
                if w and w[-1][1] >= start:       # contiguous with the previous window
                    w[-1] = (w[-1][0], end)
                else:
                    w.append((start, end))
        self._update_active()

    def advance(self, t: float, h: float) -> np.ndarray:
        """Advance the lag over [t, t+h]; return the exact mean force per thruster [N]."""
        p = self.p
        force = self.force.tolist()       # (Python floats: the same arithmetic, less overhead)
        mean = [0.0] * p.count
        t_end = t + h
        eps = self._EPS_F
        for i in range(p.count):
            w = self.windows[i]
            if not w and force[i] < eps:
                force[i] = 0.0
                continue
            f, s, acc = force[i], t, 0.0
            while s < t_end:
                while w and w[0][1] <= s:         # drop finished windows
                    w.pop(0)
                if w and w[0][0] <= s:             # valve open until the window closes
                    u, seg_end = 1.0, min(w[0][1], t_end)
                else:                              # closed until the next window opens
                    u, seg_end = 0.0, min(w[0][0], t_end) if w else t_end
                dt = seg_end - s
                tau = p.tau_rise if u else p.tau_fall
                F = p.f_max * u
                e = math.exp(-dt / tau)
                acc += F * dt + (f - F) * tau * (1.0 - e)
                f = F + (f - F) * e
                s = seg_end
            force[i] = f
            mean[i] = acc / h
        self.force = np.array(force)
        self._update_active()
        return np.array(mean)

    @property
    def active(self) -> bool:
        """False when every valve is closed with nothing scheduled and no force left."""
        return self._active

    def _update_active(self) -> None:
        self._active = any(self.windows) or bool(np.any(self.force >= self._EPS_F))
