"""``spacebot bench [COMPONENT]``: benchmarks, one JSON object on stdout.

Costs are wall-clock per 200 Hz tick (median over repeats) and, for the plant, per
simulated second. Run on an otherwise idle machine; numbers are for this machine.
"""
from __future__ import annotations

import os
import platform
import time

import numpy as np

from .config import Config
from .model.robot import load_robot
from .plant.plant import ActuatorCommand, Plant, PlantParams
from .runner.host import StealMeter, steal_s, steal_share
from .scenario import parse_scenario


def _timeit(fn, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def _collision_scenario(cfg: Config):
    """The 12 s collision-handling scenario of ``cfg``'s directory, the one ``sim``,
    ``ticks`` and ``launch`` run (a Path)."""
    from pathlib import Path
    return Path(cfg.dir) / "scenarios" / "collision_handling.yaml"


def bench_plant(cfg: Config, seconds: float = 2.0, repeats: int = 3) -> dict:
    """Plant alone (RK4 at plant_rate, VSCMG servos, idle thrusters, no contact), driven
    like free_floating.yaml; plus the same with one thruster pair firing at 50 % duty."""
    sc = parse_scenario({"duration": seconds, "controller": "none", "noise": False}, "bench")
    robot = load_robot(cfg)
    params = PlantParams.from_config(cfg)
    ticks = int(round(seconds * params.time.control_rate))

    def run(thrust: bool):
        plant = Plant(params, robot, sc)
        cmd = ActuatorCommand.zero(robot.n_arm, plant.k)
        on = np.zeros(plant.thrusters.p.count)
        on[[0, 1]] = 0.025
        n_pwm = params.time.pwm_ticks(params.thrusters.pwm_period)
        for k in range(ticks):
            cmd.joint_torque = 0.3 * np.sin(0.01 * k + np.arange(robot.n_arm))
            cmd.gimbal_rate = 0.02 * np.sin(0.01 * k + np.arange(plant.k))
            cmd.thruster_on_time = on if (thrust and k % n_pwm == 0) else None
            plant.step_tick(cmd)

    out = {}
    for label, thrust in (("idle_thrusters", False), ("thrusting", True)):
        t = min(_timeit(lambda: run(thrust), repeats)) / seconds
        out[label] = {"wall_s_per_sim_s": t, "real_time_factor": 1.0 / t,
                      "per_tick_ms": 1e3 * t / params.time.control_rate,
                      "per_plant_step_us": 1e6 * t / params.time.plant_rate}
    out["dynamics_floor"] = dynamics_floor(robot, params.time)
    return out


def dynamics_floor(robot, time_params, calls: int = 5000) -> dict:
    """What the plant's forward dynamics alone cost: one ``pinocchio.aba`` call (the
    median of 5 runs of ``calls`` calls at the initial state) and, at 4 calls per RK4 step
    and ``time.plant_rate`` steps per second, the real-time factor the plant could reach
    with nothing else in the loop (``aba_only_real_time_factor``), and the per-tick
    budget a ``sim`` real-time factor of 20 leaves the rest of the loop once the plant's
    ABA is paid (``budget_left_at_20x_ms_per_tick``; negative: 20x is out of reach at
    this plant rate, whatever the language of the rest). pinocchio's Python binding adds
    nothing measurable to a call: the same ABA called in a C++ loop (compiled against the
    wheel's headers, ``-O2`` or ``-O3 -march=native``) cost 8.1-9.8 us against 6.8-9.7 us
    through it, on this machine (session 23; README, Known issues)."""
    import pinocchio as pin
    model = robot.model
    data = model.createData()
    q = pin.neutral(model)
    v = np.full(model.nv, 0.01)
    tau = np.zeros(model.nv)

    def loop():
        for _ in range(calls):
            pin.aba(model, data, q, v, tau)

    aba_s = float(np.median(_timeit(loop, 5))) / calls
    per_tick = 4 * time_params.plant_steps_per_tick          # RK4: 4 evaluations per step
    aba_tick_ms = 1e3 * aba_s * per_tick
    tick_ms = 1e3 * time_params.tick
    return {"aba_us": 1e6 * aba_s, "aba_calls_per_tick": per_tick, "aba_ms_per_tick": aba_tick_ms,
            "aba_only_real_time_factor": tick_ms / aba_tick_ms,
            "budget_left_at_20x_ms_per_tick": tick_ms / 20.0 - aba_tick_ms}


def bench_components(cfg: Config, seconds: float = 4.0) -> dict:
    """Per-200-Hz-tick cost of each stage, measured inside ``spacebot sim`` on
    observer_validation.yaml (contact from 1.5 s: the isolator runs while the alarm is
    active), median and 99th percentile over the ticks where the stage ran [ms]."""
    from pathlib import Path

    from .runner.sim import Simulation
    from .scenario import load_scenario
    sc = load_scenario(Path(cfg.dir) / "scenarios" / "observer_validation.yaml")
    sim = Simulation(cfg, sc, duration=seconds)
    sim.plant_in_background = False      # (the plant's tick timed alone, after the stages)
    pipe = sim.pipeline
    timings: dict[str, list] = {}

    def wrap(obj, name, attr="step"):
        f = getattr(obj, attr)

        def timed(*a, **k):
            t0 = time.perf_counter()
            r = f(*a, **k)
            timings.setdefault(name, []).append(time.perf_counter() - t0)
            return r
        setattr(obj, attr, timed)
    wrap(pipe.attitude, "attitude_filter")
    wrap(pipe.velocity, "velocity_filter")
    wrap(pipe.observer, "observer")
    wrap(pipe.isolator.core, "isolator", "isolate")
    wrap(pipe.controller, "controller")
    wrap(pipe.allocator, "allocator")
    wrap(sim.plant, "plant_tick", "step_tick")
    t0 = time.perf_counter()
    sim.run()
    wall = time.perf_counter() - t0
    out = {k: {"median_ms": 1e3 * float(np.median(v)), "p99_ms": 1e3 * float(np.percentile(v, 99)),
               "ticks": len(v)} for k, v in timings.items()}
    # each stage's median in plant ticks: a figure that moves far less than the
    # milliseconds as the machine's speed drifts (up to 2x within a day here)
    plant = out["plant_tick"]["median_ms"]
    for k, v in out.items():
        if k != "plant_tick":
            v["median_plant_ticks"] = v["median_ms"] / plant
    out["sim_real_time_factor"] = seconds / wall
    return out


def reference_us(iterations: int = 3000, repeats: int = 5) -> float:
    """The machine's speed now, on work like the suite's (small numpy operations from
    Python): one iteration of a 3-vector cross product, a 6x6 matrix-vector product and a
    dict store [us], median over ``repeats`` loops. The plant tick stays at 11-12 of these
    while both drift by 1.8x here (6 runs back to back); a compiled loop (one
    ``pinocchio.aba``) follows the drift less closely (61-74 per plant tick)."""
    a, b, M, x, d = np.arange(3.0), np.ones(3), np.eye(6), np.ones(6), {}

    def loop():
        for i in range(iterations):
            c = np.cross(a, b)
            y = M @ x
            d[i % 64] = float(c[0] + y[1])
    return 1e6 * float(np.median(_timeit(loop, repeats))) / iterations


def bench_sim(cfg: Config, repeat: int = 3) -> dict:
    """``spacebot sim`` real-time factor on the 12 s collision-handling scenario (no
    recording): simulated time over the wall time of ``Simulation.run``, the median of
    ``repeat`` runs, and every run's factor. Building the simulation is timed apart
    (``startup_s``, each run's): the process's first build loads the cores' compiled
    kernels and models (~1.5 s), a fixed cost that a longer run does not repeat, and
    which ``bench all`` pays in its earlier benches. ``cpu_s``: the process's CPU over
    each run, all threads (the plant's compiled steps run on a thread of their own beside
    the detection branch: ``Simulation``), so ``cpu_s / wall_s`` is the cores it kept busy.
    ``runs_reference_us``: the machine's speed (:func:`reference_us`) measured just before
    each run, in the order of ``runs``: the figure a run is to be read against, as the
    machine's speed drifts between runs (here 16-26 us within minutes).
    ``runs_steal_share``: the share of the machine's CPU time the hypervisor took during
    each run (runner/host.py), the other thing a slow run is to be read against."""
    from .runner.sim import Simulation
    from .scenario import load_scenario
    _check_repeat(repeat)
    sc = load_scenario(_collision_scenario(cfg))
    runs = []
    for _ in range(repeat):
        ref = reference_us()
        t0 = time.perf_counter()
        sim = Simulation(cfg, sc)
        s1, t1, c1 = steal_s(), time.perf_counter(), time.process_time()
        m = sim.run().metrics
        wall, cpu = time.perf_counter() - t1, time.process_time() - c1
        runs.append({"wall_s": wall, "cpu_s": cpu, "startup_s": t1 - t0, "real_time_factor": sc.duration / wall,
                     "detected": m["detected"], "reference_us": ref, "steal_share": steal_share(s1, steal_s(), wall)})
    med = _median_run(runs, "real_time_factor")
    return {"simulated_s": sc.duration, **med, "runs": [r["real_time_factor"] for r in runs],
            "runs_reference_us": [r["reference_us"] for r in runs],
            "runs_steal_share": [r["steal_share"] for r in runs], "startup_s": [r["startup_s"] for r in runs]}


LAUNCH_CASES = (  # (label, realtime, pace, duration, --set overrides, --sched, --compose):
    # realtime_pace_0.1 is paced at a tenth of the wall clock, the fastest pace this 2-core
    # machine keeps (its first 2 s)
    ("lockstep", False, 1.0, None, (), "auto", None),
    ("realtime", True, 1.0, None, (), "auto", None),
    ("realtime_pace_0.1", True, 0.1, 2.0, (), "auto", None),
    # a two-tick budget: the command of t_k applied from t_k+1 (the loop tolerates it)
    ("realtime_delay_1", True, 1.0, None, (("time.actuation_delay_ticks", 1),), "auto", None),
    ("lockstep_delay_1", False, 1.0, None, (("time.actuation_delay_ticks", 1),), "auto", None),
    ("lockstep_delay_2", False, 1.0, None, (("time.actuation_delay_ticks", 2),), "auto", None),
    # the paper's single chain: the controller waits for its own tick's mode (How time works)
    ("lockstep_escape_0", False, 1.0, None, (("time.escape_delay_ticks", 0),), "auto", None),
    # the other --sched choices (runner/launch.py): none (lock-step's default before
    # session 33: every node as started) and fifo (opt in: SCHED_FIFO nodes)
    ("lockstep_none", False, 1.0, None, (), "none", None),
    ("lockstep_fifo", False, 1.0, None, (), "fifo", None),
    ("realtime_fifo", True, 1.0, None, (), "fifo", None),
    ("realtime_delay_1_fifo", True, 1.0, None, (("time.actuation_delay_ticks", 1),), "fifo", None),
    # --compose (runner/launch.py DEFAULT_COMPOSE): the nodes in three processes
    ("lockstep_composed", False, 1.0, None, (), "auto", "default"),
    ("realtime_composed", True, 1.0, None, (), "auto", "default"),
    ("realtime_delay_1_composed", True, 1.0, None, (("time.actuation_delay_ticks", 1),), "auto", "default"))


def bench_launch(cfg: Config, repeat: int = 3) -> dict:
    """``spacebot launch`` on the 12 s collision-handling scenario: lock-step real-time
    factor (simulated time / wall time of the run, start-up excluded), then ``--realtime``:
    the fraction of plant ticks whose command arrived in time, and each node's late ticks
    (under launch's default ``--sched auto``: batch in lock-step, nice with
    ``--realtime``); then ``--realtime --pace 0.1`` on
    its first 2 s, and ``--realtime`` with ``time.actuation_delay_ticks`` = 1 (a command
    due one tick later); then lock-step again with
    ``time.actuation_delay_ticks`` = 1 and 2 (two and three ticks in flight along the
    chain; the nominal loop's margin is two ticks), and with ``time.escape_delay_ticks`` = 0
    (the controller waits for its own tick's mode: observer, isolator and mode switcher
    back on the chain, the paper's loop); last lock-step under ``--sched none``
    (``lockstep_none``: every node as started), lock-step, ``--realtime`` and ``--realtime`` at
    D = 1 under ``--sched fifo`` (``*_fifo``), and the same three with ``--compose``
    (``*_composed``: three processes, launch.DEFAULT_COMPOSE).

    Each case runs ``repeat`` times, in rounds (every case once per round), so a drift of
    the machine's speed (here +-20 % from one run to the next, 2x over a day) falls on all
    cases alike. A case reports its median run's figures (by ``real_time_factor``, or
    ``on_time_fraction`` with ``--realtime``; a failed run counts as the worst), and
    ``runs``: every run's headline figures, in order, each with ``reference_us``, the
    machine's speed measured just before it (:func:`reference_us`), and ``steal_share``,
    the share of the machine's CPU time the hypervisor took during it (launch.json's,
    over the run: runner/host.py)."""
    import sys

    from tqdm import tqdm
    _check_repeat(repeat)
    sc = str(_collision_scenario(cfg))
    runs: dict[str, list[dict]] = {case[0]: [] for case in LAUNCH_CASES}
    # (a progress bar on a terminal: the bench takes minutes)
    with tqdm(total=repeat * len(LAUNCH_CASES), desc="bench launch", unit="run", leave=False,
              disable=not sys.stderr.isatty()) as bar:
        for _ in range(repeat):
            for label, rt, pace, dur, overrides, sched, compose in LAUNCH_CASES:
                bar.set_postfix_str(label)
                ref = reference_us()
                runs[label].append(_launch_figures(sc, rt, pace, dur, cfg.dir, overrides, sched=sched,
                                                   compose=compose) | {"reference_us": ref})
                bar.update(1)
    out = {}
    for label, rt, *_ in LAUNCH_CASES:
        out[label] = dict(_median_run(runs[label], "on_time_fraction" if rt else "real_time_factor"))
        out[label]["runs"] = [{k: r.get(k) for k in ("exit", "real_time_factor", "on_time_fraction",
                                                     "wall_ms_per_tick", "reference_us", "steal_share")}
                              | {"chain_cpu_ms_per_tick": (r.get("chain_cpu_ms_per_tick") or {}).get("process")}
                              for r in runs[label]]
    return out


def _median_run(runs: list[dict], key: str) -> dict:
    """The run whose ``key`` is the median (the lower of the middle two for an even count);
    a failed run (non-zero exit, or no figure) ranks below every other."""
    def rank(r):
        v = r.get(key)
        return (0, 0.0) if r.get("exit", 0) != 0 or v is None else (1, float(v))
    ordered = sorted(runs, key=rank)
    return ordered[(len(ordered) - 1) // 2]


def _check_repeat(repeat: int) -> None:
    if repeat < 1:
        raise ValueError(f"--repeat must be at least 1, got {repeat}")


def _launch_figures(sc: str, rt: bool, pace: float, dur, config_dir, overrides=(), sched="auto",
                    compose=None) -> dict:
    """One ``launch`` run of bench_launch (``overrides``: as ``--set``; ``sched``: as
    ``--sched``; ``compose``: as ``--compose``, None for one process per node) and its
    figures from launch.json."""
    import json
    import tempfile
    from pathlib import Path

    from .runner.launch import launch, parse_compose
    with tempfile.TemporaryDirectory() as d:
        rc = launch(sc, realtime=rt, pace=pace, duration=dur, config_dir=config_dir, run_dir=d, quiet=True,
                    progress=False, overrides=overrides, sched=sched, compose=parse_compose(compose))
        s = json.loads((Path(d) / "launch.json").read_text())
    dl = s["deadlines"]
    return {"exit": rc, "real_time_factor": s["real_time_factor"], "run_wall_s": s["run_wall_time_s"],
            "sched": s.get("sched"), "processes": len(s.get("processes") or {}) or None,
            "on_time_fraction": s.get("on_time_fraction"),
            # the hypervisor's share of the CPUs' time over the run (runner/host.py)
            "steal_share": s.get("steal_share"),
            "late_ticks": {n: v.get("late_ticks", v.get("deadline_misses")) for n, v in dl.items()},
            # ticks each node had done, and skipped, at its last /diagnostics (once per
            # 200-tick block and at the final tick): in --realtime, how much of the plant's
            # pace the chain kept
            "ticks_done": {n: v.get("ticks_done", v.get("tick")) for n, v in dl.items()},
            "dropped_ticks": {n: v["dropped_ticks"] for n, v in dl.items() if "dropped_ticks" in v},
            "drain_s": s.get("drain_s"),
            # --realtime: truth published -> its command back at the plant [ms]
            "command_latency_ms": {q: dl.get("plant", {}).get(f"command_latency_ms_{q}")
                                   for q in ("p50", "p90")} if rt else None,
            # --realtime: a tick's wall time -> its truth out at the plant [ms]
            "truth_lag_ms": {q: dl.get("plant", {}).get(f"truth_lag_ms_{q}")
                             for q in ("p50", "p90")} if rt else None,
            "safe_ticks": dl.get("plant", {}).get("safe_ticks") if rt else None,
            "cpu_fraction_of_one_core": s.get("cpu_fraction_of_one_core"),
            # where the time goes (lock-step: a tick's wall time is about the sum of the
            # chain's main-thread CPU; the cores' own work a part)
            "wall_ms_per_tick": s.get("wall_ms_per_tick"),
            "cpu_ms_per_tick": s.get("cpu_ms_per_tick"),
            "cpu_ms_per_tick_process": s.get("cpu_ms_per_tick_process"),
            "chain_cpu_ms_per_tick": _chain_sums(s.get("cpu_ms_per_tick") or {}, s.get("processes") or {},
                                                 s.get("cpu_ms_per_tick_process") or {})}


def _chain_sums(per_node: dict, processes: dict | None = None, per_process: dict | None = None) -> dict:
    """The nodes' ``cpu_ms_per_tick`` summed over the chain, per part [ms]. Nodes that
    share a process (``--compose``) have no ``main_thread`` and ``process`` of their own:
    their process's (``per_process``, launch.json ``cpu_ms_per_tick_process``) count
    instead, once (``processes``: label -> its nodes)."""
    if not per_node:
        return {}
    out = {p: round(sum(d.get(p) or 0.0 for d in per_node.values()), 3)
           for p in ("core", "tick", "main_thread", "process")}
    shared = [label for label, nodes in (processes or {}).items() if len(nodes) > 1]
    for p in ("main_thread", "process"):
        out[p] = round(out[p] + sum(((per_process or {}).get(label) or {}).get(p) or 0.0
                                    for label in shared), 3)
    return out


def bench_recorder(cfg: Config) -> dict:
    """The recorder node at the suite's full rate: ``replay --rate 1`` of the 12 s
    collision-handling golden bag (test/data; every topic, ~4200 messages per second at
    200 Hz) into a recorder process. Its CPU while the messages flow, as a fraction of one
    core, net of its idle rate (measured for 3 s before; the polls cost it even with no
    traffic) and gross; and whether every message sent is in its bag."""
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    from .bag.reader import topic_counts
    from .nodes.replay import replay
    from .runner.launch import _cpu_s, param_args
    bag = Path(cfg.dir).resolve().parent / "test" / "data" / "golden_collision_handling"
    if not bag.exists():
        raise FileNotFoundError(f"{bag}: the golden bag this benchmark replays is missing")
    with tempfile.TemporaryDirectory() as d:
        cmd = [str(Path(sys.executable).parent / "spacebot"), "node", "recorder", "--ros-args",
               *param_args(cfg), "-p", f"bag:={Path(d) / 'bag'}"]
        env = dict(os.environ)
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        log = Path(d) / "recorder.log"
        with open(log, "w") as out:
            rec = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, text=True, env=env)
        try:
            t_up = time.monotonic() + 60.0           # import, subscribe (its log line says so)
            while "recording" not in log.read_text() and time.monotonic() < t_up and rec.poll() is None:
                time.sleep(0.1)
            time.sleep(1.0)
            c0, w0 = _cpu_s(rec.pid), time.perf_counter()
            time.sleep(3.0)
            c1, w1 = _cpu_s(rec.pid), time.perf_counter()
            timing: dict = {}
            sent = replay(bag, rate=1.0, wait_s=20.0, timing=timing)
            c2, w2 = _cpu_s(rec.pid), time.perf_counter()
        finally:
            rec.send_signal(2)
            rec.wait(timeout=30)
        if rec.returncode != 0 or None in (c0, c1, c2):
            raise RuntimeError(f"recorder failed (exit {rec.returncode}): {log.read_text().strip()[-300:]}")
        got = topic_counts(Path(d) / "bag")
    idle = (c1 - c0) / (w1 - w0)
    send = timing["send_s"]
    n = sum(sent.values())
    return {"messages": n, "send_s": send, "messages_per_s": n / send,
            "idle_cpu_fraction": idle,
            "cpu_fraction_of_one_core": ((c2 - c1) - idle * ((w2 - w1) - send)) / send,
            "cpu_fraction_gross": (c2 - c1) / (w2 - w1),
            "lost": {t: k - got.get(t, 0) for t, k in sent.items() if k != got.get(t, 0)}}


def bench_ticks(cfg: Config) -> dict:
    """Where a `sim` tick's wall time goes, on the 12 s collision-handling scenario
    (runner/tick_profile.py): per tick [us], each part of the tick on the main thread
    (``groups``: ``Pipeline.begin``, ``finish``, the plant's ``begin_tick`` and ``truth``,
    the next tick's noise draw, the loop's rest) and each stage inside them (``stages``),
    with the part of each in compiled calls (numba kernels, pinocchio's functions, the
    plant's compiled step: starting it, and waiting for it in ``plant_truth``) and the
    Python around them; ``begin_stages_compiled_share``: the compiled part of the stages
    a tick's command waits for at E >= 1 (sensors and filters, controller, allocator).
    One untimed run, then one timed (its ``real_time_factor``; the untimed one's
    beside it: the timers cost a few per cent). Then the same two with the plant's tick
    in line (``plant_in_line``: both runs' real-time factors, so that the two untimed
    ones compare the plant on its thread with the plant in line; the timed run's wall
    time per tick, and ``plant_step_tick``, whose
    ``native_us`` is the plant's compiled steps a tick, ``python_us`` the Python of its
    tick; at D = 0 the steps run beside the detection branch only). ``steal_share``
    (and ``plant_in_line``'s): the hypervisor's share of the machine's CPU time over
    each pair of runs (runner/host.py)."""
    from .runner.tick_profile import compiled_share, profile_sim
    from .scenario import load_scenario
    sc = load_scenario(_collision_scenario(cfg))
    with StealMeter() as stolen:
        out = profile_sim(cfg, sc)
    del out["runs"]
    out["steal_share"] = stolen.share
    out["begin_stages_compiled_share"] = compiled_share(out)
    with StealMeter() as stolen:
        inline = profile_sim(cfg, sc, plant_in_background=False)
    out["plant_in_line"] = {"real_time_factor": inline["real_time_factor"],
                            "untimed_real_time_factor": inline["untimed_real_time_factor"],
                            "wall_us_per_tick": inline["wall_us_per_tick"],
                            "plant_step_tick": inline["groups"]["plant_step_tick"],
                            "steal_share": stolen.share}
    return out


BENCHES = {"plant": bench_plant, "components": bench_components, "sim": bench_sim, "ticks": bench_ticks,
           "recorder": bench_recorder, "launch": bench_launch}


REPEATED = ("sim", "launch")     # benches whose figure is the median of ``repeat`` runs

# The issues' speed targets (README, Benchmarks): (what, path of the figure in the bench
# result, comparison, bound). run_bench adds ``targets``: each one whose bench ran, its
# figure and whether it is met.
TARGETS = (
    ("plant alone, idle thrusters [x real time]", ("plant", "idle_thrusters", "real_time_factor"), ">=", 20.0),
    ("attitude filter [ms per tick, median]", ("components", "attitude_filter", "median_ms"), "<", 0.2),
    ("velocity filter [ms per tick, median]", ("components", "velocity_filter", "median_ms"), "<", 0.2),
    ("observer [ms per tick, median]", ("components", "observer", "median_ms"), "<", 0.3),
    ("isolator [ms per tick, median]", ("components", "isolator", "median_ms"), "<", 2.0),
    ("controller [ms per tick, median]", ("components", "controller", "median_ms"), "<", 0.5),
    ("allocator [ms per tick, median]", ("components", "allocator", "median_ms"), "<", 2.0),
    ("sim, 12 s collision handling [x real time]", ("sim", "real_time_factor"), ">=", 20.0),
    ("launch lock-step, D = 0, E = 1 (default) [x real time]", ("launch", "lockstep", "real_time_factor"), ">=", 1.0),
    ("launch lock-step, D = 1 [x real time]", ("launch", "lockstep_delay_1", "real_time_factor"), ">=", 1.0),
    ("launch lock-step, D = 2 [x real time]", ("launch", "lockstep_delay_2", "real_time_factor"), ">=", 1.0),
    ("launch lock-step, D = 0, E = 0 (the paper's chain) [x real time]",
     ("launch", "lockstep_escape_0", "real_time_factor"), ">=", 1.0),
    ("launch --realtime, pace 1, D = 0 (default) [fraction of ticks on time]",
     ("launch", "realtime", "on_time_fraction"), ">=", 0.99),
    ("launch --realtime, pace 1, D = 1 [fraction of ticks on time]",
     ("launch", "realtime_delay_1", "on_time_fraction"), ">=", 0.99),
    # the same targets with --compose (three processes: runner/launch.py DEFAULT_COMPOSE)
    ("launch --compose lock-step, D = 0, E = 1 [x real time]",
     ("launch", "lockstep_composed", "real_time_factor"), ">=", 1.0),
    ("launch --compose --realtime, pace 1, D = 0 [fraction of ticks on time]",
     ("launch", "realtime_composed", "on_time_fraction"), ">=", 0.99),
    ("launch --compose --realtime, pace 1, D = 1 [fraction of ticks on time]",
     ("launch", "realtime_delay_1_composed", "on_time_fraction"), ">=", 0.99),
    ("recorder at 200 Hz [fraction of one core]", ("recorder", "cpu_fraction_of_one_core"), "<", 0.5),
)


def check_targets(result: dict) -> list[dict]:
    """The TARGETS whose bench is in ``result``: ``{what, target, measured, met}`` each (a
    missing figure, e.g. a failed run, is not met)."""
    out = []
    for what, path, op, bound in TARGETS:
        if path[0] not in result:
            continue
        v = result
        for key in path:
            v = v.get(key) if isinstance(v, dict) else None
        met = v is not None and (v >= bound if op == ">=" else v < bound)
        out.append({"what": what, "target": f"{op} {bound:g}", "measured": v, "met": bool(met)})
    return out


def run_bench(component: str = "all", config_dir=None, repeat: int = 3) -> dict:
    """The benchmarks named (``all``: every one), as one dict; ``repeat``: runs per case of
    ``sim`` and ``launch`` (their median reported, with every run). ``machine``: the CPUs,
    the machine's speed before and after (``reference_us``), and the hypervisor's share of
    its CPU time over the benches (``steal_share``, runner/host.py)."""
    _check_repeat(repeat)            # (before any bench runs)
    cfg = Config(config_dir)
    names = list(BENCHES) if component in (None, "all") else [component]
    unknown = [n for n in names if n not in BENCHES]
    if unknown:
        raise ValueError(f"unknown benchmark {unknown[0]!r} (available: all, {', '.join(BENCHES)})")
    # the machine's speed before and after (reference_us): compare figures of runs whose
    # references agree, or scale them by the reference
    machine = {"cpus": os.cpu_count(), "python": platform.python_version(),
               "processor": platform.processor() or platform.machine(),
               "reference_us": {"start": reference_us()}}
    result = {"machine": machine}
    with StealMeter() as stolen:        # (the host's share over the whole bench)
        for n in names:
            result[n] = BENCHES[n](cfg, repeat=repeat) if n in REPEATED else BENCHES[n](cfg)
    machine["reference_us"]["end"] = reference_us()
    machine["steal_share"] = stolen.share
    result["targets"] = check_targets(result)
    return result
