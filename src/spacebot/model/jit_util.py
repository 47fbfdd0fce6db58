"""Small compiled helpers shared by the numba kernels (model/, estimation/, actuation/)."""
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
