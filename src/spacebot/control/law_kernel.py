"""Compiled reaction law, actuator map and rate limit (numba, cached on disk).

``reaction_law``, ``to_actuator_space`` (law.py) and the controller's rate limit were
some twenty numpy operations on 3- and 7-vectors per tick, ~1-3 us each. Here each is
one compiled function doing the numpy form's operations in their order (the matrix
products are the OpenBLAS routines numpy calls), so on this machine the values are the
numpy form's bit for bit (the sim bags did not change); test/test_control.py compares
them.

    f_t = -k_c (p_tc - p_tc_d) - d_c v_c,  v_c = Gamma[0:3] nu      (35a, 9)
        (with a CoM speed limit v_max > 0 and k_c |p_tc_d - p_tc| > d_c v_max:
         f_t = d_c (v_max e_hat - v_c), e_hat along p_tc_d - p_tc)
    m_c = -2 k_att eta eps - d_att omega_b                          (35b)
    tau* = -k_q (q - q_d) - d_q (qdot - qdot_d)                     (35b)
    f_b = R_tb^T f_t,  m_b = [p_bc]^ f_b + m_c,  tau = Jv_bar_arm^T f_b + tau*   (11)
    rate limit: prev + clip(x - prev, -d, d)
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ..model.jit_util import maximum, minimum, quat_error, skew


@njit(cache=True)
def reaction_terms(has_target, p_tc, p_tc_d, Gamma, nu, k_c, d_c, v_max, eps, eta, k_att, d_att, omega_b,
                   kq, dq, q, q_d, qdot, qdot_d):
    """(f_t [N] in T, m_c [N m] in C, tau* [N m]) of eqs. (35a)-(35b); f_t = 0 when not
    has_target (the CoM left free; p_tc_d is then not read). v_max [m/s] > 0: (35a) as
    the velocity loop d_c (v_ref - v_c), v_ref = k_c (p_tc_d - p_tc) / d_c, with v_ref
    clipped to v_max in norm (law.reaction_law); unclipped, (35a) as written, bit for
    bit. v_max = 0: no limit."""
    if has_target:
        v_c = np.ascontiguousarray(Gamma[0:3, :]) @ nu
        f_t = -k_c * (p_tc - p_tc_d) - d_c * v_c
        if v_max > 0.0:
            e = p_tc_d - p_tc
            n_e = np.sqrt(e @ e)
            if k_c * n_e > d_c * v_max:
                f_t = d_c * ((v_max / n_e) * e - v_c)
    else:
        f_t = np.zeros(3)
    m_c = -2.0 * k_att * eta * eps - d_att * omega_b
    tau_star = -kq * (q - q_d) - dq * (qdot - qdot_d)
    return f_t, m_c, tau_star


@njit(cache=True)
def actuator_map(R_tb, p_bc, Jv_bar_arm, f_t, m_c, tau_star):
    """Eq. (11): (f_b, m_b in B, about B; tau) from (f_t, m_c, tau*)."""
    f_b = R_tb.T @ f_t
    m_b = skew(p_bc) @ f_b + m_c
    tau = Jv_bar_arm.T @ f_b + tau_star
    return f_b, m_b, tau


@njit(cache=True)
def rate_limited(x, prev, d):
    """prev + clip(x - prev, -d, d), element by element."""
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        out[i] = prev[i] + min(max(x[i] - prev[i], -d), d)
    return out


@njit(cache=True)
def reaction_command(has_target, p_tc, p_tc_d, Gamma, nu, k_c, d_c, v_max, quat_tb, quat_d, k_att, d_att, omega_b,
                     kq, dq, q, q_d, qdot, qdot_d, R_tb, p_bc, Jv_bar, arm_cols, has_last, last_f, last_m,
                     last_tau, d_f, d_m, d_tau):
    """The controller's command in one call: the quaternion error of eq. (35b) (quat_d^*
    quat_tb, jit_util.quat_error), :func:`reaction_terms`, :func:`actuator_map` (with
    Jv_bar's arm columns, in the Fortran order law.to_actuator_space passes) and, when
    has_last, :func:`rate_limited` of (f_b, m_b, tau) against the last command with
    steps d_f [N], d_m [N m], d_tau [N m] -- the same kernels on the same values."""
    e = quat_error(quat_d, quat_tb)
    eps = e[0:3].copy()
    f_t, m_c, tau_star = reaction_terms(has_target, p_tc, p_tc_d, Gamma, nu, k_c, d_c, v_max, eps, e[3], k_att, d_att,
                                        omega_b, kq, dq, q, q_d, qdot, qdot_d)
    f_b, m_b, tau = actuator_map(R_tb, p_bc, np.asfortranarray(Jv_bar[:, arm_cols]), f_t, m_c, tau_star)
    if has_last:
        return rate_limited(f_b, last_f, d_f), rate_limited(m_b, last_m, d_m), rate_limited(tau, last_tau, d_tau)
    return f_b, m_b, tau


@njit(cache=True)
def nominal_rates(J, p_te, p_tj, p_tc, R_tb, Jv_bar, arm_cols, v_cols, p_ce_d, v_ce_d, e_R, ik_gain, ik_damping,
                  q_ref, q, dt, q_band):
    """The nominal controller's resolved rates (law.NominalController.setpoint) after its
    pinocchio calls, in one call: the numpy form's operations in their order.

    J: the end effector's joint Jacobian (6 x nv, LOCAL_WORLD_ALIGNED, of joint j at
    p_tj); p_te: the end-effector point, p_tc the CoM [m] in T; the circumcentroidal
    Jacobian J_plus = [J_v,e[arm] - R_tb Jv_bar_arm; J_w,e[arm]] (eq. 62); p_ce_d,
    v_ce_d the task's point and velocity relative to the CoM, e_R = log3(R0 R_te^T);
    damped least squares
        qdot_ref = J_plus^T (J_plus J_plus^T + ik_damping E)^-1 xdot,
        xdot = [v_ce_d + ik_gain (p_ce_d - p_ce); ik_gain e_R],
    and the integrated reference kept within q_band [rad] of the measured joints.
    Returns (q_ref, qdot_ref)."""
    r = p_te - p_tj
    Jw = np.ascontiguousarray(J[3:6, :])
    Je = np.vstack((J[0:3, :] - skew(r) @ Jw, J[3:6, :]))        # velocity of the EE point
    Jv_arm = np.ascontiguousarray(Jv_bar[:, arm_cols])
    J_plus = np.vstack((np.ascontiguousarray(Je[0:3][:, v_cols]) - R_tb @ Jv_arm,
                        np.ascontiguousarray(Je[3:6][:, v_cols])))
    e_p = p_ce_d - (p_te - p_tc)
    xdot = np.empty(6)
    xdot[0:3] = v_ce_d + ik_gain * e_p
    xdot[3:6] = ik_gain * e_R
    A = J_plus @ np.asfortranarray(J_plus.T) + ik_damping * np.eye(6)
    qdot_ref = np.asfortranarray(J_plus.T) @ np.linalg.solve(A, xdot)
    q_new = q_ref + dt * qdot_ref
    # q + clip(q_new - q, -q_band, q_band), a NaN kept as numpy's clip keeps it
    out = np.empty_like(q)
    for i in range(q.shape[0]):
        out[i] = q[i] + minimum(maximum(q_new[i] - q[i], -q_band), q_band)
    return out, qdot_ref


def warm_up() -> None:
    """Compile (or load from the on-disk cache) the kernels on zeros."""
    z3, z2, q0 = np.zeros(3), np.zeros(2), np.array([0.0, 0.0, 0.0, 1.0])
    reaction_terms(True, z3, z3, np.zeros((3, 8)), np.zeros(8), 1.0, 1.0, 0.0, z3, 1.0, 1.0, 1.0, z3,
                   z2, z2, z2, z2, z2, z2)
    actuator_map(np.eye(3), z3, np.asfortranarray(np.zeros((3, 2))), z3, z3, z2)
    rate_limited(z3, z3, 1.0)
    reaction_command(True, z3, z3, np.zeros((3, 8)), np.zeros(8), 1.0, 1.0, 0.0, q0, q0, 1.0, 1.0, z3, z2, z2, z2, z2,
                     z2, z2, np.eye(3), z3, np.zeros((3, 2)), np.arange(2), True, z3, z3, z2, 1.0, 1.0, 1.0)
    nominal_rates(np.zeros((6, 8)), z3, z3, z3, np.eye(3), np.zeros((3, 2)), np.arange(2),
                  np.arange(6, 8), z3, z3, z3, 1.0, 0.1, z2, z2, 0.005, 0.05)
