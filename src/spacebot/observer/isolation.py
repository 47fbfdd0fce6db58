"""Wrench reconstruction and contact isolation, paper eqs. (23)-(31), Fig. 2.

Residual-space map. A wrench (f, m) at a point p of link L, both in T, enters the
dynamics as ``tau_ext = J_p^T [f; m]`` (J_p: pinocchio's LOCAL_WORLD_ALIGNED Jacobian
of p, eq. 3) and the residuals as ``[f_ext_t; m_ext_c; tau*_ext] = Gamma^-T tau_ext``
(eq. 12). Keeping the m_ext_c and tau*_ext rows gives J_tilde_p*^T of eq. (24), an
(3 + n) x 6 matrix; eq. (25) inverts it by least squares, reporting rank deficiency
(smallest singular value below ``rank_tol`` times the largest) instead of garbage.

Isolation, the paper's way (``episode_window: 0``). For every link that can be hit: the
wrench at the link origin by eq. (27); the line of action by eqs. (28)-(29),
``s = (f x m) / |f|^2 + d f/|f|``; its entry point into the link's collision geometry
from the URDF (cylinder or box), i.e. the first intersection met moving along +f, where
the force pushes into the surface (when the line misses, the surface point nearest to
the line, flagged); and delta of eq. (30), ``|J_tilde*^T(p) [f; 0] - [m_hat; tau_hat*]|``.
The candidate of least delta wins; its force is then re-estimated with the point known
and a pure force (3 unknowns), and ``f_hat_ext_t`` (eq. 59) and ``tau_hat_ext``
(eq. 61) follow. (Beyond the paper, ``force_estimate: sample_and_period_mean``, the
default: that re-estimate also fits the episode's newest f_ext_t period mean, below,
which pins a force on a short lever arm that m_ext_c and tau* see poorly.)

Isolation over the episode (beyond the paper; the default, config/observer.yaml
``isolator``). The paper assumes one contact point, fixed on its link, while the alarm
lasts. The isolator therefore scores each link by the maximum likelihood of the whole
episode rather than of one sample: with the residual whitened (``residual_sigma`` and
the thrusters' unknown deviation from their command, see ``_whitening``), the negative
log-likelihood of a point p of link L is

    D_L(p) = sum_k min_f_k |W_k (J_tilde*_k^T(p) [f_k; 0] - r_k)|^2       (eq. 30 summed)

over the samples k of the last ``episode_window`` seconds (one every ``episode_period``;
the force f_k may change from sample to sample, the point may not). Each link keeps its
point and moves it every tick by a Gauss-Newton step of D_L on its surface (variable
projection: f_k eliminated in closed form), starting from the better of its point and
this sample's eq. (27)-(29) entry point; a point where the force would pull the surface
(outward on average) is refused, the paper's "pushes into the surface" made a
constraint. The link of least D_L wins: every link has the same two surface
coordinates, so this is the generalised likelihood-ratio choice, and one noisy sample
cannot flip it. The evidence restarts when the alarm clears.

The residual is the external force low-passed by eq. (21), so each sample's model is
the force map low-passed the same way (``episode_lagged_maps``, see
:meth:`Isolator._lagged_maps`): with the current map instead, a robot that moves during
the contact biases the point (7.5 mm -> 0.4 mm on a noise-free 18 N link-5 push).

The episode can also fit f_ext_t (``f_ext_t_sigma``; the paper leaves it out as noisy),
which pins the force that m_ext_c and tau* alone can only trade against the lever arm:
either each filtered sample (``f_ext_t_rows: filtered``) or, the default, its mean over
each whole thruster PWM period, in which the thrusters' PWM deviation cancels
(``period_mean``, :class:`_PeriodMeans`). Per sample, eqs. (25)-(30) keep the paper's rows.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from ..config import Config
from ..model.robot import RobotModel, skew
from ..timing import TimeParams
from .contact import ContactEstimate  # noqa: F401  (the isolator's output; light module for its users)
from .period_means import PeriodMeans as _PeriodMeans
from .episode_kernel import (candidate_lines, episode_cost, episode_derivatives, episode_sample,
                             episode_step, surface_entry, surface_frame, surface_project, warm_up,
                             whitening)


FORCE_ESTIMATES = ("sample", "sample_and_period_mean")


@dataclass(frozen=True)
class IsolatorParams:
    residual_sigma: np.ndarray     # (3 + n,) [N m]
    rank_tol: float
    episode_window: float = 0.0    # [s] evidence window of the episode likelihood (0: per sample, the paper)
    episode_period: float = 0.025  # [s] spacing of the samples kept in that window
    thrust_sigma: float = 0.0      # [N] std of one thruster's force deviation from command (0: ignore)
    thruster_wrench_b: np.ndarray | None = None   # (6, N_thr) force and torque about B per unit thrust
    # (3 + n,) K of eq. (21) per residual component [1/s] (the observer's gains): when
    # given, the episode's force maps are low-passed as the residual is (Isolator._lagged_maps)
    residual_gain: np.ndarray | None = None
    max_gap: float = float("inf")  # [s] the observer's max_gap: over a longer interval its residual only decays
    # (3,) [N] noise of f_ext_t (T) when the episode likelihood also fits it (beyond the
    # paper, which leaves the translational residual out); None: m_ext_c and tau* only
    force_sigma: np.ndarray | None = None
    force_gain: float = 20.0       # K_f of eq. (20a) [1/s], for the f_ext_t rows' lag
    # What the f_ext_t rows hold: "filtered" (the residual sample, noise force_sigma) or
    # "period_mean" (the mean external force over each whole PWM period free of a camera
    # update, recovered from the residual stream; noise force_sigma): _PeriodMeans
    force_rows: str = "filtered"
    pwm_ticks: int = 10            # control ticks per thruster PWM period (period_mean)
    # (start, end) [s] before the episode's first sample: f_ext_t's period means there,
    # with no contact acting, are its bias, taken off the episode's (period_mean); None: kept
    force_bias_window: tuple[float, float] | None = None
    time: TimeParams | None = None  # the suite's time scheme (period_mean: tick, camera ticks)
    # The reported force (force_world, f_hat_t of eq. 59, tau_hat_ext of eq. 61):
    # "sample" (the paper's eq. 25 with the point known: this sample's m_ext_c and tau*
    # rows only) or "sample_and_period_mean" (those rows and, once the episode has one,
    # its newest f_ext_t PWM-period mean, as the episode's f rows; with force_rows
    # "filtered" or no force_sigma the episode has none: as "sample")
    force_estimate: str = "sample"

    @classmethod
    def from_config(cls, cfg: Config, n_arm: int) -> "IsolatorParams":
        from ..plant.thrusters import ThrusterParams
        s = cfg.section("isolator")
        obs = cfg.section("observer")
        time = TimeParams.from_config(cfg)
        thr = ThrusterParams.from_config(cfg)
        pwm_ticks = time.pwm_ticks(thr.pwm_period)
        force_rows = s.str("f_ext_t_rows", choices=("filtered", "period_mean"))
        episode_period = s.float("episode_period", positive=True)
        if force_rows == "period_mean" and episode_period > thr.pwm_period + 1e-12:
            raise s.error("episode_period", "must not exceed actuators.thrusters.pwm_period with "
                                            "f_ext_t_rows: period_mean (one period mean per kept sample)")
        bias_window = None
        if s.raw("f_ext_t_bias_window") is not None:
            w = s.vector("f_ext_t_bias_window", 2, nonneg=True)
            if not w[0] > w[1]:
                raise s.error("f_ext_t_bias_window", f"expected [start, end] before the alarm, start > end [s], "
                                                     f"got {w.tolist()}")
            bias_window = (float(w[0]), float(w[1]))
        gain = np.r_[[obs.float("gain_m", positive=True)] * 3, [obs.float("gain_tau", positive=True)] * n_arm]
        return cls(residual_sigma=s.vector("residual_sigma", 3 + n_arm, positive=True),
                   rank_tol=s.float("rank_tol", positive=True),
                   episode_window=s.float("episode_window", nonneg=True),
                   episode_period=episode_period,
                   thrust_sigma=s.float("thrust_sigma", nonneg=True),
                   thruster_wrench_b=thr.wrench_matrix(),
                   residual_gain=gain if s.bool("episode_lagged_maps") else None,
                   max_gap=obs.float("max_gap", positive=True),
                   force_sigma=(None if s.raw("f_ext_t_sigma") is None
                                else s.vector("f_ext_t_sigma", 3, positive=True)),
                   force_gain=obs.float("gain_f", positive=True),
                   force_rows=force_rows,
                   pwm_ticks=pwm_ticks, time=time, force_bias_window=bias_window,
                   force_estimate=s.str("force_estimate", choices=FORCE_ESTIMATES))

    @classmethod
    def unweighted(cls, n_arm: int) -> "IsolatorParams":
        """The paper's plain eqs. (25)-(30): no weights, one sample at a time."""
        return cls(np.ones(3 + n_arm), 1e-6)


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


class Surfaces:
    """The candidate links' collision surfaces, in their link frames, evaluated for all
    links at once on stacks of points P (L, k, 3) (compiled: observer/episode_kernel.py).
    The surface that can be hit is a cylinder's lateral surface (its end caps are the
    joints) or a box's faces."""

    def __init__(self, geoms: list[Geometry]):
        self.kind = np.array([0 if g.kind == "cylinder" else 1 for g in geoms], np.int64)
        self.center = np.stack([g.center for g in geoms]).astype(float)
        self.radius = np.array([g.radius for g in geoms], float)
        self.hl = np.array([g.length / 2.0 for g in geoms], float)
        self.half = np.stack([g.half if g.kind == "box" else np.ones(3) for g in geoms]).astype(float)

    def project(self, P: np.ndarray) -> np.ndarray:
        """Nearest surface point (a cylinder's lateral surface; the box face nearest to P)."""
        return surface_project(self.kind, self.center, self.radius, self.hl, self.half, np.ascontiguousarray(P, float))

    def normals(self, P: np.ndarray) -> np.ndarray:
        """Outward unit normals (L, k, 3) at surface points P."""
        return self.frame(P)[0]

    def frame(self, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(outward normals (L, k, 3), unit tangents (L, k, 3, 2)) at surface points P."""
        return surface_frame(self.kind, self.center, self.half, np.ascontiguousarray(P, float))

    def entry(self, O: np.ndarray, Dv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First point where each line O + t Dv (L, 3), Dv unit, enters its link's solid
        moving along +Dv (the force pushes into the surface there): (points (L, 3), hit
        (L,)); on a miss, the surface point nearest to the line."""
        return surface_entry(self.kind, self.center, self.radius, self.hl, self.half,
                             np.ascontiguousarray(O, float), np.ascontiguousarray(Dv, float))



class _Episode:
    """Ring buffer of the samples of the episode likelihood, all candidate links.

    A sample is kept in its link frames: with Af, Am the force and moment columns of
    W J_tilde*^T at a link origin (W the whitening), b = W r and R the link rotation, a
    pure force f_l (link axes) at the link-frame point p gives the whitened residual
    A(p) f_l - b with A(p) = Af R + Am R [p]^. Then A^T A and A^T b are polynomials in p
    whose coefficients are fixed per sample:

        A^T A = C0 + sum_j p_j C1_j + sum_ij p_i p_j C2_ij,   A^T b = c0 + sum_j p_j c1_j

    with C0 = Gff, C1_j = Gfm E_j + (Gfm E_j)^T, C2_ij = -E_i Gmm E_j, c0 = cf,
    c1_j = -E_j cm (Gff = (Af R)^T Af R, Gfm = (Af R)^T Am R, Gmm = (Am R)^T Am R,
    cf = (Af R)^T b, cm = (Am R)^T b, E_j = [e_j]^). The buffer stores them as
    C (L, N, 13, 9) against phi(p) = [1, p, p (x) p] and c (L, N, 4, 3) against [1, p]
    (filled by ``episode_sample`` and evaluated by the other compiled loops of
    observer/episode_kernel.py); Gfm, Gmm (L, N, 3, 3),
    cm (L, N, 3) and bb = b^T b (N,) serve the gradient and the Gauss-Newton matrix."""

    def __init__(self, n_links: int, n_max: int):
        self.C = np.zeros((n_links, n_max, 13, 9))
        self.C[:, :, 0] = np.eye(3).ravel()    # an empty slot: A^T A = E, A^T b = 0, no residual
        self.c = np.zeros((n_links, n_max, 4, 3))
        self.Gfm = np.zeros((n_links, n_max, 3, 3))
        self.Gmm = np.zeros((n_links, n_max, 3, 3))
        self.cm = np.zeros((n_links, n_max, 3))
        self.bb = np.zeros(n_max)
        self.t = np.full(n_max, -np.inf)
        self.next = 0               # slot of the next committed sample
        self.t_commit = -np.inf     # time of the last committed sample [s]
        self.slot = -1              # slot of the newest sample

    def starts_sample(self, t: float, period: float) -> bool:
        """Whether a sample added at ``t`` opens a new kept sample (else it replaces the newest)."""
        return t - self.t_commit >= period - 1e-9 or self.slot < 0

    def add(self, t: float, period: float, Af, Am, b, R=None) -> None:
        """Store a sample (Af, Am (L, m, 3), b (m,), R (L, 3, 3); R None: Af, Am are
        already in link axes); it is kept (committed) when ``period`` has passed since the
        last kept one, otherwise it only stands in as the newest sample until the next."""
        if self.starts_sample(t, period):
            self.slot = self.next
            self.next = (self.next + 1) % self.t.size
            self.t_commit = t
        AfR, AmR = (Af, Am) if R is None else (Af @ R, Am @ R)
        episode_sample(self.C, self.c, self.Gfm, self.Gmm, self.cm, self.slot, np.ascontiguousarray(AfR),
                       np.ascontiguousarray(AmR), np.ascontiguousarray(b))
        self.bb[self.slot], self.t[self.slot] = b @ b, t

    @property
    def count(self) -> int:
        """Samples held (the ring keeps the last n_max: the evidence window)."""
        return int(np.isfinite(self.t).sum())


@dataclass
class Candidate:
    link: str
    delta: float                  # eq. (30) [N m]
    point_link: np.ndarray        # [m], link frame (the estimate's point_world: X.act of the best's)
    force_world: np.ndarray       # from eq. (27)
    hit: bool
    rank_ok: bool


class Isolator:
    """Eqs. (25)-(30) over the candidate links, at the measured configuration."""

    #: step lengths tried along the Gauss-Newton direction
    LINE_SEARCH = (1.0, 0.5, 0.2)
    #: largest surface step of one Gauss-Newton iteration [m]
    MAX_STEP = 0.05

    def __init__(self, robot: RobotModel, params: IsolatorParams | None = None):
        self.p = params or IsolatorParams.unweighted(robot.n_arm)
        self.w = 1.0 / self.p.residual_sigma
        self.W = np.diag(self.w)       # whitening of the residual, set per sample (_whitening)
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.geoms = link_geometries(robot)
        self.links = [l for l in robot.robot.contact_links if l in self.geoms]
        self.rank_tol = self.p.rank_tol
        self.arm = robot.idx_v_arm
        self.rows = np.r_[3:6, self.arm]      # m_ext_c and tau*_ext rows of Gamma^-T tau
        # the episode's rows: f_ext_t too when force_sigma is set (nf = 3 leading rows)
        self.nf = 0 if self.p.force_sigma is None else 3
        self.ep_rows = np.r_[0:3, self.rows] if self.nf else self.rows
        self.ep_sigma = np.r_[self.p.force_sigma, self.p.residual_sigma] if self.nf else self.p.residual_sigma
        # f_ext_t rows as PWM-period means (_PeriodMeans): whitened on their own, and the
        # residual's filter (the lagged maps) only applies to the m_ext_c and tau* rows
        self.period_means = bool(self.nf) and self.p.force_rows == "period_mean"
        if self.period_means and self.p.time is None:
            raise ValueError("isolator: f_ext_t_rows period_mean needs the time scheme (IsolatorParams.time)")
        self.nf_lagged = 0 if self.period_means else self.nf      # f rows low-passed with the others
        # whether an episode ever holds such a period mean (they are the episode
        # likelihood's: per-sample isolation has none); ContactEstimate.force_period_means_kept
        self.keeps_period_means = self.period_means and self.p.episode_window > 0.0
        if self.p.force_estimate not in FORCE_ESTIMATES:
            raise ValueError(f"isolator: force_estimate must be one of {', '.join(FORCE_ESTIMATES)}, "
                             f"got {self.p.force_estimate!r}")
        # (without period means in the episode there is none to take: as "sample")
        self.fuse_period_mean = self.p.force_estimate == "sample_and_period_mean" and self.period_means
        g = self.p.residual_gain
        self._rise_gain = float(np.min(g) if g is not None else self.p.force_gain)   # slowest residual filter [1/s]
        self.ep_gain = None if g is None else (np.r_[[self.p.force_gain] * 3, g] if self.nf_lagged else g)
        self.surfaces = Surfaces([self.geoms[l] for l in self.links])
        self.jids = [robot.link_joint[link] for link in self.links]     # pinocchio joint of each candidate
        self._line_search = np.array(self.LINE_SEARCH, float)
        self._thr_D = None if self.p.thruster_wrench_b is None else np.ascontiguousarray(self.p.thruster_wrench_b, float)
        # f_ext_t's period means while no alarm is active (observe_quiet): (t [s], mean (3,))
        # over the bias window's span; they outlive the episodes
        self._quiet = (_PeriodMeans([self.p.force_gain] * 3, self.p.time, self.p.pwm_ticks)
                       if self.period_means and self.p.force_bias_window is not None else None)
        self._quiet_means: deque = deque(
            maxlen=int(np.ceil(self.p.force_bias_window[0] / (self.p.time.tick * self.p.pwm_ticks))) + 1
            if self._quiet is not None else 1)
        warm_up()           # compile or load the kernels now, not at the first alarm
        # the ring holds the evidence window: window / period samples plus the newest
        self._n_max = int(np.floor(self.p.episode_window / self.p.episode_period + 1e-9)) + 1
        self.reset()

    def reset(self) -> None:
        """Forget the episode (call when the alarm clears)."""
        self._ep = _Episode(len(self.links), self._n_max)
        self._points = np.full((len(self.links), 3), np.nan)     # per link, link frame [m]
        self._maps = None       # (t_ns, lagged AfR, AmR, this sample's AfR, AmR): _lagged_maps
        if self.period_means:      # (f_ext_t, then m_ext_c and tau*: for the rise, below)
            g = self.p.residual_gain
            self._pm = _PeriodMeans(np.r_[[self.p.force_gain] * self.nf,
                                          g if g is not None else [self.p.force_gain] * self.rows.size],
                                    self.p.time, self.p.pwm_ticks)
        self._rise_0 = None     # the residual's rise at the episode's first sample (period_mean)
        self.f_bias = np.zeros(3)   # f_ext_t's bias taken off this episode's period means [N] (T)
        self._f_rows = None     # period_mean: the f rows (Af, Am, b) of the newest kept sample
        self._f_mean = None     # period_mean: the newest period mean of f_ext_t, bias off (T) [N]
        self._t_first = None    # time of the episode's first sample [s]
        self.f_periods = 0      # period means in the episode so far (period_mean)

    def observe_quiet(self, t_ns: int, f_ext_t) -> None:
        """A residual sample while no alarm is active (with f_ext_t_rows: period_mean and
        a ``force_bias_window``; else nothing to do). With no contact acting, f_ext_t's
        PWM-period means are its bias: mostly the velocity filter's, the accelerometer
        bias not yet estimated (0.3-0.5 N per axis at 1-2 s into the isolation sweep's
        runs, 150 kg x 3 mm/s^2). The episode takes their mean over the window off its
        own (_add_with_period_mean). A non-finite or mis-sized f_ext_t is skipped (its
        period then too). The means outlive an episode: when an alarm follows another one
        within the window, means from before the first may be used (the quiet stream
        restarts after each episode)."""
        if self._quiet is None:
            return
        f = np.asarray(f_ext_t, float) if f_ext_t is not None else None
        if f is None or f.shape != (3,) or not np.isfinite(f).all():
            self._quiet.prev = None
            return
        m = self._quiet.add(t_ns, f)
        if m is not None:
            self._quiet_means.append((t_ns * 1e-9, m))

    def _lagged_maps(self, t_ns: int, AfR: np.ndarray, AmR: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The force maps of this sample (L, rows, 3), link axes, low-passed by the
        residual's own filter (eq. 21): ``M_k = a M_{k-1} + (1 - a) (M_k' + M_{k-1}') / 2``,
        ``a = exp(-K dt)`` per residual component, started at the episode's first sample.

        Why: the residual is the external force low-passed at K (50 ms at 20 1/s), so
        while the robot moves under a contact (the hold controller recoils, the arm
        yields) it lags the current map by about d(J^T f)/dt / K -- over a sigma of
        m_ext_c on a 20 N push. Fitting filtered samples with current maps biases the
        point (7.5 mm on a noise-free link-5 contact of the isolation sweep). For a force
        constant in link axes over the filter's memory the residual is exactly the
        lagged map times the force, as the filter is linear. Before the episode the
        force was zero, so starting the filter at the first sample's map only assumes
        the map did not change over the few ms between contact and detection. Over an
        input gap longer than ``max_gap`` the observer's residual only decays (x = 0,
        MomentumObserver.step), and so do the maps."""
        if self._maps is None:
            self._maps = (t_ns, AfR, AmR, AfR, AmR)
            return AfR, AmR
        t0, Lf, Lm, Pf, Pm = self._maps
        dt = (t_ns - t0) * 1e-9
        a = np.exp(-self.ep_gain * dt)[None, :, None]
        b = 0.0 if dt > self.p.max_gap else 0.5 * (1.0 - a)
        Lf = a * Lf + b * (AfR + Pf)
        Lm = a * Lm + b * (AmR + Pm)
        self._maps = (t_ns, Lf, Lm, AfR, AmR)
        return Lf, Lm

    def _force_at(self, A_o: np.ndarray, r_w: np.ndarray, r: np.ndarray, f_prior=None):
        """Weighted pure-force LSQ at offset r_w (world-aligned, from the joint origin):
        A_f(p) = A_o,f + A_o,m [r_w]^  (a force at p = that force plus r_w x f at o).
        ``f_prior``: (f_obs, sigma), three more rows (f - f_obs) / sigma (T, [N]): a
        direct observation of the force (force_estimate: sample_and_period_mean).
        Returns (f, weighted residual of the m_ext_c and tau* rows, f's covariance
        [N^2]: the inverse of the whitened normal matrix, the rows' noise as whitened,
        the point taken as known)."""
        W = self.W
        A_f = W @ (A_o[:, 0:3] + A_o[:, 3:6] @ skew(r_w))
        b_w = W @ r
        # normal equations of the 3-unknown LSQ ((3 + n) x 3, well conditioned in the
        # weighted units; 5x cheaper than lstsq's SVD)
        N, rhs = A_f.T @ A_f, A_f.T @ b_w
        if f_prior is not None:
            f_obs, sigma = f_prior
            w2 = 1.0 / np.asarray(sigma, float) ** 2
            N = N + np.diag(w2)
            rhs = rhs + w2 * f_obs
        f = np.linalg.solve(N, rhs)
        return f, A_f @ f - b_w, np.linalg.inv(N)

    def force_map(self, q_full: np.ndarray, link: str, p_link: np.ndarray, rows=None) -> np.ndarray:
        """Force columns (3 + n, 3) of J_tilde_p*^T (eq. 24) at a point of ``link`` given in
        its frame: the steady residual [m_ext_c; tau_ext_star] of a force f (in T) there
        is force_map @ f (``rows``: other rows of eq. 12, e.g. ``ep_rows``)."""
        pin.computeJointJacobians(self.model, self.data, q_full)
        GiT = self.robot.gamma_inv_T(self.robot.com_terms(q_full, self.robot.mass_matrix(q_full)))
        jid = self.robot.link_joint[link]
        return self.residual_map(jid, self.data.oMi[jid].act(np.asarray(p_link, float)), GiT, rows)[:, 0:3]

    def residual_map(self, jid: int, p_world: np.ndarray, GiT: np.ndarray, rows=None) -> np.ndarray:
        """J_tilde_p*^T (eq. 24): (3 + n) x 6 map of a world-aligned wrench at p_world."""
        J = pin.getJointJacobian(self.model, self.data, jid, pin.LOCAL_WORLD_ALIGNED)
        r = p_world - self.data.oMi[jid].translation
        Jp = np.vstack([J[0:3] - skew(r) @ J[3:6], J[3:6]])
        return (GiT @ Jp.T)[self.rows if rows is None else rows]

    def _whitening(self, ct, episode: bool = False) -> np.ndarray:
        """W with W Sigma W^T = E for the residual covariance
        Sigma = diag(residual_sigma^2) + thrust_sigma^2 G G^T. The observer integrates the
        thrusters' commanded force and torque (Fig. 8); a deviation df_i of thruster i
        (valve delay, lag, dead zone) changes the base wrench by (d_i, r_i x d_i) df_i in B
        and so enters m_ext_c as (r_i x d_i - p_bc x d_i) df_i and tau*_ext as
        -Jv_arm^T d_i df_i (eqs. 11, 72): G has one such column per thruster, a subspace
        the isolation should not trust. With ``episode``, for the episode's rows
        (``ep_rows``, noise ``ep_sigma``): with the f_ext_t rows in front, a deviation
        also enters f_ext_t, as R_tb d_i df_i (eq. 20a)."""
        nf, sigma = (self.nf, self.ep_sigma) if episode else (0, self.p.residual_sigma)
        if self.p.thrust_sigma <= 0.0 or self.p.thruster_wrench_b is None:
            return np.diag(1.0 / sigma)
        _, p_bc, R_tb, Jv_bar = ct
        return whitening(sigma, self.p.thrust_sigma, self._thr_D, np.ascontiguousarray(p_bc),
                         np.ascontiguousarray(Jv_bar[:, self.arm - 6]), np.ascontiguousarray(R_tb), nf)

    def _add_with_period_mean(self, t_ns: int, A_ep: np.ndarray, Rs: np.ndarray, W: np.ndarray,
                              r: np.ndarray, f_ext_t: np.ndarray) -> None:
        """Add this tick's sample to the episode with f_ext_t_rows: period_mean. The m_ext_c
        and tau* rows are as without f_ext_t (whitened by W, maps lagged); the f rows hold
        the PWM-period mean of _PeriodMeans times the residual's rise since the onset
        (below), whitened by 1 / force_sigma (independent of the others: in a period mean
        the thrusters' deviation has cancelled), with the maps of the tick that ended the
        period, in the kept sample whose span (episode_period) saw the period end; in the
        other kept samples they are zero (no information)."""
        nf = self.nf
        z_mean = self._pm.add(t_ns, np.concatenate((f_ext_t, r)))
        t = t_ns * 1e-9
        if self._t_first is None:
            self._t_first, self._r_first = t, r.copy()
            if self._quiet is not None:
                # the bias: the quiet period means of the window before this first sample
                # (its end keeps a slow detection's onset out); none (too few, e.g. right
                # after the start): no correction
                t0, t1 = self.p.force_bias_window
                q = [m for tq, m in self._quiet_means if t - t0 <= tq <= t - t1]
                self.f_bias = np.mean(q, axis=0) if len(q) >= 3 else np.zeros(3)
                self._quiet.prev = None          # (the episode breaks the quiet stream)
        f_mean = None
        if z_mean is not None:
            f_mean = z_mean[0:nf] - self.f_bias
            if self._rise_0 is None:
                # the residual's rise at the episode's first sample: its m_ext_c and tau*
                # there against their steady value, the mean innovation of this first
                # whole period (a step of the force: r_0 = s_0 v, x = v); whitened
                wv = z_mean[nf:] * self.w
                self._rise_0 = float(np.clip((self._r_first * self.w) @ wv / max(wv @ wv, 1e-300), 0.0, 1.0))
        if self._ep.starts_sample(t, self.p.episode_period):
            self._f_rows = None
        Mf, Mm = A_ep[:, :, 0:3] @ Rs, A_ep[:, :, 3:6] @ Rs          # link axes
        if f_mean is not None:
            self._f_mean = f_mean
            w_f = (1.0 / self.p.force_sigma)[None, :, None]
            self._f_rows = (w_f * Mf[:, 0:nf], w_f * Mm[:, 0:nf], f_mean / self.p.force_sigma)
            self.f_periods += 1
        if self.p.residual_gain is None:
            Lf, Lm = Mf[:, nf:], Mm[:, nf:]
        else:
            Lf, Lm = self._lagged_maps(t_ns, Mf[:, nf:], Mm[:, nf:])
        L = len(self.links)
        if self._f_rows is None:
            Ff, Fm, bf = np.zeros((L, nf, 3)), np.zeros((L, nf, 3)), np.zeros(nf)
        else:
            # The m_ext_c and tau* rows fit the filtered residual with a free force per
            # sample, which follows the filter's rise after the onset (their maps are
            # lagged from the episode's first sample on, as if steady): for a step,
            # r(t) = (1 - (1 - s_0) e^-K(t - t_0)) A f, s_0 the rise at the first sample
            # t_0 (the onset is some ticks before the detection). A period mean is the raw
            # force, so it is compared with f times that rise. Without it, 8 N measured
            # exactly against a residual at 63 % of it pulled a noise-free base-link point
            # 7.5 mm off.
            Ff, Fm, bf = self._f_rows
            bf = bf * self._rise(t)
        self._ep.add(t, self.p.episode_period, np.concatenate((Ff, W @ Lf), axis=1),
                     np.concatenate((Fm, W @ Lm), axis=1), np.concatenate((bf, W @ r)))

    def _rise(self, t: float) -> float:
        """The residual's rise at t [s] since the episode's onset, for a step of the force:
        1 - (1 - s_0) e^-K(t - t_0) (_add_with_period_mean)."""
        return 1.0 - (1.0 - self._rise_0) * np.exp(-self._rise_gain * (t - self._t_first))

    # -- episode likelihood ---------------------------------------------------------
    def _episode_eval(self, P: np.ndarray, derivatives: bool = False):
        """D_L at trial points P (L, k, 3) (link frames) over the samples of the window
        (see :class:`_Episode`; empty slots add nothing): returns (D (L, k), push (L, k)) and, with
        ``derivatives`` (k = 1), the gradient g (L, k, 2) and the Gauss-Newton matrix
        H (L, k, 2, 2) on the surface tangents. Compiled loops: observer/episode_kernel.py.

        Per sample, f_l = (A^T A)^-1 A^T b and |e|^2 = bb - (A^T b) . f_l (eq. 30 squared,
        the force eliminated: variable projection). Moving p by dp changes A f by
        Am R (dp x f): the gradient is 2 sum (Am^T e) . (t_j x f) (f held, by variable
        projection) with Am^T e = (Am^T A) f - cm, and Kaufman's Gauss-Newton matrix is
        2 sum v_i^T (Gmm - (Am^T A)(A^T A)^-1 (A^T Am)) v_j with v_j = t_j x f and
        Am^T A = Gfm^T + Gmm [p]^. ``push`` sums the fitted forces' outward components."""
        E = self._ep
        if not derivatives:
            return episode_cost(E.C, E.c, E.bb, P, self.surfaces.normals(P))
        n_out, T = self.surfaces.frame(P)
        D, push, g, H = episode_derivatives(E.C, E.c, E.bb, E.Gfm, E.Gmm, E.cm, P[:, 0], n_out[:, 0], T[:, 0])
        return D[:, None], push[:, None], g[:, None], H[:, None]

    def episode_cost(self, link: str, p_link: np.ndarray) -> float:
        """D_L at a given point of ``link`` (link frame) over the samples held, per sample:
        for diagnostics, e.g. the isolation sweep compares it at the true point with the
        estimate's (the estimate cannot be bettered by this likelihood when it is lower)."""
        i = self.links.index(link)
        P = self._points[:, None].copy()
        P[i, 0] = p_link
        D, _ = self._episode_eval(self.surfaces.project(P))
        return float(D[i, 0]) / max(self._ep.count, 1)

    def point_sigma(self, link: str) -> float:
        """The 1-sigma RMS uncertainty [m] of ``link``'s episode point along its surface:
        the root of the trace of the inverse Fisher information of the point's two surface
        tangent coordinates with the force eliminated, H / 2 with H the Gauss-Newton matrix
        of D_L over the samples held (:meth:`_episode_eval`; the residuals are whitened, so
        of unit variance; the kept samples are taken as independent). Inf when the
        information is singular (a direction the data cannot fix the point along), NaN
        without an episode.

        It is what the likelihood itself says, not a calibrated error. On the isolation
        sweep (``spacebot sweep isolation``, seed 0, 50 contacts) the link-frame error
        over it at detection + 0.25 s has a median of 0.84, an RMS of 1.20 and a 90th
        percentile of 1.98 (median sigma 4.4 mm, as the Cramer-Rao bound; seeds 1-3:
        RMS 1.13-1.29). Later it grows
        optimistic, the likelihood leaving out model errors (the thrusters' deviation,
        the residual's rise): median 1.18 and RMS 1.68 at + 0.9 s (30 contacts); in the
        first 50 ms the median is 0.8 but the RMS ~2, and a wrong link's sigma is not
        always large (the candidates' residuals tell the links apart)."""
        E = self._ep
        if E.count == 0:
            return float("nan")
        i = self.links.index(link)
        n_out, T = self.surfaces.frame(self._points[:, None])
        j = slice(i, i + 1)          # (that link only: its kernel ~20 us, all eight ~70 us)
        _, _, _, H = episode_derivatives(E.C[j], E.c[j], E.bb, E.Gfm[j], E.Gmm[j], E.cm[j], self._points[j],
                                         n_out[j, 0], T[j, 0])
        info = 0.5 * H[0]
        if not np.isfinite(info).all() or np.linalg.det(info) <= 0.0:
            return float("inf")
        return float(np.sqrt(np.trace(np.linalg.inv(info))))

    def _episode_step(self, entries: np.ndarray) -> np.ndarray:
        """One Gauss-Newton iteration of every link's D_L on its surface from its point,
        this sample's entry point (L, 3) offered as a fresh start; the least D_L where
        the force pushes in wins. Returns D_L per sample held (L,) (inf: no such point)."""
        E, S = self._ep, self.surfaces
        self._points, D = episode_step(E.C, E.c, E.bb, E.Gfm, E.Gmm, E.cm, S.kind, S.center, S.radius, S.hl,
                                       S.half, self._points, np.ascontiguousarray(entries),
                                       self._line_search, self.MAX_STEP)
        return D / max(E.count, 1)

    def isolate(self, q_full: np.ndarray, m_ext_c: np.ndarray, tau_ext_star: np.ndarray,
                t_ns: int | None = None, f_ext_t: np.ndarray | None = None) -> ContactEstimate:
        """Eqs. (25)-(31) at this sample (m_ext_c, tau_ext_star: the observer's residuals)
        and, with ``t_ns`` and ``episode_window`` > 0, the episode likelihood; f_ext_t (T)
        is needed when ``force_sigma`` is set (its rows enter the episode only)."""
        if self.nf and t_ns is not None and self.p.episode_window > 0.0 and (
                f_ext_t is None or np.shape(f_ext_t) != (3,) or not np.isfinite(f_ext_t).all()):
            raise ValueError(f"isolator: f_ext_t_sigma is set, so each sample needs 3 finite f_ext_t values, "
                             f"got {None if f_ext_t is None else np.asarray(f_ext_t).tolist()}")
        robot = self.robot
        pin.computeJointJacobians(self.model, self.data, q_full)
        ct = robot.com_terms(q_full, robot.mass_matrix(q_full))
        GiT = self.robot.gamma_inv_T(ct)
        r = np.concatenate((m_ext_c, tau_ext_star))
        jids = self.jids
        # J_tilde*^T at each joint origin (eq. 24 with r = 0), one stacked product
        Js = np.stack([pin.getJointJacobian(self.model, self.data, jid, pin.LOCAL_WORLD_ALIGNED)
                       for jid in jids])
        A_ep = GiT[self.ep_rows] @ Js.transpose(0, 2, 1)         # (L, nf + 3 + n, 6)
        A_os = np.ascontiguousarray(A_ep[:, self.nf:])            # (L, 3 + n, 6): eqs. (24)-(30)
        # (C order: np.stack of pinocchio's column-major rotations is not, another type for
        # numba than the warm-up's, compiled at the first alarm)
        Rs = np.ascontiguousarray(np.stack([self.data.oMi[jid].rotation for jid in jids]))
        # eqs. (27)-(30) for all candidates at once (compiled: episode_kernel.candidate_lines)
        W = self.W = self._whitening(ct)
        S = self.surfaces
        Fs, oks, p_ls, entries, hits, deltas = candidate_lines(
            A_os, W, r, Rs, self.rank_tol, S.kind, S.center, S.radius, S.hl, S.half)
        f_w = Fs[:, 0:3]
        cands = [Candidate(link, float(deltas[i]), p_ls[i], f_w[i], bool(hits[i]), bool(oks[i]))
                 for i, link in enumerate(self.links)]
        best = min(cands, key=lambda k: k.delta)                  # eq. (30), per sample
        sigma = float("nan")
        if self.p.episode_window > 0.0 and t_ns is not None:
            t = t_ns * 1e-9
            if self.period_means:
                self._add_with_period_mean(t_ns, A_ep, Rs, W, r, f_ext_t)
            else:
                if self.nf:
                    W_ep, r_ep = self._whitening(ct, episode=True), np.concatenate((f_ext_t, r))
                else:
                    W_ep, r_ep = W, r
                if self.p.residual_gain is None:
                    WA = W_ep @ A_ep
                    self._ep.add(t, self.p.episode_period, WA[:, :, 0:3], WA[:, :, 3:6], W_ep @ r_ep, Rs)
                else:       # the maps lagged as the residual is, in link axes
                    Lf, Lm = self._lagged_maps(t_ns, A_ep[:, :, 0:3] @ Rs, A_ep[:, :, 3:6] @ Rs)
                    self._ep.add(t, self.p.episode_period, W_ep @ Lf, W_ep @ Lm, W_ep @ r_ep)
            D = self._episode_step(entries)
            if np.isfinite(D).any():       # else no link has an inward point yet: per sample
                for i, k in enumerate(cands):          # each link at its episode point
                    k.point_link = self._points[i]
                    k.delta = float(np.sqrt(max(D[i], 0.0))) if np.isfinite(D[i]) else float("inf")   # D >= 0 (rounding)
                best = cands[int(np.argmin(D))]
                sigma = self.point_sigma(best.link)
        i = self.links.index(best.link)
        X = self.data.oMi[jids[i]]
        p_l = best.point_link
        prior = None
        if self.fuse_period_mean and self._f_mean is not None and t_ns is not None:
            # the newest period mean, at the residual's level (times its rise: the
            # episode's f rows), as three rows beside this sample's
            prior = (self._f_mean * self._rise(t_ns * 1e-9), self.p.force_sigma)
        f_best, res_w, f_cov = self._force_at(A_os[i], X.rotation @ p_l, r, prior)    # pure force at the point
        _, _, R_tb, Jv_bar = ct
        Jv_arm = Jv_bar[:, self.arm - 6]
        tau_hat = tau_ext_star + Jv_arm.T @ R_tb.T @ f_best       # eq. (61)
        return ContactEstimate(True, best.link, p_l, X.act(p_l), f_best, float(np.linalg.norm(res_w)),
                               [(k.link, k.delta) for k in cands], f_best.copy(), tau_hat,
                               "" if best.rank_ok else "rank-deficient map at the chosen link", sigma, f_cov,
                               self.f_periods, self.keeps_period_means)
