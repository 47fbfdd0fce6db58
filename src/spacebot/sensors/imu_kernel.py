"""The IMU sample's arithmetic (eq. 74), compiled (numba, cached on disk).

``Sensors.imu`` took ~5 us a sample in numpy (three cross products of numpy scalars and
six array additions) on `spacebot sim`'s critical path, between the plant's truth and
the filters; here it is one call doing the same operations in the same order, ~2 us
with its call, so the samples are numpy's bit for bit (test_sensors checks it against
the numpy form):

    a_imu = (a_b + omega_dot_b x r) + omega_b x (omega_b x r)
    omega_m = (omega_b + b_g) + white_g,   f_m = (a_imu + b_a) + white_a

with a x b = [a1 b2 - a2 b1, a2 b0 - a0 b2, a0 b1 - a1 b0] (model.robot.cross).
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@njit(cache=True)
def imu_measurement(a_b, omega_dot_b, omega_b, r, b_g, b_a, white_g, white_a, omega_m, f_m):
    """The gyro's omega_m [rad/s] and the accelerometer's f_m [m/s^2] (B) into
    ``omega_m`` and ``f_m`` (3,): the module docstring's operations. Every argument a
    float64 (3,) array; r: the IMU's position in B [m]; b_g, b_a: the biases; white_g,
    white_a: the white noise draws."""
    c1 = _cross(omega_dot_b, r)
    c2 = _cross(omega_b, _cross(omega_b, r))
    for i in range(3):
        omega_m[i] = (omega_b[i] + b_g[i]) + white_g[i]
        f_m[i] = (((a_b[i] + c1[i]) + c2[i]) + b_a[i]) + white_a[i]


def warm_up() -> None:
    """Compile (or load from the on-disk cache) the kernel for writable float64 arrays
    (Sensors.imu copies a read-only input, e.g. a decoded message's, first)."""
    z = np.zeros(3)
    imu_measurement(z, z, z, z, z, z, z, z, np.empty(3), np.empty(3))
