"""Thruster and VSCMG allocation (paper sections V.E, VI.A).

Thrusters. The base force f_b (B frame) is distributed over the N thrusters by bounded
least squares: minimise ``|A u - [f_b; 0]|`` with ``0 <= u <= f_max``, where A stacks
the unit forces and their moments about B (so the allocation asks for no torque about
B; the VSCMGs make the torque). The solver is scipy's ``lsq_linear(method="bvls")``
compiled step for step (bvls_kernel.py, numba: the same answer bit for bit, ~30 us a
solve against ~200-800 us; session 25). If f_b is beyond
the thrusters' capacity, a linear program (HiGHS, through its own Python bindings
``highspy``) finds the largest ``alpha <= 1`` with ``alpha [f_b; 0]`` feasible: the force
is clipped along its own direction, never rotated. scipy's ``linprog(method="highs")``
solves the same LP with the same solver and gives the same answer to the last bit
(test_control.py), but its argument checks made a call cost 1.5-1.9 ms against 0.2 ms:
in the reaction, every PWM period's first tick took that, the realtime chain's deadline
misses at D = 0 fell on exactly those ticks (session 22). Each thruster's impulse for the PWM period, ``u T_pwm``, plus
the remainder carried from earlier periods, becomes an on-time ``impulse / f_max``; an
on-time below ``min_on_time`` is not fired but carried to the next period, so small
forces are delivered on average instead of lost in the dead zone. On-times invert the
valve's pulse-impulse function (rise and fall lag), so each pulse delivers its impulse.

VSCMGs. Eqs. (67)-(71): ``[gamma_dot; omega_w_dot] = -G^# (m_b + [omega_b]^ U_s I_ws
omega_w)`` with ``G = [C D]``, using the singularity-robust inverse
``G^# = G^T (G G^T + lambda E)^-1``, ``lambda = l0 exp(-mu det(G G^T))`` (Wie), plus a
null-space motion ``(E - G^# G) z`` that pulls the wheel speeds to nominal and climbs
the gradient of the CMG manipulability ``det(C C^T)`` (away from singular sets).
Gimbal rates and wheel accelerations are clipped at the limits of config/actuators.yaml.
The steering law runs compiled (steering_kernel.py, numba).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Config
from ..model.robot import norm, skew
from ..model.vscmg import VscmgParams
from ..plant.thruster_kernel import pwm_pulses, warm_up as thruster_warm_up
from ..plant.thrusters import ThrusterParams
from .bvls_kernel import bvls, warm_up as bvls_warm_up
from .steering_kernel import steering_command, warm_up as steering_warm_up


@dataclass(frozen=True)
class AllocationParams:
    thruster_torque_weight: float
    sr_lambda0: float
    sr_mu: float
    wheel_speed_gain: float
    gimbal_null_gain: float

    @classmethod
    def from_config(cls, cfg: Config) -> "AllocationParams":
        s = cfg.section("allocation")
        return cls(thruster_torque_weight=s.float("thruster_torque_weight", positive=True),
                   sr_lambda0=s.float("sr_lambda0", nonneg=True), sr_mu=s.float("sr_mu", nonneg=True),
                   wheel_speed_gain=s.float("wheel_speed_gain", nonneg=True),
                   gimbal_null_gain=s.float("gimbal_null_gain", nonneg=True))


@dataclass
class ThrusterAllocation:
    on_time: np.ndarray        # [s] per thruster, for the PWM period starting now
    force_b: np.ndarray        # mean base force these pulses deliver (valve lag included) [N]
    torque_b: np.ndarray       # mean torque about B [N m]
    clipped: bool              # the request exceeded capacity and was scaled down
    scale: float               # alpha of the clipping (1 when feasible)


class _ScaleLp:
    """max alpha s.t. ``A u = alpha target``, ``0 <= u <= f_max``, ``0 <= alpha <= 1``
    (variables [u; alpha], A's columns then -target), one HiGHS instance kept, the model
    passed afresh for each target (no warm start: the answer does not depend on the
    calls before it)."""

    def __init__(self, A: np.ndarray, f_max: float):
        import highspy
        self._highs = highspy.Highs()
        self._highs.setOptionValue("output_flag", False)
        self._optimal = highspy.HighsModelStatus.kOptimal
        m, n = A.shape
        lp = highspy.HighsLp()
        lp.num_col_, lp.num_row_ = n + 1, m
        lp.col_cost_ = np.r_[np.zeros(n), -1.0]
        lp.col_lower_ = np.zeros(n + 1)
        lp.col_upper_ = np.r_[np.full(n, f_max), 1.0]
        lp.row_lower_ = lp.row_upper_ = np.zeros(m)
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise          # dense, column by column
        lp.a_matrix_.start_ = np.arange(0, m * (n + 2), m, dtype=np.int32)
        lp.a_matrix_.index_ = np.tile(np.arange(m, dtype=np.int32), n + 1)
        self._lp, self._n = lp, n
        self._columns = np.asarray(A, float).T.ravel()

    def solve(self, target: np.ndarray) -> tuple[np.ndarray, float]:
        """(u, alpha); zeros and 0 if HiGHS finds no optimum."""
        self._lp.a_matrix_.value_ = np.r_[self._columns, -np.asarray(target, float)]
        self._highs.passModel(self._lp)
        self._highs.run()
        if self._highs.getModelStatus() != self._optimal:
            return np.zeros(self._n), 0.0
        x = np.array(self._highs.getSolution().col_value)
        return x[:self._n], float(x[self._n])


class ThrusterAllocator:
    """Base force -> on-times per PWM period; carries sub-minimum remainders."""

    def __init__(self, tp: ThrusterParams, ap: AllocationParams):
        self.tp = tp
        A = tp.wrench_matrix()
        self.A = A
        self.weights = np.r_[np.ones(3), np.full(3, ap.thruster_torque_weight)]
        self.Aw = A * self.weights[:, None]
        self.carry = np.zeros(tp.count)         # impulse not yet fired [N s]
        self._lb, self._ub = np.zeros(tp.count), np.full(tp.count, float(tp.f_max))
        self._Aw_c = np.ascontiguousarray(self.Aw, dtype=float)
        bvls_warm_up()          # compile or load the solver now, not at the first PWM period
        thruster_warm_up()      # (and the pulse-impulse kernels of ThrusterParams)
        self._lp = _ScaleLp(self.A, tp.f_max)

    def _solve(self, f_b: np.ndarray) -> tuple[np.ndarray, float]:
        if not f_b.any():
            # no force asked (the nominal controller leaves the CoM free): u = 0 is the
            # bounded least squares' optimum (residual 0) and what BVLS returns for it,
            # without its ~0.8 ms (half the PWM periods of collision handling)
            return np.zeros(self.tp.count), 1.0
        target = np.zeros(6)
        target[0:3] = f_b
        # scipy's lsq_linear(Aw, target w, bounds=(0, f_max), method="bvls").x, compiled
        u = bvls(self._Aw_c, target * self.weights, self._lb, self._ub, 1e-10)
        err = norm(self.A @ u - target)          # (np.linalg.norm's value, without its argument handling)
        if err <= 1e-6 * max(1.0, norm(f_b)):
            return u, 1.0
        # infeasible: largest alpha in [0, 1] with A u = alpha target, 0 <= u <= f_max
        return self._lp.solve(target)

    def allocate(self, f_b: np.ndarray) -> ThrusterAllocation:
        f_b = np.asarray(f_b, float)
        if f_b.shape != (3,) or not np.isfinite(f_b).all():
            raise ValueError(f"base force must be 3 finite numbers, got {f_b!r}")
        u, alpha = self._solve(f_b)
        tp, n = self.tp, self.tp.count
        # impulse u T + carry; the on-time whose pulse (with the valve's rise/fall lag)
        # delivers it, fired from min_on_time; what each delivers; the carry left
        # (compiled: thruster_kernel.pwm_pulses, the numpy form's operations)
        on, delivered, carry = np.empty(n), np.empty(n), np.empty(n)
        pwm_pulses(np.ascontiguousarray(u, dtype=float), self.carry, tp.f_max, tp.tau_rise, tp.tau_fall, tp.pwm_period,
                   tp.min_on_time, on, delivered, carry)
        self.carry = carry
        mean = self.A @ (delivered / tp.pwm_period)          # what the pulses deliver, lag included
        return ThrusterAllocation(on, mean[0:3], mean[3:6], alpha < 1.0 - 1e-9, alpha)

    def nominal_force(self, on_time: np.ndarray) -> np.ndarray:
        """Mean base force [N] (B) of on-times over one PWM period, ideal valves."""
        return self.A[0:3] @ (np.asarray(on_time) * self.tp.f_max / self.tp.pwm_period)


class VscmgSteering:
    """Base torque m_b (about B, in B) -> gimbal-rate and wheel-acceleration commands."""

    def __init__(self, vp: VscmgParams, ap: AllocationParams):
        self.vp = vp
        self.ap = ap
        ws, wt, wg = vp.wheel_inertia_stg
        gs, gt, gg = vp.gimbal_inertia_stg + vp.wheel_inertia_stg
        self.I_ws = float(ws)               # wheel alone about spin [kg m^2]
        self.I_cs, self.I_ct, self.I_cg = float(gs), float(gt), float(gg)   # gimbal-wheel structure (s, t, g)
        # the kernel's axes, float64 and contiguous once
        self._g_b, self._s0_b, self._t0_b = (np.ascontiguousarray(a, float) for a in (vp.g_b, vp.s0_b, vp.t0_b))
        # the SR damping's normalisation (h = I_ws times the nominal wheel speed [N m s])
        self._w_nom = float(vp.nominal_wheel_speed)
        h = self.I_ws * self._w_nom
        self._h2, self._h6 = h ** 2, h ** 6
        steering_warm_up()          # compile or load the kernel now, not at the first tick

    def matrices(self, omega_b, gamma, omega_w):
        """(G, C, D, U_s) of eqs. (68)-(71)."""
        U_g, U_s, U_t = self.vp.axes(gamma)
        d = self.I_cs - self.I_ct
        W = U_t * (d * (U_s.T @ omega_b)) + U_s * (d * (U_t.T @ omega_b))          # (71)
        C = W + U_t * (self.I_ws * omega_w) + skew(omega_b) @ U_g * self.I_cg      # (69)
        D = U_s * self.I_ws                                                        # (70)
        return np.hstack([C, D]), C, D, U_s

    def manipulability(self, gamma, omega_w) -> float:
        """det(C0 C0^T) with C0 = U_t diag(I_ws omega_w), the CMG part of eq. (69)."""
        _, U_s, U_t = self.vp.axes(gamma)
        C0 = U_t * (self.I_ws * omega_w)
        return float(np.linalg.det(C0 @ C0.T))

    def manipulability_gradient(self, gamma, omega_w) -> np.ndarray:
        """d det(M) / d gamma (k,), M = C0 C0^T: Jacobi's formula with du_t,i/dgamma_i =
        -u_s,i gives -2 det(M) h_i^2 u_s,i^T M^-1 u_t,i (h_i = I_ws omega_w,i)."""
        _, U_s, U_t = self.vp.axes(gamma)
        h = self.I_ws * np.asarray(omega_w, float)
        C0 = U_t * h
        M = C0 @ C0.T
        return -2.0 * np.linalg.det(M) * h ** 2 * np.einsum("ji,ji->i", U_s, np.linalg.solve(M, U_t))

    def command(self, m_b, omega_b, gamma, omega_w):
        """Eq. (67) with the SR inverse and null motion -> (gamma_dot [rad/s], omega_w_dot
        [rad/s^2]), in the compiled kernel (steering_kernel.py; test_control.py checks it
        against the numpy form of :meth:`matrices` and :meth:`manipulability_gradient`)."""
        k = self.vp.count
        # (copies: a decoded message's arrays are read-only, and numba would compile the
        # kernel again for that type at the first tick)
        args = [np.array(a, dtype=float) for a in (m_b, omega_b, gamma, omega_w)]
        # (the kernel does not check its indices: a short array would be read past its end)
        for name, a, size in zip(("m_b", "omega_b", "gamma", "omega_w"), args, (3, 3, k, k)):
            if a.shape != (size,):
                raise ValueError(f"VSCMG steering: {name} must have {size} values, got shape {a.shape}")
        gdot, wdot = np.empty(k), np.empty(k)
        steering_command(*args,
                         self._g_b, self._s0_b, self._t0_b, self.I_ws, self.I_cs, self.I_ct, self.I_cg,
                         self._w_nom, self._h2, self._h6, float(self.ap.sr_lambda0), float(self.ap.sr_mu),
                         float(self.ap.wheel_speed_gain), float(self.ap.gimbal_null_gain),
                         float(self.vp.gimbal_rate_limit), float(self.vp.wheel_torque_limit), gdot, wdot)
        return gdot, wdot

    def torque(self, gamma_dot, omega_w_dot, omega_b, gamma, omega_w) -> np.ndarray:
        """Base torque the commands produce, eq. (66) with the gimbal-acceleration term
        neglected (the inverse of ``command`` up to the SR damping) [N m]."""
        G, _, _, U_s = self.matrices(omega_b, gamma, omega_w)
        return -(G @ np.r_[gamma_dot, omega_w_dot]) - skew(omega_b) @ (U_s @ (self.I_ws * omega_w))
