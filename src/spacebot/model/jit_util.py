"""Small compiled helpers shared by the numba kernels (model/, estimation/, actuation/,
control/, plant/)."""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def skew(w):
    """[w]^ (3 x 3), as model.robot.skew: [w]^ v = w x v."""
    S = np.zeros((3, 3))
    S[0, 1], S[0, 2], S[1, 2] = -w[2], w[1], -w[0]
    S[1, 0], S[2, 0], S[2, 1] = w[2], -w[1], w[0]
    return S


@njit(cache=True)
def maximum(a, b):
    """np.maximum's value for floats (a when a >= b or a is NaN)."""
    return a if (a >= b or a != a) else b


@njit(cache=True)
def minimum(a, b):
    """np.minimum's value for floats (a when a <= b or a is NaN)."""
    return a if (a <= b or a != a) else b


# Eigen's quaternion arithmetic, operation for operation, so the values are pinocchio's
# (Eigen's) bit for bit (test_model.py compares them over random quaternions): the
# product as Eigen's packet kernel for double computes it (Geometry/arch/Geometry_SIMD.h,
# used with SSE and on ARM64), the norm as its vectorised reduction ((x^2 + z^2) +
# (y^2 + w^2)), the rotation matrix as QuaternionBase::toRotationMatrix. Coefficients in
# Eigen's order (x, y, z, w). Each checks its inputs' length (compiled code does not
# check its indices: a short array would be read past its end).


@njit(cache=True)
def _check4(q):
    if q.shape[0] != 4:
        raise ValueError("a quaternion has 4 coefficients (x, y, z, w)")

@njit(cache=True)
def quat_normalized(q):
    """q / |q| (Eigen's normalized(); q unchanged when |q| = 0)."""
    _check4(q)
    x, y, z, w = q[0], q[1], q[2], q[3]
    n2 = (x * x + z * z) + (y * y + w * w)
    out = np.empty(4)
    if n2 > 0.0:
        n = np.sqrt(n2)
        out[0], out[1], out[2], out[3] = x / n, y / n, z / n, w / n
    else:
        out[0], out[1], out[2], out[3] = x, y, z, w
    return out


@njit(cache=True)
def quat_product(a, b):
    """a * b (Hamilton product, Eigen's quat_product for double)."""
    _check4(a)
    _check4(b)
    ax, ay, az, aw = a[0], a[1], a[2], a[3]
    bx, by, bz, bw = b[0], b[1], b[2], b[3]
    out = np.empty(4)
    out[0] = (aw * bx + ay * bz) - (az * by - ax * bw)
    out[1] = (aw * by + ay * bw) + (az * bx - ax * bz)
    out[2] = (aw * bz - ay * bx) + (az * bw + ax * by)
    out[3] = (aw * bw - ay * by) - (az * bz + ax * bx)
    return out


@njit(cache=True)
def quat_to_rotation(q):
    """The rotation matrix of q (Eigen's toRotationMatrix; q taken as given, not normalised)."""
    _check4(q)
    x, y, z, w = q[0], q[1], q[2], q[3]
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - (tyy + tzz)
    R[0, 1] = txy - twz
    R[0, 2] = txz + twy
    R[1, 0] = txy + twz
    R[1, 1] = 1.0 - (txx + tzz)
    R[1, 2] = tyz - twx
    R[2, 0] = txz - twy
    R[2, 1] = tyz + twx
    R[2, 2] = 1.0 - (txx + tyy)
    return R


@njit(cache=True)
def quat_error(quat_d, quat_tb):
    """e = normalized(quat_d)^* normalized(quat_tb) (x y z w), its scalar part made >= 0:
    control.law.quaternion_error's pinocchio form, operation for operation."""
    qd = quat_normalized(quat_d)
    qd[0], qd[1], qd[2] = -qd[0], -qd[1], -qd[2]
    e = quat_product(qd, quat_normalized(quat_tb))
    if e[3] < 0.0:
        e = -e
    return e


def warm_up() -> None:
    """Compile (or load from the on-disk cache) the quaternion helpers, which the cores
    call directly (``skew`` compiles with the kernels that use it)."""
    q = np.array([0.0, 0.0, 0.0, 1.0])
    quat_to_rotation(quat_normalized(q))
    quat_product(q, q)
    quat_error(q, q)
