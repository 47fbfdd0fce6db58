"""observer node: momentum residuals and detection (spacebot.observer.residuals).

Publishes /observer/residual every tick and /observer/alarm (reliable, transient local)
on change and at ``time.alarm_rate``. ``~/reset`` (std_srvs/Trigger) zeroes the
residuals and the alarm.
"""
from __future__ import annotations

import sys

from geometry_msgs.msg import QuaternionStamped, TwistStamped, WrenchStamped
from sensor_msgs.msg import JointState
from spacebot_msgs.msg import ActuatorCommand as ActuatorCommandMsg
from spacebot_msgs.msg import CollisionAlarm, Residual, VscmgState
from std_srvs.srv import Trigger

from ..model.robot import load_robot
from ..runner.stages import ObserverStage
from ..timing import TimeParams
from . import convert
from .common import SpacebotNode, qos_for, run
from .ticksync import Input, TickSync


class ObserverNode(SpacebotNode):
    def __init__(self):
        super().__init__("observer")
        self.time = TimeParams.from_config(self.cfg)
        self.robot = load_robot(self.cfg)
        self.stage = ObserverStage(self.cfg, self.robot, self.time)
        self.n, self.k_vs = self.robot.n_arm, self.robot.vscmg.count
        self.n_thr = self.stage.thrust.tp.count
        self.pub_res = self.create_publisher(Residual, "/observer/residual", qos_for("/observer/residual"))
        self.pub_alarm = self.create_publisher(CollisionAlarm, "/observer/alarm", qos_for("/observer/alarm"))
        self.create_service(Trigger, "~/reset", self.on_reset)
        self.sync = TickSync(self, self.time.tick_ns, [
            Input("/estimation/attitude", QuaternionStamped), Input("/estimation/velocity", TwistStamped),
            Input("/sensors/joint_states", JointState), Input("/sensors/vscmg", VscmgState),
            # what the plant's actuators applied, not the allocator's command: under --realtime
            # a late command's PWM period is never fired, and its thrust taken as fired is an
            # external force to the observer (plant_node). Stamped as the command it applies,
            # t_k's acts over [t_{k+D}, t_{k+D+1}] (D: actuation_delay_ticks), so it is needed
            # from tick k + D + 1 on: waiting for it no sooner keeps D + 1 ticks in flight
            # along the chain (--realtime: used when it came before the tick; never waited for)
            Input("/actuators/applied", ActuatorCommandMsg, offset=1 + self.time.actuation_delay_ticks,
                  wait_in_realtime=False)]
            + ([Input("/sensors/wrist_wrench", WrenchStamped)] if self.stage.core.p.use_wrist_wrench else []),
            self.on_tick)
        # (--realtime: an applied command whose tick was skipped, or that came after its
        # tick ran, still counts for the ticks its PWM period reaches)
        self.sync.on_unserved = lambda topic, msg: (self._take_applied(msg, convert.time_ns(msg.header.stamp))
                                                    if topic == "/actuators/applied" else None)
        self.last = None
        self._gaps_seen = 0

    def on_reset(self, req, resp):
        self.stage.core.reset()
        resp.success, resp.message = True, "observer reset: residuals and alarm cleared"
        self.get_logger().info(resp.message)
        return resp

    def _take_applied(self, cmd_msg, t_ns: int) -> None:
        """An /actuators/applied message into the stage's commanded thrust."""
        try:
            cmd = convert.actuator_command_from_msg(cmd_msg, self.n, self.k_vs, self.n_thr)
            self.stage.on_command(convert.time_ns(cmd_msg.header.stamp), cmd)
        except ValueError as exc:
            self.fault("actuators_applied", str(exc), t_ns)

    def on_tick(self, k, t_ns, m):
        cmd_msg = m.get("/actuators/applied")
        if cmd_msg is not None:
            self._take_applied(cmd_msg, t_ns)
        try:
            js = convert.joints_from_msg(m["/sensors/joint_states"], self.n)
            vs = convert.vscmg_from_msg(m["/sensors/vscmg"], self.k_vs)
        except ValueError as exc:      # keep the integrator state; the next tick resumes
            self.fault("bad_input", str(exc), t_ns)
            return
        vel = m["/estimation/velocity"].twist
        wr = m.get("/sensors/wrist_wrench")
        res = self.stage.step(t_ns, convert.vec(vel.angular), convert.quat(m["/estimation/attitude"].quaternion),
                              convert.vec(vel.linear), js, vs,
                              convert.ee_wrench_from_msg(wr) if wr is not None else None)
        self.report_rejections(self.stage.core.rej, t_ns)
        if self.stage.core.gaps != self._gaps_seen:
            self._gaps_seen = self.stage.core.gaps
            self.fault("input_gap", f"{self.stage.core.last_gap_s:.3f} s without a sample (more than "
                       f"observer.max_gap): residuals decayed over it, not integrated", t_ns)
        self.emit(self.pub_res, convert.residual_msg(res, self.stage.core.p.thresholds))
        if res.alarm_changed or self.time.every(k, self.time.alarm_rate):
            self.emit(self.pub_alarm, convert.alarm_msg(res))
        if res.alarm_changed:
            self.get_logger().warning(
                f"t={t_ns * 1e-9:.3f} s: collision alarm {'ACTIVE' if res.alarm_active else 'cleared'}"
                + (f" ({', '.join(res.triggering)})" if res.alarm_active else ""))


def main(args=None):
    sys.exit(run(ObserverNode, args))
