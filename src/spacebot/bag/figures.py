"""PNG figures from a bag, equivalents of the paper's Figs. 4, 6, 7, 9, 10 and 11.

Figs. 4, 6 and 7 have a second column zoomed on the first contact's onset
(:func:`zoom_window`): with the reaction the contact lasts a few tens of milliseconds, a
sliver on a 12 s axis. Every figure marks the alarm onsets (/observer/residual
``alarm_active``) and the switches to REACTION (/control/escape ``mode``, the mode
switcher's output; the controller acts on it ``time.escape_delay_ticks`` later); Fig. 4
marks the estimates placed on another link than the true contact's (the isolator's
first samples after an alarm may be: the residuals of a few samples fit several links'
lines of action, and their ``point_sigma`` says so)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .analyze import _v, ticks_from_bag
from .metrics import _runs, attitude_error_angle

ZOOM_BEFORE_S = 0.05      # [s] the zoomed panels start this long before the first contact's onset
ZOOM_AFTER_S = 0.35       # [s] and end this long after it
REACTION = 1              # spacebot_msgs/ControlMode REACTION


def _series(bag):
    ticks = ticks_from_bag(bag)
    t = np.array(sorted(ticks)) * 1e-9
    rows = [ticks[k] for k in sorted(ticks)]
    get = lambda topic, f, n: np.array([f(r[topic]) if topic in r else np.full(n, np.nan) for r in rows])
    d = {"t": t}
    d["f_true"] = get("/plant/contact_truth", lambda m: _v(m.force_world) if m.active else np.zeros(3), 3)
    d["f_est"] = get("/isolator/contact", lambda m: _v(m.force_world) if m.valid else np.full(3, np.nan), 3)
    d["m_res"] = get("/observer/residual", lambda m: np.asarray(m.m_ext_c, float), 3)
    d["tau_res"] = get("/observer/residual", lambda m: np.asarray(m.tau_ext_star, float), 7)
    d["thr"] = get("/observer/residual", lambda m: np.asarray(m.thresholds, float), 10)
    d["com"] = get("/plant/com", lambda m: _v(m.point), 3)
    d["quat"] = get("/plant/base_odometry", lambda m: np.array([m.pose.pose.orientation.x, m.pose.pose.orientation.y,
                                                                m.pose.pose.orientation.z, m.pose.pose.orientation.w]), 4)
    d["q"] = get("/plant/joint_states", lambda m: np.asarray(m.position, float), 7)
    d["contact"] = np.linalg.norm(d["f_true"], axis=1) > 0
    d["link_true"] = np.array([r["/plant/contact_truth"].link if "/plant/contact_truth" in r
                               and r["/plant/contact_truth"].active else "" for r in rows], dtype=object)
    d["link_est"] = np.array([r["/isolator/contact"].link if "/isolator/contact" in r
                              and r["/isolator/contact"].valid else "" for r in rows], dtype=object)
    d["alarm"] = _held([r["/observer/residual"].alarm_active if "/observer/residual" in r else None
                        for r in rows], False)
    d["reaction"] = _held([r["/control/escape"].mode == REACTION if "/control/escape" in r else None
                           for r in rows], False)
    return d


def _held(values, first) -> np.ndarray:
    """Booleans with a missing tick's value (None) held from the tick before, as a
    subscriber sees a dropped message (``first`` before any)."""
    out, last = [], first
    for v in values:
        last = last if v is None else bool(v)
        out.append(last)
    return np.array(out, bool)


def onsets(t: np.ndarray, flag: np.ndarray) -> np.ndarray:
    """[s] The times at which ``flag`` turns on (at ``t[0]`` if it is on from the start)."""
    return t[[start for start, _ in _runs(np.asarray(flag, bool))]]


def zoom_window(*series) -> tuple[float, float] | None:
    """[s] The zoomed panels' time range: ZOOM_BEFORE_S before the earliest contact onset
    of the given runs (``_series``) to ZOOM_AFTER_S after it; None if no run has a contact."""
    starts = [onsets(d["t"], d["contact"])[:1] for d in series]
    starts = np.concatenate(starts) if starts else np.array([])
    if starts.size == 0:
        return None
    t0 = float(starts.min())
    return t0 - ZOOM_BEFORE_S, t0 + ZOOM_AFTER_S


def _events(ax, d):
    """Vertical lines at the alarm onsets and the switches to REACTION."""
    for name, key, style in (("alarm", "alarm", dict(color="C3", ls=":", lw=1.2)),
                             ("mode REACTION", "reaction", dict(color="C2", ls="-.", lw=1.2))):
        for i, tx in enumerate(onsets(d["t"], d[key])):
            ax.axvline(tx, label=name if i == 0 else None, zorder=1, **style)


def _columns(plt, rows, zoom, figsize):
    """A figure of ``rows`` rows, one column (no contact) or two: the run, and the zoom
    (narrower, its time axis shared down the column). Returns (fig, axes[row][col])."""
    cols = 2 if zoom is not None else 1
    fig, axs = plt.subplots(rows, cols, figsize=figsize if cols == 2 else (figsize[0] * 0.62, figsize[1]),
                            sharex="col", squeeze=False,
                            gridspec_kw={"width_ratios": [1.6, 1]} if cols == 2 else None)
    if cols == 2:
        for ax in axs[:, 1]:
            ax.set_xlim(*zoom)
        axs[0, 1].set_title(f"zoom: first contact onset {zoom[0] + ZOOM_BEFORE_S:.3f} s", fontsize=9)
    return fig, axs


def _shade(ax, d):
    t = d["t"]
    for k, (start, end) in enumerate(_runs(d["contact"])):
        ax.axvspan(t[max(start - 1, 0)], t[min(end, len(t) - 1)], color="0.85", zorder=0,
                   label="contact" if k == 0 else None)


def _zoom_ylim(axs, zoom, t, arrays):
    """The zoom column's y range: what the given (len(t), rows) arrays take inside the
    window, with a margin (matplotlib would scale it to the whole run's data)."""
    if zoom is None or axs.shape[1] < 2:
        return
    inside = (t >= zoom[0]) & (t <= zoom[1])
    for i, ax in enumerate(axs[:, 1]):
        vals = np.concatenate([a[inside][:, i] for a in arrays])
        vals = vals[np.isfinite(vals)]
        if vals.size:
            lo, hi = float(vals.min()), float(vals.max())
            pad = 0.08 * (hi - lo) if hi > lo else 0.5
            ax.set_ylim(lo - pad, hi + pad)


def write_figures(bag, out, compare_bag=None) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    d = _series(bag)
    t = d["t"]
    files = []

    def save(fig, name):
        fig.tight_layout()
        p = out / name
        fig.savefig(p, dpi=110)
        plt.close(fig)
        files.append(p)

    zoom = zoom_window(d)
    wrong = (d["link_est"] != "") & (d["link_true"] != "") & (d["link_est"] != d["link_true"])
    fig, axs = _columns(plt, 3, zoom, (11, 6.5))
    for i, a in enumerate("xyz"):
        for ax in axs[i]:
            _shade(ax, d)
            _events(ax, d)
            ax.plot(t, d["f_true"][:, i], "k", label="true")
            ax.plot(t, d["f_est"][:, i], "C1--", label="estimated (eq. 25)")
            if wrong.any():
                ax.plot(t[wrong], d["f_est"][wrong, i], "x", color="C3", ms=5, label="estimate on a wrong link")
        axs[i, 0].set_ylabel(f"f_{a} in T [N]")
    _zoom_ylim(axs, zoom, t, [d["f_true"], d["f_est"]])
    axs[0, 0].legend(loc="upper right", fontsize=7)
    for ax in axs[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle("Contact force: reconstructed vs true (cf. paper Fig. 4)")
    save(fig, "fig4_contact_force.png")

    thr = d["thr"][np.isfinite(d["thr"][:, 0])][0] if np.any(np.isfinite(d["thr"][:, 0])) else np.ones(10)
    fig, axs = _columns(plt, 2, zoom, (11, 6.5))
    for col in range(axs.shape[1]):
        top, bottom = axs[0, col], axs[1, col]
        for i, a in enumerate("xyz"):
            top.plot(t, d["m_res"][:, i], label=f"m_ext_c.{a}")
        for j in range(7):
            bottom.plot(t, d["tau_res"][:, j], label=f"tau*.{j + 1}")
        for ax, th in ((top, thr[0]), (bottom, thr[3])):
            ax.axhline(th, color="r", ls="--", lw=1, label="threshold")
            ax.axhline(-th, color="r", ls="--", lw=1)
            _shade(ax, d)
            _events(ax, d)
        bottom.set_xlabel("time [s]")
    for ax in axs[:, 0]:
        ax.legend(fontsize=7, ncol=4, loc="upper right")
    axs[0, 0].set_ylabel("m_ext_c [N m]")
    axs[1, 0].set_ylabel("tau*_ext [N m]")
    fig.suptitle("Residuals and detection thresholds (cf. paper Fig. 7)")
    save(fig, "fig7_residuals.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    _shade(ax, d)
    _events(ax, d)
    for i, a in enumerate("xyz"):
        ax.plot(t, d["com"][:, i] - d["com"][0, i], label=f"p_tc.{a} - p_tc.{a}(0)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("CoM displacement in T [m]")
    ax.legend(fontsize=8)
    ax.set_title("System CoM (cf. paper Fig. 9)")
    save(fig, "fig9_com.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    _shade(ax, d)
    _events(ax, d)
    ax.plot(t, attitude_error_angle(d["quat"], np.tile(d["quat"][0], (len(t), 1))), label="true vs initial attitude")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("attitude error [rad]")
    ax.legend(fontsize=8)
    ax.set_title("Spacecraft attitude error (cf. paper Fig. 10)")
    save(fig, "fig10_attitude_error.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    _shade(ax, d)
    _events(ax, d)
    for j in range(7):
        ax.plot(t, d["q"][:, j], label=f"q{j + 1}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint position [rad]")
    ax.legend(fontsize=8, ncol=4)
    ax.set_title("Joint positions (cf. paper Fig. 11)")
    save(fig, "fig11_joints.png")

    if compare_bag is not None:
        e = _series(compare_bag)
        zoom6 = zoom_window(d, e)
        fig, axs = _columns(plt, 1, zoom6, (11, 4))
        for ax in axs[0]:
            ax.plot(t, np.linalg.norm(d["f_true"], axis=1), label="with reaction")
            ax.plot(e["t"], np.linalg.norm(e["f_true"], axis=1), "--", label="without reaction")
            _events(ax, d)
            ax.set_xlabel("time [s]")
        _zoom_ylim(axs, zoom6, t, [np.linalg.norm(d["f_true"], axis=1)[:, None],
                                    np.interp(t, e["t"], np.linalg.norm(e["f_true"], axis=1))[:, None]])
        axs[0, 0].set_ylabel("|contact force| [N]")
        axs[0, 0].legend(fontsize=8)
        fig.suptitle("Contact force with and without reaction (cf. paper Fig. 6; lines: the reaction run's)")
        save(fig, "fig6_reaction_comparison.png")
    return files
