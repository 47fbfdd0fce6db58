"""Attitude filter: multiplicative extended Kalman filter (MEKF) with gyro bias.

Nominal state: quaternion q_hat of R_tb, gyro bias b_hat, and the estimated star-tracker
noise eps_hat. Error state (9): [dtheta (body-frame small angle, q = q_hat (x) exp(dtheta)),
db, deps]. Prediction at 200 Hz from the gyro (eq. 74 model):

    dtheta' = -[w]^ dtheta - db - eta_w,   db' = eta_b,   w = omega_m - b_hat,

with Phi = [[exp(-[w]^ dt), -dt E], [0, E]] and Q_d from the densities (sigma_w^2 dt +
sigma_b^2 dt^3/3, -sigma_b^2 dt^2/2, sigma_b^2 dt). Update at 3 Hz from the star
tracker: its noise is exponentially correlated (eq. 77), so it is a state, propagated
eps_{j+1} = K eps_j (+ (1 - K^2) sigma^2) at each star-tracker epoch, and the
measurement is z = 2 vec(q_hat^-1 (x) q_m) = dtheta + eps (H = [E 0 E]); the sign of
q_m is chosen so the scalar part of q_hat^-1 q_m is positive (quaternion double cover).
The quaternion is renormalised after every step.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..sensors.models import SensorParams
from ..timing import TimeParams
from .common import Rejections, check_vector
from .filter_kernel import attitude_covariance_predict, warm_up


@dataclass(frozen=True)
class AttitudeFilterParams:
    sigma_w: float       # gyro ARW density [rad/s^1/2]
    sigma_b: float       # gyro bias RW density [rad/s^3/2]
    bias_0: float        # prior sigma of the bias [rad/s]
    st_sigma: float      # star tracker stationary sigma [rad]
    st_K: float          # eq. (77) correlation per star-tracker sample
    r_floor: float = 1e-14   # white measurement variance floor [rad^2] (numerics)

    @classmethod
    def from_sensors(cls, s: SensorParams, t: TimeParams) -> "AttitudeFilterParams":
        return cls(sigma_w=s.gyro_arw, sigma_b=s.gyro_bias_rw, bias_0=max(s.gyro_bias_0, 1e-9),
                   st_sigma=max(s.st_sigma, 1e-9), st_K=float(np.exp(-1.0 / (t.slow_rate * s.st_T))))


@dataclass
class AttitudeEstimate:
    t_ns: int
    quat_tb: np.ndarray      # x y z w
    gyro_bias: np.ndarray    # [rad/s]
    omega_b: np.ndarray      # bias-corrected rate [rad/s]
    P: np.ndarray            # 9x9 error covariance
    initialised: bool


class AttitudeFilter:
    def __init__(self, p: AttitudeFilterParams):
        self.p = p
        self.q = pin.Quaternion.Identity()
        self.b = np.zeros(3)
        self.eps = np.zeros(3)
        self.P = np.zeros((9, 9))
        self.initialised = False
        self.t_ns: int | None = None
        self._w_prev: np.ndarray | None = None
        self.rej = Rejections()
        warm_up()           # compile or load the kernels now, not at the first sample

    def _init(self, quat_m: np.ndarray):
        p = self.p
        self.q = pin.Quaternion(quat_m).normalized()
        self.b = np.zeros(3)
        self.eps = np.zeros(3)
        s2 = p.st_sigma ** 2
        P = np.zeros((9, 9))
        P[0:3, 0:3] = s2 * np.eye(3)          # dtheta = -eps at initialisation
        P[6:9, 6:9] = s2 * np.eye(3)
        P[0:3, 6:9] = P[6:9, 0:3] = -s2 * np.eye(3)
        P[3:6, 3:6] = p.bias_0 ** 2 * np.eye(3)
        self.P = P
        self.initialised = True

    def predict(self, t_ns: int, omega_m) -> bool:
        """Propagate to t_ns with the gyro sample taken at t_ns (trapezoid with the last)."""
        w_m = check_vector(self.rej, "gyro", omega_m, 3)
        if w_m is None:
            return False
        if self.t_ns is not None and t_ns <= self.t_ns:
            return self.rej.reject(f"stale_stamp: gyro stamp {t_ns} <= {self.t_ns}")
        if self.t_ns is None or not self.initialised:
            self.t_ns, self._w_prev = t_ns, w_m
            return True
        dt = (t_ns - self.t_ns) * 1e-9
        w = 0.5 * (w_m + self._w_prev) - self.b
        self.q = (self.q * pin.Quaternion(pin.exp3(w * dt))).normalized()
        # Phi P Phi^T + Q_d, compiled (filter_kernel.py)
        self.P = attitude_covariance_predict(self.P, pin.exp3(-w * dt), dt, dt ** 2, dt ** 3,
                                             self.p.sigma_w ** 2, self.p.sigma_b ** 2)
        self.t_ns, self._w_prev = t_ns, w_m
        return True

    def update(self, t_ns: int, quat_m) -> bool:
        """Star-tracker update; rejects NaN, wrong size and zero-norm quaternions."""
        qm = check_vector(self.rej, "star_tracker", quat_m, 4)
        if qm is None:
            return False
        n = np.linalg.norm(qm)
        if n < 1e-6:
            return self.rej.reject("zero_quaternion: star tracker quaternion of zero norm")
        qm = qm / n
        if not self.initialised:
            self._init(qm)
            return True
        p = self.p
        # the correlated star-tracker noise steps once per star-tracker epoch
        K = p.st_K
        F = np.eye(9)
        F[6:9, 6:9] = K * np.eye(3)
        self.eps = K * self.eps
        Qe = np.zeros((9, 9))
        Qe[6:9, 6:9] = (1.0 - K ** 2) * p.st_sigma ** 2 * np.eye(3)
        self.P = F @ self.P @ F.T + Qe
        e = self.q.conjugate() * pin.Quaternion(qm)
        c = e.coeffs()
        if c[3] < 0:
            c = -c                                   # double cover
        z = 2.0 * np.array(c[0:3]) - self.eps        # innovation: dtheta + eps - eps_hat
        H = np.zeros((3, 9))
        H[:, 0:3] = np.eye(3)
        H[:, 6:9] = np.eye(3)
        S = H @ self.P @ H.T + p.r_floor * np.eye(3)
        Kg = np.linalg.solve(S, H @ self.P).T
        dx = Kg @ z
        I_KH = np.eye(9) - Kg @ H
        self.P = I_KH @ self.P @ I_KH.T + p.r_floor * Kg @ Kg.T     # Joseph form
        self.P = 0.5 * (self.P + self.P.T)
        self.q = (self.q * pin.Quaternion(pin.exp3(dx[0:3]))).normalized()
        self.b = self.b + dx[3:6]
        self.eps = self.eps + dx[6:9]
        return True

    def estimate(self) -> AttitudeEstimate:
        w = (self._w_prev - self.b) if self._w_prev is not None else np.zeros(3)
        return AttitudeEstimate(self.t_ns or 0, self.q.coeffs().copy(), self.b.copy(), w,
                                self.P.copy(), self.initialised)

    def nees(self, quat_true: np.ndarray, bias_true: np.ndarray) -> float:
        """Normalised estimation error squared over [dtheta, db] (6 DoF)."""
        e_th = pin.log3((self.q.conjugate() * pin.Quaternion(quat_true)).toRotationMatrix())
        e = np.r_[e_th, bias_true - self.b]
        return float(e @ np.linalg.solve(self.P[0:6, 0:6], e))
