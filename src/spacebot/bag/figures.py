"""PNG figures from a bag, equivalents of the paper's Figs. 4, 6, 7, 9, 10 and 11."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .analyze import _v, ticks_from_bag
from .metrics import attitude_error_angle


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
    return d


def _shade(ax, d):
    c = d["contact"]
    t = d["t"]
    start = None
    for i, on in enumerate(np.r_[c, False]):
        if on and start is None:
            start = i
        elif not on and start is not None:
            ax.axvspan(t[max(start - 1, 0)], t[min(i, len(t) - 1)], color="0.85", zorder=0,
                       label="contact" if not getattr(ax, "_shaded", False) else None)
            ax._shaded = True
            start = None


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

    fig, axs = plt.subplots(3, 1, sharex=True, figsize=(7, 6))
    for i, (ax, a) in enumerate(zip(axs, "xyz")):
        _shade(ax, d)
        ax.plot(t, d["f_true"][:, i], "k", label="true")
        ax.plot(t, d["f_est"][:, i], "C1--", label="estimated (eq. 25)")
        ax.set_ylabel(f"f_{a} in T [N]")
    axs[0].legend(loc="upper right", fontsize=8)
    axs[-1].set_xlabel("time [s]")
    fig.suptitle("Contact force: reconstructed vs true (cf. paper Fig. 4)")
    save(fig, "fig4_contact_force.png")

    fig, axs = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    thr = d["thr"][np.isfinite(d["thr"][:, 0])][0] if np.any(np.isfinite(d["thr"][:, 0])) else np.ones(10)
    for i, a in enumerate("xyz"):
        axs[0].plot(t, d["m_res"][:, i], label=f"m_ext_c.{a}")
    axs[0].axhline(thr[0], color="r", ls="--", lw=1, label="threshold")
    axs[0].axhline(-thr[0], color="r", ls="--", lw=1)
    for j in range(7):
        axs[1].plot(t, d["tau_res"][:, j], label=f"tau*.{j + 1}")
    axs[1].axhline(thr[3], color="r", ls="--", lw=1, label="threshold")
    axs[1].axhline(-thr[3], color="r", ls="--", lw=1)
    for ax in axs:
        _shade(ax, d)
        ax.legend(fontsize=7, ncol=4, loc="upper right")
    axs[0].set_ylabel("m_ext_c [N m]")
    axs[1].set_ylabel("tau*_ext [N m]")
    axs[1].set_xlabel("time [s]")
    fig.suptitle("Residuals and detection thresholds (cf. paper Fig. 7)")
    save(fig, "fig7_residuals.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    _shade(ax, d)
    for i, a in enumerate("xyz"):
        ax.plot(t, d["com"][:, i] - d["com"][0, i], label=f"p_tc.{a} - p_tc.{a}(0)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("CoM displacement in T [m]")
    ax.legend(fontsize=8)
    ax.set_title("System CoM (cf. paper Fig. 9)")
    save(fig, "fig9_com.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    _shade(ax, d)
    ax.plot(t, attitude_error_angle(d["quat"], np.tile(d["quat"][0], (len(t), 1))), label="true vs initial attitude")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("attitude error [rad]")
    ax.legend(fontsize=8)
    ax.set_title("Spacecraft attitude error (cf. paper Fig. 10)")
    save(fig, "fig10_attitude_error.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    _shade(ax, d)
    for j in range(7):
        ax.plot(t, d["q"][:, j], label=f"q{j + 1}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint position [rad]")
    ax.legend(fontsize=8, ncol=4)
    ax.set_title("Joint positions (cf. paper Fig. 11)")
    save(fig, "fig11_joints.png")

    if compare_bag is not None:
        e = _series(compare_bag)
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(t, np.linalg.norm(d["f_true"], axis=1), label="with reaction")
        ax.plot(e["t"], np.linalg.norm(e["f_true"], axis=1), "--", label="without reaction")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("|contact force| [N]")
        ax.legend()
        ax.set_title("Contact force with and without reaction (cf. paper Fig. 6)")
        save(fig, "fig6_reaction_comparison.png")
    return files
