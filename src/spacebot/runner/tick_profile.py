"""Where a `spacebot sim` tick's wall time goes (``spacebot bench ticks``).

One run of a scenario with a timer around each stage of the tick (the calls
``Simulation.run`` makes on its main thread: ``Pipeline.begin`` and ``finish``, the
plant's ``begin_tick`` and ``truth``, the next tick's noise draw, and the stages inside
them) and around each call into compiled code: the cores' numba kernels, pinocchio's
module functions (``pin.crba``, ``pin.aba``, ...) and the plant's compiled step (its
ctypes entry points). A stage's ``wall_us`` less its ``compiled_us`` is the Python (and
numpy) around those calls: what a stage compiled as one program would no longer pay,
while its ``compiled_us`` it would still pay. The figures say how far compiling which
stages could take `sim` (README, Benchmarks).

The timers are installed for the run and removed after it (:class:`TickTimers`), and
change no value: the run's outputs are the same bit for bit (test/test_tick_profile.py).
They cost 0.4-0.8 us a timed call (measured on a small kernel; ~25 compiled calls and
11 groups and stages a tick), ~5 % of a 0.43 ms tick, so the run is a few per cent
slower than an untimed one; its ``real_time_factor`` is reported as timed, the untimed
run's beside it. Compiled calls are timed where the Python code calls them: a numba
kernel called from another counts in its caller's call, and pinocchio's methods on its
objects (``SE3.act``, ``oMi[...]``) are not module functions, so they count as Python.
"""
from __future__ import annotations

import contextlib
import ctypes
import sys
import time
from collections import defaultdict

# the stages timed, as (class path, method, label): the outermost ("group") calls of a
# tick on the main thread, then the stages inside them (graph order)
GROUPS = (("runner.pipeline:Pipeline", "begin", "begin"),
          ("runner.pipeline:Pipeline", "finish", "finish"),
          ("plant.plant:Plant", "begin_tick", "plant_begin_tick"),
          # (the plant's tick in line, Simulation.plant_in_background = False: its steps
          # on the main thread, their compiled time this group's native_us)
          ("plant.plant:Plant", "step_tick", "plant_step_tick"),
          ("plant.plant:Plant", "truth", "plant_truth"),
          ("runner.pipeline:Pipeline", "draw_ahead", "noise_draw"))
STAGES = (("runner.pipeline:Pipeline", "estimate", "sensors_filters"),
          ("runner.stages:ObserverStage", "step", "observer"),
          ("runner.stages:IsolatorStage", "step", "isolator"),
          ("runner.stages:ModeStage", "step", "mode_switcher"),
          ("runner.stages:ControllerStage", "step", "controller"),
          ("runner.stages:AllocatorStage", "step", "allocator"))
COMPILED_KINDS = ("numba", "pinocchio", "native")


def _resolve(path: str):
    import importlib
    mod, _, name = path.partition(":")
    return getattr(importlib.import_module("spacebot." + mod), name)


class TickTimers:
    """The timers of a run, as a context manager: ``with TickTimers() as t: ...run...``,
    then ``t.report(ticks, wall_s)``. Installed on entry (patched class methods, module
    globals holding numba dispatchers in ``spacebot.*``, pinocchio's module functions,
    the plant library's entry points), every one put back on exit, whatever happens.
    Time on the main thread only: the calls timed are the main thread's (the plant's
    worker thread runs C++ alone)."""

    def __init__(self):
        self.wall = defaultdict(float)          # label -> s
        self.calls = defaultdict(int)           # label -> calls
        self.compiled = defaultdict(lambda: dict.fromkeys(COMPILED_KINDS, 0.0))   # label -> kind -> s
        self.compiled_calls = defaultdict(int)  # label -> compiled calls
        self._inside: list[str] = []            # the groups and stages a call is inside
        self._in_compiled = False
        self._undo: list[tuple] = []

    # -- installing ---------------------------------------------------------------
    def _patch(self, owner, name: str, new) -> None:
        # (a class's own __dict__ entry, or a module's/object's attribute, put back as was)
        self._undo.append((owner, name, owner.__dict__[name] if isinstance(owner, type) else getattr(owner, name)))
        setattr(owner, name, new)

    def _stage_timer(self, fn, label: str):
        pc = time.perf_counter
        inside = self._inside

        def timed(*a, **k):
            inside.append(label)
            t0 = pc()
            try:
                return fn(*a, **k)
            finally:
                self.wall[label] += pc() - t0
                self.calls[label] += 1
                inside.pop()
        timed.__wrapped__ = fn
        return timed

    def _compiled_timer(self, fn, kind: str):
        pc = time.perf_counter

        def timed(*a, **k):
            if self._in_compiled:            # (a compiled call inside one: counted in it)
                return fn(*a, **k)
            self._in_compiled = True
            t0 = pc()
            try:
                return fn(*a, **k)
            finally:
                dt = pc() - t0
                for label in self._inside or ("loop_rest",):    # (a stage's group's too)
                    self.compiled[label][kind] += dt
                    self.compiled_calls[label] += 1
                self._in_compiled = False
        timed.__wrapped__ = fn
        return timed

    def __enter__(self) -> "TickTimers":
        try:
            self._install()
        except BaseException:
            self._uninstall()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self._uninstall()

    def _install(self) -> None:
        import pinocchio as pin
        from numba.core.dispatcher import Dispatcher

        from ..plant import native
        for path, name, label in GROUPS + STAGES:
            cls = _resolve(path)
            self._patch(cls, name, self._stage_timer(cls.__dict__[name], label))
        # numba kernels, wherever a spacebot module holds one as a global (one timer per
        # kernel, whatever the names it goes by)
        timers: dict[int, object] = {}
        for mname, mod in list(sys.modules.items()):
            if mod is None or not (mname == "spacebot" or mname.startswith("spacebot.")):
                continue
            for attr, value in list(vars(mod).items()):
                if isinstance(value, Dispatcher):
                    if id(value) not in timers:
                        timers[id(value)] = self._compiled_timer(value, "numba")
                    self._patch(mod, attr, timers[id(value)])
        # pinocchio's module functions (Boost.Python functions; its classes untouched)
        for attr, value in list(vars(pin).items()):
            if type(value).__name__ == "function" and type(value).__module__ == "Boost.Python":
                self._patch(pin, attr, self._compiled_timer(value, "pinocchio"))
        # the plant's compiled step: its library's entry points (NativeStep calls them
        # as attributes of the loaded library)
        lib = native._lib()
        for attr in ("sb_advance", "sb_advance_start", "sb_advance_wait", "sb_advance_prepare"):
            fn = getattr(lib, attr)
            assert isinstance(fn, ctypes._CFuncPtr)
            self._patch(lib, attr, self._compiled_timer(fn, "native"))

    def _uninstall(self) -> None:
        while self._undo:
            owner, name, value = self._undo.pop()
            setattr(owner, name, value)

    # -- the figures ----------------------------------------------------------------
    def report(self, ticks: int, wall_s: float) -> dict:
        """Per tick [us]: each group's and stage's wall time, the part of it in compiled
        calls (by kind), and their calls per tick; ``loop_rest``: the main thread's time
        outside every group (the loop's own bookkeeping: the metrics trace, the estimated
        contact point placed with the true kinematics; and the run's set-up and its final
        metrics, once a run)."""
        us = 1e6 / ticks

        def entry(label: str, wall: float) -> dict:
            c = self.compiled.get(label, dict.fromkeys(COMPILED_KINDS, 0.0))
            comp = sum(c.values())
            return {"wall_us": wall * us, "compiled_us": comp * us, "python_us": (wall - comp) * us,
                    **{f"{k}_us": c[k] * us for k in COMPILED_KINDS},
                    "calls_per_tick": self.calls.get(label, 0) / ticks,
                    "compiled_calls_per_tick": self.compiled_calls.get(label, 0) / ticks}
        groups = {label: entry(label, self.wall[label]) for *_, label in GROUPS}
        rest = wall_s - sum(self.wall[label] for *_, label in GROUPS)
        groups["loop_rest"] = entry("loop_rest", rest)
        return {"ticks": ticks, "wall_us_per_tick": wall_s * us,
                "groups": groups,
                "stages": {label: entry(label, self.wall[label]) for *_, label in STAGES}}


def profile_sim(cfg, scenario, seed: int | None = None, duration: float | None = None,
                plant_in_background: bool = True) -> dict:
    """A `sim` run of ``scenario`` untimed, then the same run timed: :meth:`TickTimers.report`
    of the timed one, both runs' real-time factors, and the timed run's main-thread and
    process CPU per tick [us] (the rest of the process's is the plant's worker thread: its
    steps, and its wait for the next). The untimed run goes first so that every kernel the
    timed one calls is loaded (compiled, or read from numba's cache) before the timers
    stand in for the kernels' module globals. ``runs``: both runs' results (untimed, timed).
    ``plant_in_background`` False: the plant's ticks in line (``Simulation``), so that
    ``plant_step_tick``'s ``native_us`` is what its compiled steps take a tick."""
    from .sim import Simulation
    runs, factors = [], []
    for timed in (False, True):
        sim = Simulation(cfg, scenario, seed, duration)
        sim.plant_in_background = plant_in_background
        ticks = sim.time.n_ticks(sim.duration) + 1
        with TickTimers() if timed else contextlib.nullcontext() as timers:
            w0, m0, p0 = time.perf_counter(), time.thread_time(), time.process_time()
            runs.append(sim.run())
            wall, main_cpu, proc_cpu = (time.perf_counter() - w0, time.thread_time() - m0,
                                        time.process_time() - p0)
        factors.append(sim.duration / wall)
    return {"scenario": scenario.name, "simulated_s": sim.duration, "real_time_factor": factors[1],
            "untimed_real_time_factor": factors[0],
            "main_thread_cpu_us_per_tick": main_cpu * 1e6 / ticks,
            "process_cpu_us_per_tick": proc_cpu * 1e6 / ticks, **timers.report(ticks, wall), "runs": runs}


def compiled_share(report: dict, labels=("sensors_filters", "controller", "allocator")) -> float:
    """The compiled part of the named stages' wall time (default: ``begin``'s stages at
    E >= 1), in [0, 1]."""
    s = report["stages"]
    wall = sum(s[label]["wall_us"] for label in labels)
    return sum(s[label]["compiled_us"] for label in labels) / wall if wall else 0.0
