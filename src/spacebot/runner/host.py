"""What the host machine takes from a run: the hypervisor's steal time.

On a virtual machine a virtual CPU can have work while the host runs something else;
Linux counts that time as *steal*. It is one of two ways this 2-core machine slows a run
down (the other, a slow phase of each core, is what ``bench.reference_us`` measures), and
it falls hardest on what keeps both cores busy: the plant's thread of ``spacebot sim``,
the nine processes of a launch. ``spacebot bench`` reports it beside every timed run,
``spacebot launch`` in launch.json (``steal_share``).
"""
from __future__ import annotations

import os
import time

PROC_STAT = "/proc/stat"


def steal_s() -> float | None:
    """The hypervisor's steal time since boot, all CPUs summed [s] (``/proc/stat``'s
    ``cpu`` line, its 8th value, in USER_HZ ticks: 10 ms here). None where there is no
    such figure (not Linux, or a kernel without it)."""
    try:
        with open(PROC_STAT) as f:
            fields = f.readline().split()
        if fields[0] != "cpu":
            return None
        return int(fields[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def steal_share(steal0: float | None, steal1: float | None, wall_s: float) -> float | None:
    """The share of the machine's CPU time the hypervisor took over an interval of
    ``wall_s`` seconds that :func:`steal_s` read ``steal0`` at its start and ``steal1`` at
    its end: stolen seconds / (wall seconds x CPUs); 0 on a machine of its own, None
    without both readings."""
    if steal0 is None or steal1 is None or wall_s <= 0:
        return None
    return max(0.0, steal1 - steal0) / (wall_s * (os.cpu_count() or 1))


class StealMeter:
    """:func:`steal_share` over a ``with`` block: ``with StealMeter() as m: ...``, then
    ``m.share`` (None inside the block, and where there is no steal figure). At 10 ms a
    count, a share over a 1 s interval on 2 CPUs is known to 0.5 %.

    Session 48, 34 untimed 12 s ``sim`` runs of collision handling: every run under 7x
    lost 13-37 % of the two CPUs' time (3.6x: 2.46 s of 3.33 s wall x 2), every run over
    9x under 6 %; the bench's own runs of 8.0-9.8x lost 0.7-2.3 % (their slowness a slow
    phase of each core: ``reference_us`` 18-29)."""

    def __enter__(self) -> "StealMeter":
        self.share = None
        self._s0, self._t0 = steal_s(), time.perf_counter()
        return self

    def __exit__(self, *exc) -> None:
        self.share = steal_share(self._s0, steal_s(), time.perf_counter() - self._t0)
