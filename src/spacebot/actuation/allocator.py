"""Allocator core: controller wrench -> ActuatorCommand for the tick.

Base force -> thruster on-times at each PWM period start (allocation.ThrusterAllocator),
base torque -> gimbal-rate and wheel-acceleration commands every tick
(allocation.VscmgSteering), joint torques passed through with saturation at
``actuators.joints.torque_limit``. Also :class:`CommandedThrust`, the ideal (commanded)
thruster force profile that the observer integrates: f_max on each thruster during
[t0, t0 + t_on) of every period, i.e. the valve command, without the valve delay, dead
zone and lag that only the plant knows.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..model.vscmg import VscmgParams
from ..plant.plant import ActuatorCommand
from ..plant.thrusters import ThrusterParams
from ..timing import TimeParams
from .allocation import AllocationParams, ThrusterAllocator, VscmgSteering


class CommandedThrust:
    """Commanded (ideal-valve) thruster force profile; mean base force/torque over intervals."""

    KEPT_PERIODS = 3       # PWM periods kept: the intervals asked about end in the newest

    def __init__(self, tp: ThrusterParams):
        self.tp = tp
        self.A = tp.wrench_matrix()
        # the last KEPT_PERIODS commanded periods, stacked: starts (P, 1) and valve-closing
        # times (P, N_thr) [s]; P = 0 before the first command (the mean is then zero)
        self._t0 = np.zeros((0, 1))
        self._t1 = np.zeros((0, tp.count))

    def command(self, t0: float, on_time) -> None:
        """The PWM period starting at ``t0`` [s] with valve open times ``on_time`` (N,) [s].

        Kept in start order, whatever the order they come in, and a period given again
        (the same start) replaces itself: over DDS an applied command can come twice or
        after a later one (a re-sent tick, one served late under --realtime), and a
        period counted twice or a newer one dropped for an older one is thrust the
        plant did not fire, an external force to the observer."""
        on = np.asarray(on_time, float)
        keep = self._t0[:, 0] != t0
        t0s = np.vstack([self._t0[keep], [[t0]]])
        t1s = np.vstack([self._t1[keep], t0 + on[None, :]])
        if t0s.shape[0] > 1 and t0 < t0s[-2, 0]:          # (came after a later one)
            order = np.argsort(t0s[:, 0], kind="stable")
            t0s, t1s = t0s[order], t1s[order]
        self._t0, self._t1 = t0s[-self.KEPT_PERIODS:], t1s[-self.KEPT_PERIODS:]

    def mean_wrench(self, t_a: float, t_b: float) -> tuple[np.ndarray, np.ndarray]:
        """Mean (force, torque about B) in B over [t_a, t_b] [N, N m]."""
        # open time of each thruster within [t_a, t_b], summed over the kept periods
        u = (np.minimum(self._t1, t_b) - np.maximum(self._t0, t_a)).clip(0.0, None).sum(axis=0)
        w = self.A @ (u * self.tp.f_max / (t_b - t_a))
        return w[0:3], w[3:6]


@dataclass
class AllocatorOutput:
    command: ActuatorCommand
    clipped: bool          # thruster force request beyond capacity (scaled along itself)


class Allocator:
    def __init__(self, cfg: Config, time: TimeParams, n_arm: int):
        self.time = time
        self.tp = ThrusterParams.from_config(cfg)
        self.vp = VscmgParams.from_config(cfg)
        self.ap = AllocationParams.from_config(cfg)
        self.thrusters = ThrusterAllocator(self.tp, self.ap)
        self.steering = VscmgSteering(self.vp, self.ap)
        self.tau_limit = cfg.section("actuators").section("joints").vector("torque_limit", n_arm,
                                                                           positive=True)
        self.n_pwm = time.pwm_ticks(self.tp.pwm_period)
        self.last_f = np.zeros(3)

    def step(self, k: int, f_b, m_b, tau, omega_b, gamma, omega_w) -> AllocatorOutput:
        on = None
        clipped = False
        if k % self.n_pwm == 0:
            a = self.thrusters.allocate(f_b)
            on, clipped = a.on_time, a.clipped
        gdot, wdot = self.steering.command(m_b, omega_b, gamma, omega_w)
        # (np.minimum(np.maximum(...)): np.clip's values, without its ~3 us of wrapping)
        tau = np.minimum(np.maximum(np.asarray(tau, float), -self.tau_limit), self.tau_limit)
        cmd = ActuatorCommand(tau, gdot, wdot, on, np.asarray(f_b, float).copy(),
                              np.asarray(m_b, float).copy())
        return AllocatorOutput(cmd, clipped)
