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
def _cost_gradient(A, b, x):
    """(0.5 |A x - b|^2, A^T (A x - b))."""
    r = np.dot(A, x) - b
    return 0.5 * np.dot(r, r), np.dot(A.T, r)


@njit(cache=True)
def _free_solution(A, b, x, on_bound, free):
    """The least-squares solution on the variables ``free``, the others held at x:
    scipy's lstsq(A[:, free], b - A (x * active)) with numpy's rcond=None (eps max(m,
    k)); empty when none is free (numpy's lstsq returns that, numba's refuses)."""
    m, k = A.shape[0], free.shape[0]
    if k == 0:
        return np.empty(0)
    b_free = b - np.dot(A, x * (on_bound != 0))
    A_free = np.empty((m, k))
    for j in range(k):
        A_free[:, j] = A[:, free[j]]
    return np.linalg.lstsq(A_free, b_free, rcond=np.finfo(np.float64).eps * max(m, k))[0]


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
    cost, g = _cost_gradient(A, b, x)
    iteration = 0
    # initialization loop: free variables' least squares until it is feasible
    free = np.nonzero(on_bound == 0)[0]
    while free.shape[0] > 0:
        iteration += 1
        z = _free_solution(A, b, x, on_bound, free)
        keep = np.empty(free.shape[0], np.bool_)      # the free variables z keeps in bounds
        for j in range(free.shape[0]):
            i = free[j]
            keep[j] = False
            if z[j] < lb[i]:
                x[i] = lb[i]
                on_bound[i] = -1.0
            elif z[j] > ub[i]:
                x[i] = ub[i]
                on_bound[i] = 1.0
            else:
                x[i] = z[j]
                keep[j] = True
        cost, g = _cost_gradient(A, b, x)
        if keep.all():
            break
        free = free[keep]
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
            z = _free_solution(A, b, x, on_bound, free)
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
        cost_new, g = _cost_gradient(A, b, x)
        if cost - cost_new < tol * cost:
            status = 2
        cost = cost_new
        optimality = _kkt_optimality(g, on_bound)
    return x


def warm_up() -> None:
    """Compile (or load from the on-disk cache) the solver on a small problem that
    runs both of its loops."""
    A = np.ascontiguousarray(np.vstack([np.eye(3), -np.eye(3)]) @ np.array([[1.0, -1.0, 0.5], [0.2, 1.0, 0.0],
                                                                           [0.0, 0.3, 1.0]]))
    bvls(A, np.array([1.0, -2.0, 3.0, 0.5, 0.1, -1.0]), np.zeros(3), np.full(3, 1.0), 1e-10)
