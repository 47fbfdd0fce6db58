"""Wrench reconstruction and contact isolation, paper eqs. (23)-(31), Fig. 2.

Residual-space map. A wrench (f, m) at a point p of link L, both in T, enters the
dynamics as ``tau_ext = J_p^T [f; m]`` (J_p: pinocchio's LOCAL_WORLD_ALIGNED Jacobian
of p, eq. 3) and the residuals as ``[f_ext_t; m_ext_c; tau*_ext] = Gamma^-T tau_ext``
(eq. 12). Keeping the m_ext_c and tau*_ext rows gives J_tilde_p*^T of eq. (24), an
(3 + n) x 6 matrix; eq. (25) inverts it by least squares, reporting rank deficiency
(smallest singular value below ``rank_tol`` times the largest) instead of garbage.

Isolation. For every link that can be hit: the wrench at the link origin by eq. (27);
the line of action by eqs. (28)-(29), ``s = (f x m) / |f|^2 + d f/|f|``; its entry point
into the link's collision geometry from the URDF (cylinder or box), i.e. the first
intersection met moving along +f, where the force pushes into the surface (when the
line misses, the surface point nearest to the line, flagged); and delta of eq. (30),
``|J_tilde*^T(p) [f; 0] - [m_hat; tau_hat*]|``. The candidate of least delta wins; its
force is then re-estimated with the point known and a pure force (3 unknowns), and
``f_hat_ext_t`` (eq. 59) and ``tau_hat_ext`` (eq. 61) follow.

Beyond the paper (config/observer.yaml ``isolator``): every residual component is
weighted by the inverse of its noise level (``residual_sigma``); the point is refined
on the candidate surface by least squares, minimising the weighted delta with the
force re-estimated at each trial point (variable projection); and, since the contact
point is fixed on the link (the paper's own assumption), the point is fused over time
in the link frame with weights |f|^2 (its information grows with the force squared),
restarting when the isolated link changes or the alarm clears. The link itself is chosen
on the evidence accumulated since the alarm began (``link_memory``, see ``_choose``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from scipy.optimize import leastsq

from ..config import Config
from ..model.robot import RobotModel, cross, skew


@dataclass(frozen=True)
class IsolatorParams:
    residual_sigma: np.ndarray     # (3 + n,) [N m]
    refine: bool
    fuse: bool
    rank_tol: float
    link_memory: float = 0.0       # [s] time constant of the per-link delta^2 evidence (0: per sample)
    track: bool = False            # per-link recursive point estimate (see Isolator._track)
    delta_cap: float = np.inf      # per-sample cap of a link's weighted delta in its evidence
    thrust_sigma: float = 0.0      # [N] per-axis std of the thrusters' deviation from command

    @classmethod
    def from_config(cls, cfg: Config, n_arm: int) -> "IsolatorParams":
        s = cfg.section("isolator")
        return cls(residual_sigma=s.vector("residual_sigma", 3 + n_arm, positive=True),
                   refine=s.bool("refine"), fuse=s.bool("fuse"),
                   rank_tol=s.float("rank_tol", positive=True),
                   link_memory=s.float("link_memory", nonneg=True), track=s.bool("track"),
                   delta_cap=s.float("delta_cap", positive=True),
                   thrust_sigma=s.float("thrust_sigma", nonneg=True))

    @classmethod
    def unweighted(cls, n_arm: int) -> "IsolatorParams":
        """The paper's plain eqs. (25)-(30): no weights, no refinement, no fusion."""
        return cls(np.ones(3 + n_arm), False, False, 1e-6, 0.0, False)


@dataclass
class Geometry:
    """Collision geometry of a link, in its frame: a cylinder along z or a box."""

    kind: str                 # cylinder | box
    center: np.ndarray        # [m]
    radius: float = 0.0
    length: float = 0.0       # cylinder, along z, centred on center
    half: np.ndarray = field(default_factory=lambda: np.zeros(3))   # box half sizes


def link_geometries(robot: RobotModel) -> dict[str, Geometry]:
    import coal
    out = {}
    for go in robot.geom.geometryObjects:
        link = robot.model.frames[go.parentFrame].name
        g = go.geometry
        X = go.placement
        if not np.allclose(X.rotation, np.eye(3)):
            raise NotImplementedError(f"{go.name}: rotated collision geometry")
        if isinstance(g, coal.Cylinder):
            out[link] = Geometry("cylinder", X.translation.copy(), radius=g.radius, length=2 * g.halfLength)
        elif isinstance(g, coal.Box):
            out[link] = Geometry("box", X.translation.copy(), half=np.array(g.halfSide))
        else:
            raise NotImplementedError(f"{go.name}: unsupported collision shape {type(g).__name__}")
    return out


def _slab(o, d, lo, hi):
    """Entry/exit parameters of the line o + t d through lo <= x <= hi (per axis)."""
    t0, t1 = -np.inf, np.inf
    for i in range(len(o)):
        if abs(d[i]) < 1e-15:
            if o[i] < lo[i] or o[i] > hi[i]:
                return None
            continue
        a, b = (lo[i] - o[i]) / d[i], (hi[i] - o[i]) / d[i]
        t0, t1 = max(t0, min(a, b)), min(t1, max(a, b))
    return (t0, t1) if t0 <= t1 else None


def entry_point(geo: Geometry, o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, bool]:
    """First point where the line o + t d (d unit) enters the solid moving along +d.
    Returns (point, hit); on a miss, the surface point nearest to the line."""
    c = geo.center
    if geo.kind == "box":
        span = _slab(o - c, d, -geo.half, geo.half)
        if span is not None:
            return o + span[0] * d, True
        t = float(np.clip(-(o - c) @ d, -10, 10))
        p = np.clip(o + t * d - c, -geo.half, geo.half)
        return c + p, False
    # cylinder along z: radial quadratic, then the end caps
    r, hl = geo.radius, geo.length / 2.0
    oc = o - c
    a = d[0] ** 2 + d[1] ** 2
    cands = []
    if a > 1e-15:
        b = 2 * (oc[0] * d[0] + oc[1] * d[1])
        cc = oc[0] ** 2 + oc[1] ** 2 - r ** 2
        disc = b * b - 4 * a * cc
        if disc >= 0:
            for t in ((-b - np.sqrt(disc)) / (2 * a), (-b + np.sqrt(disc)) / (2 * a)):
                if abs(oc[2] + t * d[2]) <= hl + 1e-12:
                    cands.append(t)
    if abs(d[2]) > 1e-15:
        for zc in (-hl, hl):
            t = (zc - oc[2]) / d[2]
            if (oc[0] + t * d[0]) ** 2 + (oc[1] + t * d[1]) ** 2 <= r ** 2 + 1e-12:
                cands.append(t)
    if cands:
        return o + min(cands) * d, True
    # miss: nearest point of the line to the axis segment, projected on the surface
    t = -(oc[0] * d[0] + oc[1] * d[1]) / a if a > 1e-15 else 0.0
    p = oc + t * d
    z = np.clip(p[2], -hl, hl)
    radial = p[:2]
    nr = np.linalg.norm(radial)
    radial = radial / nr * r if nr > 1e-12 else np.array([r, 0.0])
    return c + np.array([radial[0], radial[1], z]), False


@dataclass
class Candidate:
    link: str
    delta: float                  # eq. (30) [N m]
    point_link: np.ndarray
    point_world: np.ndarray
    force_world: np.ndarray       # from eq. (27)
    hit: bool
    rank_ok: bool
    evidence_delta: float | None = None   # delta at the link's tracked point (track: true)


@dataclass
class ContactEstimate:
    valid: bool
    link: str = ""
    point_link: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    point_world: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    force_world: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    residual_norm: float = float("nan")
    candidates: list = field(default_factory=list)
    f_hat_t: np.ndarray | None = None        # eq. (59) input, T [N]
    tau_hat_ext: np.ndarray | None = None    # eq. (61) [N m]
    note: str = ""


class Isolator:
    """Eqs. (25)-(30) over the candidate links, at the measured configuration."""

    def __init__(self, robot: RobotModel, params: IsolatorParams | None = None):
        self.p = params or IsolatorParams.unweighted(robot.n_arm)
        self.w = 1.0 / self.p.residual_sigma
        self.W = np.diag(self.w)       # whitening of the residual, set per sample (_whitening)
        rank_tol = self.p.rank_tol
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.geoms = link_geometries(robot)
        self.links = [l for l in robot.robot.contact_links if l in self.geoms]
        self.rank_tol = rank_tol
        self.arm = robot.idx_v_arm
        self.rows = np.r_[3:6, self.arm]      # m_ext_c and tau*_ext rows of Gamma^-T tau
        self.reset()

    def reset(self) -> None:
        """Forget the fused point (call when the alarm clears)."""
        self._evidence: dict[str, float] = {}     # per-link discounted sum of delta^2
        self._tracked: dict[str, np.ndarray] = {}   # per-link tracked point (link frame)
        self._t_ns: int | None = None
        self._restart_fusion(None)

    def _restart_fusion(self, link: str | None) -> None:
        self._fused_link = link
        self._sum_w = 0.0
        self._sum_wp = np.zeros(3)

    def _force_at(self, A_o: np.ndarray, r_w: np.ndarray, r: np.ndarray):
        """Weighted pure-force LSQ at offset r_w (world-aligned, from the joint origin):
        A_f(p) = A_o,f + A_o,m [r_w]^  (a force at p = that force plus r_w x f at o)."""
        W = self.W
        return self._force_at_w(W @ A_o[:, 0:3], W @ A_o[:, 3:6], W @ r, r_w)

    @staticmethod
    def _force_at_w(Af_w: np.ndarray, Am_w: np.ndarray, b_w: np.ndarray, r_w: np.ndarray):
        """:meth:`_force_at` on pre-weighted blocks (the refinement's inner loop)."""
        A_f = Af_w + Am_w @ skew(r_w)
        # normal equations of the 3-unknown LSQ (A_f is (3 + n) x 3, well conditioned in
        # the weighted units; 5x cheaper than lstsq's SVD on the hot path of the refinement)
        f = np.linalg.solve(A_f.T @ A_f, A_f.T @ b_w)
        return f, A_f @ f - b_w

    def _surface_param(self, link: str, p_l: np.ndarray):
        """(point(x), x0): a 2-parameter chart of the link surface around p_l (cylinder:
        angle and height on the lateral surface; box: the two in-face coordinates of
        p_l's face), or None when p_l is on a cylinder's end cap (kept as is)."""
        geo = self.geoms[link]
        c = geo.center
        if geo.kind == "cylinder":
            hl, rad = geo.length / 2.0, geo.radius
            if abs(p_l[2] - c[2]) >= hl - 1e-9:
                return None

            def point(x):
                return c + np.array([rad * np.cos(x[0]), rad * np.sin(x[0]), min(max(float(x[1]), -hl), hl)])
            return point, np.array([np.arctan2(p_l[1] - c[1], p_l[0] - c[0]), p_l[2] - c[2]])
        rel = (p_l - c) / geo.half
        ax = int(np.argmax(np.abs(rel)))
        other = [i for i in range(3) if i != ax]
        face = np.sign(rel[ax]) * geo.half[ax]
        lo, hi = -geo.half[other], geo.half[other]

        def point(x):
            p = np.empty(3)
            p[ax] = face
            p[other] = np.clip(x, lo, hi)
            return c + p
        return point, (p_l - c)[other]

    def _refine(self, link: str, X, A_o: np.ndarray, r: np.ndarray, p_l: np.ndarray) -> np.ndarray:
        """Minimise the weighted delta (force re-estimated at each trial point: variable
        projection) over the link surface near p_l."""
        chart = self._surface_param(link, p_l)
        if chart is None:
            return p_l
        point, x0 = chart
        R = X.rotation
        W = self.W
        Af_w, Am_w, b_w = W @ A_o[:, 0:3], W @ A_o[:, 3:6], W @ r
        # MINPACK's lmdif through scipy.optimize.leastsq: the same Levenberg-Marquardt as
        # least_squares(method="lm") with ~0.1 ms instead of ~0.8 ms of per-call overhead
        # (full_output: an iteration cap reached is not an error here -- the best point so
        # far is still a surface point no worse than the start)
        x = leastsq(lambda x: self._force_at_w(Af_w, Am_w, b_w, R @ point(x))[1], x0, xtol=1e-8,
                    maxfev=100, full_output=True)[0]
        return point(np.atleast_1d(x))

    def _track(self, link: str, X, A_o: np.ndarray, r: np.ndarray, p_entry: np.ndarray,
               delta_entry: float) -> tuple[np.ndarray, float]:
        """Per-link recursive point estimate: from the better of this sample's entry point
        and the link's tracked point, one damped Gauss-Newton step of the weighted
        variable-projection delta on the surface chart. Returns (point, delta)."""
        R = X.rotation
        W = self.W
        Af_w, Am_w, b_w = W @ A_o[:, 0:3], W @ A_o[:, 3:6], W @ r

        def err(p):
            return self._force_at_w(Af_w, Am_w, b_w, R @ p)[1]
        p0, d0 = p_entry, delta_entry
        prev = self._tracked.get(link)
        if prev is not None:
            e_prev = float(np.linalg.norm(err(prev)))
            if e_prev < d0:
                p0, d0 = prev, e_prev
        chart = self._surface_param(link, p0)
        if chart is not None:
            point, x0 = chart
            e0 = err(point(x0))
            h = 1e-4                                  # [rad] or [m]
            J = np.column_stack([(err(point(x0 + h * np.eye(2)[i])) - e0) / h for i in range(2)])
            JtJ = J.T @ J
            step = -np.linalg.solve(JtJ + 1e-9 * np.trace(JtJ) * np.eye(2) + 1e-300 * np.eye(2), J.T @ e0)
            p1 = point(x0 + step)
            d1 = float(np.linalg.norm(err(p1)))
            d_chart = float(np.linalg.norm(e0))
            p0, d0 = (p1, d1) if d1 < d_chart else (point(x0), d_chart)
        self._tracked[link] = p0
        return p0, d0

    def _project(self, link: str, p_l: np.ndarray) -> np.ndarray:
        """Nearest point of the link surface (lateral surface for a cylinder)."""
        geo = self.geoms[link]
        c = geo.center
        if geo.kind == "cylinder":
            d = p_l - c
            rad = np.linalg.norm(d[:2])
            if rad < 1e-12:
                return p_l
            return c + np.r_[d[:2] / rad * geo.radius, np.clip(d[2], -geo.length / 2, geo.length / 2)]
        d = p_l - c
        ax = int(np.argmax(np.abs(d) / geo.half))
        d[ax] = np.sign(d[ax]) * geo.half[ax]
        return c + np.clip(d, -geo.half, geo.half)

    def force_map(self, q_full: np.ndarray, link: str, p_link: np.ndarray) -> np.ndarray:
        """Force columns (3 + n, 3) of J_tilde_p*^T (eq. 24) at a point of ``link`` given in
        its frame: the steady residual [m_ext_c; tau_ext_star] of a force f (in T) there
        is force_map @ f."""
        pin.computeJointJacobians(self.model, self.data, q_full)
        GiT = self.robot.gamma_inv_T(self.robot.com_terms(q_full, self.robot.mass_matrix(q_full)))
        jid = self.robot.link_joint[link]
        return self.residual_map(jid, self.data.oMi[jid].act(np.asarray(p_link, float)), GiT)[:, 0:3]

    def residual_map(self, jid: int, p_world: np.ndarray, GiT: np.ndarray) -> np.ndarray:
        """J_tilde_p*^T (eq. 24): (3 + n) x 6 map of a world-aligned wrench at p_world."""
        J = pin.getJointJacobian(self.model, self.data, jid, pin.LOCAL_WORLD_ALIGNED)
        r = p_world - self.data.oMi[jid].translation
        Jp = np.vstack([J[0:3] - skew(r) @ J[3:6], J[3:6]])
        return (GiT @ Jp.T)[self.rows]

    def wrench_at(self, A: np.ndarray, r: np.ndarray):
        """Eq. (25): least-squares wrench; (wrench, rank_ok). A may be a stack (k, 3+n, 6)
        (one batched SVD); the solution is the minimum-norm one on the rank kept (singular
        values above ``rank_tol`` times the largest), and rank_ok says whether all were."""
        U, sv, Vt = np.linalg.svd(A, full_matrices=False)
        keep = sv > self.rank_tol * sv[..., :1]
        inv = np.where(keep, 1.0 / np.where(keep, sv, 1.0), 0.0)
        F = np.einsum("...ji,...j->...i", Vt, inv * np.einsum("...ji,j->...i", U, r))
        return F, keep.all(axis=-1)

    def _whitening(self, ct) -> np.ndarray:
        """W with W Sigma W^T = E for the residual covariance
        Sigma = diag(residual_sigma^2) + thrust_sigma^2 G G^T, G = -[[p_bc]^; Jv_arm^T]:
        the thrusters' unknown deviation df_b from their commanded force (delay, lag, dead
        zone; the observer integrates the command, Fig. 8) enters m_ext_c as -p_bc x df_b
        and tau*_ext as -Jv_arm^T df_b (eqs. 11, 72), a 3-dimensional subspace that the
        isolation should not trust."""
        if self.p.thrust_sigma <= 0.0:
            return np.diag(self.w)
        _, p_bc, _, Jv_bar = ct
        G = -np.vstack([skew(p_bc), Jv_bar[:, self.arm - 6].T])
        Sigma = np.diag(self.p.residual_sigma ** 2) + self.p.thrust_sigma ** 2 * (G @ G.T)
        return np.linalg.inv(np.linalg.cholesky(Sigma))

    def _choose(self, cands: list, r_w_norm: float, t_ns: int | None):
        """The candidate of eq. (30). With ``link_memory`` > 0 (and sample times), the
        link is the one of least discounted sum of delta^2 since the alarm began --
        the contact stays on one link (the paper's assumption), so the evidence adds up
        and one noisy sample (thrusters firing with unknown non-idealities) cannot flip
        the choice; a link without a candidate this sample scores the whole residual,
        and each sample's delta is capped at ``delta_cap`` (a truncated quadratic, robust
        to the wild line-of-action samples of the first ticks)."""
        if self.p.link_memory <= 0.0 or t_ns is None:
            return min(cands, key=lambda k: k.delta)
        lam = 0.0 if self._t_ns is None else float(np.exp(-(t_ns - self._t_ns) * 1e-9 / self.p.link_memory))
        self._t_ns = t_ns
        by_link = {k.link: k for k in cands}
        for link in self.links:
            k = by_link.get(link)
            d = r_w_norm if k is None else (k.delta if k.evidence_delta is None else min(k.delta, k.evidence_delta))
            d = min(d, self.p.delta_cap)         # truncated quadratic: one wild sample is bounded
            self._evidence[link] = lam * self._evidence.get(link, 0.0) + d * d
        best_link = min((l for l in self.links if l in by_link), key=lambda l: self._evidence[l])
        return by_link[best_link]

    def isolate(self, q_full: np.ndarray, m_ext_c: np.ndarray, tau_ext_star: np.ndarray,
                t_ns: int | None = None) -> ContactEstimate:
        robot = self.robot
        pin.computeJointJacobians(self.model, self.data, q_full)
        ct = robot.com_terms(q_full, robot.mass_matrix(q_full))
        GiT = self.robot.gamma_inv_T(ct)
        r = np.concatenate((m_ext_c, tau_ext_star))
        cands: list[Candidate] = []
        jids = [robot.link_joint[link] for link in self.links]
        # J_tilde*^T at each joint origin (eq. 24 with r = 0), one stacked product
        Js = np.stack([pin.getJointJacobian(self.model, self.data, jid, pin.LOCAL_WORLD_ALIGNED)
                       for jid in jids])
        A_os = list(GiT[self.rows] @ Js.transpose(0, 2, 1))
        # eq. (27) for all candidates at once: one batched SVD of the weighted maps
        W = self.W = self._whitening(ct)
        Fs, oks = self.wrench_at(W @ np.stack(A_os), W @ r)
        for link, jid, A_o, F, rank_ok in zip(self.links, jids, A_os, Fs, oks):
            X = self.data.oMi[jid]
            f, m = F[0:3], F[3:6]
            fn = np.linalg.norm(f)
            if fn < 1e-9:
                continue
            R_l, o_w = X.rotation, X.translation
            s_perp = cross(f, m) / fn ** 2                       # eq. (29), world-aligned
            p_l, hit = entry_point(self.geoms[link], R_l.T @ s_perp, R_l.T @ (f / fn))
            r_l = R_l @ p_l
            p_w = o_w + r_l
            # eq. (30), weighted: the force f at p_w is f plus (p_w - o) x f at the origin
            pred = A_o[:, 0:3] @ f + A_o[:, 3:6] @ cross(r_l, f)
            delta = float(np.linalg.norm(W @ (pred - r)))
            cand = Candidate(link, delta, p_l, p_w, f, hit, bool(rank_ok))
            if self.p.track:        # the link's evidence also sees its tracked point
                cand.evidence_delta = self._track(link, X, A_o, r, p_l, delta)[1]
            cands.append(cand)
        if not cands:
            return ContactEstimate(False, note="no candidate with a non-zero force")
        # eq. (30); a miss is scored at its nearest surface point
        best = self._choose(cands, float(np.linalg.norm(W @ r)), t_ns)
        jid = robot.link_joint[best.link]
        X = self.data.oMi[jid]
        A_o = A_os[self.links.index(best.link)]
        p_l = best.point_link
        if self.p.refine:
            p_l = self._refine(best.link, X, A_o, r, p_l)
        if self.p.fuse and best.link != self._fused_link:
            self._restart_fusion(best.link)
        if self.p.fuse:
            f_now, _ = self._force_at(A_o, X.rotation @ p_l, r)
            wgt = float(f_now @ f_now)
            self._sum_w += wgt
            self._sum_wp += wgt * p_l
            p_l = self._sum_wp / self._sum_w
            if self.p.refine:       # the mean of surface points lies inside: back on the surface
                p_l = self._project(best.link, p_l)
        f_best, res_w = self._force_at(A_o, X.rotation @ p_l, r)    # pure force at the point
        best.point_link, best.point_world = p_l, X.act(p_l)
        best.delta = float(np.linalg.norm(res_w))
        _, _, R_tb, Jv_bar = ct
        Jv_arm = Jv_bar[:, self.arm - 6]
        tau_hat = tau_ext_star + Jv_arm.T @ R_tb.T @ f_best       # eq. (61)
        return ContactEstimate(True, best.link, best.point_link, best.point_world, f_best,
                               best.delta, [(k.link, k.delta) for k in cands], f_best.copy(),
                               tau_hat, "" if best.rank_ok else "rank-deficient map at the chosen link")
