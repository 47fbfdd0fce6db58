"""Velocity filter: kinematics-based Kalman filter, paper eqs. (75)-(76).

State (12), all in B: [p_bt, v_b, b_a, eps_cam]. Prediction at 200 Hz from the gyro
(bias-corrected by the attitude filter) and the accelerometer:

    p_bt' = -[w]^ p_bt - v_b,   v_b' = -[w]^ v_b + f_m - b_a - eta_a,   b_a' = eta_ba,

discretised for the linear part given w by the matrix-exponential series to 4th order
(|A| dt ~ 5e-3), with Q_d from the densities sigma_a, sigma_ba to 3rd order in dt. We add the accelerometer-bias states
because Table 3's b_a0 = 3 mm/s^2 would otherwise integrate to 3 mm/s of velocity
error per second. Update at 3 Hz from the camera, eq. (76), z = p_bt + eps_cam, with
the exponentially correlated camera noise (eq. 77) as a state propagated by K per
camera epoch -- the honest way to use a measurement whose errors are correlated over
seconds. The system CoM velocity the controllers need follows from v_b, omega_b, q,
qdot and the model (eq. 9).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..sensors.models import SensorParams
from ..timing import TimeParams
from .common import Rejections, check_vector
from .filter_kernel import velocity_predict, warm_up


@dataclass(frozen=True)
class VelocityFilterParams:
    sigma_a: float        # accel VRW density [m/s^3/2]
    sigma_ba: float       # accel bias RW density [m/s^5/2]
    bias_0: float         # prior sigma of the accel bias [m/s^2]
    cam_sigma: float      # camera stationary sigma [m]
    cam_K: float          # eq. (77) per camera sample
    v_0: float = 0.01     # prior sigma of v_b [m/s]
    r_floor: float = 1e-12

    @classmethod
    def from_sensors(cls, s: SensorParams, t: TimeParams) -> "VelocityFilterParams":
        return cls(sigma_a=max(s.accel_vrw, 1e-12), sigma_ba=s.accel_bias_rw,
                   bias_0=max(s.accel_bias_0, 1e-9), cam_sigma=max(s.cam_sigma, 1e-9),
                   cam_K=float(np.exp(-1.0 / (t.slow_rate * s.cam_T))))


@dataclass
class VelocityEstimate:
    t_ns: int
    p_bt: np.ndarray     # [m], B
    v_b: np.ndarray      # [m/s], B
    accel_bias: np.ndarray
    P: np.ndarray
    initialised: bool


class VelocityFilter:
    def __init__(self, p: VelocityFilterParams):
        self.p = p
        self.x = np.zeros(12)
        self.P = np.zeros((12, 12))
        self.initialised = False
        self.t_ns: int | None = None
        self._u_prev: tuple[np.ndarray, np.ndarray] | None = None
        self.rej = Rejections()
        # predict()'s constant parts, built once: the identity, A's -I blocks, Q_c
        self._I = np.eye(12)
        self._A = np.zeros((12, 12))
        self._A[0:3, 3:6] = self._A[3:6, 6:9] = -np.eye(3)
        self._Qc = np.zeros((12, 12))
        self._Qc[3:6, 3:6] = p.sigma_a ** 2 * np.eye(3)
        self._Qc[6:9, 6:9] = p.sigma_ba ** 2 * np.eye(3)
        warm_up()           # compile or load the kernels now, not at the first sample

    def _init(self, z: np.ndarray):
        p = self.p
        self.x = np.zeros(12)
        self.x[0:3] = z
        s2 = p.cam_sigma ** 2
        P = np.zeros((12, 12))
        P[0:3, 0:3] = P[9:12, 9:12] = s2 * np.eye(3)
        P[0:3, 9:12] = P[9:12, 0:3] = -s2 * np.eye(3)      # p_hat = z = p + eps
        P[3:6, 3:6] = p.v_0 ** 2 * np.eye(3)
        P[6:9, 6:9] = p.bias_0 ** 2 * np.eye(3)
        self.P = P
        self.initialised = True

    def predict(self, t_ns: int, omega_b, f_m) -> bool:
        w = check_vector(self.rej, "omega_b", omega_b, 3)
        f = check_vector(self.rej, "accel", f_m, 3)
        if w is None or f is None:
            return False
        if self.t_ns is not None and t_ns <= self.t_ns:
            return self.rej.reject(f"stale_stamp: imu stamp {t_ns} <= {self.t_ns}")
        if self.t_ns is None or not self.initialised:
            self.t_ns, self._u_prev = t_ns, (w, f)
            return True
        dt = (t_ns - self.t_ns) * 1e-9
        # gyro: trapezoid; accelerometer: its sample at t_ns is the mean specific force of
        # the interval ending at t_ns (commands change at tick boundaries), so it is held
        wa, fa = 0.5 * (w + self._u_prev[0]), f
        # |A| dt ~ 5e-3: the series to 4th order is exact to ~1e-10 (Van Loan's expm would
        # cost 0.3 ms per tick for nothing); compiled (filter_kernel.py)
        # (fa copied: a decoded message's array is read-only, another type for numba)
        self.x, self.P = velocity_predict(self._A, self._Qc, self._I, self.x, self.P, wa, np.array(fa), dt,
                                          dt ** 2, dt ** 3)
        self.t_ns, self._u_prev = t_ns, (w, f)
        return True

    def update(self, t_ns: int, p_bt_m) -> bool:
        z = check_vector(self.rej, "camera", p_bt_m, 3)
        if z is None:
            return False
        if not self.initialised:
            self._init(z)
            return True
        K = self.p.cam_K
        F = np.eye(12)
        F[9:12, 9:12] = K * np.eye(3)
        self.x[9:12] *= K
        Qe = np.zeros((12, 12))
        Qe[9:12, 9:12] = (1.0 - K ** 2) * self.p.cam_sigma ** 2 * np.eye(3)
        self.P = F @ self.P @ F.T + Qe
        H = np.zeros((3, 12))
        H[:, 0:3] = np.eye(3)
        H[:, 9:12] = np.eye(3)
        r = z - H @ self.x
        S = H @ self.P @ H.T + self.p.r_floor * np.eye(3)
        Kg = np.linalg.solve(S, H @ self.P).T
        self.x = self.x + Kg @ r
        I_KH = np.eye(12) - Kg @ H
        self.P = I_KH @ self.P @ I_KH.T + self.p.r_floor * Kg @ Kg.T
        self.P = 0.5 * (self.P + self.P.T)
        return True

    def estimate(self) -> VelocityEstimate:
        return VelocityEstimate(self.t_ns or 0, self.x[0:3].copy(), self.x[3:6].copy(),
                                self.x[6:9].copy(), self.P.copy(), self.initialised)

    def nees(self, p_bt_true, v_b_true, b_a_true) -> float:
        e = np.r_[p_bt_true, v_b_true, b_a_true] - self.x[0:9]
        return float(e @ np.linalg.solve(self.P[0:9, 0:9], e))
