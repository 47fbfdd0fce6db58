"""Compiled inner loops of the isolator's episode likelihood (numba, cached on disk).

The isolator (observer/isolation.py, class ``_Episode`` for the algebra) evaluates, at
every 200 Hz tick, the variable-projection cost of eq. (30) summed over the samples of
its evidence window, for 8 candidate links and a few trial points each: about a thousand
3x3 least-squares problems per tick. As numpy array code that is ~20 vectorised passes
over small stacks (~2 ms); as one compiled loop it is ~50 us. The formulas are those of
``Isolator._episode_eval``'s docstring; ``test/test_isolation.py`` checks them against
a direct least-squares evaluation and finite differences.

The rest of an isolator tick is compiled too, since its ~40 small numpy calls cost more
than the arithmetic (VI.C.1's alarm ticks, replayed: 1.7 -> 1.0 ms per tick):
``candidate_lines`` (this sample's eqs. 25-30 for every candidate, SVD by LAPACK as
numpy's), ``episode_sample`` (a sample's Gram blocks into the ring), ``episode_step``
(one Gauss-Newton iteration with its line search) and ``whitening``. Tests check each
against its numpy form.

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
    # A^T A is symmetric and _solve_sym3 reads its upper triangle only (0 1 2 / 4 5 / 8)
    for q in (0, 1, 2, 4, 5, 8):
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


@njit(cache=True, error_model="numpy")
def episode_step(C, c, bb, Gfm, Gmm, cm, kind, center, radius, hl, half, points, entries,
                 line_search, max_step):
    """One Gauss-Newton iteration of every link's D_L on its surface (``Isolator.
    _episode_step``): from P0 (``points``, or ``entries`` where a link has none yet), the
    damped step H dx = -g along the tangents, clipped to ``max_step`` [m], tried at the
    ``line_search`` fractions (projected on the surface) and against this sample's entry
    point; a point whose fitted forces pull outward is refused (D = inf). Returns the new
    points (L, 3) and their D (L,) (the sum over the samples held)."""
    L = points.shape[0]
    P0 = np.empty((L, 3))
    for l in range(L):
        src = entries[l] if np.isnan(points[l, 0]) or np.isnan(points[l, 1]) or np.isnan(points[l, 2]) else points[l]
        for i in range(3):
            P0[l, i] = src[i]
    n0, T0 = surface_frame(kind, center, half, P0.reshape(L, 1, 3))
    n0l = np.ascontiguousarray(n0[:, 0])
    T0l = np.ascontiguousarray(T0[:, 0])
    D0, push0, g0, H0 = episode_derivatives(C, c, bb, Gfm, Gmm, cm, P0, n0l, T0l)
    ns = line_search.shape[0]
    trial = np.empty((L, ns, 3))
    for l in range(L):
        lam = 1e-9 * (H0[l, 0, 0] + H0[l, 1, 1]) + 1e-300
        a, b, d = H0[l, 0, 0] + lam, H0[l, 0, 1], H0[l, 1, 1] + lam
        bt = H0[l, 1, 0]
        # (H + lam E) dx = -g by Cramer's rule, scaled so that a tiny H does not underflow
        sc = max(abs(a), abs(b), abs(bt), abs(d))
        a, b, bt, d = a / sc, b / sc, bt / sc, d / sc
        det = (a * d - b * bt) * sc
        dx0 = -(d * g0[l, 0] - b * g0[l, 1]) / det
        dx1 = -(a * g0[l, 1] - bt * g0[l, 0]) / det
        nrm = np.sqrt(dx0 * dx0 + dx1 * dx1)
        scale = min(1.0, max_step / max(nrm, 1e-300))
        dx0 *= scale
        dx1 *= scale
        for j in range(ns):
            for i in range(3):
                trial[l, j, i] = P0[l, i] + line_search[j] * (T0l[l, i, 0] * dx0 + T0l[l, i, 1] * dx1)
    P_try = np.empty((L, ns + 1, 3))
    P_try[:, :ns] = surface_project(kind, center, radius, hl, half, trial)
    P_try[:, ns] = entries
    n_try, _ = surface_frame(kind, center, half, P_try)
    Dt, push = episode_cost(C, c, bb, P_try, n_try)
    new_points = np.empty((L, 3))
    D = np.empty(L)
    for l in range(L):
        d0 = D0[l] if push0[l] <= 0.0 else np.inf
        jbest, dbest = 0, np.inf
        for j in range(ns + 1):
            dj = Dt[l, j] if push[l, j] <= 0.0 else np.inf
            if dj < dbest or j == 0:
                jbest, dbest = j, dj
        if dbest < d0:
            new_points[l] = P_try[l, jbest]
            D[l] = dbest
        else:
            new_points[l] = P0[l]
            D[l] = d0
    return new_points, D


@njit(cache=True)
def episode_sample(C, c, Gfm_b, Gmm_b, cm_b, k, AfR, Am, b):
    """Store one sample in slot ``k`` of the episode ring (``_Episode.add``): from the
    whitened force and moment columns AfR, Am (L, m, 3) in link axes and b (m,), the
    Gram blocks Gff, Gfm, Gmm, cf, cm and the polynomial coefficients
    C[., k] = [Gff, C1_j = Gfm E_j + (Gfm E_j)^T, C2_ij = -E_i Gmm E_j] and
    c[., k] = [cf, c1_j = -E_j cm] (E_j = [e_j]^, so E_j v = e_j x v)."""
    L, m = AfR.shape[0], AfR.shape[1]
    Gff = np.empty((3, 3))
    Gfm = np.empty((3, 3))
    Gmm = np.empty((3, 3))
    cf = np.empty(3)
    cmv = np.empty(3)
    GE = np.empty((3, 3))
    for l in range(L):
        for i in range(3):
            cf[i] = 0.0
            cmv[i] = 0.0
            for r in range(m):
                cf[i] += AfR[l, r, i] * b[r]
                cmv[i] += Am[l, r, i] * b[r]
            for j in range(3):
                sff, sfm, smm = 0.0, 0.0, 0.0
                for r in range(m):
                    sff += AfR[l, r, i] * AfR[l, r, j]
                    sfm += AfR[l, r, i] * Am[l, r, j]
                    smm += Am[l, r, i] * Am[l, r, j]
                Gff[i, j], Gfm[i, j], Gmm[i, j] = sff, sfm, smm
        for i in range(3):
            for j in range(3):
                C[l, k, 0, 3 * i + j] = Gff[i, j]
                Gfm_b[l, k, i, j] = Gfm[i, j]
                Gmm_b[l, k, i, j] = Gmm[i, j]
            c[l, k, 0, i] = cf[i]
            cm_b[l, k, i] = cmv[i]
        for jj in range(3):
            # Gfm E_j: column q of E_j is e_j x e_q, so (Gfm E_j)[:, q] = Gfm (e_j x e_q)
            for i in range(3):
                for q in range(3):
                    GE[i, q] = _cross_unit(Gfm, i, jj, q)
            for i in range(3):
                for q in range(3):
                    C[l, k, 1 + jj, 3 * i + q] = GE[i, q] + GE[q, i]
            # c1_j = -E_j cm = -(e_j x cm)
            c[l, k, 1 + jj, 0], c[l, k, 1 + jj, 1], c[l, k, 1 + jj, 2] = _neg_cross_e(jj, cmv)
        # C2_ij = -E_i Gmm E_j: entry (a, q) = -(e_i x (Gmm (e_j x e_q)))_a
        for ii in range(3):
            for jj in range(3):
                for q in range(3):
                    # w = Gmm (e_j x e_q)
                    w0 = _cross_unit(Gmm, 0, jj, q)
                    w1 = _cross_unit(Gmm, 1, jj, q)
                    w2 = _cross_unit(Gmm, 2, jj, q)
                    e0, e1, e2 = _unit_cross(ii, w0, w1, w2)
                    C[l, k, 4 + 3 * ii + jj, q] = -e0
                    C[l, k, 4 + 3 * ii + jj, 3 + q] = -e1
                    C[l, k, 4 + 3 * ii + jj, 6 + q] = -e2


@njit(cache=True)
def _cross_unit(M, i, j, q):
    """(M (e_j x e_q))_i."""
    if j == q:
        return 0.0
    # e_j x e_q = s e_r with (j, q, r) a permutation of (0, 1, 2)
    r = 3 - j - q
    s = 1.0 if (q - j + 3) % 3 == 1 else -1.0
    return s * M[i, r]


@njit(cache=True)
def _unit_cross(i, w0, w1, w2):
    """e_i x w."""
    if i == 0:
        return 0.0, -w2, w1
    if i == 1:
        return w2, 0.0, -w0
    return -w1, w0, 0.0


@njit(cache=True)
def _neg_cross_e(j, v):
    """-(e_j x v)."""
    a, b, cc = _unit_cross(j, v[0], v[1], v[2])
    return -a, -b, -cc


@njit(cache=True)
def whitening(sigma, thrust_sigma, D, p_bc, Jv_arm, R_tb, nf):
    """W = L^-1 with L L^T = Sigma = diag(sigma^2) + thrust_sigma^2 G G^T (``Isolator.
    _whitening``) for the residual rows [f_ext_t (nf = 3, T) or none (nf = 0); m_ext_c;
    tau*]: G (nf + 3 + n, N_thr) = [R_tb D_f; D_m - [p_bc]^ D_f; -Jv_arm^T D_f] from the
    thrusters' unit wrenches D (6, N_thr) about B, the CoM offset p_bc (3,), the attitude
    R_tb and the arm's CoM Jacobian Jv_arm (3, n). Cholesky and the triangular inverse
    by hand (m <= ~20)."""
    n = Jv_arm.shape[1]
    m, nt = nf + 3 + n, D.shape[1]
    G = np.empty((m, nt))
    for t in range(nt):
        f0, f1, f2 = D[0, t], D[1, t], D[2, t]
        if nf:
            for i in range(3):
                G[i, t] = R_tb[i, 0] * f0 + R_tb[i, 1] * f1 + R_tb[i, 2] * f2
        G[nf, t] = D[3, t] - (p_bc[1] * f2 - p_bc[2] * f1)
        G[nf + 1, t] = D[4, t] - (p_bc[2] * f0 - p_bc[0] * f2)
        G[nf + 2, t] = D[5, t] - (p_bc[0] * f1 - p_bc[1] * f0)
        for j in range(n):
            G[nf + 3 + j, t] = -(Jv_arm[0, j] * f0 + Jv_arm[1, j] * f1 + Jv_arm[2, j] * f2)
    S = np.empty((m, m))
    ts2 = thrust_sigma * thrust_sigma
    for i in range(m):
        for j in range(i + 1):
            s = 0.0
            for t in range(nt):
                s += G[i, t] * G[j, t]
            S[i, j] = ts2 * s
        S[i, i] += sigma[i] * sigma[i]
    Lc = np.zeros((m, m))
    for j in range(m):
        s = S[j, j]
        for q in range(j):
            s -= Lc[j, q] * Lc[j, q]
        Lc[j, j] = np.sqrt(s)
        for i in range(j + 1, m):
            s = S[i, j]
            for q in range(j):
                s -= Lc[i, q] * Lc[j, q]
            Lc[i, j] = s / Lc[j, j]
    W = np.zeros((m, m))
    for j in range(m):
        W[j, j] = 1.0 / Lc[j, j]
        for i in range(j + 1, m):
            s = 0.0
            for q in range(j, i):
                s += Lc[i, q] * W[q, j]
            W[i, j] = -s / Lc[i, i]
    return W


@njit(cache=True)
def candidate_lines(A_os, W, r, Rs, rank_tol, kind, center, radius, hl, half):
    """This sample's eqs. (25)-(30) for every candidate link (``Isolator.isolate``): with
    A_os (L, m, 6) the maps J_tilde*^T at the link origins (T axes), W (m, m) the
    whitening, r (m,) the residual [m_ext_c; tau*] and Rs (L, 3, 3) the link rotations:

    - eq. (27): the wrench F = (W A)^+ W r at the origin, by SVD, singular values below
      ``rank_tol`` times the largest dropped (minimum-norm solution; rank_ok False);
    - eqs. (28)-(29): the line of action through s = (f x m) / |f|^2 along f / |f|, and
      its entry point into the link's surface (surface_entry; ``hit`` False on a miss
      or a vanishing force), which ``entries`` holds projected on the surface;
    - eq. (30), whitened: delta = |W (A_os(p) [f; 0] - r)| at that point.

    Returns F (L, 6), rank_ok (L,), p_ls (L, 3) and entries (L, 3) in link frames, hit
    (L,), delta (L,)."""
    L, m = A_os.shape[0], A_os.shape[1]
    F = np.zeros((L, 6))
    rank_ok = np.ones(L, np.bool_)
    O = np.zeros((L, 3))
    Dv = np.zeros((L, 3))
    f_ok = np.zeros(L, np.bool_)
    Wr = W @ r
    for l in range(L):
        WA = W @ A_os[l]
        U, sv, Vt = np.linalg.svd(WA, full_matrices=False)
        for i in range(sv.size):
            if sv[i] > rank_tol * sv[0]:
                ur = 0.0
                for q in range(m):
                    ur += U[q, i] * Wr[q]
                for j in range(6):
                    F[l, j] += Vt[i, j] * (ur / sv[i])
            else:
                rank_ok[l] = False
        f0, f1, f2, m0, m1, m2 = F[l, 0], F[l, 1], F[l, 2], F[l, 3], F[l, 4], F[l, 5]
        fn = np.sqrt(f0 * f0 + f1 * f1 + f2 * f2)
        f_ok[l] = fn > 1e-9
        sc = fn if f_ok[l] else 1.0
        u = (f0 / sc, f1 / sc, f2 / sc)
        sp = ((f1 * m2 - f2 * m1) / (sc * sc), (f2 * m0 - f0 * m2) / (sc * sc), (f0 * m1 - f1 * m0) / (sc * sc))
        for i in range(3):        # to link axes: R^T
            O[l, i] = Rs[l, 0, i] * sp[0] + Rs[l, 1, i] * sp[1] + Rs[l, 2, i] * sp[2]
            Dv[l, i] = Rs[l, 0, i] * u[0] + Rs[l, 1, i] * u[1] + Rs[l, 2, i] * u[2]
    p_ls, hit = surface_entry(kind, center, radius, hl, half, O, Dv)
    entries = surface_project(kind, center, radius, hl, half, p_ls.reshape(L, 1, 3)).reshape(L, 3)
    delta = np.empty(L)
    e = np.empty(m)
    for l in range(L):
        hit[l] = hit[l] and f_ok[l]
        f0, f1, f2 = F[l, 0], F[l, 1], F[l, 2]
        rw = (Rs[l, 0, 0] * p_ls[l, 0] + Rs[l, 0, 1] * p_ls[l, 1] + Rs[l, 0, 2] * p_ls[l, 2],   # the point from
              Rs[l, 1, 0] * p_ls[l, 0] + Rs[l, 1, 1] * p_ls[l, 1] + Rs[l, 1, 2] * p_ls[l, 2],   # the origin,
              Rs[l, 2, 0] * p_ls[l, 0] + Rs[l, 2, 1] * p_ls[l, 1] + Rs[l, 2, 2] * p_ls[l, 2])   # T axes
        mc = (rw[1] * f2 - rw[2] * f1, rw[2] * f0 - rw[0] * f2, rw[0] * f1 - rw[1] * f0)
        for q in range(m):        # the force at p: f at the origin plus (p - o) x f
            e[q] = (A_os[l, q, 0] * f0 + A_os[l, q, 1] * f1 + A_os[l, q, 2] * f2
                    + A_os[l, q, 3] * mc[0] + A_os[l, q, 4] * mc[1] + A_os[l, q, 5] * mc[2]) - r[q]
        d2 = 0.0
        for q in range(m):
            s = 0.0
            for j in range(m):
                s += W[q, j] * e[j]
            d2 += s * s
        delta[l] = np.sqrt(d2)
    return F, rank_ok, p_ls, entries, hit, delta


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
    Af = np.ones((L, 4, 3))
    episode_sample(C, c, G.copy(), G.copy(), cm.copy(), 0, Af, Af, np.ones(4))
    episode_step(C, c, bb, G, G, cm, kind, center, radius, hl, half, np.full((L, 3), np.nan),
                 np.ascontiguousarray(P[:, 0]), np.array([1.0, 0.5]), 0.05)
    W = whitening(np.ones(4), 0.5, np.ones((6, 2)), np.zeros(3), np.ones((3, 1)), np.eye(3), 0)
    candidate_lines(np.ones((L, 4, 6)), W, np.ones(4), np.tile(np.eye(3), (L, 1, 1)), 1e-6,
                    kind, center, radius, hl, half)
