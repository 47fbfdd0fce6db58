"""The plant's per-tick glue around its compiled step, compiled (numba, cached on disk).

Plant.step_tick's saturation of the commanded joint torques, gimbal rates and wheel
torques was nine numpy calls (~5 us), and the bound on how far the robot can close on an
obstacle in a tick (ContactModel.point_speed_bound and obstacle_speed_bound) ~6 us: both
before the tick's steps start, on the loop's critical path (README, How time works).
Here each is one call, with the numpy form's operations in its order, so the values are
its own: np.minimum(np.maximum(x, -lim), lim) element by element (jit_util.maximum /
minimum are np.maximum's and np.minimum's values, NaN kept), the wheel torque
I_ws * wheel_accel before its clip; a norm as sqrt of the sequential dot product (BLAS
ddot's order for 3 terms), a sum of fewer than 8 terms sequential (numpy's pairwise sum
below its block of 8; beyond, the bound is equal to within rounding). test_plant_physics
compares both with the numpy form bit for bit.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..model.jit_util import maximum, minimum


@njit(cache=True)
def actuator_inputs(joint_torque, joint_lim, idx_v_arm, tau, gimbal_rate, wheel_accel, i_ws, clip_vscmg,
                    gimbal_rate_limit, wheel_torque_limit, rate_cmd, wheel_torque):
    """tau[idx_v_arm] = joint_torque clipped to +-joint_lim [N m]; rate_cmd = gimbal_rate
    [rad/s] and wheel_torque = i_ws wheel_accel [N m], each clipped to its (scalar) limit
    when ``clip_vscmg`` (the actuators' non-idealities), in place. Every array float64
    but idx_v_arm (int64); the caller checks the lengths (compiled code does not check
    its indices)."""
    for i in range(idx_v_arm.shape[0]):
        tau[idx_v_arm[i]] = minimum(maximum(joint_torque[i], -joint_lim[i]), joint_lim[i])
    for i in range(rate_cmd.shape[0]):
        r = gimbal_rate[i]
        w = i_ws * wheel_accel[i]
        if clip_vscmg:
            r = minimum(maximum(r, -gimbal_rate_limit), gimbal_rate_limit)
            w = minimum(maximum(w, -wheel_torque_limit), wheel_torque_limit)
        rate_cmd[i] = r
        wheel_torque[i] = w


@njit(cache=True)
def _norm3(v, i0):
    s = 0.0
    for i in range(i0, i0 + 3):
        s += v[i] * v[i]
    return math.sqrt(s)


@njit(cache=True)
def closing_speed_bound(v, bound_v_idx, bound_reach, reach, obstacle_v, moving):
    """2 (|v_b| + |omega_b| reach + sum_j |v[bound_v_idx[j]]| bound_reach[j]) + the
    fastest moving obstacle's speed [m/s] (0 when none moves): twice
    ContactModel.point_speed_bound(v) plus obstacle_speed_bound(), the most any robot
    point can close on an obstacle. v: the generalized velocity nu; bound_v_idx,
    bound_reach: the joints' v indices and lever arms [m] (contacts._reach_bounds);
    obstacle_v (n_ob, 3) [m/s]."""
    s = 0.0
    for i in range(bound_v_idx.shape[0]):
        s += abs(v[bound_v_idx[i]]) * bound_reach[i]
    point = _norm3(v, 0) + _norm3(v, 3) * reach + s
    ob = 0.0
    if moving:
        best = -np.inf
        for k in range(obstacle_v.shape[0]):
            s2 = 0.0
            for i in range(3):
                s2 += obstacle_v[k, i] ** 2
            best = maximum(best, s2)
        ob = math.sqrt(best)
    return 2.0 * point + ob


def warm_up() -> None:
    """Compile (or load from the on-disk cache) the kernels with the plant's argument types."""
    z = np.zeros(2)
    actuator_inputs(z, z, np.zeros(2, np.int64), np.zeros(4), z, z, 1.0, True, 1.0, 1.0, np.zeros(2), np.zeros(2))
    closing_speed_bound(np.zeros(8), np.zeros(2, np.int64), np.zeros(2), 1.0, np.zeros((1, 3)), True)
