"""``spacebot launch`` options checked before any node starts, and the CPU scheduling
each node gets (the DDS suite checks that the OS applied it)."""
from __future__ import annotations

import pytest

from spacebot.nodes.registry import GRAPH
from spacebot.runner import launch as L

from conftest import REPO

SCENARIO = str(REPO / "config/scenarios/observer_validation.yaml")


@pytest.mark.parametrize("kwargs, text", [
    ({"sched": "rr"}, "--sched must be one of fifo, batch, nice, none, got 'rr'"),
    ({"realtime": True, "pace": float("nan")}, "--pace must be a positive number"),
    ({"pace": 0.5}, "--pace only applies with --realtime"),
])
def test_bad_options_fail_before_anything_starts(tmp_path, kwargs, text):
    with pytest.raises(ValueError, match=text.replace("(", r"\(")):
        L.launch(SCENARIO, run_dir=str(tmp_path / "run"), quiet=True, progress=False, **kwargs)
    assert not (tmp_path / "run").exists()


def test_realtime_scheduling_per_node():
    import os
    # fifo, lock-step or --realtime alike: every node of the graph has a priority; the
    # plant (it keeps the wall clock) outranks all the others, which share one
    assert set(L.FIFO_PRIORITY) == set(GRAPH)
    fifo = {n: L._scheduling(n, True, "fifo") for n in GRAPH}
    assert fifo == {n: L._scheduling(n, False, "fifo") for n in GRAPH}
    assert all(nice == 0 and policy == os.SCHED_FIFO and 1 <= prio <= 99 for nice, policy, prio in fifo.values())
    others = {prio for n, (_, _, prio) in fifo.items() if n != "plant"}
    assert len(others) == 1 and fifo["plant"][2] > others.pop()
    # nice (--realtime only): plant and recorder at the default, the rest REALTIME_NICE
    # nicer, the policy left as started; lock-step, or --sched none: all left as started
    keep = -1
    for n in GRAPH:
        nice = 0 if n in ("plant", "recorder") else L.REALTIME_NICE
        assert L._scheduling(n, True, "nice") == (nice, keep, 0)
        assert L._scheduling(n, False, "nice") == (0, keep, 0) == L._scheduling(n, True, "none") \
            == L._scheduling(n, False, "none")
        # batch: SCHED_BATCH but for the plant (normal), the nice scheme with --realtime
        policy = os.SCHED_OTHER if n == "plant" else os.SCHED_BATCH
        assert L._scheduling(n, False, "batch") == (0, policy, 0)
        assert L._scheduling(n, True, "batch") == (nice, policy, 0)


def test_cli_offers_every_scheduling():
    from spacebot.cli import build_parser
    ap = build_parser()
    assert ap.parse_args(["launch", "--scenario", SCENARIO]).sched == "nice"
    for sched in L.SCHED_CHOICES:
        assert ap.parse_args(["launch", "--scenario", SCENARIO, "--sched", sched]).sched == sched
    with pytest.raises(SystemExit):
        ap.parse_args(["launch", "--scenario", SCENARIO, "--sched", "rr"])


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
