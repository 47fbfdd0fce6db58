"""``spacebot sim``: the whole closed loop in one process, no DDS.

The loop calls the very same core objects as the nodes, in the order of the node graph
and at the rates of config/sim.yaml (spacebot/timing.py): at each 200 Hz tick t_k the
plant's truth is sampled, every downstream core steps once, and the allocator's command
for t_k drives the plant to t_{k+1}. With ``--record`` the same topics and types as a
``launch`` recording are written (rosbag2, MCAP storage).
"""
from __future__ import annotations

import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..bag.metrics import Trace, compute_metrics
from ..config import Config
from ..model.robot import load_robot
from ..plant.plant import ActuationDelay, ActuatorCommand, Plant, PlantParams
from .pipeline import Pipeline
from ..scenario import Scenario, load_scenario
from ..timing import TimeParams



def git_commit() -> str:
    """The checkout's commit, with ``+changes`` when its code or config differ from it
    (src/, config/, msg_defs/, untracked files included: what the recorded values
    depend on), for bag metadata."""
    try:
        # one call: the commit ("# branch.oid" header) and the changed paths (":/": from
        # the repository's top, wherever this file sits in it)
        out = subprocess.run(["git", "status", "--porcelain=v2", "--branch", "--", ":/src", ":/config",
                              ":/msg_defs"], capture_output=True, text=True, cwd=Path(__file__).parent,
                             timeout=5).stdout.splitlines()
    except Exception:
        return "unknown"
    sha = next((line.split()[2] for line in out if line.startswith("# branch.oid ")), "")
    if len(sha) != 40:          # not a checkout, or no commit yet ("(initial)")
        return "unknown"
    return sha + ("+changes" if any(not line.startswith("#") for line in out) else "")


def parameters_metadata(cfg: Config, scenario_path) -> dict:
    """Bag metadata of a run's parameters (sim and launch): every config file and the
    scenario, verbatim, and the ``--set`` overrides applied on top (as JSON), if any."""
    import json
    meta = {f"spacebot.config.{f.name}": f.read_text() for f in sorted(Path(cfg.dir).glob("*.yaml"))}
    if cfg.overrides:
        meta["spacebot.config_overrides"] = json.dumps([[k, v] for k, v in cfg.overrides])
    if scenario_path and Path(scenario_path).exists():
        meta["spacebot.scenario_text"] = Path(scenario_path).read_text()
    return meta


@dataclass
class SimResult:
    metrics: dict
    trace: Trace
    plant: Plant


class Simulation:
    """One closed-loop run. ``Simulation(cfg, scenario, seed).run()``.

    At each tick the plant steps on the tick's command while the detection branch
    (observer, isolator, mode switcher) runs, its compiled steps on their own thread, as
    the plant and observer nodes run side by side (Pipeline.begin, Plant.begin_tick):
    the same values as one stage after the other, in less wall time on 2 cores (~7 % when
    it came in session 26; 1.20x in session 47, with the next tick's noise drawn meanwhile:
    README, Benchmarks). With an actuation delay (``time.actuation_delay_ticks`` = D >= 1) the
    coming tick's command is t_{k-D}'s, known before the tick's stages run: the plant
    then steps while all of them run.
    ``plant_in_background = False`` steps it after the tick instead (a process pool's
    runs, which have every core busy already; ``bench components``, which times the
    plant's tick alone; ``bench ticks``' ``plant_in_line``).
    """

    plant_in_background = True

    def __init__(self, cfg: Config, scenario: Scenario, seed: int | None = None,
                 duration: float | None = None, record: str | Path | None = None,
                 progress: bool = False):
        self.cfg = cfg
        self.scenario = scenario
        self.seed = scenario.seed if seed is None else int(seed)
        self.duration = scenario.run_duration(duration)
        self.time = TimeParams.from_config(cfg)
        self.robot = load_robot(cfg)
        self.plant = Plant(PlantParams.from_config(cfg), self.robot, scenario)
        # the cores of the node graph use their own model (the plant's Data stays private)
        self.pipeline = Pipeline(cfg, load_robot(cfg), scenario, self.seed)
        self.record = Path(record) if record else None
        self.progress = progress
        self.keep_outputs = False
        # optional callable(truth, TickOutputs), e.g. for sweeps; called while the plant steps
        # to the next tick (Plant.begin_tick): the truth it is given is t_k's, sim.plant the next
        self.on_tick = None
        # optional callable(k, command) -> the command the actuators apply over tick k
        # (fault injection: e.g. PWM periods left unfired, as a --realtime plant node does
        # on a deadline miss; test_observer). The observer takes what it returns, as the
        # plant node's /actuators/applied, not the allocator's command
        self.actuator_fault = None
        self.joint_names = self.robot.robot.arm_joints

    def _actuate(self, k: int, cmd: ActuatorCommand) -> ActuatorCommand:
        """What the actuators apply over tick k of the command due (``actuator_fault``)."""
        return cmd if self.actuator_fault is None else self.actuator_fault(k, cmd)

    def run(self) -> SimResult:
        writer = None
        if self.record is not None:
            from ..bag.writer import BagWriter
            from ..nodes import convert
            meta = {"spacebot.commit": git_commit(), "spacebot.scenario": self.scenario.source,
                    "spacebot.seed": str(self.seed), "spacebot.runner": "sim",
                    "spacebot.duration_s": str(self.duration)}
            meta.update(parameters_metadata(self.cfg, self.scenario.source))
            writer = BagWriter(self.record, meta)
            from ..topics import TOPICS
            for t in TOPICS:          # every topic the loop has, as the recorder node does
                if t.name != "/diagnostics":           # (node health: no nodes here)
                    writer.add_topic(t.name, t.type, t.qos)
        n = self.time.n_ticks(self.duration)
        thresholds = self.pipeline.observer.core.p.thresholds
        trace = Trace()
        # desired attitude: the controller's (its /control/wrench attitude_desired, as
        # `analyze` reads it from a bag; the initial attitude *estimate* when kept), none
        # (the error is zero) before it has one or with no controller
        quat_des = None
        self.outputs = []
        bar = None
        if self.progress:
            from tqdm import tqdm
            bar = tqdm(total=n, unit="tick", desc=self.scenario.name, leave=False)
        delay = ActuationDelay(self.time.actuation_delay_ticks, self.robot.n_arm, self.plant.k)
        ahead = self.plant_in_background and delay.d > 0     # the plant's tick begins before the stages
        wall0 = time.perf_counter()
        try:
            for k in range(n + 1):
                t_ns = self.time.tick_time_ns(k)
                tr = self.plant.truth()     # (after the plant's tick under way, if any)
                q_k = self.plant.q.copy()
                # with D >= 1 the coming tick's command is t_{k-D}'s, known now: the plant
                # steps on it (its compiled steps on their own thread) while every stage runs
                early = ahead and k < n
                applied = None      # what the actuators apply over [t_k, t_k+1]: t_{k-D}'s command
                if early:
                    applied = self._actuate(k, delay.due())
                    self.plant.begin_tick(applied)
                # the stages the command needs; then (D = 0) the plant steps on it while the
                # detection branch runs, as the plant and observer nodes run side by side
                # (Pipeline.begin)
                tick = self.pipeline.begin(k, tr)
                cmd = tick.command
                if early:
                    delay.put(cmd)
                elif k < n:
                    step = self.plant.begin_tick if self.plant_in_background else self.plant.step_tick
                    applied = self._actuate(k, delay.push(cmd))     # (time.actuation_delay_ticks)
                    step(applied)
                # the observer's thrust input: what the actuators apply, stamped as the
                # command it is, t_{k-D}'s (as the plant node's /actuators/applied: none before t_D)
                t_cmd = t_ns - self.time.actuation_delay_ns
                due = (t_cmd, applied) if applied is not None and k >= delay.d else None
                out = self.pipeline.finish(tick, due)
                if k < n and self.plant_in_background:
                    self.pipeline.draw_ahead(k + 1)     # (the next tick's noise, while the plant steps)
                c = max(tr.contacts, key=lambda s: float(np.linalg.norm(s.force_world))) if tr.contacts else None
                est = out.contact
                p_true_kin = None
                if est.valid:     # the estimated link point, placed with the true kinematics
                    X = self.robot.link_placements(q_k)[est.link]
                    p_true_kin = X.act(est.point_link)
                if out.control is not None:
                    quat_des = out.control.quat_d
                trace.add(t_ns * 1e-9, tr.p_tc, tr.quat_tb, quat_des if quat_des is not None else tr.quat_tb,
                          contact=(c.link, c.point_world, c.force_world) if c else None,
                          alarm=out.residual.alarm_active,
                          estimate=(est.link, est.point_world, est.force_world) if est.valid else None,
                          mode=out.mode.mode, est_point_true_kin=p_true_kin)
                if self.keep_outputs:
                    self.outputs.append((tr, out))
                if self.on_tick is not None:
                    self.on_tick(tr, out)
                if writer is not None:
                    for topic, msg in convert.plant_truth_msgs(tr, self.joint_names).items():
                        writer.write(topic, t_ns, msg)
                    for topic, msg in convert.stage_msgs(k, t_ns, out, self.time, self.joint_names,
                                                         thresholds, self.robot.n_arm).items():
                        writer.write(topic, t_ns, msg)
                    cmd_msg = convert.actuator_command_msg(t_ns, cmd)
                    writer.write("/actuators/command", t_ns, cmd_msg)
                    if due is not None:    # (logged at its stamp, as the recorder does)
                        writer.write("/actuators/applied", t_cmd, cmd_msg if applied is cmd
                                     else convert.actuator_command_msg(t_cmd, applied))
                if k == n:
                    break
                if bar is not None:
                    bar.update(1)
        finally:
            if bar is not None:
                bar.close()
            if writer is not None:
                writer.close()
            # (a run stopped early, by an error or Ctrl-C, leaves no steps running on the
            # plant's thread: the plant's state is the tick's end, as with step_tick)
            self.plant.end_tick()
        wall = time.perf_counter() - wall0
        metrics = compute_metrics(trace, self.scenario.name, self.seed, self.duration, wall)
        return SimResult(metrics, trace, self.plant)


def contact_link_names(cfg: Config) -> tuple[str, ...]:
    """The robot's contact links (what a scenario's contact may name)."""
    return tuple(load_robot(cfg, with_vscmg=False).robot.contact_links)


def load_run_scenario(cfg: Config, path) -> Scenario:
    """A scenario file validated against this robot's links."""
    return load_scenario(path, link_names=contact_link_names(cfg))


def run_sim(scenario_path: str, seed=None, duration=None, record=None, config_dir=None,
            progress=False, overrides=()) -> SimResult:
    """``spacebot sim``; ``overrides``: ``(dotted key, value)`` pairs over the config
    files (``--set``, :meth:`Config.with_value`, recorded in the bag's metadata)."""
    cfg = Config(config_dir).with_overrides(overrides)
    return Simulation(cfg, load_run_scenario(cfg, scenario_path), seed, duration, record, progress).run()
