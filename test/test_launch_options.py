"""``spacebot launch`` options checked before any node starts, and the CPU scheduling
each node gets (the DDS suite checks that the OS applied it)."""
from __future__ import annotations

import pytest

from spacebot.nodes.registry import GRAPH
from spacebot.runner import launch as L

from conftest import REPO

SCENARIO = str(REPO / "config/scenarios/observer_validation.yaml")


@pytest.mark.parametrize("kwargs, text", [
    ({"sched": "rr"}, "--sched must be one of fifo, nice, none, got 'rr'"),
    ({"realtime": True, "pace": float("nan")}, "--pace must be a positive number"),
    ({"pace": 0.5}, "--pace only applies with --realtime"),
])
def test_bad_options_fail_before_anything_starts(tmp_path, kwargs, text):
    with pytest.raises(ValueError, match=text.replace("(", r"\(")):
        L.launch(SCENARIO, run_dir=str(tmp_path / "run"), quiet=True, progress=False, **kwargs)
    assert not (tmp_path / "run").exists()


def test_realtime_scheduling_per_node():
    # fifo, lock-step or --realtime alike: every node of the graph has a priority; the
    # plant (it keeps the wall clock) outranks all the others, which share one
    assert set(L.FIFO_PRIORITY) == set(GRAPH)
    fifo = {n: L._scheduling(n, True, "fifo") for n in GRAPH}
    assert fifo == {n: L._scheduling(n, False, "fifo") for n in GRAPH}
    assert all(nice == 0 and 1 <= prio <= 99 for nice, prio in fifo.values())
    others = {prio for n, (_, prio) in fifo.items() if n != "plant"}
    assert len(others) == 1 and fifo["plant"][1] > others.pop()
    # nice (--realtime only): plant and recorder at the default, the rest REALTIME_NICE
    # nicer, no RT class; lock-step, or --sched none: left as started
    for n in GRAPH:
        assert L._scheduling(n, True, "nice") == ((0, 0) if n in ("plant", "recorder") else (L.REALTIME_NICE, 0))
        assert L._scheduling(n, False, "nice") == (0, 0) == L._scheduling(n, True, "none") \
            == L._scheduling(n, False, "none")


def test_interrupt_waits_for_the_c_call_to_return():
    """The launcher's SIGINT / SIGTERM handler raises KeyboardInterrupt at once, except
    inside ``_uninterrupted()`` (around rclpy's take_message, where the exception would
    come out as a pybind11 RuntimeError): there it is raised when the block ends, once."""
    import signal
    with pytest.raises(KeyboardInterrupt):
        L._interrupt(signal.SIGINT, None)
    done = []
    with pytest.raises(KeyboardInterrupt):
        with L._uninterrupted():
            with L._uninterrupted():         # (nested: raised at the outer end only)
                L._interrupt(signal.SIGTERM, None)
                done.append("inner")
            done.append("outer")
    assert done == ["inner", "outer"]
    with L._uninterrupted():                 # nothing pending any more
        pass
