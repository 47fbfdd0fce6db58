"""Compiled prediction steps of the two filters (numba, cached on disk).

Each prediction is a dozen numpy operations on 9 x 9 and 12 x 12 matrices; at a few
microseconds each they were most of a filter's time per tick. Here each is one
compiled function doing the numpy form's operations in their order: numba's matrix
products are the same OpenBLAS routines numpy calls, so on this machine the values are
the numpy form's bit for bit (the sim bags did not change). Scalar powers of dt come in
computed by Python (numba's integer powers round differently from Python's ``**``).
``test/test_estimation.py`` compares both with their numpy forms.

Velocity filter (velocity.py, eqs. 75-76): A = [[-[w]^, -E, 0, 0], [0, -[w]^, -E, 0],
0, 0], B = [0; f; 0; 0]; Phi and Gam = int_0^dt e^{As} ds by the series to 4th order in
A dt, Q_d = Q_c dt + (A Q_c + (A Q_c)^T) dt^2 / 2 + (A^2 Q_c + 2 A Q_c A^T + (A^2 Q_c)^T)
dt^3 / 6; x <- Phi x + Gam B, P <- Phi P Phi^T + sym(Q_d).

Attitude filter (attitude.py): Phi = [[exp(-[w]^ dt), -dt E, 0], [0, E, 0], [0, 0, E]],
Q_d's blocks (sigma_w^2 dt + sigma_b^2 dt^3 / 3, -sigma_b^2 dt^2 / 2, sigma_b^2 dt);
P <- Phi P Phi^T + Q_d.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..model.jit_util import skew as _skew


@njit(cache=True)
def velocity_predict(A, Qc, I, x, P, w, f, dt, dt2, dt3):
    """(x, P) after dt [s] (module docstring). A (12 x 12): its -[w]^ blocks are set here
    from w (3,) [rad/s], the rest kept (the -E blocks); Qc (12 x 12) the continuous
    noise density; I the 12 x 12 identity; f (3,) the specific force [m/s^2]; dt2, dt3
    = dt^2, dt^3."""
    Sw = -_skew(w)
    A[0:3, 0:3] = Sw
    A[3:6, 3:6] = Sw
    B = np.zeros(12)
    B[3:6] = f
    Ad = A * dt
    Ad2 = Ad @ Ad
    Ad3 = Ad2 @ Ad
    Phi = I + Ad + Ad2 / 2.0 + Ad3 / 6.0 + Ad3 @ Ad / 24.0
    Gam = dt * (I + Ad / 2.0 + Ad2 / 6.0 + Ad3 / 24.0)
    AQ = A @ Qc
    Qd = (Qc * dt + (AQ + AQ.T) * dt2 / 2.0
          + (A @ AQ + 2.0 * AQ @ A.T + (A @ AQ).T) * dt3 / 6.0)
    return Phi @ x + Gam @ B, Phi @ P @ Phi.T + 0.5 * (Qd + Qd.T)


@njit(cache=True)
def attitude_covariance_predict(P, R, dt, dt2, dt3, sw2, sb2):
    """P after dt [s] (module docstring); R = exp(-[w]^ dt) (3 x 3); sw2, sb2 the gyro's
    ARW and bias RW densities squared; dt2, dt3 = dt^2, dt^3."""
    Phi = np.eye(9)
    Phi[0:3, 0:3] = R
    Phi[0:3, 3:6] = -dt * np.eye(3)
    Q = np.zeros((9, 9))
    Q[0:3, 0:3] = (sw2 * dt + sb2 * dt3 / 3.0) * np.eye(3)
    Qx = -sb2 * dt2 / 2.0 * np.eye(3)
    Q[0:3, 3:6] = Qx
    Q[3:6, 0:3] = Qx
    Q[3:6, 3:6] = sb2 * dt * np.eye(3)
    return Phi @ P @ Phi.T + Q


def warm_up() -> None:
    """Compile (or load from the on-disk cache) both kernels on zero inputs."""
    velocity_predict(np.zeros((12, 12)), np.zeros((12, 12)), np.eye(12), np.zeros(12), np.zeros((12, 12)),
                     np.zeros(3), np.zeros(3), 1e-3, 1e-6, 1e-9)
    attitude_covariance_predict(np.zeros((9, 9)), np.eye(3), 1e-3, 1e-6, 1e-9, 1.0, 1.0)
