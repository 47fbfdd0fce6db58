"""Compiled thruster lag and wrench over a run of plant steps (numba, cached on disk).

``ThrusterBank.advance`` and ``Plant.step_tick``'s thruster wrench per 1 ms plant step
were ~15-20 us of Python each, paid at every step while a thruster fires or its force
decays: in the collision-handling run 9000 steps, more than the compiled plant step's
own time. Here a tick's run of steps is one call. The arithmetic is the Python loop's
(thrusters.py's module docstring gives the model), with the same operations in the same
order: the C library's exp, numba's matrix-vector products the OpenBLAS routine numpy
calls; ``test/test_plant_physics.py`` compares it with that loop (kept in
test/plant_reference.py) bit for bit, and the plant with the compiled step against
the numpy plant.

Valve windows: thruster i's sorted (open, close) pairs [s] are rows first[i] .. end[i]
- 1 of ``win[i]``; a window is over once a segment starts at or after its close.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..model.jit_util import maximum, minimum


@njit(cache=True)
def effective_on_time(x, pwm_period, min_on_time):
    """One on-time [s] after the period clip and the dead zone
    (ThrusterParams.effective_on_time's np.clip and np.where, NaN kept)."""
    t = minimum(maximum(x, 0.0), pwm_period)
    return 0.0 if t < min_on_time else t


@njit(cache=True)
def pwm_pulses(u, carry, f_max, tau_rise, tau_fall, pwm_period, min_on_time, on, delivered, carry_out):
    """ThrusterAllocator.allocate's pulses for one PWM period, into on, delivered and
    carry_out (each (N,)): impulse = u T + carry, the on-time that delivers it
    (:func:`on_times_for_impulses`), fired when at least min_on_time (else 0), the
    impulse each fired pulse delivers (:func:`pulse_impulses`; 0 unfired), and the carry
    min(impulse - delivered, f_max T) -- the numpy form's operations in its order (an
    unfired thruster's on-time is 0, whose pulse_impulses value is 0: np.where's)."""
    n = u.shape[0]
    impulse = np.empty(n)
    for i in range(n):
        impulse[i] = u[i] * pwm_period + carry[i]
    t_on = np.empty(n)
    on_times_for_impulses(impulse, f_max, tau_rise, tau_fall, pwm_period, t_on)
    for i in range(n):
        on[i] = t_on[i] if t_on[i] >= min_on_time else 0.0
    pulse_impulses(on, f_max, tau_rise, tau_fall, pwm_period, min_on_time, delivered)
    cap = f_max * pwm_period
    for i in range(n):
        carry_out[i] = minimum(impulse[i] - delivered[i], cap)


@njit(cache=True)
def schedule_pulses(on_time, t0, valve_delay, pwm_period, min_on_time, win, first, end):
    """ThrusterBank.command's valve windows for a PWM period starting at t0 [s], in place
    on win, first, end: each on-time after the period clip and the dead zone
    (ThrusterParams.effective_on_time's np.clip and np.where), then, when it fires, the
    window (t0 + valve_delay, t0 + valve_delay + t_on) joined to the last pending one
    it touches, else appended, the pending ones moved to the front when the row is full.
    Returns -1, or the index of a thruster whose row is full of pending windows (the
    caller raises; the thrusters before it are scheduled). The Python loop's
    operations in its order (test_plant_physics compares the windows)."""
    cap = win.shape[1]
    for i in range(on_time.shape[0]):
        t_on = effective_on_time(on_time[i], pwm_period, min_on_time)
        if t_on > 0.0:
            start, stop = t0 + valve_delay, t0 + valve_delay + t_on
            a, b = first[i], end[i]
            if b > a and win[i, b - 1, 1] >= start:      # contiguous with the previous window
                win[i, b - 1, 1] = stop
                continue
            if b == cap:                                 # full: move the pending ones to the front
                for j in range(b - a):
                    win[i, j, 0], win[i, j, 1] = win[i, a + j, 0], win[i, a + j, 1]
                a, b = 0, b - a
                first[i], end[i] = a, b
                if b == cap:
                    return i
            win[i, b, 0], win[i, b, 1] = start, stop
            end[i] = b + 1
    return -1


@njit(cache=True)
def bank_active(force, first, end, eps):
    """Whether a thruster has a window left or a force >= eps (ThrusterBank.active)."""
    for i in range(force.shape[0]):
        if first[i] < end[i] or force[i] >= eps:
            return True
    return False


@njit(cache=True)
def lag_advance(force, win, first, end, t0_ns, step_ns, h, n, f_max, tau_rise, tau_fall, eps, mean):
    """Advance the lag over n steps of h [s], the j-th from (t0_ns + j step_ns) 1e-9 [s].

    force (N,) [N], first (N,) advanced in place; mean (n, N) gets each step's exact
    mean force [N] (0 for a thruster at rest: no window left and a force below eps, which
    is then set to 0). A step is taken while the bank is active at its start (a window
    left, or a force >= eps); once at rest it stays so (only a command opens a window),
    and the rows of the steps not taken are zero. Returns the number of steps taken."""
    N = force.shape[0]
    taken = 0
    for j in range(n):
        if not bank_active(force, first, end, eps):
            break
        taken += 1
        t = (t0_ns + j * step_ns) * 1e-9
        t_end = t + h
        for i in range(N):
            w, w_end = first[i], end[i]
            if w >= w_end and force[i] < eps:
                force[i] = 0.0
                mean[j, i] = 0.0
                continue
            f, s, acc = force[i], t, 0.0
            while s < t_end:
                while w < w_end and win[i, w, 1] <= s:       # drop finished windows
                    w += 1
                if w < w_end and win[i, w, 0] <= s:           # open until the window closes
                    u, seg_end = 1.0, min(win[i, w, 1], t_end)
                else:                                         # closed until the next opens
                    u, seg_end = 0.0, min(win[i, w, 0], t_end) if w < w_end else t_end
                dt = seg_end - s
                tau = tau_rise if u != 0.0 else tau_fall
                F = f_max * u
                e = math.exp(-dt / tau)
                acc += F * dt + (f - F) * tau * (1.0 - e)
                f = F + (f - F) * e
                s = seg_end
            force[i] = f
            mean[j, i] = acc / h
            first[i] = w
    for j in range(taken, n):
        for i in range(N):
            mean[j, i] = 0.0
    return taken


@njit(cache=True)
def base_wrenches(mean, taken, dir_T, mom_T, base_joint, fext):
    """fext[j, base_joint] = [dir_T mean[j], mom_T mean[j]] (force and torque about B,
    in B) for the first ``taken`` steps; dir_T, mom_T (3, N) per unit thruster force."""
    for j in range(taken):
        f = mean[j]
        fext[j, base_joint, 0:3] = dir_T @ f
        fext[j, base_joint, 3:6] = mom_T @ f


@njit(cache=True)
def thruster_fext(force, win, first, end, t0_ns, step_ns, h, n, f_max, tau_rise, tau_fall, eps, mean,
                  dir_T, mom_T, base_joint, fext):
    """The plant's thruster wrench over a run of n steps in one call: fext[:n] zeroed,
    :func:`lag_advance` into mean[:n] (mean: (>= n, N), its later rows untouched),
    :func:`base_wrenches` of its steps into fext; returns :func:`bank_active` after them
    (ThrusterBank.advance_wrenches; the three kernels' own arithmetic, in their order)."""
    for j in range(n):
        for b in range(fext.shape[1]):
            for c in range(6):
                fext[j, b, c] = 0.0
    taken = lag_advance(force, win, first, end, t0_ns, step_ns, h, n, f_max, tau_rise, tau_fall, eps, mean)
    base_wrenches(mean, taken, dir_T, mom_T, base_joint, fext)
    return bank_active(force, first, end, eps)


@njit(cache=True)
def on_times_for_impulses(J, f_max, tau_rise, tau_fall, pwm_period, out):
    """ThrusterParams.on_time_for_impulse into out: per thruster, 8 Newton steps on the
    pulse-impulse function from t = J / f_max, then clipped to [0, pwm_period] -- the
    numpy form's operations in its order, element by element (the C library's exp)."""
    for i in range(J.shape[0]):
        j = J[i]
        t = j / f_max
        for _ in range(8):
            e = math.exp(-maximum(t, 0.0) / tau_rise)
            g = f_max * (t - tau_rise * (1 - e) + (1 - e) * tau_fall) - j
            dg = f_max * (1 - e + e * tau_fall / tau_rise)
            t = t - g / maximum(dg, 1e-12)
        out[i] = minimum(maximum(t, 0.0), pwm_period)


@njit(cache=True)
def pulse_impulses(on, f_max, tau_rise, tau_fall, pwm_period, min_on_time, out):
    """ThrusterParams.pulse_impulse of each on-time [s] into out [N s] (0 for an on-time
    <= 0): the dead zone and the period clip, then the isolated pulse's analytic impulse."""
    for i in range(on.shape[0]):
        x = on[i]
        t = effective_on_time(x, pwm_period, min_on_time)
        if not x > 0.0 or t == 0.0:
            out[i] = 0.0
            continue
        e = math.exp(-t / tau_rise)
        f_end = f_max * (1.0 - e)
        out[i] = f_max * t - f_max * tau_rise * (1.0 - e) + f_end * tau_fall


def warm_up() -> None:
    """Compile (or load from the on-disk cache) both kernels on a two-thruster bank, with
    the argument types the plant passes."""
    force, win = np.zeros(2), np.zeros((2, 2, 2))
    first, end = np.zeros(2, np.int64), np.zeros(2, np.int64)
    mean = np.zeros((2, 2))
    taken = lag_advance(force, win, first, end, 0, 1_000_000, 1e-3, 2, 1.0, 1e-3, 1e-3, 1e-14, mean)
    d = np.zeros((2, 3)).T          # (3, N) transposed views, as the plant's (F order only)
    base_wrenches(mean, taken, d, d, 0, np.zeros((2, 1, 6)))
    thruster_fext(force, win, first, end, 0, 1_000_000, 1e-3, 2, 1.0, 1e-3, 1e-3, 1e-14, mean, d, d, 0,
                  np.zeros((2, 1, 6)))
    on_times_for_impulses(np.zeros(2), 1.0, 1e-3, 1e-3, 0.1, np.zeros(2))
    schedule_pulses(np.zeros(2), 0.0, 8e-3, 0.05, 2e-3, win, first, end)
    pwm_pulses(np.zeros(2), np.zeros(2), 1.0, 1e-3, 1e-3, 0.1, 0.0, np.zeros(2), np.zeros(2), np.zeros(2))
    pulse_impulses(np.zeros(2), 1.0, 1e-3, 1e-3, 0.1, 0.0, np.zeros(2))
