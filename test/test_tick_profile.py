"""``spacebot bench ticks`` (runner/tick_profile.py): its timers change no value, are
all taken out again, and account for the tick's time without counting any of it twice."""
import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from numba.core.dispatcher import Dispatcher

from spacebot.config import Config
from spacebot.plant import native
from spacebot.plant.plant import Plant
from spacebot.runner import tick_profile as tp
from spacebot.runner.pipeline import Pipeline
from spacebot.runner.sim import load_run_scenario
from spacebot.runner.stages import ObserverStage


@pytest.fixture(scope="module")
def profile():
    cfg = Config(None)
    sc = load_run_scenario(cfg, "config/scenarios/collision_handling.yaml")
    return tp.profile_sim(cfg, sc, duration=3.5)     # (the alarm at ~3.0 s: the isolator's kernels too)


def _originals():
    from spacebot.observer import momentum_kernel
    return {"Plant.truth": Plant.__dict__["truth"], "Pipeline.begin": Pipeline.__dict__["begin"],
            "ObserverStage.step": ObserverStage.__dict__["step"],
            "kernels": {n: v for n, v in vars(momentum_kernel).items() if isinstance(v, Dispatcher)},
            "pin.crba": pin.crba, "sb_advance_wait": native._lib().sb_advance_wait}


ORIGINALS = _originals()        # (at import: before any timed run of this module)


def _timers_left():
    """Every module global of spacebot's and pinocchio's that is still one of the timers."""
    import sys
    return [f"{m}.{n}" for m, mod in list(sys.modules.items())
            if mod is not None and (m.startswith("spacebot") or m == "pinocchio")
            for n, v in list(vars(mod).items()) if getattr(v, "__qualname__", "").startswith("TickTimers.")]


def test_the_timed_run_is_the_untimed_run_bit_for_bit(profile):
    """Every series of the two runs' traces (truth, estimates, alarm, mode) is the same."""
    untimed, timed = profile["runs"]
    for f in dataclasses.fields(untimed.trace):
        a, b = getattr(untimed.trace, f.name), getattr(timed.trace, f.name)
        assert len(a) == len(b) == profile["ticks"], f.name
        for x, y in zip(a, b):
            if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
                assert np.array_equal(x, y, equal_nan=True), f.name
            else:
                assert x == y, f.name
    assert any(timed.trace.alarm_active)      # (the run reaches the contact: the isolator ran)


def test_every_timer_is_taken_out_after_the_run_and_after_an_error(profile):
    def same_as_at_import():
        now = _originals()
        assert now["kernels"] and now["kernels"] == ORIGINALS["kernels"]
        for key in ORIGINALS:
            assert now[key] is ORIGINALS[key] or now[key] == ORIGINALS[key], key
        assert type(now["pin.crba"]).__module__ == "Boost.Python"
        assert _timers_left() == []
    same_as_at_import()                       # (after the fixture's timed run)
    with pytest.raises(RuntimeError, match="inside"):
        with tp.TickTimers():
            assert Plant.__dict__["truth"] is not ORIGINALS["Plant.truth"]
            assert not isinstance(pin.crba, type(ORIGINALS["pin.crba"]))
            assert _timers_left()
            raise RuntimeError("inside")
    same_as_at_import()


def test_the_parts_of_a_tick_add_up_without_double_counting(profile):
    g, s = profile["groups"], profile["stages"]
    # the groups are the main thread's calls one after another: their sum is the run's
    # wall time, loop_rest (the remainder) is not negative
    assert sum(v["wall_us"] for v in g.values()) == pytest.approx(profile["wall_us_per_tick"], rel=1e-9)
    assert g["loop_rest"]["wall_us"] > 0
    for part in list(g.values()) + list(s.values()):
        assert 0.0 <= part["compiled_us"] <= part["wall_us"]
        assert part["compiled_us"] == pytest.approx(sum(part[f"{k}_us"] for k in tp.COMPILED_KINDS))
        assert part["python_us"] == pytest.approx(part["wall_us"] - part["compiled_us"])
    # E = 1 (config/sim.yaml): begin holds the sensors, filters, controller and allocator;
    # finish the detection branch; each stage once a tick
    for group, stages in (("begin", ("sensors_filters", "controller", "allocator")),
                          ("finish", ("observer", "isolator", "mode_switcher"))):
        assert sum(s[n]["wall_us"] for n in stages) <= g[group]["wall_us"]
        assert sum(s[n]["compiled_us"] for n in stages) <= g[group]["compiled_us"] + 1e-9
        for n in stages:
            assert s[n]["calls_per_tick"] == 1.0, n
    # known compiled calls are seen where they are made: the observer's crba and Coriolis
    # matrix (pinocchio), the plant's compiled step started in begin_tick and waited for
    # in truth (native), the filters' kernels (numba)
    assert s["observer"]["pinocchio_us"] > 0 and s["observer"]["compiled_calls_per_tick"] >= 2
    assert g["plant_begin_tick"]["native_us"] > 0 and g["plant_truth"]["native_us"] > 0
    assert s["sensors_filters"]["numba_us"] > 0
    assert g["noise_draw"]["compiled_us"] == 0.0      # (numpy's generator: not a kernel of ours)
    share = tp.compiled_share(profile)
    assert 0.0 < share < 1.0
    # the CPU the main thread used is at most its wall time; the process's at most two cores'
    assert profile["main_thread_cpu_us_per_tick"] <= profile["wall_us_per_tick"] * 1.02
    assert profile["process_cpu_us_per_tick"] <= 2 * profile["wall_us_per_tick"] * 1.02
    assert g["plant_step_tick"]["calls_per_tick"] == 0.0     # (the plant's ticks on its thread)


def test_the_plant_in_line_puts_its_steps_in_its_own_group():
    """``plant_in_background=False`` (``bench ticks``' ``plant_in_line``): the plant's
    ticks run on the main thread, step_tick once a tick (none after the last sample), its
    compiled steps in its native_us; nothing begins a tick in the background, nothing
    waits for one."""
    cfg = Config(None)
    sc = load_run_scenario(cfg, "config/scenarios/collision_handling.yaml")
    r = tp.profile_sim(cfg, sc, duration=1.0, plant_in_background=False)
    g = r["groups"]
    step = g["plant_step_tick"]
    assert step["calls_per_tick"] * r["ticks"] == r["ticks"] - 1
    assert 0.0 < step["native_us"] <= step["compiled_us"] <= step["wall_us"]
    assert g["plant_begin_tick"]["calls_per_tick"] == 0.0
    assert g["plant_truth"]["native_us"] == 0.0
    assert _timers_left() == []
