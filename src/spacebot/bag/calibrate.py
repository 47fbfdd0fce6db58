"""``spacebot calibrate BAG [BAG ...] --out FILE``: detection thresholds from
contact-free recordings (rule and reported figures: spacebot/observer/calibration.py).

Reads only what a real spacecraft records: /observer/residual for the residuals, and the
first /sensors/joint_states, /sensors/vscmg and /estimation/attitude sample for the
configuration at which the smallest detectable force is evaluated. A bag whose
/plant/contact_truth (present in simulated bags) shows a contact is refused: it is not
contact-free. The output is a ROS 2 params file that overlays config/observer.yaml
(``--params-file`` after it, or copy the two vectors into it).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from ..config import Config
from ..model.robot import load_robot
from ..observer import calibration as cal
from ..observer.isolation import Isolator, IsolatorParams
from ..observer.residuals import ObserverParams
from ..scenario import load_scenario
from ..timing import TimeParams
from .reader import read_messages

_TOPICS = ["/observer/residual", "/plant/contact_truth", "/sensors/joint_states", "/sensors/vscmg",
           "/estimation/attitude"]


def read_bag(bag: str | Path, n_arm: int, skip_s: float):
    """(residuals (T, 3 + n) after skip_s, (q, gamma, quat) of the first sensor sample)."""
    rows, first = [], {}
    t0 = None
    for topic, t_ns, m in read_messages(bag, _TOPICS):
        if topic == "/plant/contact_truth":
            if m.active:
                raise ValueError(f"{bag}: not contact-free (/plant/contact_truth active at "
                                 f"t = {t_ns * 1e-9:.3f} s on {m.link})")
            continue
        if topic != "/observer/residual":
            first.setdefault(topic, m)
            continue
        t0 = t_ns if t0 is None else t0
        tau = np.asarray(m.tau_ext_star, float)
        if tau.size != n_arm:
            raise ValueError(f"{bag}: /observer/residual has {tau.size} joint residuals, the model {n_arm}")
        if (t_ns - t0) * 1e-9 >= skip_s:
            rows.append(np.r_[np.asarray(m.m_ext_c, float), tau])
    if not rows:
        raise ValueError(f"{bag}: no /observer/residual samples after the first {skip_s} s")
    missing = [t for t in _TOPICS[2:] if t not in first]
    if missing:
        raise ValueError(f"{bag}: no {', '.join(missing)} (needed for the detectable-force figures)")
    js, vs, att = (first[t] for t in _TOPICS[2:])
    o = att.quaternion
    return np.array(rows), (np.asarray(js.position, float), np.asarray(vs.gimbal_angle, float),
                            np.array([o.x, o.y, o.z, o.w]))


def calibrate(bags: list[str], out: str | Path, cfg: Config | None = None,
              rule: cal.CalibrationRule = cal.CalibrationRule(), link: str = "link5",
              n_points: int = 400) -> dict:
    cfg = cfg or Config()
    robot = load_robot(cfg)
    n = robot.n_arm
    obs = ObserverParams.from_config(cfg, n)
    data = [read_bag(b, n, rule.skip_s) for b in bags]
    res = [d[0] for d in data]
    thr, sigma, max_abs = cal.thresholds_from(res, rule)
    hold = int(round(obs.clear_hold_time * TimeParams.from_config(cfg).control_rate))
    names = cal.component_names(n)
    iso = Isolator(robot, IsolatorParams.unweighted(n))
    if link not in iso.geoms:
        raise ValueError(f"--link {link}: not a contact link with collision geometry ({', '.join(iso.geoms)})")
    q_arm, gamma, quat = data[0][1]
    q_full = robot.configuration(np.zeros(3), quat, q_arm, gamma if robot.idx_q_gimbal.size else None)
    R_l = robot.link_placements(q_full)[link].rotation
    rng = np.random.default_rng(0)
    f_min = []
    for p_l, n_l in cal.surface_samples(iso.geoms[link], n_points, rng):
        f_min.append(cal.min_detectable_force(iso.force_map(q_full, link, p_l), R_l @ n_l, thr))
    f_min = np.array(f_min)
    report = {
        "bags": [str(b) for b in bags],
        "samples": int(sum(r.shape[0] for r in res)),
        "rule": {"margin": rule.margin, "n_sigma": rule.n_sigma, "skip_s": rule.skip_s},
        "components": names,
        "thresholds": thr.tolist(),
        "residual_sigma": sigma.tolist(),
        "max_abs": max_abs.tolist(),
        "committed_thresholds": obs.thresholds.tolist(),
        "false_alarms_leave_one_out": cal.leave_one_out(res, rule, hold) if len(res) > 1 else None,
        "false_alarm_rate_gaussian_per_h": cal.gaussian_rate_per_hour(thr, sigma, obs.gain_m),
        f"min_detectable_force_{link}_N": {
            "inward_normal_worst": float(f_min.max()), "inward_normal_median": float(np.median(f_min)),
            "inward_normal_best": float(f_min.min()), "points": n_points},
    }
    val = Path(cfg.dir) / "scenarios" / "observer_validation.yaml"
    if val.exists():
        c = load_scenario(val).applied_forces[0]
        if c.link == link and c.frame == "world":
            u = c.force / np.linalg.norm(c.force)
            report[f"min_detectable_force_{link}_N"]["observer_validation_contact"] = \
                cal.min_detectable_force(iso.force_map(q_full, link, c.point), u, thr)
    doc = {"/**": {"ros__parameters": {"observer": {"thresholds": [float(x) for x in thr]},
                                       "isolator": {"residual_sigma": [float(x) for x in np.maximum(sigma, 1e-6)]}}}}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    header = "".join(f"# {line}\n" for line in [
        "Generated by `spacebot calibrate` (spacebot/observer/calibration.py): overlay on observer.yaml.",
        f"Rule: threshold = max({rule.margin} * max|r|, {rule.n_sigma} * sigma) over {report['samples']} "
        f"contact-free samples of {len(bags)} bag(s).",
        "Order: m_ext_c x y z [N m], then tau_ext_star per joint [N m]."])
    out.write_text(header + yaml.safe_dump(doc, sort_keys=False))
    return report
