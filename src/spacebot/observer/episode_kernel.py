"""Compiled inner loops of the isolator's episode likelihood (numba, cached on disk).

The isolator (observer/isolation.py, class ``_Episode`` for the algebra) evaluates, at
every 200 Hz tick, the variable-projection cost of eq. (30) summed over the samples of
its evidence window, for 8 candidate links and a few trial points each: about a thousand
3x3 least-squares problems per tick. As numpy array code that is ~20 vectorised passes
over small stacks (~2 ms); as one compiled loop it is ~50 us. The formulas are those of
``Isolator._episode_eval``'s docstring; ``test/test_isolation.py`` checks them against
a direct least-squares evaluation and finite differences.

Arrays (all float64, C-contiguous): C (L, N, 13, 9) and c (L, N, 4, 3), the per-sample
polynomial coefficients of A^T A and A^T b in phi(p) = [1, p, p (x) p]; bb (N,) = b^T b;
Gfm, Gmm (L, N, 3, 3) and cm (L, N, 3), the Gram blocks of the moment columns.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, fastmath=False)
def _solve_sym3(a, rhs, inv, f):
    """inv <- a^-1 for a symmetric 3x3 stored row-major in a[0:9]; f <- inv @ rhs."""
    c00 = a[4] * a[8] - a[5] * a[5]
    c01 = a[2] * a[5] - a[1] * a[8]
    c02 = a[1] * a[5] - a[2] * a[4]
    c11 = a[0] * a[8] - a[2] * a[2]
    c12 = a[1] * a[2] - a[0] * a[5]
    c22 = a[0] * a[4] - a[1] * a[1]
    det = a[0] * c00 + a[1] * c01 + a[2] * c02
    inv[0], inv[1], inv[2] = c00 / det, c01 / det, c02 / det
    inv[3], inv[4], inv[5] = c01 / det, c11 / det, c12 / det
    inv[6], inv[7], inv[8] = c02 / det, c12 / det, c22 / det
    for i in range(3):
        f[i] = inv[3 * i] * rhs[0] + inv[3 * i + 1] * rhs[1] + inv[3 * i + 2] * rhs[2]


@njit(cache=True)
def _normal_equations(C, c, l, n, phi, AtA, Atb):
    for q in range(9):
        s = 0.0
        for r in range(13):
            s += phi[r] * C[l, n, r, q]
        AtA[q] = s
    for q in range(3):
        s = 0.0
        for r in range(4):
            s += phi[r] * c[l, n, r, q]
        Atb[q] = s


@njit(cache=True)
def _phi(p, phi):
    phi[0] = 1.0
    for i in range(3):
        phi[1 + i] = p[i]
        for j in range(3):
            phi[4 + 3 * i + j] = p[i] * p[j]


@njit(cache=True)
def episode_cost(C, c, bb, P, normals):
    """D (L, k) summed eq. (30) squared, and push (L, k) = sum_n n_out . f_n, at the trial
    points P (L, k, 3) with outward normals (L, k, 3)."""
    L, k = P.shape[0], P.shape[1]
    N = bb.shape[0]
    D = np.zeros((L, k))
    push = np.zeros((L, k))
    phi, AtA, Atb, inv, f = np.empty(13), np.empty(9), np.empty(3), np.empty(9), np.empty(3)
    for l in range(L):
        for j in range(k):
            _phi(P[l, j], phi)
            d, fs0, fs1, fs2 = 0.0, 0.0, 0.0, 0.0
            for n in range(N):
                _normal_equations(C, c, l, n, phi, AtA, Atb)
                _solve_sym3(AtA, Atb, inv, f)
                d += bb[n] - (Atb[0] * f[0] + Atb[1] * f[1] + Atb[2] * f[2])
                fs0 += f[0]
                fs1 += f[1]
                fs2 += f[2]
            D[l, j] = d
            push[l, j] = fs0 * normals[l, j, 0] + fs1 * normals[l, j, 1] + fs2 * normals[l, j, 2]
    return D, push


@njit(cache=True)
def episode_derivatives(C, c, bb, Gfm, Gmm, cm, P, normals, T):
    """At one point per link P (L, 3) with normals (L, 3) and surface tangents T (L, 3, 2):
    D (L,), push (L,), the gradient g (L, 2) and Kaufman's Gauss-Newton matrix H (L, 2, 2)
    along the tangents."""
    L, N = P.shape[0], bb.shape[0]
    D, push = np.zeros(L), np.zeros(L)
    g, H = np.zeros((L, 2)), np.zeros((L, 2, 2))
    phi, AtA, Atb, inv, f = np.empty(13), np.empty(9), np.empty(3), np.empty(9), np.empty(3)
    S = np.empty((3, 3))
    AmTA = np.empty((3, 3))
    AmTe = np.empty(3)
    v = np.empty((3, 2))
    fs = np.empty(3)
    Mv = np.empty((3, 2))
    W = np.empty((3, 2))
    IW = np.empty((3, 2))
    for l in range(L):
        p = P[l]
        _phi(p, phi)
        S[0, 0], S[0, 1], S[0, 2] = 0.0, -p[2], p[1]
        S[1, 0], S[1, 1], S[1, 2] = p[2], 0.0, -p[0]
        S[2, 0], S[2, 1], S[2, 2] = -p[1], p[0], 0.0
        fs[:] = 0.0
        for n in range(N):
            _normal_equations(C, c, l, n, phi, AtA, Atb)
            _solve_sym3(AtA, Atb, inv, f)
            D[l] += bb[n] - (Atb[0] * f[0] + Atb[1] * f[1] + Atb[2] * f[2])
            for i in range(3):
                fs[i] += f[i]
            # Am^T A = Gfm^T + Gmm [p]^ ; Am^T e = (Am^T A) f - cm
            for i in range(3):
                for j in range(3):
                    s = Gfm[l, n, j, i]
                    for q in range(3):
                        s += Gmm[l, n, i, q] * S[q, j]
                    AmTA[i, j] = s
            for i in range(3):
                AmTe[i] = AmTA[i, 0] * f[0] + AmTA[i, 1] * f[1] + AmTA[i, 2] * f[2] - cm[l, n, i]
            # v_t = t x f for the two tangents
            for t in range(2):
                a0, a1, a2 = T[l, 0, t], T[l, 1, t], T[l, 2, t]
                v[0, t] = a1 * f[2] - a2 * f[1]
                v[1, t] = a2 * f[0] - a0 * f[2]
                v[2, t] = a0 * f[1] - a1 * f[0]
                g[l, t] += 2.0 * (AmTe[0] * v[0, t] + AmTe[1] * v[1, t] + AmTe[2] * v[2, t])
            # H += 2 v^T (Gmm - AmTA (A^T A)^-1 AmTA^T) v
            for i in range(3):
                for t in range(2):
                    Mv[i, t] = Gmm[l, n, i, 0] * v[0, t] + Gmm[l, n, i, 1] * v[1, t] + Gmm[l, n, i, 2] * v[2, t]
                    W[i, t] = AmTA[0, i] * v[0, t] + AmTA[1, i] * v[1, t] + AmTA[2, i] * v[2, t]
            for i in range(3):
                for t in range(2):
                    IW[i, t] = inv[3 * i] * W[0, t] + inv[3 * i + 1] * W[1, t] + inv[3 * i + 2] * W[2, t]
            for a in range(2):
                for b in range(2):
                    s = 0.0
                    for i in range(3):
                        s += v[i, a] * Mv[i, b] - W[i, a] * IW[i, b]
                    H[l, a, b] += 2.0 * s
        push[l] = fs[0] * normals[l, 0] + fs[1] * normals[l, 1] + fs[2] * normals[l, 2]
    return D, push, g, H


# -- link surfaces: kind 0 = cylinder along z (lateral surface), 1 = box (faces) -------
@njit(cache=True)
def _box_axis(d, half):
    best, ax = -1.0, 0
    for i in range(3):
        v = abs(d[i]) / half[i]
        if v > best:
            best, ax = v, i
    return ax


@njit(cache=True)
def surface_project(kind, center, radius, hl, half, P):
    """Nearest surface point of each link (L) for points P (L, k, 3), link frames."""
    out = np.empty_like(P)
    d = np.empty(3)
    for l in range(P.shape[0]):
        for j in range(P.shape[1]):
            for i in range(3):
                d[i] = P[l, j, i] - center[l, i]
            if kind[l] == 0:
                rad = np.hypot(d[0], d[1])
                u0, u1 = (d[0] / rad, d[1] / rad) if rad > 1e-12 else (1.0, 0.0)
                out[l, j, 0] = center[l, 0] + u0 * radius[l]
                out[l, j, 1] = center[l, 1] + u1 * radius[l]
                out[l, j, 2] = center[l, 2] + min(max(d[2], -hl[l]), hl[l])
            else:
                ax = _box_axis(d, half[l])
                for i in range(3):
                    if i == ax:
                        v = half[l, i] if d[i] >= 0.0 else -half[l, i]
                    else:
                        v = min(max(d[i], -half[l, i]), half[l, i])
                    out[l, j, i] = center[l, i] + v
    return out


@njit(cache=True)
def surface_frame(kind, center, half, P):
    """(outward unit normals (L, k, 3), unit tangents (L, k, 3, 2)) at surface points P."""
    L, k = P.shape[0], P.shape[1]
    n = np.zeros((L, k, 3))
    T = np.zeros((L, k, 3, 2))
    d = np.empty(3)
    for l in range(L):
        for j in range(k):
            for i in range(3):
                d[i] = P[l, j, i] - center[l, i]
            if kind[l] == 0:
                rad = np.hypot(d[0], d[1])
                c0, c1 = (d[0] / rad, d[1] / rad) if rad > 1e-12 else (1.0, 0.0)
                n[l, j, 0], n[l, j, 1] = c0, c1
                T[l, j, 0, 0], T[l, j, 1, 0], T[l, j, 2, 1] = -c1, c0, 1.0
            else:
                ax = _box_axis(d, half[l])
                n[l, j, ax] = 1.0 if d[ax] >= 0.0 else -1.0
                t = 0
                for i in range(3):
                    if i != ax:
                        T[l, j, i, t] = 1.0
                        t += 1
    return n, T


@njit(cache=True)
def surface_entry(kind, center, radius, hl, half, O, Dv):
    """First point where each line O + t Dv (L, 3) (link frames, Dv unit) enters its
    link's solid moving along +Dv, and whether it hits; on a miss, the surface point
    nearest to the line (cylinder: the line's point nearest to the axis, on the lateral
    surface; box: the clipped point of the line nearest to the centre)."""
    L = O.shape[0]
    out = np.empty((L, 3))
    hit = np.zeros(L, np.bool_)
    o = np.empty(3)
    for l in range(L):
        d = Dv[l]
        for i in range(3):
            o[i] = O[l, i] - center[l, i]
        if kind[l] == 0:
            r, h = radius[l], hl[l]
            a = d[0] * d[0] + d[1] * d[1]
            t_in = np.inf
            if a > 1e-15:
                b = 2.0 * (o[0] * d[0] + o[1] * d[1])
                cc = o[0] * o[0] + o[1] * o[1] - r * r
                disc = b * b - 4.0 * a * cc
                if disc >= 0.0:
                    sq = np.sqrt(disc)
                    for t in ((-b - sq) / (2.0 * a), (-b + sq) / (2.0 * a)):
                        if abs(o[2] + t * d[2]) <= h + 1e-12 and t < t_in:
                            t_in = t
            if abs(d[2]) > 1e-15:
                for zc in (-h, h):
                    t = (zc - o[2]) / d[2]
                    x, y = o[0] + t * d[0], o[1] + t * d[1]
                    if x * x + y * y <= r * r + 1e-12 and t < t_in:
                        t_in = t
            if np.isfinite(t_in):
                hit[l] = True
                for i in range(3):
                    out[l, i] = center[l, i] + o[i] + t_in * d[i]
            else:
                t = -(o[0] * d[0] + o[1] * d[1]) / a if a > 1e-15 else 0.0
                x, y, z = o[0] + t * d[0], o[1] + t * d[1], o[2] + t * d[2]
                rad = np.hypot(x, y)
                u0, u1 = (x / rad, y / rad) if rad > 1e-12 else (1.0, 0.0)
                out[l, 0] = center[l, 0] + u0 * r
                out[l, 1] = center[l, 1] + u1 * r
                out[l, 2] = center[l, 2] + min(max(z, -h), h)
        else:
            t0, t1, inside = -np.inf, np.inf, True
            for i in range(3):
                if abs(d[i]) < 1e-15:
                    if abs(o[i]) > half[l, i]:
                        inside = False
                    continue
                ta, tb = (-half[l, i] - o[i]) / d[i], (half[l, i] - o[i]) / d[i]
                t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
            if inside and t0 <= t1:
                hit[l] = True
                for i in range(3):
                    out[l, i] = center[l, i] + o[i] + t0 * d[i]
            else:
                t = min(max(-(o[0] * d[0] + o[1] * d[1] + o[2] * d[2]), -10.0), 10.0)
                for i in range(3):
                    out[l, i] = center[l, i] + min(max(o[i] + t * d[i], -half[l, i]), half[l, i])
    return out, hit


def warm_up() -> None:
    """Compile (or load from the on-disk cache) every kernel on tiny inputs, so that the
    first alarm does not wait for the compiler (~10 s on a fresh checkout, then ~0.2 s
    to load). scripts/setup.sh calls it once; the isolator calls it when it is built."""
    L, N = 2, 2
    C = np.zeros((L, N, 13, 9))
    C[:, :, 0] = np.eye(3).ravel()
    c, bb = np.zeros((L, N, 4, 3)), np.zeros(N)
    G, cm = np.zeros((L, N, 3, 3)), np.zeros((L, N, 3))
    kind = np.array([0, 1], np.int64)
    center, radius, hl, half = np.zeros((L, 3)), np.ones(L), np.ones(L), np.ones((L, 3))
    P = surface_project(kind, center, radius, hl, half, np.full((L, 1, 3), 0.1))
    n, T = surface_frame(kind, center, half, P)
    episode_cost(C, c, bb, P, n)
    episode_derivatives(C, c, bb, G, G, cm, np.ascontiguousarray(P[:, 0]), np.ascontiguousarray(n[:, 0]),
                        np.ascontiguousarray(T[:, 0]))
    surface_entry(kind, center, radius, hl, half, np.zeros((L, 3)), np.tile([1.0, 0.0, 0.0], (L, 1)))
