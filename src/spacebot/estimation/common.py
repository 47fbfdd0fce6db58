"""Input checks shared by the filters: reject, count, keep the state."""
from __future__ import annotations

import math

import numpy as np


class Rejections:
    """Counts rejected inputs per reason; ``last`` is the newest one-line reason."""

    def __init__(self):
        self.counts: dict[str, int] = {}
        self.last = ""

    def reject(self, reason: str) -> bool:
        self.counts[reason.split(":")[0]] = self.counts.get(reason.split(":")[0], 0) + 1
        self.last = reason
        return False

    @property
    def total(self) -> int:
        return sum(self.counts.values())


def check_vector(rej: Rejections, name: str, v, n: int) -> np.ndarray | None:
    try:
        a = np.asarray(v, float) if v is not None else None
    except (TypeError, ValueError):      # strings, objects, ragged lists
        rej.reject(f"not_numeric: {name} is not {n} numbers")
        return None
    if a is None or a.shape != (n,):
        rej.reject(f"wrong_size: {name} expected {n} values, got {None if a is None else a.size}")
        return None
    # (math.isfinite per value: the same verdict as np.isfinite(a).all(), ~1 us less on 3 values)
    if not all(map(math.isfinite, a.tolist())):
        rej.reject(f"non_finite: {name} has NaN/Inf")
        return None
    return a
