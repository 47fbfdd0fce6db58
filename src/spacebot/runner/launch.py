"""``spacebot launch``: every node of the suite as its own OS process on one ROS 2 graph
(or, with ``--compose``, groups of nodes in one process each: DEFAULT_COMPOSE).

Starts the nodes (parameters from config/*.yaml via --params-file, plus the scenario,
seed and duration), streams each node's log prefixed with its name and writes it to
``<run dir>/<node>.log``, waits until every node is up and every topic of the chain is
matched, then starts simulated time (the plant's ``~/start``). The plant leaves when the
duration is simulated; the launcher then stops the others with SIGINT (the recorder
last, so the bag is closed properly). If a node dies, the launcher says which, stops
the rest, keeps the bag valid and exits non-zero. Ctrl-C stops everything cleanly.
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from datetime import datetime
from pathlib import Path

from ..config import Config
from ..nodes.dds_profiles import PROFILE_ENV, profile_xml
from ..nodes.registry import GRAPH, check_group
from ..scenario import load_scenario
from ..timing import TimeParams
from ..topics import CONSUMERS
from .host import steal_s, steal_share
from .sim import git_commit, parameters_metadata

_RUN_DIR = [Path(".")]
PARAM_FILES = ("robot.yaml", "actuators.yaml", "sim.yaml", "sensors.yaml", "control.yaml", "observer.yaml")


class LaunchError(RuntimeError):
    pass


# ``--compose``: nodes that share a process (one thread, one DDS participant; the rest
# run alone). The default puts the plant and the control chain in one process, the
# fault-detection branch in another, beside the recorder: three processes instead of ten.
# Between the nodes of a process messages are handed over as objects on its LocalBus
# (nodes/common.py), not through DDS: no serialisation, no shared-memory push, no thread
# woken (a DDS hop cost 74-85 us of CPU inside a process, 251-306 us across processes,
# scripts/hop_cost.py). The lock-step loop (plant -> sensors -> filters -> controller ->
# allocator -> plant) is serial anyway, so one thread loses it nothing; the branch (with
# time.escape_delay_ticks = 1 off that loop) runs beside it on the other core.
# Session 22 (12 s collision handling): interleaved runs before the LocalBus, lock-step
# 1.03 / 0.99x with the plant in the chain's process against 0.72 / 0.81x with it alone
# (four processes) and 0.62-0.83x for ten; `bench launch --repeat 3` with it: 1.71x,
# --realtime 100.0 % of the ticks on time at D = 0 and D = 1.
DEFAULT_COMPOSE = (("plant", "sensors", "attitude_filter", "velocity_filter", "controller", "allocator"),
                   ("observer", "isolator", "mode_switcher"))


def parse_compose(spec: str | None) -> tuple[tuple[str, ...], ...]:
    """``--compose`` groups: None (no composing), "default" (DEFAULT_COMPOSE), or groups
    separated by commas, the nodes of a group by "+" ("observer+isolator,controller+allocator").
    Raises ValueError naming what is wrong."""
    if spec is None:
        return ()
    if spec == "default":
        return DEFAULT_COMPOSE
    groups = tuple(tuple(g.split("+")) for g in spec.split(","))
    seen: list[str] = []
    for g in groups:
        why = check_group(list(g))
        if why:
            raise ValueError(f"--compose {spec!r}: {why}")
        seen += g
    twice = sorted({n for n in seen if seen.count(n) > 1})
    if twice:
        raise ValueError(f"--compose {spec!r}: {', '.join(twice)} in more than one group")
    return groups


def processes(names: list[str], compose) -> dict[str, list[str]]:
    """The launch's processes, in spawn order: label -> its nodes. A node in none of
    ``compose``'s groups runs alone (label: its name); a group's label is its nodes
    joined by "+", spawned where its first node of GRAPH order is (consumers first)."""
    group_of = {n: g for g in compose for n in g}
    out: dict[str, list[str]] = {}
    for n in names:
        g = [m for m in group_of.get(n, (n,)) if m in names]
        out.setdefault("+".join(g), g)
    return out


def _die_with_parent():
    """preexec: the node gets SIGTERM if the launcher dies (Linux prctl PR_SET_PDEATHSIG)."""
    try:
        import ctypes
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)
    except Exception:
        pass


# CPU scheduling of the nodes (``--sched``).
#
# "nice" (--realtime's default, "auto"; --realtime only: lock-step waits for every
# node, so it has nothing to protect): the physics does not wait for anyone, so the
# plant (and the recorder, which must not lose data) keep the default priority and every other node runs
# REALTIME_NICE nicer (raising one's niceness needs no privilege). The nodes' late ticks
# are then theirs, not a plant starved by them.
#
# "fifo" (opt in, on a machine dedicated to the run): every node runs under Linux
# SCHED_FIFO, the plant above the rest, which share one priority with the launcher: a
# node then runs until its tick is done, the others in the order their inputs came in,
# and nothing in the normal class preempts them. A node's DDS threads inherit its
# priority; the kernel's RT throttling (sched_rt_runtime_us) keeps 5 % of the CPU for
# the normal class. Needs CAP_SYS_NICE (root, or an rtprio limit in limits.conf);
# without it the launch says so and falls back to "nice". Not the default because a
# DDS participant left in the normal class (a user's script, a test's watcher node)
# can be starved by priority inversion: in session 20 two nodes at FIFO whose launcher
# had stalled in the normal class kept both cores busy (state R) for minutes, the
# machine crawling, until killed; with the launcher at the nodes' priority it did not
# recur, but other programs on the graph are outside the launcher's reach. In session 36
# it recurred with the launcher at the nodes' priority: the spinning threads were Fast
# DDS's sender threads (nodes/dds_profiles.py), which since then run in the normal class.
# Measured in session 20 (12 s collision handling, interleaved runs; the launcher then
# in the normal class):
# - lock-step: 1.17 / 1.31 / 0.97x real time against 0.69 / 0.75 / 0.88x with "none"
#   (a node woken by its input runs at once, on the free core, instead of after its
#   waker's time slice);
# - --realtime: 34 / 81 / 83 % of the ticks on time against 0.3 / 2.0 / 27 % with
#   "nice"; at time.actuation_delay_ticks 1, 96 / 98 / 86 % against 89 / 70 / 91 %.
#   Ranking the control chain above fault detection reached 99.3-99.9 % at D = 1, but
#   observer, isolator and mode switcher then dropped hundreds of ticks whenever the two
#   cores were full (the isolator's burst at the contact above all), and the collision
#   was handled worse (peak 6.6-15.5 N, one run isolated the wrong link, against
#   4.2-4.9 N); ranking fault detection first starved the chain. In the normal class the
#   recorder lost 200-760 messages a run, at the shared priority none.
#
# "batch" (no privilege needed): every node but the plant runs under Linux SCHED_BATCH,
# the normal time-sharing class without wake-up preemption: a node woken by a message
# waits until the running one blocks or its time slice ends, instead of preempting it
# in the middle of its publishing (a publish wakes a DDS thread in each subscriber's
# process; in a lock-step launch 20 % of the sensors node's wall time was spent in
# Fast DDS's semaphore post, preempted by the readers it woke). The plant keeps the
# normal policy (its wall-clock timer under --realtime preempts as before); under
# --realtime the nice scheme applies on top. Session 21 (12 s collision handling,
# interleaved runs): involuntary context switches of the nodes 59 % fewer (9.0k against
# 3.7k in 5 s of lock-step); lock-step real-time factor +6 % on the mean of 17 pairs,
# batch ahead in 13 (-13 % to +37 %: the machine's drift is larger than the effect; in
# a fast phase, reference_us 26-30, 0.74 / 0.57 / 0.68x against 0.54 / 0.65 / 0.61x; in
# a slow one 0.41 / 0.44 / 0.46x against 0.37 / 0.41 / 0.42x); --realtime at D = 1 no
# better than "nice" (6 / 60 / 6 % against 29 / 7 / 37 %). A longer time slice for the
# batch nodes (20 ms instead of 1.4, sched_setattr) did not add to it (0.42 / 0.39 /
# 0.49x). Small then, and opt in; lock-step's default since session 33 ("auto").
#
# "none": as started.
#
# "auto" (the default): "batch" in lock-step, "nice" under --realtime. Session 33, 12 s
# collision handling, 12 interleaved lock-step pairs: batch ahead in 11 (1.158x against
# 0.997x on the mean, medians 1.18x / 1.02x; session 32's bench 1.39x against 0.94x;
# session 33's bench 1.30x against 0.93x), more than session 21's +6 %: likely because
# the nodes' per-tick costs have fallen since, so the preemptions batch avoids are a
# larger share of a tick (not measured). Under --realtime batch was no better (two pairs: 84 / 46
# % of the ticks on time against 40 / 81 %), so "nice" stays. Running the plant under
# SCHED_BATCH too (lock-step) was ahead in 4 of 8 pairs: no evidence, left as is.
FIFO_PRIORITY = {"plant": 60, "sensors": 55, "attitude_filter": 55, "velocity_filter": 55,
                 "controller": 55, "allocator": 55, "observer": 55, "isolator": 55,
                 "mode_switcher": 55, "recorder": 55}
LAUNCHER_FIFO_PRIORITY = 55     # (--sched fifo: the launcher's own, for the run)
REALTIME_NICE = 10
SCHED_CHOICES = ("auto", "fifo", "batch", "nice", "none")
BATCH_NORMAL = ("plant",)       # (--sched batch: the nodes left in the normal policy)


def resolve_sched(sched: str, realtime: bool) -> str:
    """The scheduling ``--sched`` names: "auto" is "batch" in lock-step, "nice" under
    ``--realtime``; the others are themselves."""
    if sched not in SCHED_CHOICES:
        raise ValueError(f"--sched must be one of {', '.join(SCHED_CHOICES)}, got {sched!r}")
    if sched == "auto":
        return "nice" if realtime else "batch"
    return sched


def _scheduling(name: str, realtime: bool, sched: str) -> tuple[int, int, int]:
    """(nice increment, os.SCHED_* policy or -1 to keep the launcher's, priority) of a
    node's process."""
    sched = resolve_sched(sched, realtime)
    if sched == "fifo":
        return 0, os.SCHED_FIFO, FIFO_PRIORITY[name]
    protected = name in ("plant", "recorder")     # (the nice scheme, --realtime only)
    nice = REALTIME_NICE if realtime and sched in ("nice", "batch") and not protected else 0
    if sched == "batch":
        return nice, (os.SCHED_OTHER if name in BATCH_NORMAL else os.SCHED_BATCH), 0
    return nice, -1, 0


def _ros_value(v) -> str:
    """A parameter value as ``-p name:=VALUE`` spells it (YAML: true, 1.5, text)."""
    return str(v).lower() if isinstance(v, bool) else str(v)


def _preexec(nice: int, policy: int = -1, priority: int = 0):
    def f():
        _die_with_parent()
        if policy >= 0:
            os.sched_setscheduler(0, policy, os.sched_param(priority))
        if nice:
            os.nice(nice)
    return f


def policy_of(pid: int) -> str | None:
    """A running process's CPU policy as launch.json reports it ("SCHED_FIFO 60", "nice 10")."""
    try:
        pol = os.sched_getscheduler(pid)
        if pol == os.SCHED_FIFO:
            return f"SCHED_FIFO {os.sched_getparam(pid).sched_priority}"
        batch = "SCHED_BATCH, " if pol == os.SCHED_BATCH else ""
        return f"{batch}nice {os.getpriority(os.PRIO_PROCESS, pid)}"
    except OSError:
        return None


# SIGINT and SIGTERM raise KeyboardInterrupt in the launcher, except inside
# _uninterrupted(): an exception raised in the Python code that a C call runs (rclpy's
# take_message builds the message objects) comes out of that call as pybind11's
# "RuntimeError: Unable to convert call argument", and the launch then failed with a
# traceback instead of stopping the nodes (once in session 20's make test). There the signal
# waits until the call has returned.
_DEFERRED = {"depth": 0, "pending": False}


def _interrupt(signum, frame):
    if _DEFERRED["depth"]:
        _DEFERRED["pending"] = True
        return
    raise KeyboardInterrupt


@contextlib.contextmanager
def _uninterrupted():
    _DEFERRED["depth"] += 1
    try:
        yield
    finally:
        _DEFERRED["depth"] -= 1
        if not _DEFERRED["depth"] and _DEFERRED["pending"]:
            _DEFERRED["pending"] = False
            raise KeyboardInterrupt


def dds_profile(run_dir: Path, name: str, participant_id: int, fifo: bool = False) -> dict:
    """Environment giving one process a fixed Fast DDS participant id. Processes started
    together otherwise race for the same id (and unicast port) and may then never
    discover each other under ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. ``fifo`` (under
    --sched fifo): the participant's sender thread in the normal class
    (nodes/dds_profiles.py)."""
    d = run_dir / "dds"
    d.mkdir(exist_ok=True)
    f = d / f"{name}.xml"
    f.write_text(profile_xml(name, participant_id, sender_thread_normal=fifo))
    return {k: str(f.resolve()) for k in PROFILE_ENV}


def _stream(proc, name, log_path, echo):
    with open(log_path, "w") as log:
        for line in iter(proc.stdout.readline, ""):
            log.write(line)
            log.flush()
            if echo:
                sys.stderr.write(f"[{name}] {line}")


def launch(scenario: str, seed=None, record=None, metrics=None, duration=None, realtime=False,
           config_dir=None, run_dir=None, quiet=False, progress=True, pace: float = 1.0,
           overrides=(), sched: str = "auto", compose=()) -> int:
    """``pace`` (with ``realtime``): simulated seconds per wall second; every node's
    deadline is one tick period of wall time at that pace. ``sched``: the nodes' CPU
    scheduling, "auto" ("batch" in lock-step, "nice" with ``realtime``: resolve_sched),
    "fifo", "batch", "nice" (``realtime`` only) or "none" (FIFO_PRIORITY,
    BATCH_NORMAL); launch.json's ``sched`` is the one used. Under "fifo" the launcher
    itself runs at LAUNCHER_FIFO_PRIORITY until it returns (its nodes and threads inherit
    it); where the OS refuses that, the launch says so and runs under "auto"'s choice
    ("batch" in lock-step, "nice" with ``realtime``). ``compose``: groups of nodes that
    share a process (parse_compose, DEFAULT_COMPOSE); empty: every node its own
    process."""
    sched = resolve_sched(sched, realtime)
    own_policy = None        # (--sched fifo: the launcher's, restored at the end)
    if sched == "fifo":
        try:
            own_policy = (os.sched_getscheduler(0), os.sched_getparam(0))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(LAUNCHER_FIFO_PRIORITY))
        except (AttributeError, PermissionError):      # (no SCHED_FIFO here / no CAP_SYS_NICE)
            own_policy = None
            sched = resolve_sched("auto", realtime)
            print("spacebot launch: warning: SCHED_FIFO is not permitted here (needs CAP_SYS_NICE or an "
                  f"rtprio limit); the nodes run under --sched {sched} instead", file=sys.stderr)
    try:
        return _launch(scenario, seed, record, metrics, duration, realtime, config_dir, run_dir, quiet,
                       progress, pace, overrides, sched, tuple(compose))
    finally:
        if own_policy is not None:
            os.sched_setscheduler(0, *own_policy)


def _launch(scenario, seed, record, metrics, duration, realtime, config_dir, run_dir, quiet, progress,
            pace, overrides, sched, compose=()) -> int:
    if not (math.isfinite(pace) and pace > 0.0):
        raise ValueError(f"--pace must be a positive number, got {pace}")
    if pace != 1.0 and not realtime:
        raise ValueError("--pace only applies with --realtime (lock-step runs as fast as it can)")
    cfg = Config(config_dir).with_overrides(overrides)     # (--set: checked before anything starts)
    sc = load_scenario(scenario)
    time_p = TimeParams.from_config(cfg)
    dur = sc.run_duration(duration)
    seed = sc.seed if seed is None else int(seed)
    run_dir = Path(run_dir) if run_dir else Path("runs") / f"launch-{datetime.now():%Y%m%d-%H%M%S}"
    run_dir.mkdir(parents=True, exist_ok=True)
    shutil.rmtree(run_dir / "stats", ignore_errors=True)     # (a reused --run-dir: not last run's counts)
    _RUN_DIR[0] = run_dir
    if cfg.overrides:
        # the nodes read params files: the config with the --set values, in the run directory
        shutil.rmtree(run_dir / "config", ignore_errors=True)
        cfg = cfg.materialize(run_dir / "config")
    if metrics and not record:
        record = str(run_dir / "bag")
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    exe = str(Path(sys.executable).parent / "spacebot")
    common = param_args(cfg) + ["-p", f"scenario:={Path(scenario).resolve()}",
                                "-p", f"seed:={seed}", "-p", f"duration:={dur}"]
    names = [n for n in GRAPH if n != "recorder" or record]
    _DEFERRED["pending"] = False
    signal.signal(signal.SIGTERM, _interrupt)
    # Ctrl-C stops the run even when started as a background job of a script, where the
    # shell leaves SIGINT ignored and Python then installs no handler (the nodes set
    # theirs explicitly too): such a launch ran its 20 s to the end and exited 0
    signal.signal(signal.SIGINT, _interrupt)
    procs: dict[str, subprocess.Popen] = {}
    stats: dict = {"t_spawn": time.perf_counter(), "ready_after_s": {}, "restarted": []}
    threads = []
    echo = not quiet
    spawn_args: dict[str, list] = {}
    groups = processes(names, compose)          # label -> its nodes (one each unless --compose)
    stats["processes"] = groups
    for label, members in groups.items():
        node_params = {}
        for name in members:
            extra = {"realtime": bool(realtime), "pace": float(pace),
                     # ready only once its outputs have matched their consumers (and the recorder)
                     "launched": True, "recording": bool(record),
                     "stats_file": str((run_dir / "stats" / f"{name}.json").resolve())}
            if name == "plant":
                extra["start_delay"] = -1.0
            if name == "recorder":
                meta = {"spacebot.commit": git_commit(), "spacebot.scenario": str(scenario),
                        "spacebot.seed": str(seed), "spacebot.runner": "launch",
                        "spacebot.duration_s": str(dur), "spacebot.realtime": str(bool(realtime)),
                        "spacebot.pace": str(float(pace)), **parameters_metadata(cfg, scenario)}
                meta_file = run_dir / "bag_metadata.json"
                meta_file.write_text(json.dumps(meta))
                extra.update(bag=str(Path(record).resolve()), metadata_file=str(meta_file.resolve()))
            node_params[name] = extra
        if len(members) == 1:
            node_args = [a for k, v in node_params[members[0]].items() for a in ("-p", f"{k}:={_ros_value(v)}")]
        else:
            # -p applies to every node of a process: per-node values go in a params file
            # keyed by node name
            import yaml
            f = run_dir / "params" / f"{label}.yaml"
            f.parent.mkdir(exist_ok=True)
            f.write_text(yaml.safe_dump({n: {"ros__parameters": v} for n, v in node_params.items()}))
            node_args = ["--params-file", str(f.resolve())]
        if procs:
            # staggered: DDS participants started in the same instant can race for the
            # same participant id / ports and then never discover each other
            time.sleep(0.3)
        node_env = dict(env, **dds_profile(run_dir, label, 1 + len(procs), fifo=sched == "fifo"))
        # (a group's scheduling: the plant's if it is in it, else its first node's: the
        # other composable nodes all share one)
        spawn_args[label] = ([exe, "node", *members, "--ros-args", *common, *node_args], node_env,
                             _scheduling("plant" if "plant" in members else members[0], realtime, sched))
        procs[label] = _spawn(label, spawn_args[label], run_dir, echo, threads)
        for name in members:
            stats.setdefault("scheduling", {})[name] = policy_of(procs[label].pid)

    def respawn(name):
        p = procs[name]
        if p.poll() is None:
            p.kill()
            p.wait(timeout=10)
        if name == "recorder" and record and Path(record).exists():
            # the killed recorder's bag holds no data yet (time has not started): a fresh one
            shutil.rmtree(record)
        procs[name] = _spawn(name, spawn_args[name], run_dir, echo, threads, restart=True)

    def stop_all(order):
        """SIGINT to each in ``order``, one after the other (15 s each, then SIGKILL).
        Each lingers 0.1 s after its loop so that its last messages reach the recorder.
        Stopping them all at once was tried: in 2 of ~10 launches of a CI run one node
        then took over 15 s to go (nine DDS participants leaving together) and was killed."""
        for name in order:
            p = procs.get(name)
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(timeout=10)

    # (the plant's process: "plant", or the composed one it shares)
    plant_proc = stats["plant_process"] = next(label for label, m in groups.items() if "plant" in m)
    others = [n for n in procs if n not in (plant_proc, "recorder")]
    rc = 0
    wall0 = time.perf_counter()
    try:
        _wait_and_start(procs, names, bool(record), time_p, dur, progress and sys.stderr.isatty() and not quiet,
                        stats, respawn, realtime, fifo=sched == "fifo")
        died = [n for n, p in procs.items() if p.poll() not in (None, 0) or (p.poll() == 0 and n != plant_proc)]
        if died:
            raise LaunchError(f"died during the run: {', '.join(map(_who, died))} (logs in {run_dir})")
    except LaunchError as exc:
        print(f"spacebot launch: error: {exc}", file=sys.stderr)
        rc = 1
    except KeyboardInterrupt:
        print("spacebot launch: interrupted, stopping the nodes", file=sys.stderr)
        rc = 130
    finally:
        stop_all([plant_proc] + others)
        stop_all(["recorder"])
        for th in threads:
            th.join(timeout=5)
    # a node must also stop cleanly: one that crashed or had to be killed on the way out
    # fails the run (a recorder that did left its bag without metadata: recovered here)
    bad_exit = {n: p.returncode for n, p in procs.items() if p.returncode not in (0, None)}
    if bad_exit and rc == 0:
        print(f"spacebot launch: error: did not stop cleanly: "
              + ", ".join(f"{_who(n)} (exit {c})" for n, c in bad_exit.items()) + f" (logs in {run_dir})",
              file=sys.stderr)
        rc = 1
    if record and "recorder" in bad_exit and not (Path(record) / "metadata.yaml").exists():
        _recover_bag(Path(record))
    # a process killed or crashed (or restarted) left its DDS shared memory in /dev/shm
    # (its ports, and its segment if no peer was reading it): runner/shm.py
    shm = None
    if any(c < 0 for c in bad_exit.values()) or stats["restarted"]:
        from .shm import clean_zombies
        shm = clean_zombies()
        print("spacebot launch: " + (f"warning: {shm['error']}" if "error" in shm else
                                     f"removed the shared memory of killed processes ({shm['segments']} "
                                     f"DDS segments, {shm['ports']} ports)"), file=sys.stderr)
    wall = time.perf_counter() - wall0
    run_wall = stats.get("t_end", 0.0) - stats.get("t_start", 0.0)
    node_stats = _node_stats(run_dir / "stats")      # (every node's, written at its exit)
    summary = {"wall_time_s": wall, "exit": rc, "sim_time_s": stats.get("sim_s"),
               "run_wall_time_s": run_wall if run_wall > 0 else None,
               "real_time_factor": (stats["sim_s"] / run_wall) if run_wall > 0 and stats.get("sim_s") else None,
               "nodes": {n: p.returncode for label, p in procs.items() for n in groups[label]},
               # the OS processes (label -> its nodes): one per node unless --compose
               "compose": ["+".join(g) for g in compose], "processes": groups,
               # start-up: first spawn -> every node ready and matched [s]; when each
               # node's /spacebot/ready reached the launcher; nodes restarted (known issue)
               "startup_s": stats.get("startup_s"), "ready_after_s": stats["ready_after_s"],
               "restarted": stats["restarted"],
               # after a process was killed or crashed: the zombie Fast DDS shared memory
               # removed (runner.shm.clean_zombies: {segments, ports} or {error}), else None
               "shm_cleaned": shm,
               "realtime": bool(realtime), "pace": float(pace),
               # each node's CPU policy, read back from the OS when it was spawned
               "sched": sched, "scheduling": stats.get("scheduling", {}),
               # per node, from its last /diagnostics: ticks done more than one tick period
               # after their first input (late_ticks; a deadline miss when --realtime),
               # ticks skipped (dropped_ticks), worst latency; the plant's deadline_misses
               # are ticks whose command had not arrived when the wall clock moved on
               "deadlines": stats.get("deadlines", {}),
               "on_time_fraction": _on_time(stats, time_p) if realtime else None,
               # --realtime: the plant's deadline misses per simulated second (from its
               # stats file): whether they come at the start, at the contact, or all along
               "deadline_misses_per_second": next((st.get("deadline_misses_per_second") for st in node_stats
                                                   if st["node"] == "plant"), None) if realtime else None,
               # --realtime: wall time after the plant's end until every node of the chain
               # had served the final tick (at most 10 s) [s]
               "drain_s": stats.get("drain_s"),
               # CPU of each process (label: node name unless --compose) over the run
               # (user + system, every thread) / run wall time; the plant has exited at the
               # end, so its figure may be missing
               "cpu_fraction_of_one_core": {
                   n: (stats["cpu_end"][n] - stats["cpu_start"][n]) / run_wall
                   for n in stats.get("cpu_end", {})
                   if run_wall > 0 and stats["cpu_end"][n] is not None
                   and stats["cpu_start"].get(n) is not None},
               # the share of the machine's CPU time (wall time x CPUs) over the run that
               # the hypervisor took for other work (steal; runner/host.py), None where
               # the kernel does not count it: a slow or late run with a large share was
               # starved by the host, not by the nodes
               "steal_share": steal_share(stats.get("steal_start"), stats.get("steal_end"), run_wall),
               # where each node's CPU goes per tick it served [ms] (nodes.common.TickCpu:
               # core, tick, main_thread, process), from its stats file; and the run's wall
               # time per tick: in lock-step about the sum of the chain's main_thread
               "cpu_ms_per_tick": _cpu_per_tick(node_stats),
               # ... and each process's (label -> main_thread and process, from its nodes'
               # stats files): what composed nodes cost together (their own main_thread
               # and process above are None: they share the process)
               "cpu_ms_per_tick_process": _cpu_per_tick_process(node_stats, groups),
               # Python's cyclic garbage collector in each node over its run
               # (nodes.common.GcPauses): collections per generation, their pauses [ms]
               "gc": {st["node"]: st["gc"] for st in node_stats if "gc" in st},
               "wall_ms_per_tick": (1e3 * run_wall / (stats["sim_s"] * time_p.control_rate))
               if run_wall > 0 and stats.get("sim_s") else None}
    if record:
        summary["messages"] = _message_counts(node_stats, names)
        lost = summary["messages"]["lost"]
        if lost:
            # (a SIGKILL can cost other writers a best-effort sample on its way through
            # Fast DDS's shared memory: test_dds_suite.py, the dead-node test)
            why = ("best-effort streams under --realtime" if realtime else
                   "samples on their way when a process was killed" if any(c < 0 for c in bad_exit.values())
                   else "")
            print("spacebot launch: " + ("" if realtime else "warning: ") + "published but not in the bag: "
                  + ", ".join(f"{t} {n}" for t, n in lost.items()) + (f" ({why})" if why else ""), file=sys.stderr)
    (run_dir / "launch.json").write_text(json.dumps(summary, indent=2))
    if realtime and summary["deadlines"]:
        late = ", ".join(f"{n} {int(d.get('late_ticks', d.get('deadline_misses', 0)))}"
                         for n, d in sorted(summary["deadlines"].items()))
        frac, stolen = summary["on_time_fraction"], summary["steal_share"]
        msg = (f"spacebot launch: realtime: {100 * frac:.1f} % of plant ticks had their command in time; "
               f"late ticks per node: {late}" if frac is not None else f"late ticks per node: {late}")
        if stolen:          # (deadlines the host, not the nodes, made them miss)
            msg += f"; the host took {100 * stolen:.1f} % of the CPUs' time (steal)"
        print(msg, file=sys.stderr)
    if metrics and rc == 0:
        from ..bag.analyze import metrics_from_bag
        m = metrics_from_bag(record, cfg, wall_time=run_wall if run_wall > 0 else wall)
        Path(metrics).write_text(json.dumps(m, indent=2) + "\n")
        if not quiet:
            print(json.dumps(m, indent=2))
    return rc


def _who(label: str) -> str:
    """A process as messages name it: "node 'x'", or "process 'a+b'" for composed nodes."""
    return f"process '{label}'" if "+" in label else f"node '{label}'"


def _message_counts(node_stats: list[dict], names: list[str]) -> dict:
    """Every node's own publish counts (``node_stats``: _node_stats) summed per
    recorded topic, against what the recorder wrote. ``lost``: per topic, published
    minus recorded where they differ (in lock-step: none); ``missing_stats``: nodes of
    ``names`` that left no stats file (killed): their topics (and /diagnostics, which
    every node publishes) have no count to compare and are left out of ``lost``."""
    from ..topics import TOPICS
    published = {t.name: 0 for t in TOPICS}
    recorded, seen = None, set()
    for st in node_stats:
        seen.add(st["node"])
        for topic, n in st["published"].items():
            if topic in published:
                published[topic] += n
        recorded = st.get("recorded", recorded)
    missing = [n for n in names if n not in seen]
    uncounted = {t.name for t in TOPICS if t.publisher in missing or (missing and t.name == "/diagnostics")}
    lost = {} if recorded is None else {
        t: n - recorded.get(t, 0) for t, n in published.items()
        if t not in uncounted and n != recorded.get(t, 0)}
    return {"published": published, "recorded": recorded, "lost": lost, "missing_stats": missing}


def _node_stats(stats_dir: Path) -> list[dict]:
    """The nodes' stats files (``stats/NAME.json``, written at exit), in name order."""
    return [json.loads(f.read_text()) for f in sorted(stats_dir.glob("*.json"))] if stats_dir.exists() else []


def _cpu_per_tick(node_stats: list[dict]) -> dict:
    """Each node's ``cpu_ms_per_tick`` (``node_stats``: _node_stats; nodes that served no
    tick, the recorder, and killed nodes have none)."""
    return {st["node"]: _rounded(st["cpu_ms_per_tick"]) for st in node_stats if st.get("cpu_ms_per_tick")}


def _rounded(fig: dict) -> dict:
    """A CPU-per-tick figure with its floats to 0.1 us [ms]."""
    return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in fig.items()}


def _cpu_per_tick_process(node_stats: list[dict], groups: dict) -> dict:
    """Each process's ``process_cpu_ms_per_tick`` (its nodes' stats files hold the same
    figure; ``groups``: label -> its nodes)."""
    by_node = {st["node"]: st.get("process_cpu_ms_per_tick") for st in node_stats}
    out = {}
    for label, members in groups.items():
        fig = next((by_node[n] for n in members if by_node.get(n)), None)
        if fig:
            out[label] = _rounded(fig)      # (TickCpu.of_process: ticks, main_thread, process)
    return out


def _recover_bag(bag: Path) -> None:
    """Rebuild a bag whose recorder died (``spacebot recover``) in its place."""
    from ..bag.recover import recover
    try:
        tmp = bag.with_name(bag.name + "_recovered")
        r = recover(bag, tmp)
        broken = bag.with_name(bag.name + "_unfinished")
        bag.rename(broken)
        tmp.rename(bag)
        print(f"spacebot launch: the recorder died; {bag} rebuilt from its closed chunks "
              f"({r['messages']} messages up to t = {r['last_time_s']:.3f} s; the unfinished "
              f"file is in {broken})", file=sys.stderr)
    except (OSError, ValueError) as exc:
        print(f"spacebot launch: the recorder died and {bag} could not be recovered: {exc}", file=sys.stderr)


def _on_time(stats: dict, time_p) -> float | None:
    d = stats.get("deadlines", {}).get("plant")
    if not d or not stats.get("sim_s"):
        return None
    ticks = stats["sim_s"] * time_p.control_rate
    return max(0.0, 1.0 - d.get("deadline_misses", 0.0) / ticks) if ticks else None


def _drain_subscriptions(node) -> None:
    """Take every queued message of ``node``'s subscriptions and run its callback."""
    from ..nodes.common import drain
    with _uninterrupted():
        for sub in list(node.subscriptions):
            with sub.handle:
                drain(sub)


def param_args(cfg: Config) -> list[str]:
    """The --ros-args giving a node the config: every params file and config_dir."""
    out = []
    for f in PARAM_FILES:
        if (cfg.dir / f).exists():
            out += ["--params-file", str(cfg.dir / f)]
    return out + ["-p", f"config_dir:={cfg.dir.resolve()}"]


def _cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of a process (Linux /proc), None if it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def _spawn(name, args, run_dir, echo, threads, restart=False):
    cmd, env, policy = args
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                         start_new_session=True, preexec_fn=_preexec(*policy))
    log = run_dir / (f"{name}.restart.log" if restart else f"{name}.log")
    th = threading.Thread(target=_stream, args=(p, name, log, echo), daemon=True)
    th.start()
    threads.append(th)
    return p


def _wait_and_start(procs, names, recording, time_p: TimeParams, duration: float, progress: bool,
                    stats: dict, respawn, realtime: bool = False, fifo: bool = False):
    import rclpy
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from std_srvs.srv import Trigger

    from ..nodes.convert import time_ns

    from std_msgs.msg import String

    from ..nodes.common import LATCHED

    os.environ.update(dds_profile(_RUN_DIR[0], "launcher", 0, fifo=fifo))
    # No rclpy signal handlers (as in the nodes, nodes/common.run): Ctrl-C and SIGTERM stay
    # the KeyboardInterrupt of launch(), which stops the nodes in order
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Node("spacebot_launcher", start_parameter_services=False)
    ready: set[str] = set()
    def on_ready(m):
        if m.data not in ready:       # seconds from the first spawn (start-up diagnostics)
            stats["ready_after_s"][m.data] = round(time.perf_counter() - stats["t_spawn"], 3)
        ready.add(m.data)
    node.create_subscription(String, "/spacebot/ready", on_ready, LATCHED)
    # the DDS readers each topic needs (its consumers in the publisher's process take it
    # from their LocalBus, nodes/common.py)
    from ..topics import BY_NAME, dds_consumers
    group_of = {n: members for members in stats["processes"].values() for n in members}
    dds_readers = {t: len(dds_consumers(t, group_of.get(BY_NAME[t].publisher, ())))
                   for t in CONSUMERS}
    # before the start: the nodes report their first tick at once
    from diagnostic_msgs.msg import DiagnosticArray
    deadlines = stats.setdefault("deadlines", {})

    def on_diag(m):
        for st in m.status:
            kv = {v.key: v.value for v in st.values}
            if "late_ticks" in kv or "deadline_misses" in kv:
                deadlines[st.name] = {k: float(v) for k, v in kv.items()
                                      if k in ("tick", "ticks_done", "late_ticks", "dropped_ticks",
                                               "max_latency_ms", "deadline_misses",
                                               "command_latency_ms_p50", "command_latency_ms_p90",
                                               "truth_lag_ms_p50", "truth_lag_ms_p90", "stepped_ahead_ticks",
                                               "safe_ticks", "first_miss_tick", "decode_fallbacks")}
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 100)
    try:
        deadline = time.monotonic() + 60.0
        retry_at, restarts = time.monotonic() + 12.0, 0
        while True:
            for n, p in procs.items():
                if p.poll() is not None:
                    raise LaunchError(f"{_who(n)} exited during start-up (code {p.returncode})")
            ok = set(names) <= ready and all(
                node.count_subscribers(t) >= n + (1 if recording else 0) for t, n in dds_readers.items())
            if ok:
                break
            if time.monotonic() > retry_at and restarts < 3:
                # Fallback (README, known issues): a node whose readiness never reached
                # us is restarted. The usual cause, a transient-local /spacebot/ready
                # sample Fast DDS never delivers to this late-joining subscriber, is
                # handled by the nodes re-sending it (SpacebotNode._check_ready). At the
                # first retry only a node that is up (in the graph) but unmatched: one
                # still importing would only lose its progress; later, every node not ready.
                # (a process of composed nodes: all of them up, any of them not ready)
                up = set(node.get_node_names())
                groups = stats["processes"]
                lost = [n for n in procs if not set(groups[n]) <= ready
                        and (set(groups[n]) <= up or restarts >= 1)]
                for n in lost:
                    print(f"spacebot launch: {_who(n)} not matched after 12 s, restarting it",
                          file=sys.stderr)
                    respawn(n)
                    stats["restarted"].append(n)
                restarts += 1
                retry_at = time.monotonic() + 12.0
                deadline = max(deadline, retry_at + 5.0)
            if time.monotonic() > deadline:
                missing = sorted(set(names) - ready)
                raise LaunchError(f"the graph did not match within 60 s (not ready: {', '.join(missing) or 'none'}; see the node logs)")
            rclpy.spin_once(node, timeout_sec=0.1)
        stats["startup_s"] = time.perf_counter() - stats["t_spawn"]
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=round(duration, 3), unit="s sim", leave=False, desc="launch")
        state = {"t": 0.0}

        def on_clock(m):
            t = time_ns(m.clock) * 1e-9
            if bar is not None:
                bar.update(max(0.0, round(t - state["t"], 6)))
            state["t"] = t
        # /clock and the start service matched before time starts: a reader or a client
        # matching the plant's participant during the first ticks has its discovery
        # traffic handled there while the plant runs (with --realtime: late first ticks)
        clock_sub = node.create_subscription(Clock, "/clock", on_clock, 10)
        cli = node.create_client(Trigger, "/plant/start")
        t_match = time.monotonic() + 10.0
        while clock_sub.get_publisher_count() < 1 and time.monotonic() < t_match:
            rclpy.spin_once(node, timeout_sec=0.05)
        if not cli.wait_for_service(timeout_sec=20.0):
            raise LaunchError("plant's ~/start service not available")
        time.sleep(0.5)           # let the last matches settle
        fut = cli.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, fut, timeout_sec=20.0)
        stats["t_start"] = time.perf_counter()
        stats["cpu_start"] = {n: _cpu_s(p.pid) for n, p in procs.items()}
        stats["steal_start"] = steal_s()
        plant = procs[stats["plant_process"]]
        last_t, last_change = -1.0, time.monotonic()
        while plant.poll() is None:
            # 10 Hz: sleep, then take what came (/clock, /diagnostics) straight from the
            # queues. An executor pass per /clock message cost the launcher ~1.6 ms each,
            # 8 % of a core at lock-step's 0.25x (a third of one at 1x), taken from the chain.
            time.sleep(0.1)
            _drain_subscriptions(node)
            if state["t"] != last_t:
                last_t, last_change = state["t"], time.monotonic()
            elif time.monotonic() - last_change > 30.0:
                raise LaunchError(f"lock-step stalled at t = {state['t']:.3f} s for 30 s (see the node logs)")
            for n, p in procs.items():
                if n != stats["plant_process"] and p.poll() is not None:
                    raise LaunchError(f"{_who(n)} died (code {p.returncode}) at t = {state['t']:.3f} s")
        stats["t_end"] = time.perf_counter()
        stats["cpu_end"] = {n: _cpu_s(p.pid) for n, p in procs.items()}
        stats["steal_end"] = steal_s()
        stats["sim_s"] = state["t"]
        if realtime:
            # the plant did not wait for the chain: give the nodes behind it up to 10 s to
            # serve the final tick (each reports it on /diagnostics) before they are stopped
            final_k = int(round(state["t"] * time_p.control_rate))
            chain = [n for n in names if n not in ("plant", "recorder")]
            while time.perf_counter() - stats["t_end"] < 10.0 and not all(
                    deadlines.get(n, {}).get("tick", -1) >= final_k for n in chain):
                rclpy.spin_once(node, timeout_sec=0.05)
            stats["drain_s"] = time.perf_counter() - stats["t_end"]
        if bar is not None:
            bar.close()
        if plant.returncode != 0:
            raise LaunchError(f"node 'plant' exited with code {plant.returncode}")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
