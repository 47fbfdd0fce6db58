"""Worker processes for the long commands (filters Monte Carlo, sweeps), with a bar."""
from __future__ import annotations

import os


def run_parallel(fn, work: list, jobs: int | None = None, progress: bool = False,
                 desc: str = "", unit: str = "run") -> list:
    """[fn(w) for w in work] in ``jobs`` processes (default: CPU count), in order."""
    from concurrent.futures import ProcessPoolExecutor
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(work)))
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(work), unit=unit, desc=desc, leave=False)
    out = []
    # (runs side by side keep every core busy already: each steps its plant in its main thread)
    with ProcessPoolExecutor(jobs, initializer=_plant_in_foreground if jobs > 1 else None) as ex:
        for r in ex.map(fn, work):
            out.append(r)
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    return out


def _plant_in_foreground() -> None:
    from .sim import Simulation
    Simulation.plant_in_background = False
