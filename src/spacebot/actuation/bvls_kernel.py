"""Compiled bounded-variable least squares for the thruster allocation (numba, cached).

``scipy.optimize.lsq_linear(A, b, bounds=(lb, ub), method="bvls")`` for a dense A, its
exact least-squares start and scipy's BVLS (Stark and Parker 1995; scipy
``optimize/_lsq/bvls.py``), step for step: the same least-squares solves (LAPACK
gelsd, with scipy's rcond: machine precision for the start, eps max(m, k) in the
loops), the same products and the same tests in the same order, so the same answer
bit for bit (``test/test_control.py`` compares them over random problems of the
allocator's shape). scipy's Python costs ~0.25 ms a solve in a loop and ~0.8 ms once
per PWM period in a tick (the allocation runs at every PWM period start); compiled it
is a few tens of microseconds. Only the solution is returned: the allocator reads
nothing else of scipy's result.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _kkt_optimality(g, on_bound):
    """The largest violation of the KKT conditions (bvls.compute_kkt_optimality)."""
    g_kkt = g * on_bound
    for i in range(g.shape[0]):
        if on_bound[i] == 0:
            g_kkt[i] = abs(g[i])
    return np.max(g_kkt)


@njit(cache=True)
def bvls(A, b, lb, ub, tol):
    """argmin ||A x - b|| subject to lb <= x <= ub (A dense, m x n, C-contiguous):
    ``lsq_linear(..., method="bvls", tol=tol).x``."""
    m, n = A.shape
    if b.shape[0] != m or lb.shape[0] != n or ub.shape[0] != n:
        # (compiled code does not check indices: a short array would be read past its end)
        raise ValueError("bvls: b must have A's rows, lb and ub its columns")
    x_lsq = np.linalg.lstsq(A, b, rcond=-1.0)[0]
    inside = True
    for i in range(n):
        if not (x_lsq[i] >= lb[i] and x_lsq[i] <= ub[i]):
            inside = False
    if inside:
        return x_lsq
    x = x_lsq.copy()
    on_bound = np.zeros(n)
    for i in range(n):
        if x[i] <= lb[i]:
            x[i] = lb[i]
            on_bound[i] = -1.0
    for i in range(n):
        if x[i] >= ub[i]:
            x[i] = ub[i]
            on_bound[i] = 1.0
    r = np.dot(A, x) - b
    cost = 0.5 * np.dot(r, r)
    g = np.dot(A.T, r)
    iteration = 0
    # initialization loop: free variables' least squares until it is feasible
    free = np.nonzero(on_bound == 0)[0]
    while free.shape[0] > 0:
        iteration += 1
        held = x * (on_bound != 0)
        b_free = b - np.dot(A, held)
        A_free = np.empty((m, free.shape[0]))
        for j in range(free.shape[0]):
            A_free[:, j] = A[:, free[j]]
        # (numpy's rcond=None, which scipy's loops use: eps * max(m, k))
        z = np.linalg.lstsq(A_free, b_free, rcond=np.finfo(np.float64).eps * max(m, free.shape[0]))[0]
        any_v = False
        for j in range(free.shape[0]):
            i = free[j]
            if z[j] < lb[i]:
                x[i] = lb[i]
                on_bound[i] = -1.0
                any_v = True
            elif z[j] > ub[i]:
                x[i] = ub[i]
                on_bound[i] = 1.0
                any_v = True
            else:
                x[i] = z[j]
        r = np.dot(A, x) - b
        cost = 0.5 * np.dot(r, r)
        g = np.dot(A.T, r)
        if any_v:
            keep = np.empty(free.shape[0], np.bool_)
            for j in range(free.shape[0]):
                keep[j] = not (z[j] < lb[free[j]] or z[j] > ub[free[j]])
            free = free[keep]
        else:
            break
    max_iter = n + iteration
    optimality = _kkt_optimality(g, on_bound)
    status = -1
    for iteration in range(iteration, max_iter):
        if optimality < tol:
            status = 1
        if status != -1:
            break
        move_to_free = np.argmax(g * on_bound)
        on_bound[move_to_free] = 0.0
        while True:
            free = np.nonzero(on_bound == 0)[0]
            k = free.shape[0]
            x_free = np.empty(k)
            lb_free = np.empty(k)
            ub_free = np.empty(k)
            for j in range(k):
                x_free[j] = x[free[j]]
                lb_free[j] = lb[free[j]]
                ub_free[j] = ub[free[j]]
            held = x * (on_bound != 0)
            b_free = b - np.dot(A, held)
            A_free = np.empty((m, k))
            for j in range(k):
                A_free[:, j] = A[:, free[j]]
            # (no free variable left: numpy's lstsq returns the empty solution, numba's refuses)
            z = np.linalg.lstsq(A_free, b_free, rcond=np.finfo(np.float64).eps * max(m, k))[0] if k else np.empty(0)
            lbv = np.nonzero(z < lb_free)[0]
            ubv = np.nonzero(z > ub_free)[0]
            nv = lbv.shape[0] + ubv.shape[0]
            if nv > 0:
                v = np.empty(nv, np.int64)
                alphas = np.empty(nv)
                for j in range(lbv.shape[0]):
                    v[j] = lbv[j]
                    alphas[j] = lb_free[lbv[j]] - x_free[lbv[j]]
                for j in range(ubv.shape[0]):
                    v[lbv.shape[0] + j] = ubv[j]
                    alphas[lbv.shape[0] + j] = ub_free[ubv[j]] - x_free[ubv[j]]
                for j in range(nv):
                    alphas[j] = alphas[j] / (z[v[j]] - x_free[v[j]])
                i = np.argmin(alphas)
                i_free = v[i]
                alpha = alphas[i]
                x_free *= 1 - alpha
                x_free += alpha * z
                for j in range(k):
                    x[free[j]] = x_free[j]
                on_bound[free[i_free]] = -1.0 if i < lbv.shape[0] else 1.0
            else:
                for j in range(k):
                    x[free[j]] = z[j]
                break
        r = np.dot(A, x) - b
        cost_new = 0.5 * np.dot(r, r)
        cost_change = cost - cost_new
        if cost_change < tol * cost:
            status = 2
        cost = cost_new
        g = np.dot(A.T, r)
        optimality = _kkt_optimality(g, on_bound)
    return x


def warm_up() -> None:
    """Compile (or load from the on-disk cache) the solver on a small problem that
    runs both of its loops."""
    A = np.ascontiguousarray(np.vstack([np.eye(3), -np.eye(3)]) @ np.array([[1.0, -1.0, 0.5], [0.2, 1.0, 0.0],
                                                                           [0.0, 0.3, 1.0]]))
    bvls(A, np.array([1.0, -2.0, 3.0, 0.5, 0.1, -1.0]), np.zeros(3), np.full(3, 1.0), 1e-10)
