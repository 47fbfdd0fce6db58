"""time.actuation_delay_ticks (timing.py): the command computed at t_k acts over
[t_{k+D}, t_{k+D+1}], in the plant and in the observer's commanded-thrust model alike."""
from __future__ import annotations

import os
import shutil
import time
import types
from pathlib import Path

import numpy as np
import pytest
import yaml

from spacebot.config import Config
from spacebot.plant.plant import ActuationDelay, ActuatorCommand
from spacebot.runner.sim import Simulation
from spacebot.runner.stages import ObserverStage
from spacebot.scenario import load_scenario
from spacebot.timing import TimeParams

from conftest import REPO


def delayed_config(tmp_path, d: int) -> Config:
    cfg = tmp_path / "config"
    shutil.copytree(REPO / "config", cfg)
    doc = yaml.safe_load((cfg / "sim.yaml").read_text())
    doc["/**"]["ros__parameters"]["time"]["actuation_delay_ticks"] = d
    (cfg / "sim.yaml").write_text(yaml.safe_dump(doc))
    return Config(cfg)


def test_delay_queue_returns_zero_then_the_command_d_ticks_back():
    q = ActuationDelay(2, n_arm=7, k_vscmg=4)
    cmds = [ActuatorCommand(np.full(7, float(i)), np.zeros(4), np.zeros(4)) for i in range(5)]
    out = [q.push(c) for c in cmds]
    assert all(not o.joint_torque.any() and o.thruster_on_time is None for o in out[:2])
    assert [o.joint_torque[0] for o in out[2:]] == [0.0, 1.0, 2.0]
    c = cmds[0]
    assert ActuationDelay(0, 7, 4).push(c) is c
    # due() before the tick's command, put() after it (`spacebot sim` with D >= 1): push's order
    q = ActuationDelay(2, n_arm=7, k_vscmg=4)
    out = []
    for c in cmds:
        out.append(q.due())
        q.put(c)
    assert [o.joint_torque[0] for o in out] == [0.0, 0.0, 0.0, 1.0, 2.0]
    with pytest.raises(RuntimeError, match="with D = 0"):
        ActuationDelay(0, 7, 4).due()


def test_plant_applies_the_command_of_t_k_from_t_k_plus_d(tmp_path):
    """sim, D = 1, collision_handling's first second: the arm torque the plant applied over
    [t_{j+1}, t_{j+2}] (/plant/joint_states effort at t_{j+2}) is exactly the allocator's
    command stamped t_j, and zero over the first tick."""
    cfg = delayed_config(tmp_path, 1)
    sim = Simulation(cfg, load_scenario(REPO / "config/scenarios/collision_handling.yaml"), duration=1.0)
    sim.keep_outputs = True
    sim.run()
    tau = [tr.tau for tr, _ in sim.outputs]            # applied over the tick before each sample
    cmd = [out.command.joint_torque for _, out in sim.outputs]
    assert not tau[1].any() and np.abs(cmd[0]).max() > 0.0
    assert max(np.abs(tau[j + 2] - cmd[j]).max() for j in range(len(cmd) - 2)) == 0.0
    # (with no delay it would be the command of t_{j+1}: the two differ)
    assert max(np.abs(tau[j + 2] - cmd[j + 1]).max() for j in range(len(cmd) - 2)) > 0.0


def test_observer_thrust_model_starts_with_the_plant(tmp_path):
    """The observer's commanded thrust for a command stamped t_k: nothing over
    [t_k, t_{k+D}], then the PWM pulse from t_{k+D} on (D = 2), its mean over the pulse's
    first tick the allocation wrench A u f_max."""
    cfg = delayed_config(tmp_path, 2)
    time = TimeParams.from_config(cfg)
    from spacebot.model.robot import load_robot
    st = ObserverStage(cfg, load_robot(cfg), time)
    n_thr = st.thrust.tp.count
    on = np.zeros(n_thr)
    on[0] = time.tick                                  # thruster 0 open for one whole tick
    k = 40
    st.on_command(time.tick_time_ns(k), ActuatorCommand(np.zeros(7), np.zeros(4), np.zeros(4), on))
    t = lambda j: time.tick_time_ns(j) * 1e-9                  # noqa: E731
    f_before, m_before = st.thrust.mean_wrench(t(k), t(k + 2))
    f, m = st.thrust.mean_wrench(t(k + 2), t(k + 3))
    w = st.thrust.A[:, 0] * st.thrust.tp.f_max
    assert not f_before.any() and not m_before.any()
    np.testing.assert_allclose(np.concatenate([f, m]), w, rtol=1e-12, atol=1e-12)


def test_bench_launch_runs_its_delayed_cases_with_one_and_two_ticks(monkeypatch, tmp_path):
    """``spacebot bench launch``: lock-step, realtime and paced runs on the given config,
    ``realtime_delay_1`` with ``--set time.actuation_delay_ticks=1``, then ``lockstep_delay_1`` and ``lockstep_delay_2`` with ``--set
    time.actuation_delay_ticks=1`` / ``=2`` and ``lockstep_escape_0`` with ``--set
    time.escape_delay_ticks=0``: their nodes' copy of the config (what ``launch``
    materializes) differs from the original in that one value. With ``repeat``
    the cases run in rounds and each reports its median run, every run listed."""
    import spacebot.bench as bench
    import yaml
    cfg = Config(REPO / "config")
    runs = []                                 # (realtime, pace, duration, overrides)
    factors = iter([0.5, 0.1, 1.0, 0.95, 0.9, 0.8, 0.4, 0.8, 1.2, 0.5, 0.97, 1.1, 0.8, 0.99,  # round 1:
                    0.3, 0.2, 0.9, 0.99, 1.1, 0.7, 0.6, 0.7, 1.3, 0.6, 0.98, 1.0, 0.7, 0.995])  # lockstep,
    # realtime, pace 0.1, realtime D=1, D=1, D=2, E=0, then lockstep under --sched none,
    # lockstep, realtime and realtime D=1 under --sched fifo, then lockstep, realtime and
    # realtime D=1 under --compose; round 2

    def fake(sc, rt, pace, dur, config_dir, overrides, sched, compose):
        runs.append((rt, pace, dur, overrides, config_dir, sched, compose))
        f = next(factors)
        return {"exit": 0, "real_time_factor": None if rt else f, "on_time_fraction": f if rt else None,
                "steal_share": len(runs) / 1000}
    refs = iter(range(100, 200))           # the machine's speed, measured before each run
    monkeypatch.setattr(bench, "_launch_figures", fake)
    monkeypatch.setattr(bench, "reference_us", lambda: next(refs))
    out = bench.bench_launch(cfg, repeat=2)
    # each run carries the reference taken just before it: round 1 took 100-113, round 2 114-127
    n_cases = len(bench.LAUNCH_CASES)
    for i, case in enumerate(bench.LAUNCH_CASES):
        assert [r["reference_us"] for r in out[case[0]]["runs"]] == [100 + i, 100 + n_cases + i]
        # ... and the host's steal over it, from its launch.json
        assert [r["steal_share"] for r in out[case[0]]["runs"]] == [(1 + i) / 1000, (1 + n_cases + i) / 1000]
    assert list(out) == ["lockstep", "realtime", "realtime_pace_0.1", "realtime_delay_1", "lockstep_delay_1",
                         "lockstep_delay_2", "lockstep_escape_0", "lockstep_none", "lockstep_fifo",
                         "realtime_fifo", "realtime_delay_1_fifo", "lockstep_composed", "realtime_composed",
                         "realtime_delay_1_composed"]
    once = [(False, 1.0, None), (True, 1.0, None), (True, 0.1, 2.0), (True, 1.0, None)] + [(False, 1.0, None)] * 5 \
        + [(True, 1.0, None)] * 2 + [(False, 1.0, None)] + [(True, 1.0, None)] * 2
    assert [r[:3] for r in runs] == once * 2
    assert [r[5] for r in runs] == (["auto"] * 7 + ["none"] + ["fifo"] * 3 + ["auto"] * 3) * 2
    assert [r[6] for r in runs] == ([None] * 11 + ["default"] * 3) * 2
    assert runs[13][3] == (("time.actuation_delay_ticks", 1),) and runs[11][3] == runs[12][3] == ()
    assert out["lockstep_composed"]["real_time_factor"] == 1.0
    assert out["realtime_delay_1_composed"]["on_time_fraction"] == 0.99
    assert runs[10][3] == (("time.actuation_delay_ticks", 1),) and runs[7][3] == runs[8][3] == runs[9][3] == ()
    assert out["lockstep_none"]["real_time_factor"] == 0.7
    assert out["lockstep_fifo"]["real_time_factor"] == 1.2 and out["realtime_delay_1_fifo"]["on_time_fraction"] == 0.97
    assert [r[3] for r in runs[:3]] == [()] * 3 and all(r[4] == cfg.dir for r in runs)
    # median of two: the lower run, by the case's headline figure
    assert out["lockstep"]["real_time_factor"] == 0.3
    assert out["realtime"]["on_time_fraction"] == 0.1
    assert out["realtime_delay_1"]["on_time_fraction"] == 0.95
    assert runs[3][3] == runs[4][3] == (("time.actuation_delay_ticks", 1),)
    assert out["lockstep_delay_1"]["real_time_factor"] == 0.9
    assert [r["real_time_factor"] for r in out["lockstep_delay_2"]["runs"]] == [0.8, 0.7]
    assert out["lockstep_escape_0"]["real_time_factor"] == 0.4
    for run, key, ticks in ((runs[4], "actuation_delay_ticks", 1), (runs[5], "actuation_delay_ticks", 2),
                            (runs[6], "escape_delay_ticks", 0)):
        copy = cfg.with_overrides(run[3]).materialize(tmp_path / f"config{key}{ticks}")
        doc = yaml.safe_load((REPO / "config" / "sim.yaml").read_text())
        assert doc["/**"]["ros__parameters"]["time"][key] == (0 if key == "actuation_delay_ticks" else 1)
        doc["/**"]["ros__parameters"]["time"][key] = ticks
        assert yaml.safe_load((copy.dir / "sim.yaml").read_text()) == doc
    with pytest.raises(ValueError, match="repeat"):
        bench.bench_launch(cfg, repeat=0)


def test_bench_sim_pairs_each_run_with_the_machine_speed_before_it(monkeypatch):
    """``bench sim``: the machine's speed (reference_us) is measured right before each
    run's build, and ``runs_reference_us`` lists them in the order of ``runs``, so a
    run's factor is read against the speed of its own minute, not the bench's start."""
    import spacebot.bench as bench
    import spacebot.runner.sim as sim_mod
    events = []
    walls = iter([0.2, 0.1, 0.4])            # each run's wall time [s]: the median run is the first

    class FakeSim:
        def __init__(self, cfg, sc):
            events.append("build")
            self.wall = next(walls)

        def run(self):
            time.sleep(self.wall)
            events.append("run")
            return types.SimpleNamespace(metrics={"detected": True})
    refs = iter([21.0, 16.0, 25.0])

    def ref():
        events.append("ref")
        return next(refs)
    stolen = iter([100.0, 100.3, 200.0, 200.0, 300.0, 300.8])   # steal_s before and after each run [s]

    def steal():
        events.append("steal")
        return next(stolen)
    monkeypatch.setattr(sim_mod, "Simulation", FakeSim)
    monkeypatch.setattr(bench, "reference_us", ref)
    monkeypatch.setattr(bench, "steal_s", steal)
    out = bench.bench_sim(Config(REPO / "config"), repeat=3)
    # the steal is read around the run alone, not the build nor the reference loop
    assert events == ["ref", "build", "steal", "run", "steal"] * 3
    assert out["runs_reference_us"] == [21.0, 16.0, 25.0]
    f = out["runs"]
    assert f[1] > f[0] > f[2]
    assert out["real_time_factor"] == f[0] and out["reference_us"] == 21.0     # the median run's
    # the stolen seconds over the run's wall time on every CPU
    walls = [12.0 / x for x in f]
    cpus = os.cpu_count()
    assert out["runs_steal_share"] == pytest.approx([0.3 / (walls[0] * cpus), 0.0, 0.8 / (walls[2] * cpus)],
                                                    rel=1e-9)
    assert out["steal_share"] == out["runs_steal_share"][0]


def test_steal_s_reads_the_cpu_line_of_proc_stat(monkeypatch, tmp_path):
    """``steal_s`` (runner/host.py): /proc/stat's summed ``cpu`` line, its 8th value
    (steal) in USER_HZ ticks, as seconds; None, not an error, where the file or the field
    is missing, and a StealMeter then has no share to give."""
    import spacebot.runner.host as host
    stat = tmp_path / "stat"
    stat.write_text("cpu  5075856 821574 760905 7750464 16797 0 11315 186187 0 0\n"
                    "cpu0 2537928 410787 380452 3875232 8398 0 5657 93093 0 0\n")
    monkeypatch.setattr(host, "PROC_STAT", str(stat))
    assert host.steal_s() == 186187 / os.sysconf("SC_CLK_TCK")
    with host.StealMeter() as m:
        pass
    assert m.share == 0.0
    for text in ("cpu  5075856 821574 760905 7750464\n", "intr 1 2 3 4 5 6 7 8 9\n", ""):
        stat.write_text(text)
        assert host.steal_s() is None
    monkeypatch.setattr(host, "PROC_STAT", str(tmp_path / "missing"))
    assert host.steal_s() is None
    with host.StealMeter() as m:
        pass
    assert m.share is None
    # the share: stolen seconds over wall seconds x CPUs, none without both readings
    cpus = os.cpu_count()
    assert host.steal_share(10.0, 10.5, 2.0) == pytest.approx(0.25 / cpus)
    assert host.steal_share(None, 10.5, 2.0) is None and host.steal_share(10.0, 10.5, 0.0) is None


def test_bench_median_run_ranks_failed_runs_lowest():
    """The run a repeated bench case reports: the median (lower middle for an even count)
    of its figure, a failed run (non-zero exit or no figure) below every other."""
    from spacebot.bench import _median_run
    ok = lambda f: {"exit": 0, "real_time_factor": f}          # noqa: E731
    assert _median_run([ok(0.9), ok(0.5), ok(1.2)], "real_time_factor") == ok(0.9)
    assert _median_run([ok(0.9), ok(0.5), ok(1.2), ok(1.0)], "real_time_factor") == ok(0.9)
    failed = {"exit": 1, "real_time_factor": 5.0}
    assert _median_run([failed, ok(0.5), ok(0.7)], "real_time_factor") == ok(0.5)
    assert _median_run([failed, {"exit": 0, "real_time_factor": None}, ok(0.7)],
                       "real_time_factor")["exit"] == 0
    assert _median_run([ok(0.4)], "real_time_factor") == ok(0.4)


def test_delay_sweep_runs_each_scenario_at_each_delay(tmp_path):
    """``spacebot sweep delay`` on a 0.3 s station keeping: one row per (scenario, delay),
    the delay really applied (the two runs differ), the tolerated-delay summary, and the
    delay model's prediction for the nominal loop at the same delays (both stable)."""
    from spacebot.runner.sweeps import delay_sweep
    sc = tmp_path / "short_hold.yaml"
    text = (REPO / "config/scenarios/contact_free_hold.yaml").read_text()
    sc.write_text(text.replace("duration: 60.0", "duration: 0.3"))
    res = delay_sweep([str(sc)], [0, 1], jobs=1)
    assert [(r["scenario"], r["delay_ticks"], r["duration_s"]) for r in res["runs"]] == \
        [("contact_free_hold", 0, 0.3), ("contact_free_hold", 1, 0.3)]
    a, b = (r["max_attitude_error_rad"] for r in res["runs"])
    assert a != b and all(r["false_alarms"] == 0 for r in res["runs"])
    assert res["tolerated_ticks"] == {"contact_free_hold": 1}
    model = res["model"]
    assert list(model["worst_spectral_radius"]) == [0, 1] and model["stable_up_to_ticks"] == 1
    assert 0.9 < model["worst_spectral_radius"][0] < 1.0
    # a config directory without the model's scenario: the model says why, the runs stand
    from spacebot.runner.sweeps import nominal_delay_model
    bare = tmp_path / "config"
    shutil.copytree(REPO / "config", bare, ignore=shutil.ignore_patterns("contact_free_motion.yaml"))
    assert "contact_free_motion.yaml" in nominal_delay_model(Config(bare), [0])["error"]


def test_sweeps_run_on_a_config_with_overrides(tmp_path):
    """``spacebot sweep ... --set``: a sweep given a Config runs every worker on it, the
    overrides included (thresholds 1000x lower: the observer's noise floor then alarms;
    the same sweep on the files alone does not)."""
    from spacebot.runner.sweeps import false_alarm_sweep
    sc = tmp_path / "short_hold.yaml"
    sc.write_text((REPO / "config/scenarios/contact_free_hold.yaml").read_text().replace(
        "duration: 60.0", "duration: 1.0"))
    cfg = Config(REPO / "config")
    low = cfg.with_value("observer.thresholds", (cfg.section("observer").vector("thresholds") * 1e-3).tolist())
    plain = false_alarm_sweep([str(sc)], [1], config_dir=cfg.dir, jobs=1)
    lowered = false_alarm_sweep([str(sc)], [1], config_dir=low, jobs=1)
    assert plain["total_alarms"] == 0 and lowered["total_alarms"] > 0
    assert lowered["max_peak_ratio"] == pytest.approx(1e3 * plain["max_peak_ratio"], rel=1e-9)
    # the force detection's margin is reported too (f_ext_t's largest PWM-period mean /
    # observer.force_threshold): under 1 where no alarm came
    assert 0.0 < plain["max_force_peak_ratio"] < 1.0


def test_bench_targets_report_each_figure_against_its_bound():
    """``spacebot bench``'s ``targets``: every target whose bench ran, with its figure and
    whether it holds (>= bounds inclusive, < bounds strict); a missing figure is not met,
    and a bench that did not run adds no row."""
    from spacebot.bench import check_targets
    result = {"sim": {"real_time_factor": 20.0},
              "launch": {"lockstep": {"real_time_factor": 0.7}, "lockstep_delay_1": {"real_time_factor": None},
                         "lockstep_delay_2": {"real_time_factor": 1.06}, "realtime": {"on_time_fraction": 0.0},
                         "realtime_delay_1": {"on_time_fraction": 0.99},
                         "lockstep_composed": {"real_time_factor": 1.0}, "realtime_composed": {"on_time_fraction": 0.989},
                         "realtime_delay_1_composed": {}},
              "recorder": {"cpu_fraction_of_one_core": 0.5}}
    rows = {r["what"]: r for r in check_targets(result)}
    assert not any(w.startswith(("plant", "attitude", "observer")) for w in rows)
    met = {w.split(" [")[0]: r["met"] for w, r in rows.items()}
    assert met == {"sim, 12 s collision handling": True, "launch lock-step, D = 0, E = 1 (default)": False,
                   "launch lock-step, D = 1": False, "launch lock-step, D = 2": True,
                   "launch lock-step, D = 0, E = 0 (the paper's chain)": False,
                   "launch --realtime, pace 1, D = 0 (default)": False, "launch --realtime, pace 1, D = 1": True,
                   "launch --compose lock-step, D = 0, E = 1": True,
                   "launch --compose --realtime, pace 1, D = 0": False,
                   "launch --compose --realtime, pace 1, D = 1": False, "recorder at 200 Hz": False}
    assert rows["launch lock-step, D = 2 [x real time]"]["measured"] == 1.06
    assert rows["recorder at 200 Hz [fraction of one core]"]["target"] == "< 0.5"


@pytest.mark.parametrize("d", [0, 1, 2])
def test_sim_observer_takes_each_command_as_the_plant_node_echoes_it(d):
    """``sim`` hands its observer what the actuators apply over each tick, as the plant
    node's /actuators/applied carries it: at tick k the command computed at t_{k-D}
    (the allocator's own object, no fault injected), stamped t_{k-D}, and none before
    t_D. (A stamp one tick off shifts each PWM period by 5 ms in the observer's thrust
    model, less than the thresholds see: this checks it directly.)"""
    cfg = Config(REPO / "config").with_overrides([("time.actuation_delay_ticks", d)])
    sim = Simulation(cfg, load_scenario(REPO / "config/scenarios/contact_free_hold.yaml"), duration=0.2)
    computed = {}                 # stamp [ns] -> the allocator's command
    taken = []                    # (tick, stamp [ns], command) of each observer call
    alloc_step, on_command = sim.pipeline.allocator.step, sim.pipeline.observer.on_command

    def step(k, *args):
        computed[sim.time.tick_time_ns(k)] = cmd = alloc_step(k, *args)
        return cmd

    def take(t_ns, cmd):
        taken.append((len(computed) - 1, t_ns, cmd))
        on_command(t_ns, cmd)
    sim.pipeline.allocator.step, sim.pipeline.observer.on_command = step, take
    sim.run()
    n = sim.time.n_ticks(0.2)
    assert [k for k, _, _ in taken] == list(range(d, n))
    for k, t_ns, cmd in taken:
        assert t_ns == sim.time.tick_time_ns(k - d) and cmd is computed[t_ns]
