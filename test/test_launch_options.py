"""``spacebot launch`` options checked before any node starts, and the CPU scheduling
each node gets (the DDS suite checks that the OS applied it)."""
from __future__ import annotations

import pytest

from spacebot.nodes.registry import GRAPH
from spacebot.runner import launch as L

from conftest import REPO

SCENARIO = str(REPO / "config/scenarios/observer_validation.yaml")


@pytest.mark.parametrize("kwargs, text", [
    ({"sched": "rr"}, "--sched must be one of auto, fifo, batch, nice, none, got 'rr'"),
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
        # auto (the default): batch in lock-step, nice with --realtime
        assert L._scheduling(n, False, "auto") == L._scheduling(n, False, "batch")
        assert L._scheduling(n, True, "auto") == L._scheduling(n, True, "nice")
    assert (L.resolve_sched("auto", False), L.resolve_sched("auto", True)) == ("batch", "nice")
    assert all(L.resolve_sched(s, rt) == s for s in L.SCHED_CHOICES if s != "auto" for rt in (False, True))
    with pytest.raises(ValueError, match="--sched must be one of"):
        L.resolve_sched("rr", False)


def test_cli_offers_every_scheduling():
    from spacebot.cli import build_parser
    ap = build_parser()
    assert ap.parse_args(["launch", "--scenario", SCENARIO]).sched == "auto"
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


def test_compose_groups_and_their_processes():
    """``--compose``: the default groups (the control chain; the detection branch), a
    custom spec, and the processes a launch then starts, in spawn order (a group where
    its first node of GRAPH order is: consumers before the plant, which starts time).
    Every node is in exactly one process; the recorder always alone."""
    from spacebot.cli import build_parser
    ap = build_parser()
    assert ap.parse_args(["launch", "--scenario", SCENARIO]).compose is None
    assert ap.parse_args(["launch", "--scenario", SCENARIO, "--compose"]).compose == "default"
    assert L.parse_compose(None) == ()
    assert L.parse_compose("default") == L.DEFAULT_COMPOSE
    assert L.parse_compose("observer+isolator,controller+allocator") == (
        ("observer", "isolator"), ("controller", "allocator"))
    names = list(GRAPH)
    procs = L.processes(names, L.DEFAULT_COMPOSE)
    assert list(procs) == ["recorder", "plant+sensors+attitude_filter+velocity_filter+controller+allocator",
                           "observer+isolator+mode_switcher"]
    assert sorted(n for g in procs.values() for n in g) == sorted(GRAPH)
    assert L.processes(names, ()) == {n: [n] for n in GRAPH}
    # without a recorder (no --record) its process is simply not there
    assert "recorder" not in L.processes([n for n in names if n != "recorder"], L.DEFAULT_COMPOSE)
    # the nodes of a group but the plant share one scheduling, whatever the choice (a
    # group's is the plant's if it is in it, else its first node's: launch.py)
    from spacebot.nodes.registry import COMPOSABLE
    for sched in L.SCHED_CHOICES:
        for rt in (False, True):
            assert len({L._scheduling(n, rt, sched) for n in COMPOSABLE if n != "plant"}) == 1, (sched, rt)


@pytest.mark.parametrize("spec, text", [
    ("observer+recorder", "recorder runs in a process of its own"),
    ("observer+nosuch", "unknown node 'nosuch'"),
    ("observer+observer", "a node named twice"),
    ("observer+isolator,isolator+controller", "isolator in more than one group"),
])
def test_bad_compose_fails_before_anything_starts(spec, text):
    with pytest.raises(ValueError, match=text):
        L.parse_compose(spec)


def test_node_command_runs_several_nodes_or_says_why_not(capsys):
    """``spacebot node A B ..``: the names, then the ROS arguments; a group that may not
    share a process is refused with one line, exit 2, before rclpy starts."""
    from spacebot.cli import build_parser, main
    a = build_parser().parse_args(["node", "observer", "isolator", "--ros-args", "-p", "x:=1"])
    assert a.names == ["observer", "isolator"] and a.ros_args == ["--ros-args", "-p", "x:=1"]
    assert main(["node", "recorder", "sensors"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["spacebot node: error: recorder runs in a process of its own (composable: plant, "
                   "sensors, attitude_filter, velocity_filter, observer, isolator, mode_switcher, "
                   "controller, allocator)"]
    from spacebot.nodes.registry import NODES, node_class
    assert {n: node_class(n).__module__ for n in NODES} == NODES


def test_bench_prints_its_json_alone_on_stdout(monkeypatch, capfd):
    """What a benchmark's run writes to file descriptor 1 (Fast DDS logs its errors there,
    from the launcher's process or a child that inherited it) goes to stderr: stdout holds
    the JSON object alone, for `spacebot bench | jq` and scripts."""
    import json
    import os
    import spacebot.bench as B
    from spacebot.cli import main

    def fake_run_bench(component, config_dir=None, repeat=1):
        os.write(1, b"2026-12-20 RTPS_TRANSPORT_SHM Error: Failed init_port\n")
        return {"component": component, "repeat": repeat}
    monkeypatch.setattr(B, "run_bench", fake_run_bench)
    assert main(["bench", "plant", "--repeat", "2"]) == 0
    out, err = capfd.readouterr()
    assert json.loads(out) == {"component": "plant", "repeat": 2}
    assert "RTPS_TRANSPORT_SHM" in err


_THREAD_POLICIES = """
import json, os, sys
os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
import rclpy
rclpy.init()
node = rclpy.create_node("fifo_probe")
out = {}
for tid in sorted(os.listdir("/proc/self/task")):
    with open(f"/proc/self/task/{tid}/comm") as f:
        name = f.read().strip()
    out.setdefault(name.rsplit(".", 2)[0] if name.startswith("dds.asyn") else name, []).append(
        os.sched_getscheduler(int(tid)))
node.destroy_node()
rclpy.shutdown()
print(json.dumps(out))
"""


def _fifo_permitted() -> bool:
    import os
    try:
        pid = os.fork()
        if pid == 0:                      # (probe in a child: this process keeps its policy)
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
                os._exit(0)
            except OSError:
                os._exit(1)
        return os.waitpid(pid, 0)[1] == 0
    except OSError:
        return False


def test_fifo_profile_keeps_the_dds_sender_thread_in_the_normal_class(tmp_path):
    """Under --sched fifo each participant's profile (dds_profile(fifo=True)) puts Fast
    DDS's asynchronous sender thread in the normal class, since it can spin (and at FIFO
    starve its core: nodes/dds_profiles.py), while the process's other
    threads, its DDS reception threads among them, keep the FIFO policy. Without it the
    sender thread inherits FIFO: the setting is what moves it."""
    import json
    import os
    import subprocess
    import sys
    if not _fifo_permitted():
        pytest.skip("SCHED_FIFO is not permitted here (no CAP_SYS_NICE)")
    policies = {}
    for fifo in (True, False):
        env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                   **L.dds_profile(tmp_path, f"probe_{fifo}", 0, fifo=fifo))
        r = subprocess.run([sys.executable, "-c", _THREAD_POLICIES], env=env, capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 0, r.stderr[-2000:]
        policies[fifo] = json.loads(r.stdout.strip().splitlines()[-1])
    for fifo, pol in policies.items():
        assert "dds.asyn" in pol and any(n.startswith("dds.shm") or n.startswith("dds.udp") for n in pol), pol
        others = [p for n, ps in pol.items() if n != "dds.asyn" for p in ps]
        assert set(others) == {os.SCHED_FIFO}, pol
    assert set(policies[True]["dds.asyn"]) == {os.SCHED_OTHER}
    assert set(policies[False]["dds.asyn"]) == {os.SCHED_FIFO}


_HAND_STARTED = """
import json, os, sys
from spacebot.nodes.dds_profiles import sender_thread_profile_for_realtime
if sys.argv[1] != "normal":
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10))
note = sender_thread_profile_for_realtime("probe")
path = os.environ.get("FASTRTPS_DEFAULT_PROFILES_FILE")
import rclpy
rclpy.init()
node = rclpy.create_node("hand_probe")
pol = sorted({os.sched_getscheduler(int(t)) for t in os.listdir("/proc/self/task")
              if open(f"/proc/self/task/{t}/comm").read().startswith("dds.asyn")})
node.destroy_node()
rclpy.shutdown()
print(json.dumps({"note": note, "path": path, "sender": pol}))
"""


def test_a_node_started_by_hand_under_fifo_gets_the_sender_thread_profile(tmp_path):
    """``spacebot node NAME`` under chrt (no launcher, so no launcher profile): run_main
    writes a profile with Fast DDS's sender thread in the normal class before rclpy
    starts (dds_profiles.sender_thread_profile_for_realtime), says so in its log, and
    removes the file at exit; a profile the user set is left as it is, with a warning
    when it lacks the setting (the sender thread then stays at FIFO); in the normal
    policy nothing changes."""
    import json
    import os
    import subprocess
    import sys
    from spacebot.nodes.dds_profiles import profile_xml
    if not _fifo_permitted():
        pytest.skip("SCHED_FIFO is not permitted here (no CAP_SYS_NICE)")
    env = {k: v for k, v in os.environ.items() if k not in ("FASTRTPS_DEFAULT_PROFILES_FILE",
                                                             "FASTDDS_DEFAULT_PROFILES_FILE")}
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

    def probe(mode, extra=()):
        r = subprocess.run([sys.executable, "-c", _HAND_STARTED, mode], env=dict(env, **dict(extra)),
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr[-2000:]
        return json.loads(r.stdout.strip().splitlines()[-1])

    out = probe("fifo")
    assert out["sender"] == [os.SCHED_OTHER] and out["note"][1] is False and out["path"] in out["note"][0]
    assert not os.path.exists(out["path"])                    # (removed at exit)
    own = tmp_path / "own.xml"           # (a user's profile: no sender thread setting)
    own.write_text(profile_xml("own"))
    out = probe("fifo", {"FASTRTPS_DEFAULT_PROFILES_FILE": str(own)})
    assert out["sender"] == [os.SCHED_FIFO] and out["note"][1] is True and out["path"] == str(own)
    out = probe("normal")
    assert out["note"] is None and out["path"] is None and out["sender"] == [os.SCHED_OTHER]
