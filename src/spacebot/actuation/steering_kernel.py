"""Compiled VSCMG steering law (numba, cached on disk): ``VscmgSteering.command``.

The steering law (allocation.py's module docstring; paper eqs. 67-71) is some forty
numpy operations on 3 x k and 3 x 3 arrays; at ~1-2 us each they cost ~0.2 ms a tick,
the allocator's largest share. Here they are one compiled function. The formulas are those
of ``VscmgSteering.matrices`` and ``VscmgSteering.manipulability_gradient``:

    U_s, U_t = cos(gamma) s0 + sin(gamma) t0, cos(gamma) t0 - sin(gamma) s0     (per unit)
    C = U_t (d (U_s^T w)) + U_s (d (U_t^T w)) + U_t I_ws omega_w + [w]^ U_g I_cg   (69, 71)
    D = U_s I_ws                                                                 (70)
    G = [C D],  lambda = l0 h^2 exp(-mu det(G G^T) / h^6)  (h = I_ws omega_nominal)
    x = G^T (G G^T + lambda E)^-1 (-(m_b + [w]^ U_s I_ws omega_w))
        + (E - G^# G) z                                                          (67)

with z the null motion (wheel speeds to nominal, the normalised gradient of the CMG
manipulability det(C0 C0^T), C0 = U_t diag(I_ws omega_w)), then the rate and torque
limits. The kernel is the numpy form's operations in their order (numba's matrix
products and LAPACK calls are the same OpenBLAS routines numpy calls), so on this
machine it gives the numpy form's values bit for bit (the sim bags did not change);
``test/test_control.py`` compares the two to rounding.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..model.jit_util import skew as _skew


@njit(cache=True)
def steering_command(m_b, omega_b, gamma, omega_w, g_b, s0_b, t0_b, I_ws, I_cs, I_ct, I_cg,
                     nominal_speed, h2, h6, l0, mu, wheel_gain, null_gain, rate_limit, wheel_torque_limit,
                     gamma_dot, omega_w_dot):
    """Eq. (67) with the SR inverse and null motion (module docstring) into gamma_dot
    (k,) [rad/s] and omega_w_dot (k,) [rad/s^2]. g_b, s0_b, t0_b: (k, 3) unit axes in B;
    inertias [kg m^2]; h2, h6: (I_ws nominal_speed)^2 and ^6 (Python's powers: numba's
    integer powers round differently); limits [rad/s], [N m]."""
    k = gamma.shape[0]
    # VscmgParams.axes
    c, s = np.cos(gamma).reshape(k, 1), np.sin(gamma).reshape(k, 1)
    u_s = c * s0_b + s * t0_b
    u_t = c * t0_b - s * s0_b
    U_g, U_s, U_t = np.ascontiguousarray(g_b.T), u_s.T, u_t.T
    # VscmgSteering.matrices
    d = I_cs - I_ct
    W = U_t * (d * (U_s.T @ omega_b)) + U_s * (d * (U_t.T @ omega_b))          # (71)
    C = W + U_t * (I_ws * omega_w) + _skew(omega_b) @ U_g * I_cg               # (69)
    D = U_s * I_ws                                                             # (70)
    G = np.hstack((C, D))
    rhs = -(m_b + _skew(omega_b) @ (U_s @ (I_ws * omega_w)))
    GGt = G @ G.T
    lam = l0 * h2 * np.exp(-mu * np.linalg.det(GGt) / h6)
    # (numpy's inv is LAPACK's gesv on the identity: the same as this solve)
    Gsr = G.T @ np.linalg.solve(GGt + lam * np.eye(3), np.eye(3))
    x = Gsr @ rhs
    z = np.zeros(2 * k)
    if wheel_gain > 0:
        z[k:] = wheel_gain * (nominal_speed - omega_w)
    if null_gain > 0:
        # VscmgSteering.manipulability_gradient
        h = I_ws * omega_w
        C0 = U_t * h
        M = C0 @ C0.T
        S = np.linalg.solve(M, U_t)
        e = np.zeros(k)
        for i in range(k):
            e[i] = U_s[0, i] * S[0, i] + U_s[1, i] * S[1, i] + U_s[2, i] * S[2, i]
        grad = -2.0 * np.linalg.det(M) * (h * h) * e
        nrm = np.sqrt(grad @ grad)
        if nrm > 0:
            z[:k] = null_gain * grad / nrm
    x = x + (np.eye(2 * k) - Gsr @ G) @ z
    wlim = wheel_torque_limit / I_ws
    for i in range(k):
        gamma_dot[i] = min(max(x[i], -rate_limit), rate_limit)
        omega_w_dot[i] = min(max(x[k + i], -wlim), wlim)


def warm_up() -> None:
    """Compile (or load from the on-disk cache) the kernel on a tiny cluster (three units,
    gimbal axes along B's axes)."""
    g = np.eye(3)
    s0 = np.ascontiguousarray(np.roll(g, 1, axis=1))
    steering_command(np.ones(3), np.zeros(3), np.zeros(3), np.ones(3), g, s0, np.cross(g, s0),
                     1.0, 2.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.1, 0.1, 0.1, 1.0, 1.0, np.zeros(3), np.zeros(3))
