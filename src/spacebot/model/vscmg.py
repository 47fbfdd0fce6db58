"""VSCMG cluster geometry and inertias (paper section V.E, Table 2).

Frames: for unit i the gimbal axis ``g_i`` is fixed in B; spin ``s_i(gamma)`` and
transverse ``t_i(gamma) = g_i x s_i`` rotate about it with the gimbal angle gamma_i
(the paper's hat n_g, hat n_s, hat n_t). Pyramid: unit i sits on the face with azimuth
alpha_i = i * 90 deg and skew angle beta, so ``g_i = (sin b cos a, sin b sin a, cos b)``
and ``s_i(0) = (-sin a, cos a, 0)``; with all gimbals at 0 the wheel momenta cancel.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import Config, ConfigError


@dataclass(frozen=True)
class VscmgParams:
    """Frozen VSCMG cluster parameters; all vectors in B.

    Attributes
    ----------
    count : number of units k.
    g_b, s0_b, t0_b : (k, 3) gimbal axes, spin and transverse axes at gamma = 0.
    position_b : (3,) rotor CoM location (all units) [m]; their mass is in the base (eq. 65).
    wheel_inertia_stg : wheel alone about spin, transverse, gimbal [kg m^2] (I_ws, I_wt, I_wg).
    gimbal_inertia_stg : gimbal frame alone = gimbal-wheel structure minus wheel [kg m^2].
    nominal_wheel_speed : [rad/s]; gimbal_rate_bandwidth [rad/s]; *_limit in N m, rad/s.
    """

    count: int
    g_b: np.ndarray
    s0_b: np.ndarray
    t0_b: np.ndarray
    position_b: np.ndarray
    wheel_inertia_stg: np.ndarray
    gimbal_inertia_stg: np.ndarray
    nominal_wheel_speed: float
    gimbal_rate_bandwidth: float
    gimbal_torque_limit: float
    wheel_torque_limit: float
    gimbal_rate_limit: float
    wheel_speed_limits: tuple[float, float]

    @classmethod
    def from_config(cls, cfg: Config) -> "VscmgParams":
        s = cfg.section("actuators").section("vscmg")
        k = s.int("count", positive=True)
        beta = s.float("skew_angle", positive=True)
        wheel = s.vector("wheel_inertia_stg", 3, positive=True)
        total = s.vector("gimbal_wheel_inertia_stg", 3, positive=True)
        gimbal = total - wheel
        if np.any(gimbal <= 0.0):
            raise s.error("gimbal_wheel_inertia_stg", "must exceed wheel_inertia_stg on every axis")
        lims = s.vector("wheel_speed_limits", 2, positive=True)
        if not lims[0] < s.float("nominal_wheel_speed") < lims[1]:
            raise s.error("nominal_wheel_speed", f"must lie inside wheel_speed_limits {lims.tolist()}")
        alpha = 2.0 * np.pi * np.arange(k) / k
        g = np.stack([np.sin(beta) * np.cos(alpha), np.sin(beta) * np.sin(alpha),
                      np.full(k, np.cos(beta))], axis=1)
        s0 = np.stack([-np.sin(alpha), np.cos(alpha), np.zeros(k)], axis=1)
        t0 = np.cross(g, s0)
        return cls(count=k, g_b=g, s0_b=s0, t0_b=t0, position_b=s.vector("position_b", 3),
                   wheel_inertia_stg=wheel, gimbal_inertia_stg=gimbal,
                   nominal_wheel_speed=s.float("nominal_wheel_speed", positive=True),
                   gimbal_rate_bandwidth=s.float("gimbal_rate_bandwidth", positive=True),
                   gimbal_torque_limit=s.float("gimbal_torque_limit", positive=True),
                   wheel_torque_limit=s.float("wheel_torque_limit", positive=True),
                   gimbal_rate_limit=s.float("gimbal_rate_limit", positive=True),
                   wheel_speed_limits=(float(lims[0]), float(lims[1])))

    def axes(self, gamma: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(U_g, U_s, U_t), each (3, k), for gimbal angles gamma (k,) [rad]."""
        c, s = np.cos(gamma)[:, None], np.sin(gamma)[:, None]
        u_s = c * self.s0_b + s * self.t0_b
        u_t = c * self.t0_b - s * self.s0_b
        return self.g_b.T.copy(), u_s.T, u_t.T

    def frame_rotation(self, i: int) -> np.ndarray:
        """R_b,gi: columns (s0, t0, g) of unit i at gamma = 0 (gimbal frame, x = spin)."""
        if not 0 <= i < self.count:
            raise ConfigError(f"VSCMG index {i} out of range 0..{self.count - 1}")
        return np.stack([self.s0_b[i], self.t0_b[i], self.g_b[i]], axis=1)
