"""plant node: the simulator core behind topics, in lock-step with the allocator.

Publishes /clock and the truth topics of tick k, then waits for /actuators/command
stamped t_k, steps the plant to t_{k+1} and publishes again (lock-step); with
``time.actuation_delay_ticks`` = D it waits for the command of t_{k-D} instead (zero
before t_D), so the chain works on D + 1 ticks at once. With
``realtime: true`` it instead advances on a wall-clock timer with the latest command,
counting the ticks whose command was late (deadline misses, on /diagnostics; per
simulated second in the stats file); the clock starts when the chain has answered tick 0
(``_start_wall_clock``).

Before each step it publishes /actuators/applied, what the actuators apply over the
step, stamped as the command due for it: the allocator's command in lock-step, and under
--realtime on a deadline miss the held or safe one (``_realtime_tick``). The observer
integrates the thrust of that, not of /actuators/command: a late command whose PWM period
the plant never fired, taken by the observer as fired, is an external force of minus the
thrust to it (in-process, one period in ten left unfired: 8 false alarms in 12 s of
collision_handling, the alarm on 5.4 s instead of 0.67; README, How time works).

Parameters (besides config/*.yaml): ``scenario`` (path), ``seed`` (int),
``duration`` [s] (0 = the scenario's), ``realtime`` (bool), ``start_delay`` [s]
(wall time to wait before tick 0, so subscribers are matched).
"""
from __future__ import annotations

import collections
import dataclasses
import sys
import time

import numpy as np

from spacebot_msgs.msg import ActuatorCommand as ActuatorCommandMsg

from ..model.robot import load_robot
from ..plant.plant import ActuatorCommand, Plant, PlantParams
from ..scenario import load_scenario
from ..timing import TimeParams
from . import convert
from .common import SpacebotNode, msg_class, qos_for, run
from ..topics import TOPICS


class PlantNode(SpacebotNode):
    CORE = ("core", ("step_tick",))     # (a tick: the step and publishing the truth)

    def __init__(self):
        super().__init__("plant")
        robot = load_robot(self.cfg)
        self.scenario = load_scenario(self.param("scenario", ""), link_names=robot.robot.contact_links)
        self.time = TimeParams.from_config(self.cfg)
        self.core = Plant(PlantParams.from_config(self.cfg), robot, self.scenario)
        self.robot = robot
        duration = float(self.param("duration", 0.0)) or self.scenario.duration
        self.n_ticks = self.time.n_ticks(duration)
        self.realtime = bool(self.param("realtime", False))
        self.pace = float(self.param("pace", 1.0))     # --realtime: simulated s per wall s
        if not self.pace > 0.0:
            raise ValueError(f"parameter pace must be positive, got {self.pace}")
        self.k = 0
        self.exit_code = 0
        self.deadline_misses = 0
        self.safe_ticks = 0            # --realtime: ticks run with the safe (zero) command
        self.first_miss = -1           # --realtime: the first tick without its command (-1: none)
        self.miss_ticks: list[int] = []    # --realtime: every tick without its command (stats file)
        self._cmd_timeout_ns = int(round(1e9 * self.cfg.section("plant").float(
            "realtime_command_timeout", nonneg=True)))
        self._cmd_tick_ns = 0          # the tick the held command was for
        self._published_k = 0          # the tick whose truth went out last (--realtime: k may be one ahead)
        self.stepped_ahead = 0         # --realtime: ticks stepped at their command's arrival (_step_ahead)
        self.delay_ns = self.time.actuation_delay_ns
        # the truth messages of the ticks whose command is still awaited (the oldest: the
        # one a lock-step re-send repeats)
        self._sent: collections.deque = collections.deque(maxlen=self.time.actuation_delay_ticks + 1)
        self.pubs = {t.name: self.create_publisher(msg_class(t.type), t.name, qos_for(t.name))
                     for t in TOPICS if t.publisher == "plant"}
        self.cmd = ActuatorCommand.zero(robot.n_arm, self.core.k)
        self._last_applied = None      # the last /actuators/applied message (a lock-step re-send repeats it)
        # --realtime: the commands come in, by stamp, with their messages (sent on as
        # /actuators/applied when applied as they came)
        self._pending: dict[int, tuple[ActuatorCommand, ActuatorCommandMsg]] = {}
        # --realtime: wall time from publishing a tick's truth to receiving its command [s],
        # over the last 60 s (reported as median and 90th percentile on /diagnostics)
        self._published_at: dict[int, float] = {}
        self._cmd_latency: collections.deque[float] = collections.deque(maxlen=60 * self.time.control_rate)
        # ... and from a tick's wall time to its truth going out [s] (the plant's own lag)
        self._truth_lag: collections.deque[float] = collections.deque(maxlen=60 * self.time.control_rate)
        self._rt_t0: float | None = None           # --realtime: wall time of tick _rt_k0 [s, monotonic]
        cmd_sub = self.create_subscription(ActuatorCommandMsg, "/actuators/command", self.on_command,
                                           qos_for("/actuators/command"))
        # the command's publisher matched in DDS (its consumers: unmatched_outputs)
        self.ready_check = lambda: cmd_sub.get_publisher_count() >= 1
        from rclpy.clock import Clock, ClockType
        from std_srvs.srv import Trigger
        self._started = False
        self._last_publish = time.monotonic()
        self.retransmits = 0
        self.create_timer(0.25, self._retransmit, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_service(Trigger, "~/start", self._on_start)
        delay = float(self.param("start_delay", 1.0))   # < 0: wait for ~/start (the launcher)
        self._start_timer = self.create_timer(max(delay, 1e-3), self._start) if delay >= 0 else None

    def _on_start(self, req, resp):
        resp.success = not self._started
        resp.message = "started" if resp.success else "already running"
        if resp.success:
            self._start()
        return resp

    def _retransmit(self):
        """Lock-step self-healing: the command awaited is late, re-send the truth it comes
        from. --realtime: start the wall clock if the chain never answered tick 0."""
        if self._started and self.realtime and self._rt_t0 is None and time.monotonic() > self._warmup_until:
            self.get_logger().warning(f"no command for tick 0 after {self.WARMUP_TIMEOUT_S:.0f} s; "
                                      "starting the wall clock without it")
            self._start_wall_clock()
        if self._started and not self.realtime and self.k < self.n_ticks \
                and time.monotonic() - self._last_publish > 1.0:
            self.retransmits += 1
            self.get_logger().warning(f"tick {self.k}: no command for 1 s, re-sending the truth of tick "
                                      f"{self.k - len(self._sent) + 1} ({self.retransmits} so far)")
            self.publish_tick(resend=True)

    def _start(self):
        if self._start_timer is not None:
            self._start_timer.cancel()
        if self._started:
            return
        self._started = True
        self.publish_tick()
        self._advance_undelayed()
        if self.realtime:
            # the wall clock starts once the chain has answered tick 0 (on_command), or
            # after WARMUP_TIMEOUT_S without an answer
            self._warmup_until = time.monotonic() + self.WARMUP_TIMEOUT_S

    # --realtime: wall time to wait for the chain's first command before the clock runs [s]
    WARMUP_TIMEOUT_S = 5.0

    def _start_wall_clock(self):
        """--realtime: tick k's wall time from now on (``_realtime_tick``).

        Not at ``~/start`` but when the command of tick 0 is in: one tick in lock-step
        first. Whatever the nodes do the first time (first samples between processes,
        first calls into their libraries) then falls outside the deadlines: started at
        ``~/start``, the chain's first pass took ~150 ms here and ticks 1-33 missed theirs
        (session 22, ``--compose``, with time.actuation_delay_ticks = 1: 30 of the run's
        30 misses; a process's first log line, the other first-time cost found, is logged
        before time starts, common.run). The physics is the same: tick 0's command is used
        as before (D = 0: over [t_0, t_1]; D > 0: later)."""
        self._rt_t0, self._rt_k0 = time.monotonic(), self.k
        self._rt_timer = self.create_timer(self.time.tick / self.pace, self._realtime_tick)

    def publish_tick(self, resend: bool = False):
        """Publish the truth of tick k (``resend``: again, for lock-step self-healing; the
        tick's diagnostics went out the first time)."""
        self._last_publish = time.monotonic()
        t_ns = self.time.tick_time_ns(self.k)
        if resend:
            for topic, msg in self._sent[0].items():
                self.pubs[topic].resend(msg)
            if self._last_applied is not None:      # (and the last step's actuators, for the observer)
                self.pubs["/actuators/applied"].resend(self._last_applied)
            return
        # what the sensors node waits for first (the next tick's chain starts there), then
        # the topics only the recorder and users take
        truth = self.core.truth()
        msgs = convert.sensed_truth_msgs(truth, self.robot.robot.arm_joints)
        for topic, msg in msgs.items():
            self.pubs[topic].publish(msg)
        rest = convert.recorded_truth_msgs(truth)
        for topic, msg in rest.items():
            self.pubs[topic].publish(msg)
        msgs.update(rest)
        self._sent.append(msgs)
        if self.realtime:
            self._published_at[t_ns] = self._last_publish
            if len(self._published_at) > self._cmd_latency.maxlen:     # (commands that never came)
                del self._published_at[next(iter(self._published_at))]
            if self._rt_t0 is not None:
                self._truth_lag.append(self._last_publish - self._rt_t0
                                       - (self.k - self._rt_k0) * self.time.tick / self.pace)
        if self.k % (self.time.control_rate // self.time.diagnostics_rate) == 0 or self.k >= self.n_ticks:
            values = {"tick": self.k, "deadline_misses": self.deadline_misses}
            if self.realtime:
                values["safe_ticks"] = self.safe_ticks
                values["first_miss_tick"] = self.first_miss
                values["stepped_ahead_ticks"] = self.stepped_ahead
                for name, window in (("command_latency_ms", self._cmd_latency), ("truth_lag_ms", self._truth_lag)):
                    if window:
                        ms = 1e3 * np.array(window)
                        values.update({f"{name}_p50": round(float(np.median(ms)), 3),
                                       f"{name}_p90": round(float(np.quantile(ms, 0.9)), 3)})
            self.publish_diagnostics(t_ns, values=values)

    def on_command(self, msg: ActuatorCommandMsg):
        t_ns = convert.time_ns(msg.header.stamp)
        try:
            cmd = convert.actuator_command_from_msg(msg, self.robot.n_arm, self.core.k,
                                                    self.core.thrusters.p.count)
        except ValueError as exc:
            self.fault("actuator_command", str(exc), t_ns)
            return
        if self.realtime:
            if self._rt_t0 is None:
                self._start_wall_clock()
            # commands come in tick order: the table's entries up to this one are done
            # (popped from its front, not rebuilt for every command)
            while self._published_at:
                t_pub = next(iter(self._published_at))
                if t_pub > t_ns:
                    break
                sent = self._published_at.pop(t_pub)
                if t_pub == t_ns:
                    self._cmd_latency.append(time.monotonic() - sent)
            self._pending[t_ns] = (cmd, msg)
            self.stepped_ahead += self._step_ahead()
            return
        due_ns = self.time.tick_time_ns(self.k) - self.delay_ns
        if t_ns != due_ns:
            self.fault("stale_command", f"command stamped {t_ns} ns, plant at tick {self.k} "
                       f"(waiting for the command of {due_ns} ns)", t_ns)
            return
        self._advance(cmd, msg)

    def _advance_undelayed(self):
        """Lock-step, the first actuation_delay_ticks ticks (from _start: every later
        tick has its command due): no command is due yet, the actuators are at zero."""
        while not self.realtime and self.k < self.n_ticks and self.time.tick_time_ns(self.k) < self.delay_ns:
            self._advance(ActuatorCommand.zero(self.robot.n_arm, self.core.k))

    def _advance(self, cmd: ActuatorCommand, msg: ActuatorCommandMsg | None = None):
        if self.k >= self.n_ticks:
            return
        c0 = self.cpu.begin()
        self._publish_applied(cmd, msg)
        self.core.step_tick(cmd)
        self.k += 1
        self.publish_tick()
        self.cpu.end(c0)
        self._finish_at_end()

    def _finish_at_end(self):
        """After the last tick's truth is out: exit in 0.5 s (the nodes behind take it)."""
        if self.k >= self.n_ticks:
            self.get_logger().info(f"simulated {self.k * self.time.tick:.3f} s; done")
            self.create_timer(0.5, self._finish)

    def _realtime_tick(self):
        """--realtime: publish the truth of every tick the wall clock has reached since the
        start (a timer that fires late publishes several: the physics does not wait),
        each stepped to with the command due for the interval before it (stamped
        actuation_delay_ticks before its start; none is due before t_D: zero) if it came
        in time, mostly ahead of the timer (``_step_ahead``). Else (a deadline miss) with
        the last command's joint torques and VSCMG rates held, with no new thruster pulse
        (a held command must not fire its PWM period a second time), for at most
        ``plant.realtime_command_timeout`` after its tick; then with the safe command
        (zero, counted in ``safe_ticks``): a stale command held for seconds drove the arm
        into the obstacle (143 N) while the chain could not keep up."""
        due = self._rt_k0 + int((time.monotonic() - self._rt_t0) * self.pace / self.time.tick)
        while self._published_k < min(due, self.n_ticks):
            if self.k == self._published_k and not self._step_ahead():     # its command is late
                t_ns = self.time.tick_time_ns(self.k)
                self.deadline_misses += 1
                self.miss_ticks.append(self.k)
                if self.first_miss < 0:
                    self.first_miss = self.k
                if t_ns - self._cmd_tick_ns > self._cmd_timeout_ns:
                    self.safe_ticks += 1
                    cmd = ActuatorCommand.zero(self.robot.n_arm, self.core.k)
                else:
                    cmd = dataclasses.replace(self.cmd, thruster_on_time=None)
                self._rt_step(cmd)
            c0 = self.cpu.begin()
            self.publish_tick()
            self._published_k = self.k
            self.cpu.end(c0)
            self._finish_at_end()

    def _step_ahead(self) -> bool:
        """--realtime, at a command's arrival (the chain has just finished a tick, so the
        step does not compete with it): once t_k's truth is out and the command due for
        [t_k, t_k+1] is in, step the plant to t_k+1; its truth waits for t_k+1's wall time
        (_realtime_tick, which steps here itself if no command came since the due one).
        The same physics as stepping at that wall time, but the chain's 5 ms no longer
        include the plant's own step (~1 ms). Whether it stepped."""
        if self._rt_t0 is None or self.k != self._published_k or self.k >= self.n_ticks:
            return False                         # (not started, stepped already, or done)
        t_ns = self.time.tick_time_ns(self.k)
        t_cmd = t_ns - self.delay_ns             # the command due now (actuation_delay_ticks)
        due = self._pending.pop(t_cmd, None) if t_cmd >= 0 else (ActuatorCommand.zero(
            self.robot.n_arm, self.core.k), None)
        if due is None:
            return False
        self._cmd_tick_ns = t_ns
        self._rt_step(*due)
        return True

    def _rt_step(self, cmd: ActuatorCommand, msg: ActuatorCommandMsg | None = None):
        """--realtime: step the plant over [t_k, t_k+1] with ``cmd`` (``msg``: the
        allocator's message it came in, if applied as it came); later commands stay
        pending, earlier ones are dropped."""
        t_cmd = self.time.tick_time_ns(self.k) - self.delay_ns
        self.cmd = cmd
        self._pending = {t: c for t, c in self._pending.items() if t > t_cmd}
        c0 = self.cpu.begin()
        self._publish_applied(cmd, msg)
        self.core.step_tick(cmd)
        self.k += 1
        self.cpu.end(c0, tick_done=False)

    def _publish_applied(self, cmd: ActuatorCommand, msg: ActuatorCommandMsg | None = None):
        """/actuators/applied: ``cmd``, what the actuators apply over [t_k, t_k+1] (k:
        the tick about to be stepped), stamped t_k - D as the command due for it (none
        before t_D, when no command is due and the actuators are at zero); ``msg``: the
        allocator's message ``cmd`` came from, stamped so, sent on as it is."""
        t_cmd = self.time.tick_time_ns(self.k) - self.delay_ns
        if t_cmd >= 0:
            self._last_applied = msg if msg is not None else convert.actuator_command_msg(t_cmd, cmd)
            self.pubs["/actuators/applied"].publish(self._last_applied)

    def extra_stats(self) -> dict:
        """--realtime: the deadline misses per simulated second (when in the run they fell)."""
        if not self.realtime:
            return {}
        per_s = [0] * (self.n_ticks // self.time.control_rate + 1)
        for k in self.miss_ticks:
            per_s[k // self.time.control_rate] += 1
        return {"deadline_misses_per_second": per_s}

    def _finish(self):
        raise SystemExit(0)


def main(args=None):
    sys.exit(run(PlantNode, args))


if __name__ == "__main__":
    main()
