"""``spacebot analyze BAG``: the metrics of interfaces.md section 5 from a bag alone.

The trace is rebuilt from the truth and estimate topics (/plant/*, /observer/residual,
/isolator/contact, /control/escape) at each tick and fed to the same
:func:`compute_metrics` as ``spacebot sim``; the estimated contact point is placed with
the true kinematics (from /plant/base_odometry and /plant/joint_states) as in sim.
"""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from ..config import Config
from ..model.robot import load_robot
from .metrics import Trace, compute_metrics
from .reader import custom_data, read_messages

TOPICS = ["/plant/base_odometry", "/plant/joint_states", "/plant/com", "/plant/contact_truth",
          "/plant/vscmg_state", "/observer/residual", "/isolator/contact", "/control/escape",
          "/control/wrench"]


def _v(m):
    return np.array([m.x, m.y, m.z], float)


def _q(m):
    return np.array([m.x, m.y, m.z, m.w], float)


def ticks_from_bag(bag: str | Path) -> dict[int, dict]:
    by_t: dict[int, dict] = defaultdict(dict)
    for topic, t_ns, msg in read_messages(bag, TOPICS):
        by_t[t_ns][topic] = msg
    return dict(sorted(by_t.items()))


def trace_from_bag(bag: str | Path, cfg: Config) -> Trace:
    robot = load_robot(cfg)
    tr = Trace()
    quat_des = None
    # a tick whose residual, contact estimate or escape message is missing (dropped, e.g.
    # by a --realtime node that fell behind) holds the last one, as a subscriber would:
    # counting it as "alarm off" split one alarm into many activations
    res = ce = esc = None
    for t_ns, m in ticks_from_bag(bag).items():
        odo, com = m.get("/plant/base_odometry"), m.get("/plant/com")
        if odo is None or com is None:
            continue
        quat = _q(odo.pose.pose.orientation)
        w = m.get("/control/wrench")
        if w is not None and w.fault != "controller: none":
            quat_des = _q(w.attitude_desired)
        qd = quat_des if quat_des is not None else quat
        ct = m.get("/plant/contact_truth")
        contact = (ct.link, _v(ct.point_world), _v(ct.force_world)) if ct is not None and ct.active else None
        res = m.get("/observer/residual", res)
        ce = m.get("/isolator/contact", ce)
        est, p_kin = None, None
        if ce is not None and ce.valid:
            est = (ce.link, _v(ce.point_world), _v(ce.force_world))
            js, vs = m.get("/plant/joint_states"), m.get("/plant/vscmg_state")
            q = robot.configuration(_v(odo.pose.pose.position), quat, np.asarray(js.position),
                                    np.asarray(vs.gimbal_angle) if vs is not None else None)
            p_kin = robot.link_placements(q)[ce.link].act(_v(ce.point_link))
        esc = m.get("/control/escape", esc)
        tr.add(t_ns * 1e-9, _v(com.point), quat, qd, contact=contact,
               alarm=bool(res.alarm_active) if res is not None else False, estimate=est,
               mode=int(esc.mode) if esc is not None else 0, est_point_true_kin=p_kin)
    return tr


def metrics_from_bag(bag: str | Path, cfg: Config | None = None, wall_time: float | None = None) -> dict:
    cfg = cfg or Config()
    meta = custom_data(bag)
    tr = trace_from_bag(bag, cfg)
    duration = tr.t[-1] - tr.t[0] if tr.t else 0.0
    name = Path(meta.get("spacebot.scenario", "unknown")).stem
    return compute_metrics(tr, name, int(meta.get("spacebot.seed", 0)), duration, wall_time)


def health_from_bag(bag: str | Path) -> dict[str, dict[str, str]] | None:
    """Each node's last /diagnostics values (node name -> {key: value}, as published:
    the plant's ``tick``, ``deadline_misses``, ``safe_ticks``; the others' ``late_ticks``,
    ``dropped_ticks``, ``rejected.REASON``); None when the bag has no /diagnostics (a
    ``spacebot sim`` bag: no nodes)."""
    last: dict[str, dict[str, str]] = {}
    for _, _, msg in read_messages(bag, ["/diagnostics"]):
        for st in msg.status:
            last[st.name] = {kv.key: kv.value for kv in st.values}
    return last or None


def health_lines(health: dict[str, dict[str, str]] | None) -> list[str]:
    """What the summary says about the nodes' health from :func:`health_from_bag`: the
    plant's deadline misses (with ``--realtime`` the loop was open on those ticks: the
    actuators held the last command, or the safe one), and per node the dropped ticks,
    the late ones (``--realtime`` runs only: in lock-step nothing has a deadline) and the
    faults it counted (``rejected.REASON``: bad and late inputs; the dropped ticks apart);
    one line when all are zero; none without /diagnostics."""
    if health is None:
        return []

    def num(v) -> int:
        try:
            return int(float(v))
        except (TypeError, ValueError):
            return 0

    lines = []
    plant = health.get("plant", {})
    misses, safe = num(plant.get("deadline_misses")), num(plant.get("safe_ticks"))
    if misses:
        lines.append(f"deadline misses: {misses} of {num(plant.get('tick'))} ticks, {safe} of them on the safe "
                     "command (the loop was open on those ticks: the metrics are not the controller's alone)")
    realtime = "safe_ticks" in plant        # (late ticks mean a missed deadline only with --realtime)
    for what, key in (("dropped ticks", "dropped_ticks"),) + ((("late ticks", "late_ticks"),) if realtime else ()):
        per = {n: num(v.get(key)) for n, v in sorted(health.items()) if num(v.get(key))}
        if per:
            lines.append(f"{what}: " + ", ".join(f"{n} {c}" for n, c in per.items()))
    faults = {f"{n} {k.removeprefix('rejected.')}": num(c) for n, v in sorted(health.items())
              for k, c in v.items() if k.startswith("rejected.") and k != "rejected.dropped_tick" and num(c)}
    if faults:
        lines.append("faults (rejected inputs, late inputs; /diagnostics rejected.*): "
                     + ", ".join(f"{k} {c}" for k, c in faults.items()))
    return lines or [f"node health ({len(health)} nodes' /diagnostics): no deadline misses, dropped or late ticks, "
                     "or faults"]


def summary(m: dict, without: dict | None = None, health: dict | None = None) -> list[str]:
    """The short text summary of a run's metrics (``spacebot analyze``, interfaces.md
    section 1; ``make demo`` prints it): detection, isolation, the contact episodes (and
    ``without``'s, the metrics of the same scenario without reaction, from ``--compare``),
    the settled window's errors, the CoM and attitude response and the false alarms;
    then, from a launch bag's /diagnostics (``health``, :func:`health_from_bag`), the
    nodes' health (:func:`health_lines`)."""
    def contact(x):
        return (f"{x['contact_episodes']} episode(s), peak {x['peak_contact_force_N']:.1f} N, "
                f"impulse {x['contact_impulse_Ns']:.3f} N s")

    def settled(x):
        if x["isolation_error_max_m"] is None:
            return "n/a (no contact past detection + 0.25 s)" if x["detected"] else "n/a (not detected)"
        return (f"point error {x['isolation_error_max_m'] * 1e3:.1f} mm max, force error "
                f"{x['force_error_rms_N']:.2f} N RMS over {x['settled_window_s']:.2f} s")

    delay = m["detection_delay_s"]
    lines = [f"detected: {m['detected']}" + (f" after {delay * 1e3:.0f} ms" if delay is not None else "")
             + f"; isolated link: {m['isolated_link']} (true: {m['true_link']}); "
             + (f"mode REACTION at {m['mode_switch_time_s']:.3f} s" if m["mode_switch_time_s"] is not None
                else "no mode switch"),
             f"contact{' with reaction' if without is not None else ''}: {contact(m)}"]
    if without is not None:
        lines.append(f"contact without reaction: {contact(without)}")
    lines.append("settled window (detection + 0.25 s to contact end): " + (
        f"with reaction {settled(m)}; without reaction {settled(without)}" if without is not None else settled(m)))
    d = np.asarray(m["com_displacement_m"], float)
    lines.append(f"CoM moved {np.linalg.norm(d):.3g} m; max attitude error {m['max_attitude_error_rad']:.2e} rad; "
                 f"false alarms {m['false_alarms']}")
    return lines + health_lines(health)
