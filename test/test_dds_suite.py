"""The whole node suite over DDS (``spacebot launch``, 10 processes, lock-step) against
the in-process runner (``spacebot sim``) on the paper's scenario VI.C.1 through the
contact onset and the detection: every numeric field of every message on every topic
both record is identical (same cores, same inputs, deterministic lock-step), and the
launch bag's metrics (``spacebot analyze``) show the detection and isolation."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from spacebot.bag.reader import read_messages, topic_counts
from spacebot.config import Config
from spacebot.nodes.convert import time_ns
from spacebot.nodes.registry import GRAPH
from spacebot.runner import launch as L

from conftest import REPO
from dds_util import zombie_shm

pytestmark = pytest.mark.dds
SPACEBOT = str(Path(sys.executable).parent / "spacebot")
SCENARIO = str(REPO / "config/scenarios/observer_validation.yaml")


def _flatten(msg, out):
    if isinstance(msg, (int, float, bool, np.integer, np.floating)):
        out.append(float(msg))
    elif isinstance(msg, str):
        out.append(float(hash(msg) % 1000003))
    elif isinstance(msg, np.ndarray):
        out.extend(np.asarray(msg, float).ravel().tolist())
    elif isinstance(msg, (list, tuple)):
        for x in msg:
            _flatten(x, out)
    elif hasattr(msg, "__dataclass_fields__"):
        for f in msg.__dataclass_fields__:
            if f != "__msgtype__":
                _flatten(getattr(msg, f), out)
    return out


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    d = tmp_path_factory.mktemp("suite")
    env = dict(os.environ)
    r = subprocess.run([SPACEBOT, "launch", "--scenario", SCENARIO, "--duration", "1.8", "--record",
                        str(d / "launch"), "--run-dir", str(d / "run"), "--quiet"],
                       capture_output=True, text=True, timeout=400, env=env)
    logs = "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in (d / "run").glob("*.log"))
    assert r.returncode == 0, r.stderr[-3000:] + logs
    r = subprocess.run([SPACEBOT, "sim", "--scenario", SCENARIO, "--duration", "1.8", "--record",
                        str(d / "sim"), "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    return d / "launch", d / "sim", d


def test_same_topics_and_counts(bags):
    """Nothing lost: on every recorded topic, /diagnostics included, the bag holds as many
    messages as its publishers say they sent (each node's own count, written at exit);
    and the same topics and counts as ``sim``'s bag."""
    launch, sim, d = bags
    a, b = topic_counts(launch), topic_counts(sim)
    own = json.loads((d / "run" / "launch.json").read_text())["messages"]
    assert own["missing_stats"] == [] and own["lost"] == {}, own
    assert own["published"] == a
    # and no node's tick made cyclic garbage enough for a full collection (a 20-50 ms
    # pause of the garbage collector, walking each node's ~100k objects)
    gc = json.loads((d / "run" / "launch.json").read_text())["gc"]
    assert len(gc) == 10 and all(g["collections"][2] == 0 for g in gc.values()), gc
    assert a.pop("/diagnostics") >= 10                    # every node's first-tick report
    assert a == b
    assert a["/observer/residual"] == 361 and a["/sensors/star_tracker"] == 6   # t = 0, 1/3, ..., 5/3 s


def test_rosbags_and_rclpy_decode_the_wire_alike(bags):
    """What the nodes take (rosbags' decoder, TickSync raw_take) equals what rclpy would
    give, bit for bit, on the DDS wire bytes of every message the recorder took in a
    launch (every topic of the suite, /diagnostics included; commands with and without
    thruster on-times); and in that launch no node needed rclpy's decoder instead."""
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader

    from spacebot.bag.typestore import typestore
    from spacebot.bag.writer import _to_rosbags
    from spacebot.nodes.common import msg_class
    ts = typestore()

    topics, empty_on_times = set(), 0
    launch, _, _ = bags
    with Reader(launch) as r:
        for conn, _, raw in r.messages():
            a = deserialize_message(bytes(raw), msg_class(conn.msgtype))
            # the same values, every bit: rosbags' serializations of both decodes are equal
            # (rclpy's message converted field by field, as the bag writer does)
            assert bytes(ts.serialize_cdr(_to_rosbags(ts, a, conn.msgtype), conn.msgtype)) == \
                bytes(ts.serialize_cdr(ts.deserialize_cdr(bytes(raw), conn.msgtype), conn.msgtype)), conn.topic
            topics.add(conn.topic)
            empty_on_times += conn.topic == "/actuators/command" and len(a.thruster_on_time) == 0
    assert len(topics) >= 25 and "/diagnostics" in topics and empty_on_times > 100
    # and in the run itself every node decoded every input with rosbags (no rclpy fallback)
    dl = json.loads((bags[2] / "run" / "launch.json").read_text())["deadlines"]
    chain = {n: v["decode_fallbacks"] for n, v in dl.items() if n != "plant"}
    assert len(chain) == 8 and set(chain.values()) == {0.0}, chain


def _worst_difference(launch, sim):
    """The largest difference of any numeric field over every message of every topic of
    ``sim``'s bag, and where (the two bags must hold the same messages)."""
    topics = sorted(set(topic_counts(sim)))
    A = {(tp, t): _flatten(m, []) for tp, t, m in read_messages(launch, topics)}
    B = {(tp, t): _flatten(m, []) for tp, t, m in read_messages(sim, topics)}
    assert A.keys() == B.keys()
    def diff(a, b):       # NaN (an invalid estimate's fields) equals NaN, inf equals inf;
        a, b = np.asarray(a), np.asarray(b)                  # NaN vs a number is a difference
        same = (a == b) | (np.isnan(a) & np.isnan(b))
        with np.errstate(invalid="ignore"):
            d = np.where(same, 0.0, np.abs(a - b))
        return float(np.nan_to_num(d, nan=np.inf).max())
    return max((diff(A[k], B[k]), k) for k in A if A[k])


def test_launch_equals_sim(bags):
    launch, sim, _ = bags
    worst = _worst_difference(launch, sim)
    assert worst[0] == 0.0, worst


def test_lockstep_runs_the_nodes_under_batch(bags):
    """Lock-step with the default ``--sched auto``: ``batch``, every node but the plant
    under SCHED_BATCH at the launcher's niceness, the plant in the launcher's normal
    policy (launch.json ``scheduling``, read back from the OS); the recorder too is
    batch (it loses nothing there: test_same_topics_and_counts)."""
    s = json.loads((bags[2] / "run" / "launch.json").read_text())
    assert s["sched"] == "batch" and len(s["scheduling"]) == 10
    base = os.getpriority(os.PRIO_PROCESS, 0)
    assert s["scheduling"] == {n: (f"nice {base}" if n == "plant" else f"SCHED_BATCH, nice {base}")
                               for n in s["scheduling"]}, s["scheduling"]


def _assert_equals_sim_first_half_second(bag, sim):
    """Every message of every topic of the ``sim`` bag's first 0.5 s is in ``bag``,
    bit for bit, and nothing else is (but /actuators/applied stamped 0.5 s: a 0.5 s run's
    plant does not step past its end)."""
    topics = sorted(set(topic_counts(sim)))
    A = {(tp, t): _flatten(m, []) for tp, t, m in read_messages(bag, topics)}
    B = {(tp, t): _flatten(m, []) for tp, t, m in read_messages(sim, topics)
         if t < 500_000_000 or (t == 500_000_000 and tp != "/actuators/applied")}
    assert A.keys() == B.keys() and len(A) > 100 * len(topics) // 2
    assert all(np.array_equal(A[k], B[k], equal_nan=True) for k in A), [k for k in A if A[k] != B[k]][:3]


def test_sched_none_lockstep_equals_sim(bags, tmp_path):
    """``--sched none`` (lock-step's scheduling before ``auto`` chose batch): every node
    keeps the launcher's CPU policy, as the OS reports it, and the run is still the
    lock-step run: over its 0.5 s every message of every topic equals the ``sim`` bag's,
    bit for bit."""
    r = subprocess.run([SPACEBOT, "launch", "--scenario", SCENARIO, "--duration", "0.5", "--sched", "none",
                        "--record", str(tmp_path / "bag"), "--run-dir", str(tmp_path / "run"), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    s = json.loads((tmp_path / "run" / "launch.json").read_text())
    base = os.getpriority(os.PRIO_PROCESS, 0)
    assert s["sched"] == "none" and len(s["scheduling"]) == 10
    assert set(s["scheduling"].values()) == {f"nice {base}"}, s["scheduling"]
    _assert_equals_sim_first_half_second(tmp_path / "bag", bags[1])


def test_composed_lockstep_equals_sim(bags, tmp_path):
    """``--compose``: three processes (the plant with the control chain; the detection
    branch; the recorder), the nodes of each on one thread and one DDS participant, and
    the run is still the lock-step run: over its 0.5 s every message of every topic
    equals the ``sim`` bag's, bit for bit, and every message each node published is in
    the bag. Each node still reports its own ticks and core; a shared process's main
    thread and process CPU are the process's, not split among its nodes."""
    r = subprocess.run([SPACEBOT, "launch", "--scenario", SCENARIO, "--duration", "0.5", "--compose",
                        "--record", str(tmp_path / "bag"), "--run-dir", str(tmp_path / "run"), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    s = json.loads((tmp_path / "run" / "launch.json").read_text())
    chain, branch = ("+".join(g) for g in L.DEFAULT_COMPOSE)
    assert s["processes"] == {"recorder": ["recorder"], chain: chain.split("+"), branch: branch.split("+")}
    assert set(s["nodes"]) == set(GRAPH) and set(s["nodes"].values()) == {0}
    # one log per process (and one more for a process restarted at start-up, README known
    # issues: a readiness sample Fast DDS did not deliver; once in a fresh-clone CI run)
    run = tmp_path / "run"
    assert sorted(p.name for p in run.glob("*.log") if not p.name.endswith(".restart.log")) == \
        sorted(f"{x}.log" for x in s["processes"])
    assert sorted(p.name[:-len(".restart.log")] for p in run.glob("*.restart.log")) == sorted(s["restarted"])
    assert s["messages"]["lost"] == {} and s["messages"]["missing_stats"] == []
    ticks = {"plant": 100}            # (the plant: its steps; the nodes: the ticks they served)
    for name in chain.split("+"):
        c = s["cpu_ms_per_tick"][name]
        assert c["ticks"] == ticks.get(name, 101) and 0 < c["core"] <= c["tick"], (name, c)
        assert c["main_thread"] is None and c["process"] is None, (name, c)
        st = json.loads((tmp_path / "run" / "stats" / f"{name}.json").read_text())
        assert st["process_nodes"] == chain.split("+")
    # the process: every tick of its six nodes on its main thread, less than all its threads
    p = s["cpu_ms_per_tick_process"][chain]
    assert p["ticks"] == 101
    assert sum(s["cpu_ms_per_tick"][n]["tick"] for n in chain.split("+")) < p["main_thread"] <= p["process"], p
    assert p["main_thread"] <= s["wall_ms_per_tick"]
    _assert_equals_sim_first_half_second(tmp_path / "bag", bags[1])


def test_composed_under_rclpys_executor_equals_sim(bags, tmp_path):
    """``SPACEBOT_EXECUTOR=rclpy`` (rclpy's own executor instead of the lean loop) with
    ``--compose``: the LocalBus is served after each of the executor's passes, so the
    composed chain still runs, and its 0.5 s equal ``sim``'s bit for bit (before that
    fix the bus's queue was never delivered and the run stalled)."""
    env = dict(os.environ, SPACEBOT_EXECUTOR="rclpy")
    r = subprocess.run([SPACEBOT, "launch", "--scenario", SCENARIO, "--duration", "0.5", "--compose",
                        "--record", str(tmp_path / "bag"), "--run-dir", str(tmp_path / "run"), "--quiet"],
                       capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-3000:]
    _assert_equals_sim_first_half_second(tmp_path / "bag", bags[1])


def test_composed_without_recorder_keeps_local_topics_off_dds(tmp_path):
    """``--compose`` without ``--record``: a topic whose every reader is in its
    publisher's process goes only to them (LocalBus), not to DDS; one read by another
    process goes out too, and a latched one always (a reader joining later gets it from
    the writer's history). Counted per topic in each node's stats (``local_only``)."""
    r = subprocess.run([SPACEBOT, "launch", "--scenario", SCENARIO, "--duration", "0.5", "--compose",
                        "--run-dir", str(tmp_path / "run"), "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    s = json.loads((tmp_path / "run" / "launch.json").read_text())
    assert s["sim_time_s"] == pytest.approx(0.5)
    stats = {st["node"]: st for st in map(json.loads, map(Path.read_text, (tmp_path / "run" / "stats").glob("*.json")))}
    # the chain's own topics: every message local only (truth of ticks 0..100, the IMU
    # of ticks 0..100, the wrench the allocator takes)
    assert stats["plant"]["local_only"]["/plant/base_odometry"] == stats["plant"]["published"]["/plant/base_odometry"] == 101
    assert stats["sensors"]["local_only"]["/sensors/imu"] == 101
    assert stats["controller"]["local_only"] == {"/control/wrench": 101}
    assert stats["allocator"]["local_only"] == {"/actuators/command": 101}     # (the plant's alone)
    # read by the detection branch's process, or by the launcher: on DDS every time
    for node, topic in (("sensors", "/sensors/joint_states"), ("plant", "/actuators/applied"),
                        ("attitude_filter", "/estimation/attitude"), ("plant", "/clock"),
                        ("mode_switcher", "/control/escape")):
        n_pub = 100 if topic == "/actuators/applied" else 101         # (steps 0..99; ticks 0..100)
        assert topic not in stats[node]["local_only"] and stats[node]["published"][topic] >= n_pub, (node, topic)
    # the branch's own: the residual stays in its process; the latched alarm goes out
    assert stats["observer"]["local_only"].get("/observer/residual") == 101
    assert "/observer/alarm" not in stats["observer"]["local_only"]


def test_delayed_actuation_launch_equals_sim(tmp_path):
    """``--set time.actuation_delay_ticks=1`` on both commands: the plant steps on the
    command of the tick before (its applied arm torque over [t_k, t_k+1] is the command of
    t_k-1), so two ticks are in flight along the chain at once (the observer waits for
    the command one tick later too); the run is still deterministic and equals ``sim``'s,
    every field; both bags name the override. With ``time.escape_delay_ticks=0`` too: the
    controller node waits for the mode switcher's output of its own tick (the paper's
    single chain)."""
    import json

    from spacebot.bag.reader import custom_data
    common = ["--scenario", SCENARIO, "--duration", "1.0", "--set", "time.actuation_delay_ticks=1",
              "--set", "time.escape_delay_ticks=0", "--quiet"]
    r = subprocess.run([SPACEBOT, "launch", *common, "--record", str(tmp_path / "launch"),
                        "--run-dir", str(tmp_path / "run")], capture_output=True, text=True, timeout=400)
    assert r.returncode == 0, r.stderr[-3000:]
    r = subprocess.run([SPACEBOT, "sim", *common, "--record", str(tmp_path / "sim")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    for bag in ("launch", "sim"):
        assert json.loads(custom_data(tmp_path / bag)["spacebot.config_overrides"]) == \
            [["time.actuation_delay_ticks", 1], ["time.escape_delay_ticks", 0]]
    a = topic_counts(tmp_path / "launch")
    a.pop("/diagnostics")
    assert a == topic_counts(tmp_path / "sim") and a["/actuators/command"] == 201
    assert a["/actuators/applied"] == 199       # (steps 1..199: none is due before t_1)
    worst = _worst_difference(tmp_path / "launch", tmp_path / "sim")
    assert worst[0] == 0.0, worst
    # the delay acted: the plant's applied torque at t_k+1 is the command of t_k-1
    # (and /actuators/applied over [t_k, t_k+1] is the command of t_k-1, stamped so: in
    # lock-step the plant applies every command as it came)
    applied, commanded, echoed = {}, {}, {}
    for topic, _, m in read_messages(tmp_path / "launch", ["/plant/joint_states", "/actuators/command",
                                                               "/actuators/applied"]):
        stamp = time_ns(m.header.stamp)
        if topic == "/plant/joint_states":
            applied[stamp] = np.array(m.effort)
        elif topic == "/actuators/command":
            commanded[stamp] = np.array(m.joint_torque)
        else:
            echoed[stamp] = np.array(m.joint_torque)
    stamps = sorted(commanded)
    assert np.abs(commanded[stamps[100]]).max() > 0 and np.all(applied[stamps[1]] == 0)
    for k in range(1, len(stamps) - 1):
        assert np.array_equal(applied[stamps[k + 1]], commanded[stamps[k - 1]]), k
    assert sorted(echoed) == stamps[:-2] and all(np.array_equal(echoed[s], commanded[s]) for s in echoed)


def test_cpu_per_tick_is_reported_per_node(bags):
    """``launch.json`` says where each node's CPU went per tick (nodes.common.TickCpu),
    over exactly the ticks it served (1.8 s: 361 ticks; the plant's 360 steps), in nested
    intervals: core <= tick <= main thread <= process; no thread uses more CPU than the
    wall time per tick."""
    _, _, d = bags
    s = json.loads((d / "run" / "launch.json").read_text())
    cpu = s["cpu_ms_per_tick"]
    assert set(cpu) == {"plant", "sensors", "attitude_filter", "velocity_filter", "observer", "isolator",
                        "mode_switcher", "controller", "allocator"}, cpu
    for name, c in cpu.items():
        assert c["ticks"] == (360 if name == "plant" else 361), (name, c)
        assert 0 < c["core"] <= c["tick"] <= c["main_thread"] <= c["process"], (name, c)
        assert c["main_thread"] <= s["wall_ms_per_tick"], (name, c, s["wall_ms_per_tick"])
    # the hypervisor's steal over the run: a share of the CPUs' time (None without /proc/stat)
    assert s["steal_share"] is None or 0.0 <= s["steal_share"] < 1.0, s["steal_share"]


def test_launch_bag_metrics(bags):
    launch, _, d = bags
    r = subprocess.run([SPACEBOT, "analyze", str(launch), "--metrics", str(d / "m.json")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    m = json.loads((d / "m.json").read_text())
    assert m["detected"] and m["isolated_link"] == "link5" and m["detection_delay_s"] <= 0.02
    assert m["false_alarms"] == 0


def test_collision_handling_end_to_end(tmp_path):
    """The paper's VI.C.2 over DDS as users run it: ``spacebot launch`` on
    collision_handling with --record (through the hit at ~3 s, the detection, the latch
    and the escape), then ``spacebot analyze`` on the bag alone: detected within 20 ms on
    link5, one contact episode, and the reaction keeps it short -- peak under 5 N and
    impulse under 1 N s (the run without reaction: 15.2 N, 14.9 N s). The metrics equal
    ``sim``'s of the same 5 s (wall-clock figures aside): the mode switcher's output reaches
    the controller node ``time.escape_delay_ticks`` later, as in the in-process loop."""
    scenario = str(REPO / "config/scenarios/collision_handling.yaml")
    r = subprocess.run([SPACEBOT, "launch", "--scenario", scenario, "--duration", "5", "--record",
                        str(tmp_path / "bag"), "--run-dir", str(tmp_path / "run"), "--quiet"],
                       capture_output=True, text=True, timeout=400)
    logs = "\n".join(f"--- {p.name}\n{p.read_text()[-2000:]}" for p in (tmp_path / "run").glob("*.log"))
    assert r.returncode == 0, r.stderr[-3000:] + logs
    r = subprocess.run([SPACEBOT, "analyze", str(tmp_path / "bag"), "--metrics", str(tmp_path / "m.json")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["detected"] and m["false_alarms"] == 0
    assert m["detection_delay_s"] <= 0.020 + 1e-9     # 4 ticks: the sphere's force grows from 0
    assert m["isolated_link"] == "link5"
    assert m["contact_episodes"] == 1
    assert m["peak_contact_force_N"] < 5.0 and m["contact_impulse_Ns"] < 1.0
    r = subprocess.run([SPACEBOT, "sim", "--scenario", scenario, "--duration", "5", "--metrics",
                        str(tmp_path / "sim.json"), "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    m_sim = json.loads((tmp_path / "sim.json").read_text())
    skip = {"wall_time_s", "real_time_factor"}
    assert {k: v for k, v in m.items() if k not in skip} == {k: v for k, v in m_sim.items() if k not in skip}


def test_realtime_launch_paces_and_counts_deadlines(tmp_path):
    """``launch --realtime`` (2 s): the plant follows the wall clock, never ahead of it
    (the run takes at least the simulated time), advances every tick, and every tick is
    either on time or a counted deadline miss; the deadline figures of every node of the
    chain are in launch.json, the on-time fraction follows from the plant's misses, and
    the chain accounts for every tick up to the last."""
    r = subprocess.run([SPACEBOT, "launch", "--scenario", SCENARIO, "--duration", "2.0", "--realtime",
                        "--run-dir", str(tmp_path / "run"), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    s = json.loads((tmp_path / "run" / "launch.json").read_text())
    assert s["realtime"] and s["sim_time_s"] == pytest.approx(2.0, abs=0.005)
    assert s["run_wall_time_s"] >= 2.0
    ticks = 400
    d = s["deadlines"]
    assert {"plant", "sensors", "attitude_filter", "velocity_filter", "observer", "isolator",
            "mode_switcher", "controller", "allocator"} <= set(d)
    misses = d["plant"]["deadline_misses"]
    assert 0 <= misses <= ticks
    # the chain never stalls (it did while the observer waited for the previous tick's
    # command): every node serves the final tick, and every tick 0..400 was either done
    # or skipped and counted
    for name in set(d) - {"plant"}:
        assert d[name]["tick"] == ticks, (name, d[name])
        assert d[name]["ticks_done"] + d[name]["dropped_ticks"] == ticks + 1, (name, d[name])
    assert s["drain_s"] is not None and s["drain_s"] < 10.0
    # how late the commands come back: truth published -> its command at the plant
    lat = d["plant"]
    assert 0.0 < lat["command_latency_ms_p50"] <= lat["command_latency_ms_p90"]
    # a missed deadline holds the last on-time command for at most 50 ms (10 ticks past
    # its own), then the actuators go safe: every other missed tick is a safe one
    on_time = ticks - misses
    assert misses - 11 * (on_time + 1) <= lat["safe_ticks"] <= misses
    assert s["on_time_fraction"] == pytest.approx(1.0 - misses / ticks, abs=1.0 / ticks)
    assert "% of plant ticks had their command in time" in r.stderr
    # when they fell: per simulated second (the last holds the final tick), all counted
    per_s = s["deadline_misses_per_second"]
    assert len(per_s) == 3 and sum(per_s) == misses, (per_s, misses)
    # --sched auto (the default): nice under --realtime, as the OS reports it
    assert s["sched"] == "nice" and set(s["scheduling"]) == set(d)
    assert s["scheduling"] == _realtime_nice_scheme(s["scheduling"])


def test_realtime_overload_holds_then_goes_safe_without_a_false_alarm(tmp_path):
    """``launch --realtime --pace 8`` (8 simulated seconds per wall second: 0.625 ms of
    wall time a tick, under a fifth of what the chain's CPU takes per tick on the fastest
    phase of this machine measured, README Benchmarks; the plant's own steps cannot keep
    that pace either, so it steps every tick the wall clock has reached as fast as it
    can, ~0.7x real time here): most ticks miss their deadline, whatever the machine's
    phase, so the miss path runs in every ``make test``, not only when the machine
    happens to be slow. Each tick the plant steps is one of three, told apart in
    the bag's /actuators/applied: the allocator's command as it came (on time), the last
    applied command's joint torques and VSCMG rates held with no thruster pulse (a held
    command must not fire its PWM period twice: test_dds_plant fires and withholds
    pulses on purpose), or the zero command once ``plant.realtime_command_timeout`` has
    passed since the last command applied as it came (``safe_ticks``); their counts are
    the launch's own. The recorder still loses nothing, and the observer, which integrates
    the thrust the actuators applied (not the allocator's command), raises no alarm on
    the contact-free hold."""
    scenario = str(REPO / "config/scenarios/contact_free_hold.yaml")
    r = subprocess.run([SPACEBOT, "launch", "--scenario", scenario, "--duration", "1.0", "--realtime", "--pace", "8",
                        "--record", str(tmp_path / "bag"), "--run-dir", str(tmp_path / "run"), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    s = json.loads((tmp_path / "run" / "launch.json").read_text())
    ticks = 200
    plant = s["deadlines"]["plant"]
    misses, safe = plant["deadline_misses"], plant["safe_ticks"]
    assert misses >= ticks // 2, plant          # (the overload this test is about)
    assert s["messages"]["lost"] == {} and s["messages"]["missing_stats"] == [], s["messages"]
    commands = {}
    applied = []
    for topic, _, m in read_messages(tmp_path / "bag", ["/actuators/command", "/actuators/applied"]):
        stamp = time_ns(m.header.stamp)
        if topic == "/actuators/applied":
            applied.append((stamp, m))
        else:
            commands[stamp] = m
    assert len(applied) == ticks                # (D = 0: one per tick stepped, t_0 .. t_199)
    timeout_ns = round(1e9 * Config(REPO / "config").section("plant").float("realtime_command_timeout"))
    kinds = {"on_time": 0, "held": 0, "safe": 0}
    last, last_ns = None, 0         # the last command applied as it came (the zero one before any)
    for stamp, m in applied:
        values = [np.asarray(getattr(m, f), float) for f in ("joint_torque", "gimbal_rate", "wheel_accel")]
        c = commands.get(stamp)
        if c is not None and _flatten(c, []) == _flatten(m, []):
            kinds["on_time"] += 1
            last, last_ns = values, stamp
            continue
        assert not np.any(m.thruster_on_time), stamp          # no pulse fired twice
        if stamp - last_ns > timeout_ns:                      # (D = 0: a command's stamp is its tick)
            assert not any(v.any() for v in values), stamp
            kinds["safe"] += 1
        else:
            held = last if last is not None else [np.zeros_like(v) for v in values]
            assert all(np.array_equal(a, b) for a, b in zip(values, held)), stamp
            kinds["held"] += 1
    assert kinds == {"on_time": ticks - misses, "held": misses - safe, "safe": safe}, (kinds, plant)
    assert s["on_time_fraction"] == pytest.approx(1.0 - misses / ticks, abs=1.0 / ticks)
    r = subprocess.run([SPACEBOT, "analyze", str(tmp_path / "bag"), "--metrics", str(tmp_path / "m.json")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["false_alarms"] == 0 and not m["detected"], m


def _realtime_nice_scheme(names) -> dict:
    """launch.json ``scheduling`` of a --realtime launch under ``nice`` without a recorder:
    the plant at the launcher's niceness, every other node REALTIME_NICE nicer."""
    from spacebot.runner.launch import REALTIME_NICE
    base = os.getpriority(os.PRIO_PROCESS, 0)
    return {n: f"nice {min(19, base + (0 if n == 'plant' else REALTIME_NICE))}" for n in names}


@pytest.mark.skipif(not Path("/usr/bin/setpriv").exists(), reason="needs util-linux setpriv")
def test_sched_fifo_without_the_privilege_falls_back_to_nice(tmp_path):
    """``--sched fifo`` where the OS refuses SCHED_FIFO (started without CAP_SYS_NICE, and
    root's rtprio limit is 0): one warning line, and the nodes run under ``nice`` (plant
    at the launcher's niceness, the others REALTIME_NICE nicer), as launch.json reports;
    no process of the run is in the RT class."""
    unprivileged = ["/usr/bin/setpriv", "--bounding-set", "-sys_nice", "--inh-caps", "-sys_nice"]
    probe = subprocess.run(unprivileged + [sys.executable, "-c", "import os; os.sched_setscheduler("
                                           "0, os.SCHED_FIFO, os.sched_param(1))"], capture_output=True)
    if probe.returncode == 0:
        pytest.skip("SCHED_FIFO is permitted without CAP_SYS_NICE here (an rtprio limit): nothing to fall back from")
    r = subprocess.run(unprivileged + [SPACEBOT, "launch", "--scenario", SCENARIO, "--duration", "0.5", "--realtime",
                                       "--sched", "fifo", "--run-dir", str(tmp_path / "run"), "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    assert sum("SCHED_FIFO is not permitted" in ln for ln in r.stderr.splitlines()) == 1
    s = json.loads((tmp_path / "run" / "launch.json").read_text())
    assert s["sched"] == "nice"
    assert s["scheduling"] == _realtime_nice_scheme(s["scheduling"])


def test_paced_realtime_meets_deadlines_and_equals_lockstep(bags, tmp_path):
    """``launch --realtime --pace 0.05`` (1 s simulated in 20 s of wall clock, a 100 ms
    deadline per tick, which this machine can keep): at least 90 % of the plant's ticks
    get their command in time, and until the first tick that did not, the run *is* the
    lock-step run: every message on every /plant topic equals the ``sim`` bag's. The plant
    steps to a tick when its command comes in, ahead of the tick's wall time."""
    r = subprocess.run([SPACEBOT, "launch", "--scenario", SCENARIO, "--duration", "1.0", "--realtime",
                        "--pace", "0.05", "--record", str(tmp_path / "bag"), "--run-dir", str(tmp_path / "run"),
                        "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    s = json.loads((tmp_path / "run" / "launch.json").read_text())
    assert s["pace"] == 0.05 and s["run_wall_time_s"] >= 1.0 / 0.05
    assert s["on_time_fraction"] >= 0.9, s["deadlines"]
    plant = s["deadlines"]["plant"]
    assert plant["safe_ticks"] <= plant["deadline_misses"]
    # the plant steps when a tick's command comes in, not at the next tick's wall time, so
    # that truth goes out at its wall time (the step is no longer part of the chain's
    # budget): every tick on time but the first few (whose commands can come in the same
    # wake as the timer) was stepped ahead
    assert plant["stepped_ahead_ticks"] >= 200 - plant["deadline_misses"] - 3, plant
    assert plant["truth_lag_ms_p50"] >= 0.0
    first_miss = int(plant["first_miss_tick"])
    t_last = (first_miss if first_miss >= 0 else 200) * 5_000_000       # [ns]
    _, sim, _ = bags
    topics = [t for t in topic_counts(sim) if t.startswith("/plant/")]
    A = {(tp, t): _flatten(m, []) for tp, t, m in read_messages(tmp_path / "bag", topics) if t <= t_last}
    B = {(tp, t): _flatten(m, []) for tp, t, m in read_messages(sim, topics) if t <= t_last}
    assert A.keys() == B.keys() and len(A) >= len(topics)
    assert all(A[k] == B[k] for k in A), [k for k in A if A[k] != B[k]][:3]


def test_paced_realtime_with_delay_equals_lockstep_sim(tmp_path):
    """``--realtime --pace 0.1 --set time.actuation_delay_ticks=1`` (1 s simulated): the
    plant applies the command of the tick before (zero over the first), due two ticks
    after its truth; at least 90 % of the ticks get it in time, and until the first that
    did not, every message on every /plant topic equals ``sim``'s at the same delay.

    The comparison needs a prefix of 20 ticks or more to say much; a run whose first
    miss comes earlier (once in ~5 full suites in session 25: tick 5, where a node
    skipped the tick, its input not yet in when the next tick's were, with every latency
    under 20 ms of the 100 ms budget) is run once more, and says so."""
    common = ["--scenario", SCENARIO, "--duration", "1.0", "--set", "time.actuation_delay_ticks=1", "--quiet"]
    for attempt in (1, 2):
        run = tmp_path / f"attempt{attempt}"
        r = subprocess.run([SPACEBOT, "launch", *common, "--realtime", "--pace", "0.1", "--record", str(run / "bag"),
                            "--run-dir", str(run / "run")], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr[-3000:]
        s = json.loads((run / "run" / "launch.json").read_text())
        assert s["on_time_fraction"] >= 0.9, s["deadlines"]
        first_miss = int(s["deadlines"]["plant"]["first_miss_tick"])
        if first_miss < 0 or first_miss >= 20:
            break
        print(f"attempt {attempt}: first deadline miss at tick {first_miss}, too early to compare 20 ticks",
              s["deadlines"]["plant"])
    r = subprocess.run([SPACEBOT, "sim", *common, "--record", str(tmp_path / "sim")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    t_last = (first_miss if first_miss >= 0 else 200) * 5_000_000       # [ns]
    topics = [t for t in topic_counts(tmp_path / "sim") if t.startswith("/plant/")]
    A = {(tp, t): _flatten(m, []) for tp, t, m in read_messages(run / "bag", topics) if t <= t_last}
    B = {(tp, t): _flatten(m, []) for tp, t, m in read_messages(tmp_path / "sim", topics) if t <= t_last}
    assert A.keys() == B.keys() and len(A) >= 20 * len(topics)
    assert all(A[k] == B[k] for k in A), [k for k in A if A[k] != B[k]][:3]


def _children(pid: int) -> dict[int, str]:
    """Direct child processes of ``pid``: {pid: command line}."""
    out = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int(next(ln for ln in (d / "status").read_text().splitlines()
                            if ln.startswith("PPid:")).split()[1])
            if ppid == pid:
                out[int(d.name)] = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, StopIteration, ValueError):
            continue                                    # gone meanwhile
    return out


def _launch_and_act(tmp_path, act, t_sim=0.5, quiet=True, sigint_ignored=False, options=()):
    """Start a recorded 20 s VI.C.1 ``launch`` in its own session, wait until simulated
    time passes ``t_sim``, call ``act(proc, children)``, and return (proc, stderr,
    children): children are the launcher's node processes, {pid: command line}.
    ``sigint_ignored``: started with SIGINT ignored, as a shell script starts a
    background job (``spacebot launch ... &``). ``options``: more launch options
    (``--compose``: three node processes instead of ten)."""
    import signal
    import time

    import rclpy
    from rosgraph_msgs.msg import Clock

    # a domain of its own per run: these runs kill or interrupt nodes, and a participant
    # killed in the suite's domain left Fast DDS state behind there (shared-memory ports)
    # on which a later run's node twice died of SIGSEGV in destroy_node at stop (session 23)
    _launch_and_act.runs = getattr(_launch_and_act, "runs", 0) + 1
    base = int(os.environ.get("ROS_DOMAIN_ID", "10"))
    env = dict(os.environ, ROS_DOMAIN_ID=str(10 + (base - 10 + 7 * _launch_and_act.runs) % 90))
    proc = subprocess.Popen([SPACEBOT, "launch", "--scenario", SCENARIO, "--duration", "20", "--record",
                             str(tmp_path / "bag"), "--run-dir", str(tmp_path / "run"), *options]
                            + (["--quiet"] if quiet else []),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=env,
                            preexec_fn=(lambda: signal.signal(signal.SIGINT, signal.SIG_IGN)) if sigint_ignored else None)
    saved = os.environ["ROS_DOMAIN_ID"]
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]          # (the watcher's participant)
    try:
        rclpy.init()
    finally:
        os.environ["ROS_DOMAIN_ID"] = saved
    node = rclpy.create_node("launch_watcher")
    seen = {"t": 0.0}
    node.create_subscription(Clock, "/clock", lambda m: seen.__setitem__(
        "t", m.clock.sec + 1e-9 * m.clock.nanosec), 10)
    try:
        t0 = time.time()
        while seen["t"] < t_sim and time.time() - t0 < 120 and proc.poll() is None:
            rclpy.spin_once(node, timeout_sec=0.1)
        assert seen["t"] >= t_sim, "the run never started"
        kids = _children(proc.pid)
        assert len(kids) == (3 if "--compose" in options else 10), kids
        act(proc, kids)
        _, err = proc.communicate(timeout=120)
    finally:
        node.destroy_node()
        rclpy.shutdown()
        if proc.poll() is None:
            os.killpg(proc.pid, 9)
    return proc, err, kids


def _finished_bag(tmp_path):
    """The bag of a run stopped early: finished (metadata written) and holding the run up
    to the stop, every tick's truth with it."""
    bag = tmp_path / "bag"
    assert (bag / "metadata.yaml").exists()
    counts = topic_counts(bag)
    assert 100 <= counts["/clock"] < 20 * 200
    assert counts["/plant/joint_states"] == counts["/clock"]
    assert counts["/observer/residual"] >= 100


def _stamps(bag, topic) -> np.ndarray:
    """The header stamps [s] of ``topic``'s messages in ``bag``, in log order."""
    return np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
                     for _, _, m in read_messages(bag, [topic])])


def _lost_only_at_the_kill(bag, counts, window_s=0.1):
    """What a SIGKILL may cost the other nodes' recording: a best-effort sample on its
    way when the process died (likely dropped by Fast DDS's shared-memory transport; a
    reliable one is sent again: README, Known issues). Seen once (session 31:
    ``/sensors/imu`` 1; not in 26 reruns). Asserted: reliable and latched topics lose
    nothing; a best-effort topic loses at most 2, all published within ``window_s`` of
    simulated time of the kill (the dead observer's last residual), not anywhere else
    in the run; the missing stamps are found from the publisher's count and the
    topic's period."""
    from spacebot.topics import TOPICS
    lost = counts["lost"]
    best_effort = {t.name for t in TOPICS if t.qos == "sensor"}
    assert set(lost) <= best_effort and all(0 < n <= 2 for n in lost.values()), counts
    if not lost:
        return
    t_kill = _stamps(bag, "/observer/residual")[-1]
    for topic, n in lost.items():
        got = _stamps(bag, topic)
        period = float(np.median(np.diff(got)))
        expected = got[0] + period * np.arange(counts["published"][topic])
        missing = [t for t in expected if np.min(np.abs(got - t)) > 0.25 * period]
        assert len(missing) == n and all(abs(t - t_kill) <= window_s for t in missing), \
            (topic, n, missing, t_kill)


@pytest.mark.parametrize("composed", [False, True], ids=["one-per-node", "composed"])
def test_dead_node_stops_the_run_and_keeps_the_bag(tmp_path, composed):
    """A node killed mid-run (SIGKILL of the observer once simulated time passes 0.5 s):
    ``launch`` names it on a one-line error, stops every other node cleanly (exit 0, none
    left running), exits non-zero, and leaves a finished bag holding the run up to the
    death (the recorder was stopped, not killed: its metadata is written). Composed
    (``--compose``), the observer's process takes isolator and mode switcher with it:
    the error names the process, and all three nodes count as dead."""
    import signal
    dead = list(L.DEFAULT_COMPOSE[1]) if composed else ["observer"]
    label = "+".join(dead)

    def kill_observer(proc, kids):
        victim = [p for p, cmd in kids.items() if f" node {' '.join(dead)} " in cmd]
        assert len(victim) == 1, kids
        os.kill(victim[0], signal.SIGKILL)
    zombies_before = zombie_shm()
    proc, err, kids = _launch_and_act(tmp_path, kill_observer, options=["--compose"] if composed else [])
    assert proc.returncode == 1
    lines = [ln for ln in err.splitlines() if "error" in ln]
    who = f"process '{label}'" if composed else "node 'observer'"
    assert len(lines) == 1 and f"{who} died (code -9)" in lines[0], err[-2000:]
    assert not [p for p in kids if Path(f"/proc/{p}").exists()], "nodes left running"
    s = json.loads((tmp_path / "run" / "launch.json").read_text())
    assert s["exit"] == 1 and {n: s["nodes"].pop(n) for n in dead} == {n: -9 for n in dead}
    assert set(s["nodes"].values()) == {0}, s["nodes"]          # the rest stopped cleanly
    _finished_bag(tmp_path)
    # every other node's messages are in the bag (the dead ones left no count to compare),
    # but for a best-effort sample on its way when the process was killed (below)
    own = s["messages"]
    assert own["missing_stats"] == [n for n in GRAPH if n in dead], own
    _lost_only_at_the_kill(tmp_path / "bag", own)
    # the killed process left shared memory in /dev/shm (its ports; its segment too when
    # no peer was reading it, and its peers may remove some of it first): the launcher
    # had Fast DDS's cleaner run, and no new zombie is left
    assert s["shm_cleaned"] is not None and "error" not in s["shm_cleaned"], s["shm_cleaned"]
    assert "removed the shared memory of killed processes" in err
    assert not zombie_shm() - zombies_before


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
def test_interrupt_stops_every_node_cleanly(tmp_path, how):
    """Ctrl-C on a terminal (SIGINT to the launcher's process group; each node runs in
    its own session, so the launcher stops them, plant first and recorder last) and a
    script's ``kill`` (SIGTERM to the launcher) both stop the run: exit 130, every node
    exits 0 and none is left running, the bag is finished. The Ctrl-C case starts the
    launcher with SIGINT ignored, as a script's background job is (Python then sets no
    handler of its own: such a launch once ran to its end and exited 0)."""
    import signal

    def interrupt(proc, kids):
        if how == "ctrl-c":
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGTERM)
    # (the SIGTERM run also streams the node logs: each line with its node's name)
    proc, err, kids = _launch_and_act(tmp_path, interrupt, quiet=how == "ctrl-c", sigint_ignored=how == "ctrl-c")
    assert proc.returncode == 130, err[-2000:]
    assert "interrupted, stopping the nodes" in err and "error" not in err, err[-2000:]
    if how == "sigterm":
        streamed = [ln for ln in err.splitlines() if ln.startswith("[recorder] ")]
        logged = (tmp_path / "run" / "recorder.log").read_text().splitlines()
        assert streamed and [ln.removeprefix("[recorder] ") for ln in streamed] == logged, (streamed, logged)
        assert any("recording" in ln for ln in logged) and any("bag closed" in ln for ln in logged)
    assert not [p for p in kids if Path(f"/proc/{p}").exists()], "nodes left running"
    s = json.loads((tmp_path / "run" / "launch.json").read_text())
    assert s["exit"] == 130 and set(s["nodes"].values()) == {0}, s["nodes"]
    _finished_bag(tmp_path)
    # stopped in order (plant first, recorder last): nothing any node sent is missing
    assert s["messages"]["lost"] == {} and s["messages"]["missing_stats"] == [], s["messages"]
