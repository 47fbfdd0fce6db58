"""Momentum residuals of paper eqs. (20a), (72)/(73) and (20c), and detection, eq. (22).

Momenta. With the VSCMG rotors as bodies of the model, the generalized momentum at
nu_bar = [v_bar_b, omega_b, qdot, gamma_dot, omega_w], where v_bar_b is chosen so that
the system CoM is at rest (v_c = 0 in eq. 9), is ``p_bar = M(q) nu_bar``; its angular
part is h_c of eq. (73) (base, arm and rotors, about C, in C) and its arm part is h_j
of eq. (20c). Both depend on omega_b, qdot and the VSCMG sensing only -- never on v_b,
the quantity the paper warns is hard to measure.

Integrands. Rotational, eq. (72): ``dh_c/dt = m_thr,c - [omega_b]^ h_c + m_ext,c`` with
m_thr,c the commanded thruster torque about C (the paper's -[p_bc]^ f_b when the
thrusters make no torque about B). Joints, eq. (20c): ``dh_j/dt = tau* + dT/dq +
tau*_ext`` with ``tau* = tau - Jv_bar^T f_b`` (eq. 11) and ``dT/dq`` the
(1/2)(...) terms of eq. (20c), which equal ``(C(q, nu_bar)^T nu_bar)_arm`` (pinocchio's
Coriolis matrix, Mdot = C + C^T; checked against finite differences of
1/2 w^T M* w in the tests). Translational, eq. (20a): ``h_t = m v_c`` from the velocity
estimate, ``dh_t/dt = R_tb f_b + f_ext,t``.

Discretisation. Over each sample interval the residual obeys r' = K (x - r) with x the
external force; with x held over the interval (its mean, from the momentum change minus
the integrated model terms) the exact solution is
``r_k = a r_{k-1} + (1 - a) (Delta h - int beta) / Delta t``, ``a = exp(-K Delta t)``,
with the real elapsed Delta t (a gap in the stream is integrated as it is, up to
``max_gap``; see :meth:`MomentumObserver.step` for longer ones). The
integrals use the trapezoid for -[omega]^ h and dT/dq, the measured torque of the
interval (zero-order hold), and the exact impulse of the commanded thruster pulse
train (the thrusters' real force is unknown to the observer: its delay, dead zone and
lag show in the residual, as in the paper's Fig. 8).

Detection, eq. (22): the alarm activates at the first sample where any component of
[m_ext_c, tau_ext_star] reaches its threshold, names the triggering components, and
clears only after every component stays below threshold for ``clear_hold_time``.

Force detection (beyond the paper; ``observer.force_threshold``, null: off): a push on
the base reaches m_ext_c only through its moment about the CoM and tau* only through
the arm's share of the CoM motion (-Jv_bar^T f, eq. 11), so a line of action near the
CoM can pass eq. (22) unseen (README, Known issues: a drifting obstacle's 14 N, 4 cm
from the CoM). The linear residual f_ext_t sees it, but it jumps at every camera
correction of v_b (to 12 N and more); its mean over each whole thruster PWM period
with the camera periods left out (period_means.py, as the isolator's rows) stayed
within 1.27 N over `spacebot sweep false-alarms`' 20 x 60 s. The alarm then also
activates at the end of a period whose mean force reaches ``force_threshold`` in norm
(triggering component ``f_ext_t``), and that verdict holds until the next clean
period; it counts as a component for the clearing.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..config import Config
from ..estimation.common import Rejections, check_vector
from ..model.robot import RobotModel
from ..timing import TimeParams
from .momentum_kernel import com_velocity, momentum_terms, residual_update, term_slices, warm_up
from .period_means import PeriodMeans


@dataclass(frozen=True)
class ObserverParams:
    gain_f: float
    gain_m: float
    gain_tau: float
    thresholds: np.ndarray      # (3 + n_arm,) [N m]
    clear_hold_time: float      # [s]
    use_wrist_wrench: bool = False   # subtract a measured wrist wrench (planned EE contact, section VII)
    max_gap: float = float("inf")    # longest input gap integrated on held inputs [s]
    # force detection (module docstring): threshold on the norm of f_ext_t's PWM-period
    # mean [N] (None: off), the time scheme and the control ticks per PWM period
    force_threshold: float | None = None
    time: TimeParams | None = None
    pwm_ticks: int = 10

    def __post_init__(self):
        if self.force_threshold is not None and self.time is None:
            raise ValueError("ObserverParams: force detection (force_threshold) needs the time scheme (time)")

    @classmethod
    def from_config(cls, cfg: Config, n_arm: int) -> "ObserverParams":
        from ..plant.thrusters import ThrusterParams
        s = cfg.section("observer")
        time = TimeParams.from_config(cfg)
        force_threshold = (s.float("force_threshold", positive=True)
                           if s.raw("force_threshold") is not None else None)
        return cls(gain_f=s.float("gain_f", positive=True), gain_m=s.float("gain_m", positive=True),
                   gain_tau=s.float("gain_tau", positive=True),
                   thresholds=s.vector("thresholds", 3 + n_arm, positive=True),
                   clear_hold_time=s.float("clear_hold_time", nonneg=True),
                   use_wrist_wrench=s.bool("use_wrist_wrench", False),
                   max_gap=s.float("max_gap", positive=True),
                   force_threshold=force_threshold, time=time,
                   pwm_ticks=time.pwm_ticks(ThrusterParams.from_config(cfg).pwm_period))


@dataclass
class ObserverInput:
    """One 200 Hz sample of what a real spacecraft has.

    omega_b : bias-corrected gyro [rad/s] (attitude filter); quat_tb : attitude estimate;
    v_b : velocity-filter estimate [m/s] (used by f_ext_t only); q, qdot : encoders;
    tau : joint torque sensors [N m] (the torque over the interval ending now);
    gamma, gamma_dot, omega_w : VSCMG sensing; f_thr_b, m_thr_b : mean commanded thruster
    force [N] and torque about B [N m] over the interval ending now (B frame).
    """

    t_ns: int
    omega_b: np.ndarray
    quat_tb: np.ndarray
    v_b: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    tau: np.ndarray
    gamma: np.ndarray
    gamma_dot: np.ndarray
    omega_w: np.ndarray
    f_thr_b: np.ndarray
    m_thr_b: np.ndarray
    wrench_ee: np.ndarray | None = None   # wrist F/T (f [N], m [N m]) about the EE link origin, EE frame


@dataclass
class ResidualSample:
    t_ns: int
    m_ext_c: np.ndarray          # [N m], C
    tau_ext_star: np.ndarray     # [N m]
    f_ext_t: np.ndarray          # [N], T
    exceeded: np.ndarray         # bool (3 + n)
    alarm_active: bool
    alarm_changed: bool
    detection_time_ns: int | None
    triggering: list[str] = field(default_factory=list)


class MomentumObserver:
    """Residuals (eqs. 20a, 72, 20c) with the exact first-order discretisation, and the
    detection logic of eq. (22)."""

    def __init__(self, p: ObserverParams, robot: RobotModel):
        self.p = p
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.n = robot.n_arm
        self.arm = robot.idx_v_arm
        self.ee_joint = robot.link_joint.get(robot.robot.ee_link)
        self.arm_i = np.ascontiguousarray(self.arm, dtype=np.int64)
        self.slices = term_slices(self.n)
        self._R, self._p_bc, self._v_c = np.zeros((3, 3)), np.zeros(3), np.zeros(3)
        self._nu_bar = np.zeros(robot.nv)
        self._no_extra = (np.zeros(3), np.zeros(3), np.zeros(self.n))     # (no wrist wrench)
        # _valid's checks: (field, size) each, and the shapes they must have, without and
        # with the wrist wrench
        k = robot.idx_v_gimbal.size
        fields = [("omega_b", 3), ("quat_tb", 4), ("v_b", 3), ("q", self.n), ("qdot", self.n), ("tau", self.n),
                  ("f_thr_b", 3), ("m_thr_b", 3)] + ([("gamma", k), ("gamma_dot", k), ("omega_w", k)] if k else [])
        self._checks = tuple((f, [(size,) for _, size in f]) for f in (fields, fields + [("wrench_ee", 6)]))
        warm_up()           # compile or load the kernels now, not at the first sample
        self.rej = Rejections()
        self.gaps = 0                  # input gaps longer than max_gap (re-anchored)
        self.last_gap_s = 0.0          # [s]
        self.reset()

    def reset(self) -> None:
        self.r_m = np.zeros(3)
        self.r_tau = np.zeros(self.n)
        self.r_f = np.zeros(3)
        self.prev = None               # (t_ns, terms vector of that sample: momentum_kernel layout)
        self.alarm = False
        self.detection_ns: int | None = None
        self.below_since_ns: int | None = None
        self.triggering: list[str] = []
        # force detection: f_ext_t's PWM-period means, and the last clean period's verdict
        self._f_periods = (PeriodMeans([self.p.gain_f] * 3, self.p.time, self.p.pwm_ticks)
                           if self.p.force_threshold is not None else None)
        self.f_period_mean: np.ndarray | None = None     # the last clean period's mean [N], T
        self.f_exceeded = False

    def momenta(self, u: ObserverInput) -> dict:
        """Momenta and integrand terms at one sample (see the module docstring), by name:
        h_c (3, C), h_j (n), h_t (3, T), gyro_r = -[omega]^ h_c, dTdq (n), the held terms
        m_thr_c (3) and tau_star (n) of the interval ending now, f_t = R_tb f_thr_b."""
        terms, _ = self._terms(u)
        return {name: terms[sl] for name, sl in self.slices.items()}

    def _terms(self, u: ObserverInput):
        """(terms vector, wrist-wrench term (f_t, m_c, tau*) or None) of one sample; the
        vector's layout is observer/momentum_kernel.py's. Two pinocchio calls (crba, the
        Coriolis matrix at nu_bar) and the compiled arithmetic around them."""
        r = self.robot
        q = r.configuration(np.zeros(3), u.quat_tb, u.q, u.gamma if r.idx_q_gimbal.size else None)
        nu = r.velocity(u.v_b, u.omega_b, u.qdot,
                        u.gamma_dot if r.idx_v_gimbal.size else None,
                        u.omega_w if r.idx_v_wheel.size else None)
        M_u = pin.crba(self.model, self.data, q)      # upper triangle (all the kernels read)
        m_tot = com_velocity(M_u, q[3:7], nu, self._R, self._p_bc, self._v_c, self._nu_bar)
        # (the Coriolis pass leaves data.M as crba left it: the kernel test would see otherwise)
        Cmat = pin.computeCoriolisMatrix(self.model, self.data, q, self._nu_bar)
        terms = np.empty(15 + 3 * self.n)
        # contiguous, writable float64 copies: the kernels' compiled (cached) signature (a
        # decoded message's arrays are read-only, another type for numba)
        c64 = np.array
        momentum_terms(M_u, Cmat, self._nu_bar, self._R, self._p_bc, m_tot, self._v_c, self.arm_i,
                       c64(u.tau, float), c64(u.f_thr_b, float), c64(u.m_thr_b, float), terms)
        extra = None
        if self.p.use_wrist_wrench and u.wrench_ee is not None:
            # the measured wrench's generalized force J_ee^T w (LOCAL frame of the EE link,
            # eq. 3) in the residuals' coordinates (Gamma^-T, eq. 12): [f_t; m_c; tau*]
            ct = (m_tot, self._p_bc, self._R, M_u[0:3, 6:] / m_tot)    # com_terms, from the kernel's pass
            pin.computeJointJacobians(self.model, self.data, q)
            J = pin.getJointJacobian(self.model, self.data, self.ee_joint, pin.LOCAL)
            z = r.gamma_inv_T(ct) @ (J.T @ np.asarray(u.wrench_ee, float))
            extra = (z[0:3], z[3:6], z[self.arm])
        return terms, extra

    def _valid(self, u: ObserverInput) -> bool:
        """Sizes and finiteness of every input, and a stamp newer than the last one;
        a rejected sample is counted in ``self.rej`` and leaves the state untouched."""
        fields, shapes = self._checks[self.p.use_wrist_wrench and u.wrench_ee is not None]
        vals = [getattr(u, name) for name, _ in fields]
        try:      # fast path: float arrays of the right shapes, one isfinite over all of them
            ok = [v.shape for v in vals] == shapes and bool(np.isfinite(np.concatenate(vals)).all())
        except (AttributeError, TypeError):     # lists, None, objects: the slow path decides
            ok = False
        if not ok:       # slow path names the offending field
            for (name, size), v in zip(fields, vals):
                if check_vector(self.rej, name, v, size) is None:
                    return False
        quat = u.quat_tb
        if float(np.dot(quat, quat)) < 1e-12:        # (|quat| < 1e-6)
            return self.rej.reject("zero_quaternion: attitude quaternion of zero norm")
        if self.prev is not None and u.t_ns <= self.prev[0]:
            return self.rej.reject(f"stale_stamp: sample stamp {u.t_ns} <= {self.prev[0]}")
        return True

    def step(self, u: ObserverInput) -> ResidualSample:
        """One sample. The interval is the real elapsed time since the last accepted
        sample (a gap of dropped samples is integrated exactly, eq. 21 with its dt).
        A rejected sample returns the current residuals unchanged.

        A gap longer than ``max_gap`` is not integrated: its torque and thrust are only
        known at its end, so holding them over it puts one sample's sensor noise, and
        the inputs' change over the gap, unfiltered into x (a 0.6 s gap in a --realtime
        run raised a false alarm). The residuals then decay over the gap as eq. (21)
        with x = 0, the momenta are re-anchored at this sample, and the gap is counted
        (``gaps``); an external force that persists shows again from the next sample. A
        force that came and went within the gap is not seen (its impulse is not in the
        data the observer has)."""
        if not self._valid(u):
            return self._detect(self.prev[0] if self.prev is not None else u.t_ns)
        m, extra = self._terms(u)
        if self.prev is not None:
            t0, m0 = self.prev
            dt = (u.t_ns - t0) * 1e-9
            a_m, a_t, a_f = (np.exp(-self.p.gain_m * dt), np.exp(-self.p.gain_tau * dt),
                             np.exp(-self.p.gain_f * dt))
            if dt > self.p.max_gap:         # decay only (x = 0), re-anchored below
                self.gaps += 1
                self.last_gap_s = dt
                self.r_m, self.r_tau, self.r_f = a_m * self.r_m, a_t * self.r_tau, a_f * self.r_f
            else:
                # mean external force over the interval (trapezoid for the state-dependent
                # terms, the held torque and thrust of the interval), then the exact filter,
                # less the wrist wrench's terms (a planned wrist contact is not an
                # unexpected one): momentum_kernel.residual_update, in place on fresh
                # copies (a caller may hold the arrays of the step before)
                r_m, r_tau, r_f = self.r_m.copy(), self.r_tau.copy(), self.r_f.copy()
                ex = self._no_extra if extra is None else tuple(np.array(e, float) for e in extra)
                residual_update(m, m0, dt, a_m, a_t, a_f, extra is not None, ex[0], ex[1], ex[2], r_m, r_tau, r_f)
                self.r_m, self.r_tau, self.r_f = r_m, r_tau, r_f
        self.prev = (u.t_ns, m)
        if self._f_periods is not None:
            mean = self._f_periods.add(u.t_ns, self.r_f)
            if mean is not None:
                self.f_period_mean = mean
                self.f_exceeded = bool(np.linalg.norm(mean) >= self.p.force_threshold)
        return self._detect(u.t_ns)

    def _detect(self, t_ns: int) -> ResidualSample:
        r = np.concatenate((self.r_m, self.r_tau))
        exceeded = np.abs(r) >= self.p.thresholds
        changed = False
        if exceeded.any() or self.f_exceeded:
            self.below_since_ns = None
            if not self.alarm:
                self.alarm, changed = True, True
                self.detection_ns = t_ns
                names = [f"m_ext_c.{a}" for a in "xyz"] + [f"tau_ext_star.{i + 1}" for i in range(self.n)]
                self.triggering = [n for n, e in zip(names, exceeded) if e] + (["f_ext_t"] if self.f_exceeded else [])
        elif self.alarm:
            if self.below_since_ns is None:
                self.below_since_ns = t_ns
            elif (t_ns - self.below_since_ns) * 1e-9 >= self.p.clear_hold_time:
                self.alarm, changed = False, True
                self.triggering = []
        return ResidualSample(t_ns, self.r_m.copy(), self.r_tau.copy(), self.r_f.copy(), exceeded,
                              self.alarm, changed, self.detection_ns if self.alarm else None,
                              list(self.triggering))
