"""The plant's integration step in numpy, as it was before the compiled step
(src/spacebot/plant/native/plant_step.cpp), and the thruster lag in Python, as it was
before the compiled lag (plant/thruster_kernel.py), and the pulse on-time and impulse
functions in numpy: the oracles they must match bit for bit (test_plant_physics.py).
Only ``step_tick`` and the thruster bank differ from ``Plant``'s."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from spacebot.model.robot import cross
from spacebot.plant.plant import ActuatorCommand, Plant
from spacebot.plant.thrusters import ThrusterParams


class ReferenceThrusterBank:
    """The thruster bank with the lag in Python, one plant step per ``advance_py`` call,
    the windows in lists (thrusters.py's model)."""

    _EPS_F = 1e-14

    def __init__(self, params: ThrusterParams):
        self.p = params
        self.force = np.zeros(params.count)
        self.windows: list[list[tuple[float, float]]] = [[] for _ in range(params.count)]
        self._active = False

    def command(self, t0: float, on_time: np.ndarray) -> None:
        on = self.p.effective_on_time(on_time)
        for i, t_on in enumerate(on):
            if t_on > 0.0:
                w = self.windows[i]
                start, end = t0 + self.p.valve_delay, t0 + self.p.valve_delay + t_on
                if w and w[-1][1] >= start:       # contiguous with the previous window
                    w[-1] = (w[-1][0], end)
                else:
                    w.append((start, end))
        self._update_active()

    def advance_py(self, t: float, h: float) -> np.ndarray:
        """Advance the lag over [t, t+h]; return the exact mean force per thruster [N]."""
        p = self.p
        force = self.force.tolist()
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
        return self._active

    def _update_active(self) -> None:
        self._active = any(self.windows) or bool(np.any(self.force >= self._EPS_F))


class ReferencePlant(Plant):
    """``Plant`` with the numpy RK4 loop of every plant step (one per substep) and the
    Python thruster lag."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.thrusters = ReferenceThrusterBank(self.thrusters.p)

    def _deriv(self, x, tau, fext):
        nq = self._nq
        dx = np.empty(x.size)
        if fext is None:
            dx[nq:] = pin.aba(self.model, self.data, x[:nq], x[nq:], tau)
        else:
            dx[nq:] = pin.aba(self.model, self.data, x[:nq], x[nq:], tau, fext)
        qx, qy, qz, qw = x[3:7].tolist()
        vx, vy, vz, wx, wy, wz = x[nq:nq + 6].tolist()
        tx, ty, tz = 2.0 * (qy * vz - qz * vy), 2.0 * (qz * vx - qx * vz), 2.0 * (qx * vy - qy * vx)
        dx[0:7] = (vx + qw * tx + (qy * tz - qz * ty),
                   vy + qw * ty + (qz * tx - qx * tz),
                   vz + qw * tz + (qx * ty - qy * tx),
                   0.5 * (qw * wx + qy * wz - qz * wy),
                   0.5 * (qw * wy + qz * wx - qx * wz),
                   0.5 * (qw * wz + qx * wy - qy * wx),
                   -0.5 * (qx * wx + qy * wy + qz * wz))
        dx[7:nq] = x[nq + 6:]
        return dx

    def _rk4(self, tau, fext):
        h = self.h
        x0 = self._x
        k1 = self._deriv(x0, tau, fext)
        k2 = self._deriv(x0 + (0.5 * h) * k1, tau, fext)
        k3 = self._deriv(x0 + (0.5 * h) * k2, tau, fext)
        k4 = self._deriv(x0 + h * k3, tau, fext)
        x = x0 + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
        if self.track_work:
            self._work += float(tau[6:] @ (x[7:self._nq] - x0[7:self._nq]))
        self._x = x

    def _vscmg_torques(self, rate_cmd, tw, tau):
        tg = self._gimbal_gain * (rate_cmd - self._x[self._nq + self.robot.idx_v_gimbal])
        if self.nonideal:
            lim = self.robot.vscmg.gimbal_torque_limit
            tg = np.minimum(np.maximum(tg, -lim), lim)
        tau[self.robot.idx_v_gimbal] = tg
        tau[self.robot.idx_v_wheel] = tw

    def step_tick(self, cmd: ActuatorCommand) -> None:
        r = self.robot
        if cmd.thruster_on_time is not None:
            self.thrusters.command(self.t, cmd.thruster_on_time)
        tau = np.zeros(self.model.nv)
        tau[r.idx_v_arm] = np.clip(cmd.joint_torque, -self.p.joint_torque_limit, self.p.joint_torque_limit)
        self._last_contacts = []
        if self.k:
            vs = self.robot.vscmg
            rate_cmd = np.asarray(cmd.gimbal_rate, float)
            tw = self._i_ws * np.asarray(cmd.wheel_accel, float)
            if self.nonideal:
                rate_cmd = np.clip(rate_cmd, -vs.gimbal_rate_limit, vs.gimbal_rate_limit)
                tw = np.clip(tw, -vs.wheel_torque_limit, vs.wheel_torque_limit)
        self.tau = tau
        acc = np.zeros(6)
        has_contacts = self.contacts.has_any
        check_obstacles = True
        for i_sub in range(self.substeps):
            if self.k:
                self._vscmg_torques(rate_cmd, tw, tau)
            fext = None
            thrusting = self.thrusters.active
            t = self.t_ns * 1e-9
            contacts_now = has_contacts and (check_obstacles or self.contacts.applied_active(t))
            if not contacts_now:
                self._last_contacts = []
            if thrusting or contacts_now:
                forces = np.zeros((self.model.njoints, 6))
                if thrusting:
                    f = self.thrusters.advance_py(t, self.h)
                    forces[r.base_joint] = np.r_[self._thr_dir_T @ f, self._thr_mom_T @ f]
                if contacts_now:
                    pin.forwardKinematics(self.model, self.data, self.q, self.v)
                    self._last_contacts = self.contacts.evaluate(t, self.q, self.v, self.data, forces, self.h,
                                                                 obstacles=check_obstacles)
                    if i_sub == 0 and self.contacts.obstacles:
                        reach = 2.0 * self.contacts.point_speed_bound(self.v) * self.h * self.substeps + self.skip_margin
                        forced = self.contacts.applied_active_in_steps(     # (Plant: no skip under an applied force)
                            self.t_ns, self.p.time.plant_step_ns, self.substeps)
                        check_obstacles = self.contacts.min_distance <= reach or not self.skip_far_obstacles or forced
                fext = pin.StdVec_Force()
                fext.extend([pin.Force(row[:3], row[3:]) for row in forces])
            v0 = self._x[self._nq:self._nq + 6].copy()
            self._rk4(tau, fext)
            v1 = self._x[self._nq:self._nq + 6]
            acc[0:3] += (v1[0:3] - v0[0:3]) + self.h * cross(0.5 * (v0[3:6] + v1[3:6]),
                                                                 0.5 * (v0[0:3] + v1[0:3]))
            acc[3:6] += v1[3:6] - v0[3:6]
            self.t_ns += self.p.time.plant_step_ns
        self._tick_accel = acc / (self.substeps * self.h)
        self._x[3:7] *= 1.0 / np.sqrt(self._x[3:7] @ self._x[3:7])


# exp element by element with the C library's (math.exp), as the compiled kernels call
# it: numpy's float64 exp runs its own SIMD code on a CPU with AVX-512 (numpy's X86_V4
# dispatch), which can round differently in the last bit; on such a machine (session 37)
# the numpy form differed from the kernel's on-times in the last bit for some impulses,
# on the AVX2 machines before it they agreed bit for bit. Every other operation is
# numpy's, as before.
_libm_exp = np.frompyfunc(math.exp, 1, 1)


def _exp(x):
    return np.asarray(_libm_exp(x), float)


def reference_on_time_for_impulse(tp, impulse):
    """ThrusterParams.on_time_for_impulse as numpy computed it before it was compiled
    (session 27): vectorised Newton, 8 steps (its exp the C library's: _exp)."""
    J = np.asarray(impulse, float)
    t = J / tp.f_max
    for _ in range(8):
        e = _exp(-np.maximum(t, 0.0) / tp.tau_rise)
        g = tp.f_max * (t - tp.tau_rise * (1 - e) + (1 - e) * tp.tau_fall) - J
        dg = tp.f_max * (1 - e + e * tp.tau_fall / tp.tau_rise)
        t = t - g / np.maximum(dg, 1e-12)
    return np.clip(t, 0.0, tp.pwm_period)


def reference_pulse_impulse(tp, on_time):
    """ThrusterParams.pulse_impulse as it was before it was compiled (session 27): the
    analytic impulse of one isolated pulse, in Python floats."""
    t = float(tp.effective_on_time(np.array([on_time]))[0])
    if t == 0.0:
        return 0.0
    e = math.exp(-t / tp.tau_rise)
    f_end = tp.f_max * (1.0 - e)
    return tp.f_max * t - tp.f_max * tp.tau_rise * (1.0 - e) + f_end * tp.tau_fall


def reference_pulse_impulses(tp, on):
    """The allocator's per-thruster impulses as it computed them before (session 27):
    :func:`reference_pulse_impulse`, a scalar at a time, 0 for an on-time <= 0."""
    return np.array([reference_pulse_impulse(tp, x) if x > 0 else 0.0 for x in on])
