"""``spacebot sweep reaction``: the reaction (eqs. 59-61) on random obstacle contacts,
per escape latch.

The isolation sweep measures the estimate; this one measures what a reaction built from
it does to the contact. The mode switcher builds the escape directions from the
isolator's estimate ``mode_switcher.escape_settle_time`` after detection, or up to
``escape_period_mean_wait`` later while the estimate holds no f_ext_t period mean
(control/mode.py, ModeSwitcher.latch_due):
early, the estimate can still be on a wrong link with its force far off, and a direction
more than 90 deg off the contact force drives the robot *into* the obstacle; late, the
robot stays against the obstacle longer (until the latch the reaction holds the
detection pose, less the back-off of ``control.retreat_time``, control/law.py). The
sweep runs each contact once per latch asked for, and once without reaction (the
nominal controller carries on), on the same noise draws; ``--set
control.retreat_time=T`` compares retreats.

A contact (:func:`random_obstacle_contacts`, seeded): the nominal coordinated controller
moves the end effector 0.25 m along a random direction (uniform on the sphere) at a
random top speed of 3-6 cm/s from 0.5 s (``ee_trapezoid``, as collision_handling's
task); a contact-free reference run of the same scenario and seed gives the arm's pose at
a random time t_hit in [1.5, 3.5] s; a link among link2..link6 and a point on its lateral
collision surface are drawn until the point moves at 1 cm/s or more with its outward
normal within 60 deg of its velocity (the surface faces the motion: base_link and link1
barely move under the nominal controller, whose CoM is free); a 5 cm sphere (stiffness
2000 N/m, damping 20 N s/m: collision_handling's obstacle) is placed touching that
point at t_hit, on the outward side. The run ends 3 s after t_hit. Noise and actuator
non-idealities are on. The truth is read for evaluation only. The sphere is checked
against the reference run's whole path up to t_hit (:func:`reached_first`, coal
distances at every tick): a candidate that a link touches before t_hit, or that another
link comes within 1 mm of by then, is drawn again (``rejected`` counts them; before
session 32, 12 of seeds 0-2's 120 contacts were such, one touched from the first tick).
Each row still names the link touched and when (``touched_link``, ``contact_start_s``).

``--obstacle drifting`` and ``--obstacle free`` (:func:`random_moving_contacts`, beyond
the paper): the obstacle comes to a robot at rest (the nominal controller with no task:
joints held, attitude held, CoM free) anywhere on its body. A link among base_link and
link1..link6 and a point on its surface (an arm link's lateral one) are drawn from the
initial pose (the robot stays there until hit); the 5 cm sphere moves at 2-6 cm/s along
the inward normal tilted by up to 45 deg, touching the point at t_hit in [1.5, 3.5] s
(checked along the path as above, the robot in its initial pose: before session 32,
17 of the 160 contacts of seeds 0-1 were reached first, 6 of them by base_link from the
first tick, the path to a link1 point passing through the base). ``drifting``: it keeps
its velocity (infinitely heavy: a client spacecraft's appendage). ``free``: a
free-flying sphere of 2-20 kg (log-uniform; debris, a released tool) that the contact
pushes back. The run without reaction is the same controller with no reaction: the
robot, its CoM free, is shoved off.

Per run: the contact metrics of interfaces.md section 5 (peak force, impulse, episodes:
more than one is a re-contact), the detection, the isolated link, whether the robot is
still in contact at the end, and the angle between the latched escape force f_hat_t and
the true contact force (the mean over the first 0.3 s of contact: the obstacle's normal
there); beside it (``normal_angle_deg``, session 32) the angle the inward surface normal
at the isolated point, at the latch, makes with that force (another escape direction:
a frictionless contact pushes along the normal). Per policy: the statistics over the
contacts.
"""
from __future__ import annotations

import numpy as np

from ..scenario import parse_scenario
from .pool import run_parallel
from .sim import contact_link_names
from .sweeps import SWEEP_LINKS, _config, angle_deg, initial_configuration

OBSTACLE_KINDS = ("fixed", "drifting", "free")
REACTION_LINKS = ("link2", "link3", "link4", "link5", "link6")
OBSTACLE = {"type": "obstacle", "shape": "sphere", "radius": 0.05, "stiffness": 2000.0, "damping": 20.0}
TASK_DISTANCE_M = 0.25
SPEED_RANGE_MPS = (0.03, 0.06)
HIT_TIME_RANGE_S = (1.5, 3.5)
AFTER_HIT_S = 3.0
MIN_POINT_SPEED_MPS = 0.01
MIN_FACING_COS = 0.5                 # outward normal within 60 deg of the point's velocity
FORCE_WINDOW_S = 0.3                 # the true force direction: its mean over this much of the contact
DEFAULT_LATCHES_S = (0.0, 0.02, 0.05, 0.1, 0.15)
MOVING_SPEED_RANGE_MPS = (0.02, 0.06)      # drifting and free obstacles
MAX_TILT_DEG = 45.0                        # their approach: the inward normal tilted by up to this
FREE_MASS_RANGE_KG = (2.0, 20.0)           # log-uniform
NEIGHBOUR_CLEARANCE_M = 1e-3               # every other link's least clearance until t_hit
MAX_ATTEMPTS = 500                         # draws per contact before giving up


def _scenario_doc(i: int, axis, speed: float | None, controller: str, duration: float, contacts=()) -> dict:
    """A sweep run's scenario: the nominal task along ``axis`` at ``speed`` [m/s] (none
    when axis is None: the robot at rest)."""
    doc = {"name": f"reaction_sweep_{i}", "duration": float(duration), "seed": 2000 + i, "noise": True,
           "actuator_nonidealities": True, "controller": controller, "contacts": [dict(c) for c in contacts]}
    if axis is not None:
        doc["nominal_task"] = {"type": "ee_trapezoid", "axis": [float(x) for x in axis],
                               "distance": TASK_DISTANCE_M, "max_speed": float(speed), "start": 0.5}
    return doc


def reached_first(cfg, robot, obstacle: dict, link: str, k_hit: int, config_at) -> bool:
    """Whether ``obstacle`` (a scenario entry) is touched before tick k_hit, or comes
    within NEIGHBOUR_CLEARANCE_M of a link other than ``link`` by then, along the path of
    configurations ``config_at(k)`` (q at tick k) and the obstacle's own motion: the
    draw it makes is then not the contact it names (module docstring). Distances from
    coal (ContactModel.link_clearances), at every tick from 0 to k_hit."""
    import pinocchio as pin
    from ..plant.contacts import ContactModel
    from ..timing import TimeParams
    tick = TimeParams.from_config(cfg).tick
    model = ContactModel(robot, parse_scenario(_scenario_doc(0, None, None, "nominal", 1.0, [obstacle]),
                                               "reaction_sweep[check]", link_names=contact_link_names(cfg)))
    data = robot.model.createData()
    q_last = None
    for k in range(k_hit + 1):
        q = config_at(k)
        if q is not q_last:
            pin.forwardKinematics(robot.model, data, q)
            q_last = q
        d = model.link_clearances(k * tick, data)
        if any(v <= NEIGHBOUR_CLEARANCE_M for name, v in d.items() if name != link):
            return True
        if k < k_hit and d[link] <= 0.0:
            return True
    return False


def _draw(args) -> dict:
    """One contact of :func:`random_obstacle_contacts` (its docstring): a reference run,
    then the point. ValueError if no link point faces the motion at t_hit."""
    from ..observer.calibration import surface_samples
    from ..observer.isolation import link_geometries
    from .sim import Simulation
    config_dir, i, seed = args
    cfg = _config(config_dir)
    rng = np.random.default_rng([seed, i])
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    speed = rng.uniform(*SPEED_RANGE_MPS)
    t_hit = rng.uniform(*HIT_TIME_RANGE_S)
    sim = Simulation(cfg, parse_scenario(_scenario_doc(i, axis, speed, "nominal", t_hit + 0.05),
                                         f"reaction_sweep[{i}]", link_names=contact_link_names(cfg)))
    robot = sim.robot
    k_hit = int(round(t_hit / sim.time.tick))
    t_hit = k_hit * sim.time.tick
    configs = {}

    def watch(tr, out):            # (the truth: this picks where to put the obstacle)
        k = int(round(tr.t_ns / sim.time.tick_ns))
        if k <= k_hit:
            configs[k] = robot.configuration(tr.p_tb, tr.quat_tb, tr.q, tr.gamma)
    sim.on_tick = watch
    sim.run()
    geoms = link_geometries(robot)
    X0, X1 = robot.link_placements(configs[k_hit - 1]), robot.link_placements(configs[k_hit])
    rejected = 0            # candidates that face the motion but whose obstacle reached_first refuses
    for _ in range(MAX_ATTEMPTS):
        link = REACTION_LINKS[rng.integers(len(REACTION_LINKS))]
        (p_l, n_in), = surface_samples(geoms[link], 1, rng, caps=False)
        p1 = X1[link].act(p_l)
        v = (p1 - X0[link].act(p_l)) / sim.time.tick
        n_out = -(X1[link].rotation @ n_in)
        if np.linalg.norm(v) >= MIN_POINT_SPEED_MPS and n_out @ v >= MIN_FACING_COS * np.linalg.norm(v):
            obstacle = {**OBSTACLE, "center": (p1 + OBSTACLE["radius"] * n_out).tolist()}
            if reached_first(cfg, robot, obstacle, link, k_hit, configs.__getitem__):
                rejected += 1
                continue
            return {"i": i, "axis": axis.tolist(), "speed_mps": float(speed), "t_hit_s": float(t_hit),
                    "link": link, "point": p_l.tolist(), "point_speed_mps": float(np.linalg.norm(v)),
                    "rejected": rejected, "obstacle": obstacle}
    raise ValueError(f"reaction sweep contact {i} (seed {seed}): no link point faces the motion at {t_hit:.3f} s "
                     f"with its obstacle free of the path until then ({rejected} that faced it were not)")


def random_obstacle_contacts(n: int, seed: int, config_dir=None, jobs=None, progress=False) -> list[dict]:
    """n obstacle contacts (module docstring), each from a contact-free reference run."""
    return run_parallel(_draw, [(config_dir, i, seed) for i in range(n)], jobs, progress, "reaction: draw")


def random_moving_contacts(n: int, seed: int, kind: str, config_dir=None) -> list[dict]:
    """n contacts of a ``drifting`` or ``free`` obstacle with the robot at rest (module
    docstring), drawn on the initial pose (no reference run: nothing moves the robot
    before the contact). Obstacle centres and velocities in T."""
    from ..observer.calibration import surface_samples
    from ..observer.isolation import link_geometries
    from ..timing import TimeParams
    if kind not in ("drifting", "free"):
        raise ValueError(f"reaction sweep: a moving obstacle is drifting or free, not {kind!r}")
    cfg = _config(config_dir)
    robot, q0 = initial_configuration(cfg)
    X = robot.link_placements(q0)
    geoms = link_geometries(robot)
    tick = TimeParams.from_config(cfg).tick
    rng = np.random.default_rng([seed, 1 + OBSTACLE_KINDS.index(kind)])
    out = []
    for i in range(n):
        for rejected in range(MAX_ATTEMPTS):
            k_hit = int(round(rng.uniform(*HIT_TIME_RANGE_S) / tick))
            t_hit = k_hit * tick
            link = SWEEP_LINKS[rng.integers(len(SWEEP_LINKS))]
            (p_l, n_in), = surface_samples(geoms[link], 1, rng, caps=False)
            n_out = -(X[link].rotation @ n_in)
            t1 = np.cross(n_out, rng.normal(size=3))
            t1 /= np.linalg.norm(t1)
            tilt = np.radians(rng.uniform(0.0, MAX_TILT_DEG))
            d = -np.cos(tilt) * n_out + np.sin(tilt) * t1          # approach direction (unit)
            speed = rng.uniform(*MOVING_SPEED_RANGE_MPS)
            ob = {**OBSTACLE, "center": (X[link].act(p_l) + OBSTACLE["radius"] * n_out - speed * t_hit * d).tolist(),
                  "velocity": (speed * d).tolist()}
            if kind == "free":
                ob["mass"] = float(np.exp(rng.uniform(*np.log(FREE_MASS_RANGE_KG))))
            # (the robot at rest: its initial pose all along the path)
            if not reached_first(cfg, robot, ob, link, k_hit, lambda k: q0):
                break
        else:
            raise ValueError(f"reaction sweep contact {i} (seed {seed}): every path of {MAX_ATTEMPTS} drawn "
                             "reached another link first")
        out.append({"i": i, "obstacle_kind": kind, "axis": None, "speed_mps": None, "t_hit_s": float(t_hit),
                    "link": link, "point": p_l.tolist(), "approach_tilt_deg": float(np.degrees(tilt)),
                    "obstacle_speed_mps": float(speed), "rejected": rejected, "obstacle": ob})
    return out


def _run(args) -> dict:
    from .sim import Simulation
    config_dir, draw, latch_s = args
    cfg = _config(config_dir)
    if latch_s is not None:
        cfg = cfg.with_value("mode_switcher.escape_settle_time", float(latch_s))
    i = draw["i"]
    doc = _scenario_doc(i, draw["axis"], draw["speed_mps"], "nominal" if latch_s is None else "nominal_with_reaction",
                        draw["t_hit_s"] + AFTER_HIT_S, [draw["obstacle"]])
    sim = Simulation(cfg, parse_scenario(doc, f"reaction_sweep[{i}]", link_names=contact_link_names(cfg)))
    window_ns = int(round(FORCE_WINDOW_S * 1e9))
    rec = {"t0": None, "link": None, "f_sum": np.zeros(3), "f_hat": None, "normal": None, "in_contact": False}
    robot, surfaces = sim.robot, _surfaces(sim.robot)

    def watch(tr, out):            # (evaluation only: the loop never sees the truth)
        rec["in_contact"] = bool(tr.contacts)
        if tr.contacts:
            if rec["t0"] is None:
                rec["t0"], rec["link"] = tr.t_ns, tr.contacts[0].link
            if tr.t_ns < rec["t0"] + window_ns:
                rec["f_sum"] += sum(c.force_world for c in tr.contacts)
        la = out.mode.latch if out.mode is not None else None
        if rec["f_hat"] is None and la is not None and la.f_hat_t is not None:
            rec["f_hat"] = np.asarray(la.f_hat_t, float).copy()
            rec["t_latch"] = tr.t_ns * 1e-9
            rec["f_latch"] = sum(c.force_world for c in tr.contacts) if tr.contacts else None
            c = out.contact
            if c is not None and c.valid:
                rec["angle_sigma"] = float(np.degrees(force_angle_sigma(c.force_world, c.force_covariance)))
            if c is not None and c.valid and np.isfinite(c.point_link).all():
                # the inward surface normal at the isolated point, then (another escape
                # direction, for comparison: a frictionless contact pushes along it)
                if c.link in surfaces:
                    X = robot.link_placements(robot.configuration(tr.p_tb, tr.quat_tb, tr.q, tr.gamma))[c.link]
                    n_out = surfaces[c.link].normals(np.reshape(c.point_link, (1, 1, 3)))[0, 0]
                    rec["normal"] = -(X.rotation @ n_out)
    sim.on_tick = watch
    m = sim.run().metrics
    f, g = rec["f_sum"], rec["f_hat"]
    ang = angle_deg(f, g) if g is not None and np.linalg.norm(f) > 0 and np.linalg.norm(g) > 0 else None
    n = rec["normal"]
    ang_n = angle_deg(f, n) if n is not None and np.linalg.norm(f) > 0 else None
    return {"i": i, "escape_settle_time_s": latch_s, "link": draw["link"], "touched_link": rec["link"],
            "contact_start_s": None if rec["t0"] is None else rec["t0"] * 1e-9,
            "detected": m["detected"], "detection_delay_s": m["detection_delay_s"],
            "isolated_link": m["isolated_link"], "false_alarms": m["false_alarms"],
            "escape_angle_deg": ang, "normal_angle_deg": ang_n,
            "escape_angle_sigma_deg": rec.get("angle_sigma"), "latch_s": rec.get("t_latch"),
            "escape_angle_at_latch_deg": (angle_deg(rec["f_latch"], g) if rec.get("f_latch") is not None
                                          and g is not None and np.linalg.norm(rec["f_latch"]) > 0 else None),
            "peak_contact_force_N": m["peak_contact_force_N"],
            "contact_impulse_Ns": m["contact_impulse_Ns"], "contact_episodes": m["contact_episodes"],
            "in_contact_at_end": rec["in_contact"]}


def force_angle_sigma(f: np.ndarray, cov: np.ndarray) -> float:
    """The 1-sigma uncertainty [rad] of the direction of a force estimate f (any frame
    [N]) with covariance cov (3 x 3 [N^2], same frame): the largest standard deviation
    of f across its own direction, over |f| (first order). inf for a zero force, NaN
    for an unknown covariance."""
    f, cov = np.asarray(f, float), np.asarray(cov, float)
    n = float(np.linalg.norm(f))
    if not np.isfinite(cov).all() or not np.isfinite(f).all():
        return float("nan")
    if n <= 0.0:
        return float("inf")
    u = f / n
    P = np.eye(3) - np.outer(u, u)
    lam = float(np.linalg.eigvalsh(P @ (0.5 * (cov + cov.T)) @ P)[-1])
    return float(np.sqrt(max(lam, 0.0)) / n)


def _surfaces(robot) -> dict:
    """Each candidate link's collision surface (observer.isolation.Surfaces of one link)."""
    from ..observer.isolation import Surfaces, link_geometries
    return {name: Surfaces([g]) for name, g in link_geometries(robot).items()}


def _stats(x) -> dict | None:
    x = np.asarray([v for v in x if v is not None], float)
    if not x.size:
        return None
    return {"median": float(np.median(x)), "p90": float(np.quantile(x, 0.9)), "max": float(x.max()),
            "mean": float(x.mean())}


def policy_summary(rows: list[dict]) -> dict:
    """One policy's rows: detection, impulse and peak statistics, re-contacts, contacts
    still held at the end, escape directions more than 45 / 90 deg off."""
    ang = [r["escape_angle_deg"] for r in rows if r["escape_angle_deg"] is not None]
    return {"runs": len(rows), "detected": int(sum(r["detected"] for r in rows)),
            "contact_impulse_Ns": _stats(r["contact_impulse_Ns"] for r in rows),
            "peak_contact_force_N": _stats(r["peak_contact_force_N"] for r in rows),
            "recontacts": int(sum(r["contact_episodes"] > 1 for r in rows)),
            "in_contact_at_end": int(sum(r["in_contact_at_end"] for r in rows)),
            "escape_angle_deg": _stats(ang),
            # the inward normal at the isolated point, latched at the same time, for comparison
            "normal_angle_deg": _stats(r.get("normal_angle_deg") for r in rows),
            "escape_over_45_deg": int(sum(a > 45.0 for a in ang)),
            "escape_over_90_deg": int(sum(a > 90.0 for a in ang)),
            "right_link": int(sum(r["isolated_link"] == r["touched_link"] for r in rows)),
            "false_alarms": int(sum(r["false_alarms"] for r in rows))}


def reaction_sweep(n: int = 40, seed: int = 0, latches=DEFAULT_LATCHES_S, config_dir=None, jobs=None,
                   progress=False, no_reaction: bool = True, obstacle: str = "fixed") -> dict:
    """Every contact of :func:`random_obstacle_contacts` (``obstacle`` fixed) or
    :func:`random_moving_contacts` (drifting, free) under each escape latch [s] of
    ``latches`` (and, with ``no_reaction``, under the nominal controller alone)."""
    latches = [float(x) for x in latches]
    if not latches or any(not np.isfinite(x) or x < 0 for x in latches):
        raise ValueError(f"reaction sweep: the escape latches must be finite and >= 0 s, got {latches}")
    if obstacle not in OBSTACLE_KINDS:
        raise ValueError(f"reaction sweep: --obstacle is one of {', '.join(OBSTACLE_KINDS)}, not {obstacle!r}")
    draws = (random_obstacle_contacts(n, seed, config_dir, jobs, progress) if obstacle == "fixed"
             else random_moving_contacts(n, seed, obstacle, config_dir))
    policies = ([None] if no_reaction else []) + latches
    rows = run_parallel(_run, [(config_dir, d, p) for d in draws for p in policies], jobs, progress, "reaction")
    return {"contacts": n, "seed": seed, "obstacle": obstacle, "draws": draws, "rows": rows,
            "policies": [{"escape_settle_time_s": p, **policy_summary([r for r in rows if r["escape_settle_time_s"] == p])}
                         for p in policies]}


def policy_table(policies: list[dict]) -> str:
    """The per-policy summary as a plain-text table (the terminal, the closing note)."""
    from .sweeps import table

    def q(d, k, scale=1.0):
        return None if d is None else d[k] * scale
    rows = [{"escape latch": "no reaction" if p["escape_settle_time_s"] is None
             else f"{1e3 * p['escape_settle_time_s']:.0f} ms",
             "runs": p["runs"], "detected": p["detected"], "right link": p["right_link"],
             "impulse med": q(p["contact_impulse_Ns"], "median"), "p90": q(p["contact_impulse_Ns"], "p90"),
             "max": q(p["contact_impulse_Ns"], "max"), "mean [N s]": q(p["contact_impulse_Ns"], "mean"),
             "peak med": q(p["peak_contact_force_N"], "median"), "p90 [N]": q(p["peak_contact_force_N"], "p90"),
             "re-contacts": p["recontacts"], "held at end": p["in_contact_at_end"],
             "escape med": q(p["escape_angle_deg"], "median"), "p90 [deg]": q(p["escape_angle_deg"], "p90"),
             ">45": p["escape_over_45_deg"], ">90": p["escape_over_90_deg"]} for p in policies]
    return table(rows, list(rows[0]))
