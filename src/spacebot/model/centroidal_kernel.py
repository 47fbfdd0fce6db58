"""Compiled centroidal quantities from the joint-space inertia (numba, cached on disk).

``RobotModel.centroidal`` needs, after pinocchio's crba, some twenty numpy operations
on blocks of M (eqs. 9-15, 33); at a few microseconds each they were most of its ~80 us,
paid by the controller, the mode switcher and the isolator every tick. Here they are one
compiled function doing the same operations in the same order: numba's matrix products
and solves are the same OpenBLAS and LAPACK routines numpy calls, so on this machine the
values are numpy's bit for bit (the sim bags did not change). ``test/test_model.py``
checks the results against pinocchio's momentum and kinetic energy and eq. (13).

With M = [[m E, M_tr, M_tm], [M_tr^T, M_r, M_rm], [M_tm^T, M_rm^T, M_m]] (B frame;
M_tr = -m [p_bc]^):

    Jv_bar = M_tm / m                                           (10)
    I_c = M_r - M_tr^T M_tr / m                                 (inertia about C, in C)
    Jw_bar = I_c^-1 (M_rm - M_tr^T M_tm / m)                    (14)
    Mm_tilde = M_m - M_tm^T M_tm / m                            (15)
    Gamma = [[R_tb, -R_tb [p_bc]^, R_tb Jv_bar], [0, E, 0], [0, 0, E]]   (9)
    M_star = [[I_c, I_c Jw_bar], [(I_c Jw_bar)^T, Mm_tilde]]    (33)
    p_tc = p_tb + R_tb p_bc
"""
from __future__ import annotations

import numpy as np
from numba import njit

from . import jit_util
from .jit_util import skew as _skew


@njit(cache=True)
def _com_frame(M, R, p_tb):
    """(m, p_tc, p_bc, Gamma, Jv_bar, M_tr, M_tm) of the module docstring from R = R_tb,
    p_tb [m] and M's first three rows, which are in crba's upper triangle (M itself, or
    that triangle)."""
    m = M[0, 0]
    M_tr = np.ascontiguousarray(M[0:3, 3:6])
    p_bc = -np.array([M_tr[2, 1], M_tr[0, 2], M_tr[1, 0]]) / m
    M_tm = np.ascontiguousarray(M[0:3, 6:])
    Jv_bar = M_tm / m
    n = M.shape[0] - 6
    Gamma = np.eye(6 + n)
    Gamma[0:3, 0:3] = R
    Gamma[0:3, 3:6] = -R @ _skew(p_bc)
    Gamma[0:3, 6:] = R @ Jv_bar
    p_tc = p_tb + R @ p_bc
    return m, p_tc, p_bc, Gamma, Jv_bar, M_tr, M_tm


@njit(cache=True)
def centroidal_terms(M, R, p_tb):
    """(m, p_tc, p_bc, Gamma, Jv_bar, Jw_bar, Mm_tilde, I_c, M_star) of the module
    docstring from the symmetric M (6+n, 6+n), R = R_tb and p_tb [m]."""
    m, p_tc, p_bc, Gamma, Jv_bar, M_tr, M_tm = _com_frame(M, R, p_tb)
    M_r, M_rm, M_m = M[3:6, 3:6], M[3:6, 6:], M[6:, 6:]
    M_trT = np.ascontiguousarray(M_tr.T)
    I_c = M_r - M_trT @ M_tr / m
    Jw_bar = np.linalg.solve(I_c, M_rm - M_trT @ M_tm / m)
    Mm_tilde = M_m - np.ascontiguousarray(M_tm.T) @ M_tm / m
    n = M.shape[0] - 6
    M_star = np.empty((3 + n, 3 + n))
    M_star[0:3, 0:3] = I_c
    IJ = I_c @ Jw_bar
    M_star[0:3, 3:] = IJ
    M_star[3:, 0:3] = IJ.T
    M_star[3:, 3:] = Mm_tilde
    return m, p_tc, p_bc, Gamma, Jv_bar, Jw_bar, Mm_tilde, I_c, M_star


@njit(cache=True)
def com_frame_from_crba(M_up, q):
    """(R_tb, m, p_tc, p_bc, Gamma, Jv_bar) at the configuration q (its base position and
    attitude quaternion, normalised here) from crba's upper triangle M_up: what
    :func:`centroidal_from_crba` gives of them, the same operations (RobotModel.com_frame:
    the controller's need, without eqs. 14, 15 and 33 or the symmetric copy of M)."""
    R = jit_util.quat_to_rotation(jit_util.quat_normalized(q[3:7].copy()))
    m, p_tc, p_bc, Gamma, Jv_bar, _, _ = _com_frame(M_up, R, q[0:3].copy())
    return R, m, p_tc, p_bc, Gamma, Jv_bar


@njit(cache=True)
def symmetric_from_upper(M_up):
    """M (C order) from crba's upper triangle, its strict lower triangle copied from it."""
    n = M_up.shape[0]
    M = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            M[i, j] = M_up[i, j] if i <= j else M_up[j, i]
    return M


@njit(cache=True)
def centroidal_from_crba(M_up, q):
    """(M, R_tb, m, p_tc, p_bc, Gamma, Jv_bar, Jw_bar, Mm_tilde, I_c, M_star) at the
    configuration q (its base position and attitude quaternion, normalised here) from
    crba's upper triangle M_up: :func:`symmetric_from_upper`, the quaternion's rotation
    (jit_util: pinocchio's normalized().toRotationMatrix()) and :func:`centroidal_terms`
    in one call."""
    M = symmetric_from_upper(M_up)
    R = jit_util.quat_to_rotation(jit_util.quat_normalized(q[3:7].copy()))
    m, p_tc, p_bc, Gamma, Jv_bar, Jw_bar, Mm_tilde, I_c, M_star = centroidal_terms(M, R, q[0:3].copy())
    return M, R, m, p_tc, p_bc, Gamma, Jv_bar, Jw_bar, Mm_tilde, I_c, M_star


def warm_up() -> None:
    """Compile (or load from the on-disk cache) the kernel on a point-mass-like M, and
    the quaternion helpers that RobotModel and the stages call (jit_util)."""
    M = np.eye(8)
    centroidal_terms(M, np.eye(3), np.zeros(3))
    centroidal_from_crba(M, np.r_[np.zeros(6), 1.0, np.zeros(1)])
    com_frame_from_crba(M, np.r_[np.zeros(6), 1.0, np.zeros(1)])
    jit_util.warm_up()
