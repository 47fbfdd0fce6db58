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
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..model.robot import RobotModel, skew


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

    def __init__(self, robot: RobotModel, rank_tol: float = 1e-6):
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.geoms = link_geometries(robot)
        self.links = [l for l in robot.robot.contact_links if l in self.geoms]
        self.rank_tol = rank_tol
        self.arm = robot.idx_v_arm
        self.rows = np.r_[3:6, self.arm]      # m_ext_c and tau*_ext rows of Gamma^-T tau

    def _gamma_inv_T(self, c):
        """Gamma^-T (eq. 9): Gamma^-1 = [[R^T, [p_bc]^, -Jv_bar], [0, E, 0], [0, 0, E]]."""
        nv = c.M.shape[0]
        Gi = np.eye(nv)
        Gi[0:3, 0:3] = c.R_tb.T
        Gi[0:3, 3:6] = skew(c.p_bc)
        Gi[0:3, 6:] = -c.Jv_bar
        return Gi.T

    def residual_map(self, jid: int, p_world: np.ndarray, GiT: np.ndarray) -> np.ndarray:
        """J_tilde_p*^T (eq. 24): (3 + n) x 6 map of a world-aligned wrench at p_world."""
        J = pin.getJointJacobian(self.model, self.data, jid, pin.LOCAL_WORLD_ALIGNED)
        r = p_world - self.data.oMi[jid].translation
        Jp = np.vstack([J[0:3] - skew(r) @ J[3:6], J[3:6]])
        return (GiT @ Jp.T)[self.rows]

    def wrench_at(self, A: np.ndarray, r: np.ndarray):
        """Eq. (25): least-squares wrench; (wrench, rank_ok)."""
        sv = np.linalg.svd(A, compute_uv=False)
        ok = sv[-1] > self.rank_tol * sv[0]
        return np.linalg.lstsq(A, r, rcond=None)[0], bool(ok)

    def isolate(self, q_full: np.ndarray, m_ext_c: np.ndarray, tau_ext_star: np.ndarray) -> ContactEstimate:
        robot = self.robot
        pin.computeJointJacobians(self.model, self.data, q_full)
        c = robot.centroidal(q_full)
        GiT = self._gamma_inv_T(c)
        r = np.r_[m_ext_c, tau_ext_star]
        cands: list[Candidate] = []
        for link in self.links:
            jid = robot.link_joint[link]
            X = self.data.oMi[jid]
            A_o = self.residual_map(jid, X.translation, GiT)
            F, rank_ok = self.wrench_at(A_o, r)                  # eq. (27)
            f, m = F[0:3], F[3:6]
            fn = np.linalg.norm(f)
            if fn < 1e-9:
                continue
            s_perp = np.cross(f, m) / fn ** 2                    # eq. (29), world-aligned
            o_l = X.rotation.T @ s_perp
            d_l = X.rotation.T @ (f / fn)
            p_l, hit = entry_point(self.geoms[link], o_l, d_l)
            p_w = X.act(p_l)
            A_p = self.residual_map(jid, p_w, GiT)
            delta = float(np.linalg.norm(A_p[:, 0:3] @ f - r))   # eq. (30)
            cands.append(Candidate(link, delta, p_l, p_w, f, hit, rank_ok))
        if not cands:
            return ContactEstimate(False, note="no candidate with a non-zero force")
        best = min(cands, key=lambda k: (not k.hit, k.delta))
        jid = robot.link_joint[best.link]
        A_p = self.residual_map(jid, best.point_world, GiT)
        f_best = np.linalg.lstsq(A_p[:, 0:3], r, rcond=None)[0]  # pure force at the point
        Jv_arm = c.Jv_bar[:, self.arm - 6]
        tau_hat = tau_ext_star + Jv_arm.T @ c.R_tb.T @ f_best     # eq. (61)
        return ContactEstimate(True, best.link, best.point_link, best.point_world, f_best,
                               best.delta, [(k.link, k.delta) for k in cands], f_best.copy(),
                               tau_hat, "" if best.rank_ok else "rank-deficient map at the chosen link")
