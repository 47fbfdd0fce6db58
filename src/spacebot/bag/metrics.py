"""Metrics of interfaces.md section 5, computed from a :class:`Trace`.

A Trace is a set of 200 Hz time series. ``spacebot sim`` fills it from the cores as it
runs; ``spacebot analyze`` fills it from a bag's topics; both then call
:func:`compute_metrics`, so the two agree by construction.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def most_frequent(links: list[str]) -> str:
    """The link estimated most often; among equally frequent ones, the one estimated last
    (the isolator's latest verdict). Deterministic: a set's order (string hashes are
    salted per process) decided ties before, so one sweep contact, 96 ticks link2 and 96
    link4, was counted right in one run and wrong in the next."""
    counts: dict[str, int] = {}
    last: dict[str, int] = {}
    for k, link in enumerate(links):
        counts[link] = counts.get(link, 0) + 1
        last[link] = k
    return max(counts, key=lambda link: (counts[link], last[link]))


# the fill of a missing sample's vector (read-only, one array for every such sample: a
# Trace is only read, np.asarray stacks it; np.full per sample cost ~1 us each, at 200 Hz)
_NAN3 = np.full(3, np.nan)
_NAN3.setflags(write=False)
_ZERO3 = np.zeros(3)
_ZERO3.setflags(write=False)


@dataclass
class Trace:
    t: list = field(default_factory=list)                 # [s]
    p_tc: list = field(default_factory=list)              # truth CoM in T [m]
    quat_tb: list = field(default_factory=list)           # truth attitude (x y z w)
    quat_des: list = field(default_factory=list)          # desired attitude (x y z w)
    contact_active: list = field(default_factory=list)
    contact_link: list = field(default_factory=list)
    contact_point_w: list = field(default_factory=list)   # [m]
    contact_force_w: list = field(default_factory=list)   # [N]
    alarm_active: list = field(default_factory=list)
    est_valid: list = field(default_factory=list)
    est_link: list = field(default_factory=list)
    est_point_w: list = field(default_factory=list)
    est_force_w: list = field(default_factory=list)
    est_point_true_kin: list = field(default_factory=list)  # estimated link point placed with true kinematics
    mode: list = field(default_factory=list)               # 0 nominal, 1 reaction, 2 hold

    def add(self, t, p_tc, quat_tb, quat_des, contact=None, alarm=False, estimate=None, mode=0,
            est_point_true_kin=None):
        """contact/estimate: (link, point_w, force_w) or None; est_point_true_kin: the
        estimated point (on its link) placed in T with the true kinematics [m]."""
        self.t.append(float(t))
        self.p_tc.append(np.asarray(p_tc, float))
        self.quat_tb.append(np.asarray(quat_tb, float))
        self.quat_des.append(np.asarray(quat_des, float))
        self.contact_active.append(contact is not None)
        self.contact_link.append(contact[0] if contact else "")
        self.contact_point_w.append(np.asarray(contact[1], float) if contact else _NAN3)
        self.contact_force_w.append(np.asarray(contact[2], float) if contact else _ZERO3)
        self.alarm_active.append(bool(alarm))
        self.est_valid.append(estimate is not None)
        self.est_link.append(estimate[0] if estimate else "")
        self.est_point_w.append(np.asarray(estimate[1], float) if estimate else _NAN3)
        self.est_force_w.append(np.asarray(estimate[2], float) if estimate else _NAN3)
        self.mode.append(int(mode))
        self.est_point_true_kin.append(np.asarray(est_point_true_kin, float) if est_point_true_kin is not None
                                       else _NAN3)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, end) index intervals where mask is True."""
    out, start = [], None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        elif not m and start is not None:
            out.append((start, i))
            start = None
    if start is not None:
        out.append((start, len(mask)))
    return out


def attitude_error_angle(q_a: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    """Rotation angle [rad] between unit quaternions (rows, x y z w), sign-invariant."""
    d = np.abs(np.sum(q_a * q_b, axis=-1))
    return 2.0 * np.arccos(np.clip(d, -1.0, 1.0))


def compute_metrics(tr: Trace, scenario: str, seed: int, duration: float,
                    wall_time: float | None = None, settle: float = 0.25) -> dict:
    """The contract's metrics. Isolation errors are measured on the robot: the estimated
    point (in its link's frame) is placed in T with the true kinematics and compared
    with the true point, so they measure *where on the robot* the contact was found.
    ``isolation_error_world_max_m`` (an extra key) compares the estimated T-frame point
    itself, which also carries the base-position navigation error (camera, 5 mm).
    ``force_error_rms_N`` (extra) is the RMS of norm(f_hat - f) over the settled window:
    the contract's relative error divides by norm(f), which grows without bound where a
    contact force fades to zero at the contact's end. ``settled_window_s`` (extra) is the
    time in the window with a valid estimate, i.e. what those metrics cover (0: the
    contact ended before detection + ``settle``, and the window's metrics are None)."""
    t = np.asarray(tr.t)
    active = np.asarray(tr.contact_active, bool)
    alarm = np.asarray(tr.alarm_active, bool)
    force = np.asarray(tr.contact_force_w)
    fnorm = np.linalg.norm(force, axis=1) if len(force) else np.zeros(0)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    contacts = _runs(active)
    alarms = _runs(alarm)
    m: dict = {"scenario": scenario, "seed": int(seed), "duration_s": float(duration)}
    # a truth sample reports the contact of the interval ending at its stamp, so an
    # episode starts one sample before its first active sample
    first_contact = (t[contacts[0][0]] - dt) if contacts else None
    # detection: the first alarm activation (rising edge) while a contact is active
    onsets = [a[0] for a in alarms if active[a[0]]]
    det_time = float(t[onsets[0]]) if onsets else None
    m["detected"] = det_time is not None
    m["detection_delay_s"] = (None if det_time is None or first_contact is None
                              else float(det_time - first_contact))
    # an alarm activation that starts while no contact is active
    m["false_alarms"] = int(sum(1 for a in alarms if not active[a[0]]))
    m["true_link"] = tr.contact_link[contacts[0][0]] if contacts else None
    est_valid = np.asarray(tr.est_valid, bool)
    iso = None
    if contacts:
        c_start, c_end = contacts[0]
        ok = np.nonzero(est_valid[c_start:c_end])[0]
        if ok.size:
            iso = most_frequent([tr.est_link[c_start + i] for i in ok])
    m["isolated_link"] = iso
    err_max = err_rms = f_rel = None
    if contacts and det_time is not None:
        c_start, c_end = contacts[0]
        win = (t >= det_time + settle) & (np.arange(t.size) < c_end) & active & est_valid
        if np.any(win):
            true_p = np.asarray(tr.contact_point_w)[win]
            d = np.linalg.norm(np.asarray(tr.est_point_true_kin)[win] - true_p, axis=1)
            err_max, err_rms = float(d.max()), float(np.sqrt(np.mean(d ** 2)))
            dw = np.linalg.norm(np.asarray(tr.est_point_w)[win] - true_p, axis=1)
            m["isolation_error_world_max_m"] = float(dw.max())
            fe = np.asarray(tr.est_force_w)[win] - force[win]
            rel = np.linalg.norm(fe, axis=1) / np.maximum(fnorm[win], 1e-12)
            f_rel = float(np.sqrt(np.mean(rel ** 2)))
            m["force_error_rms_N"] = float(np.sqrt(np.mean(np.sum(fe ** 2, axis=1))))
        m["settled_window_s"] = float(np.count_nonzero(win) * dt)
    m.setdefault("isolation_error_world_max_m", None)
    m.setdefault("force_error_rms_N", None)
    m.setdefault("settled_window_s", None)
    m["isolation_error_max_m"] = err_max
    m["isolation_error_rms_m"] = err_rms
    m["force_error_rel_rms"] = f_rel
    m["peak_contact_force_N"] = float(fnorm.max()) if fnorm.size else 0.0
    m["contact_impulse_Ns"] = float(fnorm.sum() * dt)
    m["contact_episodes"] = len(contacts)
    att = attitude_error_angle(np.asarray(tr.quat_tb), np.asarray(tr.quat_des))
    m["max_attitude_error_rad"] = float(att.max()) if att.size else 0.0
    p = np.asarray(tr.p_tc)
    m["com_displacement_m"] = (p[-1] - p[0]).tolist() if len(p) else [0.0, 0.0, 0.0]
    mode = np.asarray(tr.mode)
    sw = np.nonzero(mode == 1)[0]
    m["mode_switch_time_s"] = float(t[sw[0]]) if sw.size else None
    m["wall_time_s"] = None if wall_time is None else float(wall_time)
    m["real_time_factor"] = (None if not wall_time else float(duration / wall_time))
    return m
