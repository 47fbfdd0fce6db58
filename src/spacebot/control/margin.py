"""Delay margin of the nominal joint PD loop: a linearised, discrete-time model.

Used to choose ``control.nominal_d_q`` (config/control.yaml) and checked against the
closed-loop simulation in test/test_control.py. The model: the arm joints of the
free-floating robot with the base free and the VSCMG rotors held (their servo loops),
linearised at a configuration q,

    S(q) qddot = tau,   S = M_aa - M_ba^T M_bb^-1 M_ba      (Schur complement of eq. 2's M
                                                           over the base block),

under the joint PD of eq. (35b) with the nominal gains, ``tau_k = -K q_k - D qdot_k``,
sampled every tick h and applied through a zero-order hold (the plant holds the joint
torques over a tick) ``delay_ticks`` ticks late (``time.actuation_delay_ticks``). The
loop is stable when the spectral radius of the discrete closed-loop matrix is below 1.
(The joint rates come from the encoders, so no filter lag enters this loop.) What the
model leaves out: the coordinated controller's task-space feedback and the base
attitude loop, the joint torque rate limit (``joint_torque_rate_limit``), the
excitation and the sensor noise; near the margin these make the simulated loop a
little less stable than the model.
Checked against the closed-loop simulation along the ``contact_free_motion`` trapezoid
(0-10 s): with the earlier 30, 30, 20, 20 on joints 1-4 and one tick of delay the model
turns unstable between 6.0 and 6.25 s, the simulated arm started to oscillate at 6.4 s; with the
session-15 damping (15, 30, 10, 10, 1, 1, 0.2) and two ticks it is marginal at the start
(0.995) and unstable from 3.5 s, the simulation oscillated from 1.7 s (what the model
leaves out); with the present damping it is stable up to two ticks everywhere on
the path (<= 0.981) and unstable at three (>= 1.053), as the simulation is (spacebot
sweep delay).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sl

from ..model.robot import RobotModel


def free_floating_arm_inertia(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """S(q) [kg m^2]: the arm's joint-space inertia with the base free (the Schur
    complement of M(q) over the 6 base coordinates), rotors held."""
    M = robot.mass_matrix(q)
    a = robot.idx_v_arm
    M_ba = M[:6, a]
    return M[np.ix_(a, a)] - M_ba.T @ np.linalg.solve(M[:6, :6], M_ba)


def joint_pd_spectral_radius(S: np.ndarray, k_q: np.ndarray, d_q: np.ndarray, h: float,
                             delay_ticks: int) -> float:
    """Spectral radius of the sampled joint PD loop (module docstring).

    S : (n, n) free-floating arm inertia [kg m^2].
    k_q, d_q : (n,) PD stiffness [N m/rad] and damping [N m s/rad].
    h : tick period [s]; delay_ticks : whole ticks between sampling and application.
    Returns max |eigenvalue| of the closed loop, a number of ticks' worth of decay: < 1
    stable (the slowest mode decays as rho**k), > 1 unstable.
    """
    S = np.asarray(S, float)
    n = S.shape[0]
    if delay_ticks < 0:
        raise ValueError(f"delay_ticks must be >= 0, got {delay_ticks}")
    # exact ZOH discretisation of x = (q, qdot), xdot = [[0, I], [0, 0]] x + [0; S^-1] u
    Ac = np.zeros((2 * n, 2 * n))
    Ac[:n, n:] = np.eye(n)
    Bc = np.vstack([np.zeros((n, n)), np.linalg.inv(S)])
    E = sl.expm(np.block([[Ac, Bc], [np.zeros((n, 3 * n))]]) * h)
    Ad, Bd = E[:2 * n, :2 * n], E[:2 * n, 2 * n:]
    K = np.hstack([np.diag(k_q), np.diag(d_q)])          # u_k = -K x_k
    if delay_ticks == 0:
        return float(np.max(np.abs(np.linalg.eigvals(Ad - Bd @ K))))
    # augmented state (x_k, u_{k-1}, ..., u_{k-D}); the plant gets u_{k-D}
    D = delay_ticks
    N = 2 * n + D * n
    A = np.zeros((N, N))
    A[:2 * n, :2 * n] = Ad
    A[:2 * n, 2 * n + (D - 1) * n:] = Bd
    A[2 * n:3 * n, :2 * n] = -K
    for i in range(1, D):
        A[2 * n + i * n:2 * n + (i + 1) * n, 2 * n + (i - 1) * n:2 * n + i * n] = np.eye(n)
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def worst_spectral_radius(path_S, k_q: np.ndarray, d_q: np.ndarray, h: float, delays,
                          inertia_scale: float = 1.0) -> dict:
    """``{D: max over the configurations of joint_pd_spectral_radius}`` for each delay D
    [ticks] in ``delays``; ``path_S``: free-floating arm inertias along a motion (e.g.
    :func:`spacebot.runner.sweeps.nominal_path_inertia`), each scaled by
    ``inertia_scale`` (model error, payload)."""
    return {int(D): max(joint_pd_spectral_radius(inertia_scale * S, k_q, d_q, h, int(D)) for S in path_S)
            for D in delays}


def stable_up_to(worst: dict) -> int | None:
    """The largest delay D of ``worst`` such that every delay of it up to D is stable
    (< 1), None if the smallest is not (as the delay sweep's tolerated ticks)."""
    return max((D for D in worst if all(r < 1.0 for E, r in worst.items() if E <= D)), default=None)
