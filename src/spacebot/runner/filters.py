"""``spacebot filters``: accuracy and consistency of the attitude and velocity filters.

One run drives the plant, the sensors and both filters with the very cores of the node
graph (the rest of the loop only when the scenario's controller is not ``none``) and
compares the estimates with the plant's truth -- for evaluation only; no core ever sees it.
Over several seeds it is a Monte Carlo consistency test (Bar-Shalom, Li, Kirubarajan,
*Estimation with Applications to Tracking and Navigation*, sec. 5.4):

* NEES at tick k of one run: e_k^T P_k^-1 e_k, with e the error of the states the filter
  claims (attitude: [dtheta, b_omega], 6 DoF, dtheta = log(q_hat^-1 q) in B as in the
  MEKF; velocity: [p_bt, v_b, b_a], 9 DoF).
* ANEES_k: the mean over the N runs. For a consistent filter N * ANEES_k ~ chi2(N n), so
  its two-sided 95 % bounds are chi2.ppf([0.025, 0.975], N n) / N. We report the time
  average of ANEES over the window (after ``skip_s``), and the fraction of ticks whose
  ANEES lies inside the bounds (about 95 % for a consistent filter).

Accuracy numbers (per run, window after ``skip_s``):

* ``attitude_rms_per_axis_rad``: sqrt(mean |dtheta|^2 / 3), i.e. comparable with the star
  tracker's per-axis sigma; ``star_tracker_rms_per_axis_rad`` is the same statistic of the
  raw star-tracker error at its samples (the sensor the filter must beat).
* ``v_b_rms_m_s``: sqrt(mean |v_hat - v|^2) (vector norm, all three axes together).
* ``bias_within_3sigma``: every axis of the final gyro-bias error within 3 sqrt(P_bb).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..config import Config
from ..model.robot import load_robot
from ..plant.plant import Plant, PlantParams
from ..scenario import Scenario
from ..sensors.models import SensorParams
from ..timing import TimeParams
from .pipeline import Pipeline
from .pool import run_parallel
from .sim import load_run_scenario


@dataclass
class FilterRun:
    t: np.ndarray            # [s], every 200 Hz tick after the filters initialised
    att_err: np.ndarray      # (N, 3) dtheta [rad], B
    bias_err: np.ndarray     # (N, 3) [rad/s]
    bias_sigma: np.ndarray   # (N, 3) sqrt(diag P_bb) [rad/s]
    nees_att: np.ndarray     # (N,)
    v_err: np.ndarray        # (N, 3) [m/s], B
    nees_vel: np.ndarray     # (N,)
    v_sigma: np.ndarray      # (N,) sqrt(trace P_vv), the filter's own v_b error claim [m/s]
    att_sigma: np.ndarray    # (N,) sqrt(trace P_thth) [rad]
    st_err: np.ndarray       # (M, 3) raw star-tracker error at its samples [rad]
    st_t: np.ndarray         # (M,) [s]


def _rot_err(q_est: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """dtheta with q_true = q_est (x) exp(dtheta) (body frame), [rad]."""
    return pin.log3((pin.Quaternion(q_est).conjugate() * pin.Quaternion(q_true)).toRotationMatrix())


def run_filters(cfg: Config, scenario: Scenario, seed: int, duration: float | None = None) -> FilterRun:
    """One run (see the module docstring). Truth is read here for the errors only."""
    time_p = TimeParams.from_config(cfg)
    robot = load_robot(cfg)
    plant = Plant(PlantParams.from_config(cfg), robot, scenario)
    pipe = Pipeline(cfg, load_robot(cfg), scenario, seed)
    full_loop = scenario.controller != "none"
    n = time_p.n_ticks(scenario.run_duration(duration))
    rows, st_rows = [], []
    for k in range(n + 1):
        t_ns = time_p.tick_time_ns(k)
        tr = plant.truth()
        if full_loop:
            out = pipe.tick(k, tr)
            slow, ae, ve, cmd = out.slow, out.attitude, out.velocity, out.command
        else:
            imu, js, vs, slow, ae, ve, omega = pipe.estimate(k, tr)
            cmd = pipe.allocator.step(k, None, omega, vs)
        st = pipe.sensors.truth()
        if slow is not None and slow.quat_tb is not None:
            st_rows.append((t_ns * 1e-9, _rot_err(slow.quat_tb, tr.quat_tb)))
        if ae.initialised and ve.initialised:
            e_th = _rot_err(ae.quat_tb, tr.quat_tb)
            e_b = st.gyro_bias - ae.gyro_bias
            p_bt = -pin.Quaternion(tr.quat_tb).toRotationMatrix().T @ tr.p_tb
            rows.append((t_ns * 1e-9, e_th, e_b, np.sqrt(np.diag(ae.P)[3:6]),
                         pipe.attitude.core.nees(tr.quat_tb, st.gyro_bias), tr.v_b - ve.v_b,
                         pipe.velocity.core.nees(p_bt, tr.v_b, st.accel_bias),
                         float(np.sqrt(np.trace(ve.P[3:6, 3:6]))), float(np.sqrt(np.trace(ae.P[0:3, 0:3])))))
        if k < n:
            plant.step_tick(cmd)
    cols = list(zip(*rows))
    return FilterRun(np.array(cols[0]), np.array(cols[1]), np.array(cols[2]), np.array(cols[3]),
                     np.array(cols[4]), np.array(cols[5]), np.array(cols[6]), np.array(cols[7]), np.array(cols[8]),
                     np.array([r[1] for r in st_rows]), np.array([r[0] for r in st_rows]))


def run_summary(r: FilterRun, skip_s: float) -> dict:
    w = r.t >= skip_s
    ws = r.st_t >= skip_s
    final = np.abs(r.bias_err[-1]) / r.bias_sigma[-1]
    return {
        "attitude_rms_per_axis_rad": float(np.sqrt(np.mean(np.sum(r.att_err[w] ** 2, axis=1)) / 3.0)),
        "star_tracker_rms_per_axis_rad": float(np.sqrt(np.mean(np.sum(r.st_err[ws] ** 2, axis=1)) / 3.0)),
        "attitude_rms_norm_rad": float(np.sqrt(np.mean(np.sum(r.att_err[w] ** 2, axis=1)))),
        "v_b_rms_m_s": float(np.sqrt(np.mean(np.sum(r.v_err[w] ** 2, axis=1)))),
        "v_b_rms_claimed_m_s": float(np.sqrt(np.mean(r.v_sigma[w] ** 2))),
        "bias_error_final_sigmas": final.tolist(),
        "bias_within_3sigma": bool(np.all(final <= 3.0)),
        "nees_attitude_mean": float(r.nees_att[w].mean()),
        "nees_velocity_mean": float(r.nees_vel[w].mean()),
    }


def _one(args):
    config_dir, scenario_path, seed, duration = args
    cfg = Config(config_dir)
    return seed, run_filters(cfg, load_run_scenario(cfg, scenario_path), seed, duration)


def monte_carlo(scenario_path: str, seeds: list[int], duration: float | None = None, skip_s: float = 5.0,
                config_dir=None, jobs: int | None = None, progress: bool = False) -> dict:
    """Runs every seed (``jobs`` processes), returns per-seed summaries and the NEES test."""
    from scipy.stats import chi2
    cfg = Config(config_dir)
    sigma_st = SensorParams.from_config(cfg).st_sigma
    work = [(config_dir, scenario_path, s, duration) for s in seeds]
    runs: dict[int, FilterRun] = dict(run_parallel(_one, work, jobs, progress, "filters", "seed"))
    per_seed = {s: run_summary(runs[s], skip_s) for s in seeds}
    n_t = min(len(r.t) for r in runs.values())
    t = runs[seeds[0]].t[:n_t]
    w = t >= skip_s
    out = {"scenario": scenario_path, "seeds": seeds, "skip_s": skip_s, "star_tracker_sigma_rad": sigma_st,
           "per_seed": per_seed}
    N = len(seeds)
    for name, dof in (("attitude", 6), ("velocity", 9)):
        anees = np.mean([getattr(runs[s], "nees_att" if name == "attitude" else "nees_vel")[:n_t]
                         for s in seeds], axis=0)[w]
        lo, hi = chi2.ppf([0.025, 0.975], N * dof) / N
        out[f"nees_{name}"] = {"dof": dof, "runs": N, "anees_time_mean": float(anees.mean()),
                               "bounds_95": [float(lo), float(hi)],
                               "inside": bool(lo <= anees.mean() <= hi),
                               "fraction_of_ticks_inside": float(np.mean((anees >= lo) & (anees <= hi)))}
    ratio = [per_seed[s]["attitude_rms_per_axis_rad"] / sigma_st for s in seeds]
    vrms = [per_seed[s]["v_b_rms_m_s"] for s in seeds]
    out["summary"] = {
        "attitude_rms_over_sigma_st": {"max": max(ratio), "mean": float(np.mean(ratio))},
        "star_tracker_rms_over_sigma_st_mean": float(np.mean(
            [per_seed[s]["star_tracker_rms_per_axis_rad"] / sigma_st for s in seeds])),
        "v_b_rms_mm_s": {"max": 1e3 * max(vrms), "mean": 1e3 * float(np.mean(vrms))},
        "bias_within_3sigma_all": all(per_seed[s]["bias_within_3sigma"] for s in seeds),
    }
    return out
