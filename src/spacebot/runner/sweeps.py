"""``spacebot sweep false-alarms|isolation|delay``: the long checks (issue 4, and the
loop's tolerance of output latency).

All run ``spacebot sim`` (the very cores of the node graph) in worker processes.

false-alarms
    Contact-free scenarios (default: contact_free_motion and contact_free_hold, 60 s),
    several seeds, noise and actuator non-idealities on, the committed thresholds. Per
    run: alarm activations (every one is false) and the largest |r_i| / threshold_i seen
    (how close the run came to a false alarm).

isolation
    N random single contacts (seeded): a link among base_link and link1..link6, a point
    uniform on its collision surface (the lateral surface of an arm link: its end caps
    are the joints shared with the neighbouring links, out of reach), a force of 5-20 N along the inward normal plus a
    random tangential part of up to 0.5 times the normal magnitude, starting at a random
    time in [1, 2] s for 1 s, under the hold controller with noise on. Per contact: the
    isolated link and the metrics of interfaces.md section 5 (isolation error over the
    settled window, detection + 0.25 s to contact end; force error), and the likelihood
    gap at the contact's last sample: the isolator's episode cost D (eq. 30 summed, per
    sample held) at the true point minus that at its estimate. A gap >= 0 means the
    estimate explains the residuals at least as well as the truth does: the data cannot
    tell them apart, and no isolator using this model could.

    Also per contact: the isolation error at the start of the settled window (detection
    + 0.25 s, where the max error mostly sits) and the Cramer-Rao bound there
    (:func:`isolation_crb`): the least RMS error any unbiased estimate of the point can
    have from the residuals seen so far, given the residual noise. A median bound near
    the 1 cm target says the target is out of reach of the sensors, not of the isolator.

delay
    Scenarios (default: contact_free_motion, contact_free_hold, collision_handling) at
    each ``time.actuation_delay_ticks`` asked for (default 0, 1, 2, 3; timing.py): per run
    the false alarms, the largest attitude error and, where there is a contact, the
    detection, the isolated link and the peak contact force. How much output latency the
    controllers tolerate. Beside the runs, the delay model of the nominal joint PD
    (control/margin.py) on the arm inertia along contact_free_motion's first 10 s: its
    worst spectral radius at each delay and the delay it predicts the loop tolerates.

reaction
    Random obstacle contacts met by the reaction, per escape latch: runner/reaction_sweep.py.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..config import Config
from ..model.robot import load_robot
from ..scenario import parse_scenario
from .pool import run_parallel
from .sim import contact_link_names, load_run_scenario

SWEEP_LINKS = ("base_link", "link1", "link2", "link3", "link4", "link5", "link6")


def angle_deg(a, b) -> float:
    """The angle between two 3-vectors [deg] (90 when either is zero)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    c = a @ b / max(np.linalg.norm(a) * np.linalg.norm(b), 1e-300)
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def _config(config_dir) -> Config:
    """A sweep's ``config_dir``: a config directory (None: the repo's) or a Config (with
    ``--set`` overrides, passed to the worker processes as it is)."""
    return config_dir if isinstance(config_dir, Config) else Config(config_dir)


def _false_alarm_run(args):
    from .sim import Simulation
    config_dir, path, seed, duration = args
    cfg = _config(config_dir)
    sc = load_run_scenario(cfg, path)
    sim = Simulation(cfg, sc, seed=seed, duration=duration)
    core = sim.pipeline.observer.core
    thr, f_thr = core.p.thresholds, core.p.force_threshold
    peak = np.zeros(thr.size)
    f_peak = [0.0]              # f_ext_t's largest PWM-period mean / force_threshold
    skip_ns = int(0.5e9)        # observer start-up (residuals start from zero, no transient expected)

    def watch(tr, out):
        if tr.t_ns >= skip_ns:
            np.maximum(peak, np.abs(np.r_[out.residual.m_ext_c, out.residual.tau_ext_star]) / thr, out=peak)
            if f_thr is not None and core.f_period_mean is not None:
                f_peak[0] = max(f_peak[0], float(np.linalg.norm(core.f_period_mean)) / f_thr)
    sim.on_tick = watch
    m = sim.run().metrics
    return {"scenario": sc.name, "seed": seed, "duration_s": sim.duration, "alarms": m["false_alarms"],
            "peak_ratio": float(peak.max()), "peak_component": int(np.argmax(peak)),
            "force_peak_ratio": f_peak[0] if f_thr is not None else None, "wall_s": m["wall_time_s"]}


def false_alarm_sweep(scenarios: list[str], seeds: list[int], duration: float | None = None,
                      config_dir=None, jobs=None, progress=False) -> dict:
    from ..observer.calibration import component_names
    work = [(config_dir, s, seed, duration) for s in scenarios for seed in seeds]
    rows = run_parallel(_false_alarm_run, work, jobs, progress, "false alarms")
    names = component_names(7)
    for r in rows:
        r["peak_component"] = names[r["peak_component"]]
    return {"runs": rows, "total_alarms": int(sum(r["alarms"] for r in rows)),
            "simulated_s": float(sum(r["duration_s"] for r in rows)),
            "max_peak_ratio": float(max(r["peak_ratio"] for r in rows)),
            "max_force_peak_ratio": max((r["force_peak_ratio"] for r in rows if r["force_peak_ratio"] is not None),
                                        default=None)}


def _delay_run(args):
    from .sim import Simulation
    config_dir, path, delay = args
    cfg = _config(config_dir).with_value("time.actuation_delay_ticks", int(delay))
    sc = load_run_scenario(cfg, path)
    m = Simulation(cfg, sc).run().metrics
    return {"scenario": sc.name, "delay_ticks": int(delay), "duration_s": sc.duration,
            "false_alarms": m["false_alarms"], "max_attitude_error_rad": m["max_attitude_error_rad"],
            "detected": m["detected"], "isolated_link": m["isolated_link"],
            "peak_contact_force_N": m["peak_contact_force_N"], "wall_s": m["wall_time_s"]}


NOMINAL_PATH_SCENARIO = "scenarios/contact_free_motion.yaml"     # (in the config directory)


def nominal_path_inertia(cfg: Config, scenario_path=None, duration: float = 10.0,
                         every_s: float = 0.25):
    """The free-floating arm inertia S(q) [kg m^2] along a closed-loop run (default:
    contact_free_motion's first 10 s, the whole 0.30 m trapezoid and its stop), every
    ``every_s`` of simulated time, for the delay model (control/margin.py). Returns
    ``(path, qdot, params)``: ``[(t [s], S)]``, the true joint rates of every tick
    (n_ticks, n_arm) [rad/s], and the run's ControlParams."""
    from ..control.margin import free_floating_arm_inertia
    from .sim import Simulation
    path_file = scenario_path or Path(cfg.dir) / NOMINAL_PATH_SCENARIO
    sim = Simulation(cfg, load_run_scenario(cfg, path_file), duration=duration)
    r = sim.robot
    every_ns = int(round(every_s * 1e9))
    path, qdot = [], []

    def on_tick(tr, out):
        qdot.append(tr.qdot.copy())
        if tr.t_ns % every_ns == 0:
            path.append((tr.t_ns * 1e-9, free_floating_arm_inertia(
                r, r.configuration(tr.p_tb, tr.quat_tb, tr.q, tr.gamma))))
    sim.on_tick = on_tick
    sim.run()
    return path, np.array(qdot), sim.pipeline.controller.core.p


def nominal_delay_model(cfg: Config, delays) -> dict:
    """The delay model's prediction for the config's nominal joint PD (module doc); with
    ``error`` instead when it cannot be made (e.g. a config without the scenario)."""
    from ..config import ConfigError
    from ..control.margin import stable_up_to, worst_spectral_radius
    from ..timing import TimeParams
    try:
        path, _, p = nominal_path_inertia(cfg.with_value("time.actuation_delay_ticks", 0))
    except (ConfigError, OSError, ValueError) as exc:
        return {"error": str(exc).splitlines()[0]}
    worst = worst_spectral_radius([S for _, S in path], p.nominal_k_q, p.nominal_d_q,
                                  TimeParams.from_config(cfg).tick, delays)
    return {"path": "contact_free_motion, 0-10 s", "worst_spectral_radius": worst,
            "stable_up_to_ticks": stable_up_to(worst)}


def delay_sweep(scenarios: list[str], delays: list[int], config_dir=None, jobs=None, progress=False) -> dict:
    """Each scenario at each actuation delay [ticks] (the ``delay`` sweep of the module
    doc), and the delay model's prediction (``model``)."""
    if not delays or min(delays) < 0:
        raise ValueError(f"--delays: expected ticks >= 0, got {delays}")
    model = nominal_delay_model(_config(config_dir), delays)       # (seconds; before the long runs)
    rows = run_parallel(_delay_run, [(config_dir, s, d) for s in scenarios for d in delays], jobs, progress, "delay")
    return {"runs": rows, "delays": list(delays), "model": model,
            # per scenario: the largest delay up to which no run raised a false alarm
            "tolerated_ticks": {sc: max((d for d in delays if all(
                r["false_alarms"] == 0 for r in rows if r["scenario"] == sc and r["delay_ticks"] <= d)), default=None)
                for sc in dict.fromkeys(r["scenario"] for r in rows)}}


def initial_configuration(cfg: Config):
    """The robot model and its initial configuration q0 of config/sim.yaml."""
    from ..plant.plant import PlantParams
    robot = load_robot(cfg)
    ini = PlantParams.from_config(cfg).initial
    k = robot.idx_q_gimbal.size
    return robot, robot.configuration(ini["base_position"], ini["attitude"], ini["joint_positions"],
                                      ini["gimbal_angles"][:k] if k else None)


def initial_placements(cfg: Config):
    """The robot model and its links' placements in T at the initial configuration of
    config/sim.yaml (name -> pinocchio.SE3)."""
    robot, q0 = initial_configuration(cfg)
    return robot, robot.link_placements(q0)


def random_contacts(n: int, seed: int, cfg: Config) -> list[dict]:
    """The sweep's contacts (module docstring), as scenario contact entries (link frame
    points, world-frame forces at the initial configuration of config/sim.yaml)."""
    from ..observer.calibration import surface_samples
    from ..observer.isolation import link_geometries
    robot, X = initial_placements(cfg)
    rng = np.random.default_rng(seed)
    geoms = link_geometries(robot)
    out = []
    for _ in range(n):
        link = SWEEP_LINKS[rng.integers(len(SWEEP_LINKS))]
        (p_l, n_in), = surface_samples(geoms[link], 1, rng, caps=False)
        t1 = np.cross(n_in, rng.normal(size=3))
        t1 /= np.linalg.norm(t1)
        mag = rng.uniform(5.0, 20.0)
        f_l = mag * (n_in + rng.uniform(0.0, 0.5) * t1)
        out.append({"type": "applied_force", "link": link, "point": [float(x) for x in p_l],
                    "force": [float(x) for x in X[link].rotation @ f_l], "frame": "world",
                    "start": float(rng.uniform(1.0, 2.0)), "duration": 1.0})
    return out


def isolation_crb(iso, q_full: np.ndarray, link: str, p_link: np.ndarray, f_world: np.ndarray,
                  n_samples: int, a: np.ndarray, n_periods: int = 0) -> float:
    """Cramer-Rao lower bound [m] on the RMS error of an unbiased estimate of a contact
    point on ``link``'s surface (link frame ``p_link``; force ``f_world`` in T, held)
    from ``n_samples`` 200 Hz residual samples.

    The residual of eq. (21) is r_k = a r_{k-1} + (1 - a) y_k with y_k = A(p) f + w_k
    (A: the force columns of J_tilde_p*^T, eq. 24; ``a`` = exp(-K dt) per component). The
    innovations y_k carry all the information of the residual stream; their noise w_k is
    white with the std sigma_raw = residual_sigma sqrt((1 + a) / (1 - a)) that makes the
    filtered residual's std ``residual_sigma`` (the isolator's measured noise model; the
    thrusters' deviation is left out, so the bound is optimistic). That is exact for
    tau*, whose noise is the torque sensors' (an input of the filter). Most of m_ext_c's
    is gyro and VSCMG noise in the momentum itself, white in the residual: counted that
    way (sigma_raw = residual_sigma, a = 0 for those rows) the sweep's median bound moves
    by under 3 % (seed 0: 26.3 mm both ways, seed 1: 7.5 -> 7.3 mm): tau* sets it. With
    G = [dA f / du_1, dA f / du_2, A] / sigma_raw (u: the two surface tangents), the
    Fisher information of u with f unknown is n (G_u^T G_u - G_u^T G_f (G_f^T G_f)^-1
    G_f^T G_u); the bound is the root of the trace of its inverse. Evaluation only: it
    uses the true configuration, point and force.

    With ``iso.period_means`` (f_ext_t_rows: period_mean) the f_ext_t rows are not
    residual samples but ``n_periods`` PWM-period means of the force itself (T), each of
    noise ``force_sigma``: they add n_periods diag(1 / force_sigma^2) to the force block
    of the information, and ``a`` covers the m_ext_c and tau* rows only."""
    p = np.asarray(p_link, float)
    f = np.asarray(f_world, float)
    _, T = iso.surfaces.frame(np.tile(p, (len(iso.links), 1, 1)))
    t = T[iso.links.index(link), 0]            # (3, 2) unit tangents, link frame
    h = 1e-6
    k0 = iso.nf - iso.nf_lagged                # leading f rows that are period means
    rows, sigma = iso.ep_rows[k0:], iso.ep_sigma[k0:]
    du = [(iso.force_map(q_full, link, p + h * t[:, j], rows) - iso.force_map(q_full, link, p - h * t[:, j], rows))
          @ f / (2 * h) for j in range(2)]
    sigma_raw = sigma * np.sqrt((1 + a) / (1 - a))
    G = np.column_stack(du + [iso.force_map(q_full, link, p, rows)]) / sigma_raw[:, None]
    J = n_samples * (G.T @ G)                  # Fisher information of (u1, u2, f)
    if k0:
        J[2:, 2:] += n_periods * np.diag(1.0 / iso.p.force_sigma ** 2)
    info = J[:2, :2] - J[:2, 2:] @ np.linalg.solve(J[2:, 2:], J[2:, :2])
    return float(np.sqrt(np.trace(np.linalg.inv(info))))


def _isolation_run(args):
    from .sim import Simulation
    config_dir, i, contact, noise = args
    cfg = _config(config_dir)
    links = contact_link_names(cfg)
    doc = {"name": f"isolation_sweep_{i}", "duration": contact["start"] + contact["duration"] + 0.2,
           "seed": 1000 + i, "noise": noise, "actuator_nonidealities": True, "controller": "hold",
           "contacts": [contact]}
    sc = parse_scenario(doc, f"isolation_sweep[{i}]", link_names=links)
    sim = Simulation(cfg, sc)
    iso = sim.pipeline.isolator.core
    t_end_ns = int(round((contact["start"] + contact["duration"]) * 1e9))
    t_start_ns = int(round(contact["start"] * 1e9))
    obs = sim.pipeline.observer.core.p
    n = sim.pipeline.robot.n_arm
    # the residual filter's pole per row of the per-sample likelihood (eq. 21 gains)
    a = np.exp(-np.r_[[obs.gain_f] * iso.nf_lagged, [obs.gain_m] * 3, [obs.gain_tau] * n] * sim.time.tick)
    robot = sim.pipeline.robot
    modes = sim.pipeline.modes.core               # (the mode switcher's escape latch rule)
    gap, settle = {}, {}

    def watch(tr, out):
        # the likelihood gap at the contact's last sample (evaluation only: the isolator
        # never sees the truth): D at the true point minus D at the estimate, per sample
        est = out.contact
        if est is not None and est.valid and abs(tr.t_ns - t_end_ns) < sim.time.tick_ns // 2:
            gap["v"] = iso.episode_cost(contact["link"], contact["point"]) - iso.episode_cost(est.link, est.point_link)
        if "det" not in settle and out.residual.alarm_active and tr.contacts:
            settle["det"] = tr.t_ns
        # the isolated link after detection: when it last changed before the contact's end,
        # and which it was at the escape latch (detection + escape_settle_time, later while
        # escape_period_mean_wait passes over an estimate with no f_ext_t period mean: the
        # estimate a reaction is built from, ModeSwitcher.latch_due)
        if "det" in settle and est is not None and est.valid and tr.t_ns <= t_end_ns:
            if settle.get("link") != est.link:
                settle["link"], settle["link_t"] = est.link, tr.t_ns
            if "latch_link" not in settle and modes.latch_due(tr.t_ns * 1e-9, settle["det"] * 1e-9,
                                                               est.period_means_for_latch):
                settle["latch_link"] = est.link
                if tr.contacts:           # the escape direction's error: f_hat against the true force
                    settle["latch_angle"] = angle_deg(est.force_world, tr.contacts[0].force_world)
        # the start of the settled window (interfaces.md section 5): error and bound there
        if ("det" in settle and "crb" not in settle and tr.contacts and est is not None and est.valid
                and tr.t_ns >= settle["det"] + int(0.25e9)):
            q = robot.configuration(tr.p_tb, tr.quat_tb, tr.q, tr.gamma)
            X = robot.link_placements(q)[contact["link"]]      # (a wrong link: no error, counted as inf)
            settle["err"] = (float(np.linalg.norm(X.act(est.point_link) - X.act(np.asarray(contact["point"]))))
                             if est.link == contact["link"] else None)
            settle["sigma"] = float(est.point_sigma)        # the isolator's own uncertainty there
            cov = np.asarray(est.force_covariance, float)   # and its force's: the squared Mahalanobis distance
            if est.link == contact["link"] and np.isfinite(cov).all():
                d = est.force_world - tr.contacts[0].force_world
                settle["f_m2"] = float(d @ np.linalg.solve(cov, d))
            settle["crb"] = isolation_crb(iso, q, contact["link"], contact["point"], tr.contacts[0].force_world,
                                          -(-(tr.t_ns - t_start_ns) // sim.time.tick_ns), a,   # innovations since the start (a partial first one counted whole: the bound errs low)
                                          iso.f_periods)        # (period_mean: the PWM-period means the isolator had)
    sim.on_tick = watch
    m = sim.run().metrics
    return {"i": i, "link": contact["link"], "force_N": float(np.linalg.norm(contact["force"])),
            "likelihood_gap": gap.get("v"),
            "error_at_settle_m": settle.get("err"), "crb_at_settle_m": settle.get("crb"),
            "point_sigma_at_settle_m": settle.get("sigma"),
            "force_mahalanobis2_at_settle": settle.get("f_m2"),
            "link_settled_after_s": (settle["link_t"] - settle["det"]) * 1e-9 if "link_t" in settle else None,
            "link_at_latch": settle.get("latch_link"), "force_angle_at_latch_deg": settle.get("latch_angle"),
            "escape_settle_time_s": modes.escape_settle_time,
            "isolated_link": m["isolated_link"], "detected": m["detected"],
            "detection_delay_s": m["detection_delay_s"], "isolation_error_max_m": m["isolation_error_max_m"],
            "isolation_error_rms_m": m["isolation_error_rms_m"], "force_error_rel_rms": m["force_error_rel_rms"]}


def isolation_sweep(n: int = 50, seed: int = 0, config_dir=None, jobs=None, progress=False,
                    noise: bool = True) -> dict:
    cfg = _config(config_dir)
    contacts = random_contacts(n, seed, cfg)
    rows = run_parallel(_isolation_run, [(config_dir, i, c, noise) for i, c in enumerate(contacts)], jobs,
                        progress, "isolation")
    right = [r["isolated_link"] == r["link"] for r in rows]
    err = np.array([r["isolation_error_max_m"] if r["isolation_error_max_m"] is not None else np.inf
                    for r in rows])
    rms = np.array([r["isolation_error_rms_m"] if r["isolation_error_rms_m"] is not None else np.inf
                    for r in rows])
    per_link = {}
    for link in SWEEP_LINKS:
        sel = [k for k, r in enumerate(rows) if r["link"] == link]
        if sel:
            per_link[link] = {"contacts": len(sel), "right_link": int(sum(right[k] for k in sel)),
                              "median_error_max_m": float(np.median(err[sel])),
                              "median_crb_at_settle_m": float(np.median([rows[k]["crb_at_settle_m"] or np.inf for k in sel]))}
    return {"contacts": n, "seed": seed, "noise": noise, "rows": rows,
            "right_link_fraction": float(np.mean(right)), "detected_fraction": float(np.mean([r["detected"] for r in rows])),
            "median_isolation_error_max_m": float(np.median(err)),
            "median_isolation_error_rms_m": float(np.median(rms)),
            "wrong_link": int(len(rows) - sum(right)),
            "wrong_link_at_likelihood_limit": int(sum(1 for r, ok in zip(rows, right) if not ok
                                                      and r["likelihood_gap"] is not None and r["likelihood_gap"] >= 0.0)),
            "median_crb_at_settle_m": float(np.median([r["crb_at_settle_m"] if r["crb_at_settle_m"] is not None else np.inf for r in rows])),
            "median_error_at_settle_m": float(np.median([r["error_at_settle_m"] if r["error_at_settle_m"] is not None else np.inf for r in rows])),
            "median_force_error_rel_rms": float(np.median([r["force_error_rel_rms"] if r["force_error_rel_rms"] is not None else np.inf for r in rows])),
            # ContactEstimate.point_sigma against the error at the settled window's start
            # (right link): a calibrated uncertainty gives a normalized error of RMS 1
            **_sigma_calibration(rows),
            **_force_calibration(rows),
            **_link_settling(rows),
            "per_link": per_link}


def _link_settling(rows: list[dict]) -> dict:
    """How long after detection the isolated link kept changing (its last change before
    the contact's end: median, 90th percentile, max [s]), how often the estimate at the
    escape latch (detection + escape_settle_time, ModeSwitcher.latch_due: what a reaction's escape directions
    are built from, eqs. 59-61) was on the true link, and the angle between its force and
    the true one there (median, 90th percentile, max [deg])."""
    t = np.array([r["link_settled_after_s"] for r in rows if r.get("link_settled_after_s") is not None])
    latch = [r["link_at_latch"] == r["link"] for r in rows if r.get("link_at_latch") is not None]
    ang = np.array([r["force_angle_at_latch_deg"] for r in rows if r.get("force_angle_at_latch_deg") is not None])
    return {"link_settled_after_s": {"median": float(np.median(t)), "p90": float(np.quantile(t, 0.9)),
                                     "max": float(t.max())} if t.size else None,
            "right_link_at_latch_fraction": float(np.mean(latch)) if latch else None,
            "force_angle_at_latch_deg": {"median": float(np.median(ang)), "p90": float(np.quantile(ang, 0.9)),
                                         "max": float(ang.max())} if ang.size else None,
            "escape_settle_time_s": rows[0].get("escape_settle_time_s") if rows else None}


def _sigma_calibration(rows: list[dict]) -> dict:
    """Median point_sigma and the error / point_sigma statistics at settle (right link, finite sigma)."""
    z = [(r["error_at_settle_m"], r["point_sigma_at_settle_m"]) for r in rows
         if r.get("error_at_settle_m") is not None and r.get("point_sigma_at_settle_m") is not None
         and np.isfinite(r["point_sigma_at_settle_m"]) and r["point_sigma_at_settle_m"] > 0.0]
    if not z:
        return {"median_point_sigma_at_settle_m": None, "normalized_error_at_settle": None}
    e, sig = np.array(z).T
    u = e / sig
    return {"median_point_sigma_at_settle_m": float(np.median(sig)),
            "normalized_error_at_settle": {"contacts": int(u.size), "median": float(np.median(u)),
                                           "rms": float(np.sqrt(np.mean(u ** 2))), "p90": float(np.quantile(u, 0.9))}}


def _force_calibration(rows: list[dict]) -> dict:
    """ContactEstimate.force_covariance against the force error at settle (right link):
    the squared Mahalanobis distance is chi-square with 3 degrees of freedom for a
    calibrated covariance (median 2.37, 95 % under 7.81). The covariance takes the point
    as known and the residual noise as whitened, so a larger spread says by how much
    the force is less certain than it claims."""
    from scipy.stats import chi2
    m2 = np.array([r["force_mahalanobis2_at_settle"] for r in rows
                   if r.get("force_mahalanobis2_at_settle") is not None])
    if not m2.size:
        return {"force_covariance_calibration": None}
    return {"force_covariance_calibration": {
        "contacts": int(m2.size), "median_mahalanobis2": float(np.median(m2)),
        "chi2_3_median": float(chi2.median(3)),
        "within_chi2_3_95_fraction": float(np.mean(m2 <= chi2.ppf(0.95, 3)))}}


def table(rows: list[dict], cols: list[str]) -> str:
    """A plain-text table of sweep rows (for the terminal and the closing note)."""
    def fmt(v):
        if isinstance(v, float):
            return f"{v:.4g}"
        return "-" if v is None else str(v)
    cells = [[fmt(r.get(c)) for c in cols] for r in rows]
    w = [max(len(c), *(len(x[i]) for x in cells)) for i, c in enumerate(cols)]
    lines = ["  ".join(c.ljust(w[i]) for i, c in enumerate(cols))]
    lines += ["  ".join(x[i].ljust(w[i]) for i in range(len(cols))) for x in cells]
    return "\n".join(lines)


DEFAULT_FA_SCENARIOS = ("config/scenarios/contact_free_motion.yaml", "config/scenarios/contact_free_hold.yaml")
DEFAULT_DELAY_SCENARIOS = DEFAULT_FA_SCENARIOS + ("config/scenarios/collision_handling.yaml",)


def default_scenarios(config_dir=None, names=DEFAULT_FA_SCENARIOS) -> list[str]:
    base = Path(_config(config_dir).dir)
    return [str(base / "scenarios" / Path(s).name) for s in names]
