"""Compiled per-sample arithmetic of the momentum observer (numba, cached on disk).

The observer's sample (observer/residuals.py) is two pinocchio calls (crba, the Coriolis
matrix) and some forty 3- to 21-element vector operations around them. As numpy calls
those cost ~1-2 us each, most of the observer's time; here they are two compiled loops.
The formulas are those of residuals.py's module docstring and ``MomentumObserver.momenta``
(eqs. 9-11, 20c, 72-73); ``test/test_observer.py`` checks the kernels against the numpy
forms of RobotModel (com_terms, mass_matrix) and against finite differences.

Conventions: ``M_u`` is pinocchio's crba output, of which only the upper triangle is
read (crba does not fill the lower one); ``nu`` = [v_b, omega_b, qdot, gamma_dot,
omega_w] in the model's DoF order; ``arm`` the arm's velocity indices.

Layout of the terms vector (n arm joints): h_c [0:3], h_j [3:3+n], h_t [3+n:6+n],
gyro_r [6+n:9+n], dTdq [9+n:9+2n], m_thr_c [9+2n:12+2n], tau_star [12+2n:12+3n],
f_t [12+3n:15+3n].
"""
from __future__ import annotations

import numpy as np
from numba import njit


def term_slices(n: int) -> dict:
    """Name -> slice of the terms vector for n arm joints (see the module docstring)."""
    sizes = [("h_c", 3), ("h_j", n), ("h_t", 3), ("gyro_r", 3), ("dTdq", n), ("m_thr_c", 3),
             ("tau_star", n), ("f_t", 3)]
    out, k = {}, 0
    for name, size in sizes:
        out[name] = slice(k, k + size)
        k += size
    return out


@njit(cache=True)
def _rotation(quat, R):
    """R <- rotation matrix of the unit quaternion (x, y, z, w)."""
    x, y, z, w = quat[0], quat[1], quat[2], quat[3]
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - z * w)
    R[0, 2] = 2.0 * (x * z + y * w)
    R[1, 0] = 2.0 * (x * y + z * w)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - x * w)
    R[2, 0] = 2.0 * (x * z - y * w)
    R[2, 1] = 2.0 * (y * z + x * w)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True)
def com_velocity(M_u, quat, nu, R, p_bc, v_c, nu_bar):
    """Eq. (9) from crba's M: fills R (R_tb), p_bc (CoM in B), v_c (CoM velocity in T,
    from the velocity estimate) and nu_bar (nu with v_b replaced by the v_bar_b that puts
    the CoM at rest, v_c = 0). Returns the total mass m.

    m = M[0, 0]; M[0:3, 3:6] = -m [p_bc]^; Jv_bar = M[0:3, 6:] / m (eq. 10);
    v_c = R (v_b + omega_b x p_bc + Jv_bar nu[6:]); v_bar_b = p_bc x omega_b - Jv_bar nu[6:]."""
    m = M_u[0, 0]
    p_bc[0] = -M_u[2, 4] / m
    p_bc[1] = -M_u[0, 5] / m
    p_bc[2] = -M_u[1, 3] / m
    _rotation(quat, R)
    nv = nu.shape[0]
    jq = np.zeros(3)
    for i in range(3):
        s = 0.0
        for j in range(6, nv):
            s += M_u[i, j] * nu[j]
        jq[i] = s / m
    w0, w1, w2 = nu[3], nu[4], nu[5]
    c0 = w1 * p_bc[2] - w2 * p_bc[1]          # omega_b x p_bc
    c1 = w2 * p_bc[0] - w0 * p_bc[2]
    c2 = w0 * p_bc[1] - w1 * p_bc[0]
    vb0, vb1, vb2 = nu[0] + c0 + jq[0], nu[1] + c1 + jq[1], nu[2] + c2 + jq[2]
    for i in range(3):
        v_c[i] = R[i, 0] * vb0 + R[i, 1] * vb1 + R[i, 2] * vb2
    for j in range(nv):
        nu_bar[j] = nu[j]
    nu_bar[0] = -c0 - jq[0]
    nu_bar[1] = -c1 - jq[1]
    nu_bar[2] = -c2 - jq[2]
    return m


@njit(cache=True)
def momentum_terms(M_u, C, nu_bar, R, p_bc, m, v_c, arm, tau, f_thr_b, m_thr_b, out):
    """The terms of one sample (module docstring layout) into ``out``:
    p_bar = M nu_bar (h_c its angular part, eq. 73; h_j its arm part, eq. 20c),
    h_t = m v_c, gyro_r = -omega_b x h_c (eq. 72), dTdq = (C^T nu_bar)_arm (eq. 20c),
    m_thr_c = m_thr_b - p_bc x f_thr_b, tau_star = tau - Jv_arm^T f_thr_b (eq. 11),
    f_t = R_tb f_thr_b."""
    nv = nu_bar.shape[0]
    n = arm.shape[0]
    hc = np.zeros(3)
    for a in range(3):
        i = 3 + a
        s = 0.0
        for j in range(nv):
            s += (M_u[i, j] if j >= i else M_u[j, i]) * nu_bar[j]
        hc[a] = s
        out[a] = s
    for k in range(n):
        i = arm[k]
        s = 0.0
        for j in range(nv):
            s += (M_u[i, j] if j >= i else M_u[j, i]) * nu_bar[j]
        out[3 + k] = s
    o = 3 + n
    for a in range(3):
        out[o + a] = m * v_c[a]
    o += 3
    w0, w1, w2 = nu_bar[3], nu_bar[4], nu_bar[5]
    out[o] = -(w1 * hc[2] - w2 * hc[1])
    out[o + 1] = -(w2 * hc[0] - w0 * hc[2])
    out[o + 2] = -(w0 * hc[1] - w1 * hc[0])
    o += 3
    for k in range(n):
        c = arm[k]
        s = 0.0
        for j in range(nv):
            s += nu_bar[j] * C[j, c]
        out[o + k] = s
    o += n
    out[o] = m_thr_b[0] - (p_bc[1] * f_thr_b[2] - p_bc[2] * f_thr_b[1])
    out[o + 1] = m_thr_b[1] - (p_bc[2] * f_thr_b[0] - p_bc[0] * f_thr_b[2])
    out[o + 2] = m_thr_b[2] - (p_bc[0] * f_thr_b[1] - p_bc[1] * f_thr_b[0])
    o += 3
    for k in range(n):
        c = arm[k]
        out[o + k] = tau[k] - (M_u[0, c] * f_thr_b[0] + M_u[1, c] * f_thr_b[1] + M_u[2, c] * f_thr_b[2]) / m
    o += n
    for a in range(3):
        out[o + a] = R[a, 0] * f_thr_b[0] + R[a, 1] * f_thr_b[1] + R[a, 2] * f_thr_b[2]


@njit(cache=True)
def residual_update(m, m0, dt, a_m, a_t, a_f, has_extra, extra_f, extra_m, extra_tau, r_m, r_tau, r_f):
    """Eq. (21), the exact first-order filter over one interval of ``dt`` [s], in place
    on the residuals r_m (3), r_tau (n), r_f (3): r <- a r + (1 - a) x, with a =
    exp(-gain dt) per residual (computed by the caller) and x the mean external term
    over the interval from the terms vectors m0 (its start) and m (its end; module
    docstring layout):

    x_m = (h_c - h_c0) / dt - (gyro_r0 + gyro_r) / 2 - m_thr_c,
    x_tau = (h_j - h_j0) / dt - (dTdq0 + dTdq) / 2 - tau_star,
    x_f = (h_t - h_t0) / dt - f_t,

    less the wrist wrench's terms (extra_f, extra_m, extra_tau) when ``has_extra``.
    residuals.py's numpy form of it, element by element in the same order: the same
    values bit for bit (test_observer)."""
    n = r_tau.shape[0]
    g, dT, mt, ts, ft, ht = 6 + n, 9 + n, 9 + 2 * n, 12 + 2 * n, 12 + 3 * n, 3 + n
    b_m, b_t, b_f = 1.0 - a_m, 1.0 - a_t, 1.0 - a_f
    for a in range(3):
        x = (m[a] - m0[a]) / dt - 0.5 * (m0[g + a] + m[g + a]) - m[mt + a]
        if has_extra:
            x = x - extra_m[a]
        r_m[a] = a_m * r_m[a] + b_m * x
    for k in range(n):
        x = (m[3 + k] - m0[3 + k]) / dt - 0.5 * (m0[dT + k] + m[dT + k]) - m[ts + k]
        if has_extra:
            x = x - extra_tau[k]
        r_tau[k] = a_t * r_tau[k] + b_t * x
    for a in range(3):
        x = (m[ht + a] - m0[ht + a]) / dt - m[ft + a]
        if has_extra:
            x = x - extra_f[a]
        r_f[a] = a_f * r_f[a] + b_f * x


def warm_up() -> None:
    """Compile (or load from the on-disk cache) the kernels on tiny inputs."""
    nv, n = 8, 2
    M = np.eye(nv)
    M[0, 0] = M[1, 1] = M[2, 2] = 2.0
    quat = np.array([0.0, 0.0, 0.0, 1.0])
    nu, R, p, v, nb = np.zeros(nv), np.zeros((3, 3)), np.zeros(3), np.zeros(3), np.zeros(nv)
    m = com_velocity(M, quat, nu, R, p, v, nb)
    momentum_terms(M, np.zeros((nv, nv)), nb, R, p, m, v, np.array([6, 7], np.int64), np.zeros(n),
                   np.zeros(3), np.zeros(3), np.zeros(15 + 3 * n))
    residual_update(np.zeros(15 + 3 * n), np.zeros(15 + 3 * n), 0.005, 0.9, 0.9, 0.9, False, np.zeros(3),
                    np.zeros(3), np.zeros(n), np.zeros(3), np.zeros(n), np.zeros(3))
