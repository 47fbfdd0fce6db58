"""The plant's compiled integration step (native/plant_step.cpp, built by
scripts/build_native.sh into ``.venv/lib/spacebot/``), loaded through ctypes.

:class:`NativeStep` holds a copy of the plant's pinocchio model (its text archive, which
round-trips every double) and advances the state ``x = [q, nu]`` in place: per 1 ms plant
step the VSCMG gimbal-rate servo, one RK4 step with ABA, and the tick's delta-velocity
sums (plant.py's module docstring gives the equations), a tick's steps in one call when
no contact can act. Bit-identical to the numpy code it replaced (test/plant_reference.py,
checked in test/test_plant_physics.py); with it `bench plant` runs 22.6x real time with
idle thrusters against 13.6x (session 23: README, Benchmarks). ``BoundStep.start`` and
``NativeStep.wait`` run the steps on a thread of the library's own, outside the GIL,
while the caller goes on (``Plant.begin_tick``; `spacebot sim` steps the plant so while
the detection branch runs).
"""
from __future__ import annotations

import ctypes
import os
import sys
from pathlib import Path

import numpy as np

LIB_ENV = "SPACEBOT_NATIVE_LIB"        # another build of the library (tests, benchmarks)


def library_path() -> Path:
    return Path(os.environ.get(LIB_ENV) or Path(sys.prefix) / "lib" / "spacebot" / "libspacebot_plant.so")


_LIB = None


def _lib():
    global _LIB
    if _LIB is None:
        path = library_path()
        if not path.exists():
            raise RuntimeError(f"the plant's compiled step is not built ({path} missing): run `make setup` "
                               "(scripts/build_native.sh)")
        lib = ctypes.CDLL(str(path))
        missing = [f for f in ("sb_advance", "sb_advance_start", "sb_advance_wait", "sb_advance_prepare")
                   if not hasattr(lib, f)]
        if missing:
            raise RuntimeError(f"the plant's compiled step ({path}) is older than its source (no "
                               f"{', '.join(missing)}): run `make setup` (scripts/build_native.sh)")
        vp, ip, d = ctypes.c_void_p, ctypes.POINTER(ctypes.c_int), ctypes.c_double
        lib.sb_create.restype = vp
        lib.sb_create.argtypes = [ctypes.c_char_p, ctypes.c_long, ctypes.c_int, ip, ip]
        lib.sb_last_error.restype = ctypes.c_char_p
        lib.sb_destroy.argtypes = [vp]
        for f in (lib.sb_nq, lib.sb_nv, lib.sb_njoints):
            f.argtypes, f.restype = [vp], ctypes.c_int
        for f in (lib.sb_advance, lib.sb_advance_start):
            f.argtypes = [vp, vp, vp, vp, vp, d, vp, ctypes.c_int, d, vp, vp, vp]
            f.restype = ctypes.c_int
        lib.sb_advance_wait.argtypes, lib.sb_advance_wait.restype = [vp], ctypes.c_int
        lib.sb_advance_prepare.argtypes, lib.sb_advance_prepare.restype = [vp], ctypes.c_int
        _LIB = lib
    return _LIB


class NativeStep:
    """The compiled step on a copy of ``model``.

    Parameters
    ----------
    model : pinocchio.Model
    idx_v_gimbal, idx_v_wheel : (k,) int arrays
        The VSCMG units' gimbal and wheel DoF in nu (empty: no servo).
    """

    def __init__(self, model, idx_v_gimbal, idx_v_wheel):
        self._init(model.saveToString().encode(), idx_v_gimbal, idx_v_wheel, (model.nq, model.nv, model.njoints))

    def __reduce__(self):
        # a copy (pickle, deepcopy) rebuilds its own C++ Plant from the model's archive:
        # two objects never share, nor both free, one handle
        return (_rebuild, (self._text, self._idx_v_gimbal, self._idx_v_wheel, self._sizes))

    def _init(self, text: bytes, idx_v_gimbal, idx_v_wheel, sizes) -> None:
        lib = _lib()
        self._lib = lib
        self._text, self._sizes = text, sizes
        self._idx_v_gimbal, self._idx_v_wheel = np.array(idx_v_gimbal, int), np.array(idx_v_wheel, int)
        g = np.ascontiguousarray(idx_v_gimbal, dtype=np.intc)
        w = np.ascontiguousarray(idx_v_wheel, dtype=np.intc)
        if g.shape != w.shape:
            raise ValueError("idx_v_gimbal and idx_v_wheel differ in length")
        if g.size and not (0 <= min(g.min(), w.min()) and max(g.max(), w.max()) < sizes[1]):
            raise ValueError(f"rotor DoF indices outside nu (0..{sizes[1] - 1})")
        ip = ctypes.POINTER(ctypes.c_int)
        handle = lib.sb_create(text, len(text), g.size, g.ctypes.data_as(ip), w.ctypes.data_as(ip))
        if not handle:
            raise RuntimeError(f"compiled plant step: cannot load the model: {lib.sb_last_error().decode()}")
        self._handle = ctypes.c_void_p(handle)
        nq, nv, njoints = sizes
        if (lib.sb_nq(self._handle), lib.sb_nv(self._handle), lib.sb_njoints(self._handle)) != sizes:
            raise RuntimeError("compiled plant step: the model's copy differs in size")
        self.k = g.size
        self.njoints = njoints
        self.nv = nv
        self.nx = nq + nv
        self._running = None      # the arrays of the steps _start() began, until wait()

    def advance(self, x: np.ndarray, tau: np.ndarray, gimbal_rate_cmd, wheel_torque, gain: float,
                torque_limit, n: int, h: float, fext: np.ndarray | None, acc: np.ndarray,
                work: np.ndarray | None = None) -> None:
        """``n`` plant steps of ``h`` [s], in place on ``x`` (float64, contiguous, nq + nv).

        tau (nv, float64, contiguous): the torques; its gimbal and wheel entries are set
        at each step. gimbal_rate_cmd, wheel_torque (k,), gain [N m s/rad] and
        torque_limit (k,) [N m] or None: the servo. fext: None, or (n, njoints, 6)
        float64 of [f, m] per joint in its frame, held over each step. acc (6,): += each
        step's delta-velocity terms. work: None, or a (1,) float64 array += the internal
        torques' work.
        """
        self._run(self._arguments(x, tau, gimbal_rate_cmd, wheel_torque, gain, torque_limit, n, h, fext, acc,
                                  work)[0])

    def _run(self, args: tuple) -> None:
        """sb_advance on ``args`` (its arguments after the handle), here, after the steps
        under way."""
        self.wait()
        if self._lib.sb_advance(self._handle, *args):
            raise RuntimeError(f"compiled plant step: {self._lib.sb_last_error().decode()}")

    def _start(self, args: tuple, keep: tuple) -> None:
        """sb_advance_start on ``args``: returns at once, the steps running on the
        compiled step's own thread (outside the GIL) while the caller goes on; :meth:`wait`
        ends them. Until then the arrays in ``keep`` are the thread's: kept alive here,
        and not to be read or written (``running`` says whether steps are under way)."""
        self.wait()
        rc = self._lib.sb_advance_start(self._handle, *args)
        if rc:
            raise RuntimeError("compiled plant step: " + ("a run already under way" if rc == 2 else
                                                           self._lib.sb_last_error().decode()))
        self._running = keep

    def prepare(self) -> None:
        """Wakes the compiled step's thread ahead of a :meth:`BoundStep.start` to come: it then polls
        for the job (up to 1 ms) instead of sleeping, and the job starts without the
        ~30 us a sleeping core takes to wake (README, How time works)."""
        if self._running is None and self._lib.sb_advance_prepare(self._handle):
            raise RuntimeError(f"compiled plant step: {self._lib.sb_last_error().decode()}")

    @property
    def running(self) -> bool:
        return self._running is not None

    def wait(self) -> None:
        """Ends the steps :meth:`BoundStep.start` began (at once if none)."""
        if self._running is None:
            return
        rc = self._lib.sb_advance_wait(self._handle)
        self._running = None
        if rc:
            raise RuntimeError(f"compiled plant step: {self._lib.sb_last_error().decode()}")

    def _arguments(self, x, tau, gimbal_rate_cmd, wheel_torque, gain, torque_limit, n, h, fext, acc, work):
        """sb_advance's arguments after the handle, and the arrays they point into."""
        # (what the C++ side reads and writes must be there: a wrong array is an error, not
        # memory past its end)
        for a, size in ((x, self.nx), (tau, self.nv), (acc, 6)):
            if a.dtype != np.float64 or not a.flags.c_contiguous or a.size != size:
                raise ValueError(f"NativeStep.advance: x, tau and acc must be contiguous float64 arrays of "
                                 f"{self.nx}, {self.nv} and 6 values")
        if work is not None and (work.dtype != np.float64 or work.size != 1):
            raise ValueError("NativeStep.advance: work must be a float64 array of 1 value")
        if fext is not None and fext.shape != (n, self.njoints, 6):
            raise ValueError(f"NativeStep.advance: fext shape {fext.shape}, expected {(n, self.njoints, 6)}")
        rate = tw = lim = None
        if self.k:
            rate, tw, lim = (None if a is None else np.ascontiguousarray(a, float)
                             for a in (gimbal_rate_cmd, wheel_torque, torque_limit))
            for name, a in (("gimbal_rate_cmd", rate), ("wheel_torque", tw), ("torque_limit", lim)):
                if (a is None and name != "torque_limit") or (a is not None and a.shape != (self.k,)):
                    raise ValueError(f"NativeStep.advance: {name} has shape {None if a is None else a.shape}, "
                                     f"expected ({self.k},)")
        fx = None if fext is None else np.ascontiguousarray(fext, float)
        keep = (x, tau, rate, tw, lim, fx, acc, work)
        args = (x.ctypes.data, tau.ctypes.data, None if rate is None else rate.ctypes.data,
                None if tw is None else tw.ctypes.data, float(gain), None if lim is None else lim.ctypes.data,
                int(n), float(h), None if fx is None else fx.ctypes.data, acc.ctypes.data,
                None if work is None else work.ctypes.data)
        return args, keep

    def bind(self, x: np.ndarray, tau: np.ndarray, gimbal_rate_cmd, wheel_torque, torque_limit,
             fext: np.ndarray | None, acc: np.ndarray, work: np.ndarray | None) -> "BoundStep":
        """A :class:`BoundStep`: :meth:`advance`, and the same steps on the library's own
        thread, on arrays fixed once (the caller's own buffers, filled in place before
        each run): their checks and pointers are taken here, not at every call (~11 us a
        call). ``fext``: (n_max, njoints, 6), of which a
        run of n steps reads the first n blocks."""
        arrays = (x, tau, gimbal_rate_cmd, wheel_torque, torque_limit, fext, acc, work)
        if any(a is not None and not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.flags.c_contiguous)
               for a in arrays):
            raise ValueError("NativeStep.bind: every array must be contiguous float64 (the buffers the "
                             "steps read and write in place)")
        n_max = 0 if fext is None else fext.shape[0]
        args, _ = self._arguments(x, tau, gimbal_rate_cmd, wheel_torque, 0.0, torque_limit, n_max, 0.0,
                                  fext, acc, work)     # (the sizes' checks; the pointers: the arrays' own)
        return BoundStep(self, arrays, args, n_max)

    def __del__(self):
        handle = getattr(self, "_handle", None)
        if handle is not None and handle.value:
            self._lib.sb_destroy(handle)      # (after the steps under way, if any)
            self._handle = None


class BoundStep:
    """A :class:`NativeStep` bound to fixed buffers (:meth:`NativeStep.bind`):
    ``advance(n, gain, h, with_fext, with_work)`` is the step's :meth:`~NativeStep.advance`
    on them, ``start(...)`` the same on the library's own thread (:meth:`NativeStep.wait`
    ends it). A copy (pickle, deepcopy) binds the copied step to the copied buffers, never
    to the original's."""

    def __init__(self, step: NativeStep, arrays: tuple, args: tuple, n_max: int):
        self._step, self._arrays, self._n_max = step, arrays, n_max
        x, tau, rate, tw, _, lim, _, _, fext, acc, work = args
        self._ptr = (x, tau, rate, tw, lim, fext, acc, work)

    def __reduce__(self):
        return (_rebind, (self._step, self._arrays))

    def _args(self, n: int, gain: float, h: float, with_fext: bool, with_work: bool) -> tuple:
        x, tau, rate, tw, lim, fext, acc, work = self._ptr
        if with_fext and not (fext is not None and n <= self._n_max):
            raise ValueError(f"BoundStep: a run of {n} steps with fext, its buffer holds {self._n_max}")
        if with_work and work is None:
            raise ValueError("BoundStep: bound without a work buffer")
        return (x, tau, rate, tw, gain, lim, n, h, fext if with_fext else None, acc,
                work if with_work else None)

    def advance(self, n: int, gain: float, h: float, with_fext: bool, with_work: bool) -> None:
        self._step._run(self._args(n, gain, h, with_fext, with_work))

    def start(self, n: int, gain: float, h: float, with_fext: bool, with_work: bool) -> None:
        self._step._start(self._args(n, gain, h, with_fext, with_work), self._arrays)


def _rebind(step: NativeStep, arrays: tuple) -> BoundStep:
    x, tau, rate, tw, lim, fext, acc, work = arrays
    return step.bind(x, tau, rate, tw, lim, fext, acc, work)


def _rebuild(text: bytes, idx_v_gimbal, idx_v_wheel, sizes) -> NativeStep:
    step = NativeStep.__new__(NativeStep)
    step._init(text, idx_v_gimbal, idx_v_wheel, sizes)
    return step
