"""controller node: hold / nominal / reaction laws (spacebot.control.controller)."""
from __future__ import annotations

import sys

from geometry_msgs.msg import PointStamped, QuaternionStamped, TwistStamped
from sensor_msgs.msg import JointState
from spacebot_msgs.msg import ControlWrench, EscapeDirections, VscmgState

from ..control.mode import ModeSwitcher
from ..model.robot import load_robot
from ..runner.stages import ControllerStage
from ..scenario import load_scenario
from ..timing import TimeParams
from . import convert
from .common import SpacebotNode, qos_for, run
from .ticksync import Input, TickSync


class ControllerNode(SpacebotNode):
    def __init__(self):
        super().__init__("controller")
        self.time = TimeParams.from_config(self.cfg)
        self.robot = load_robot(self.cfg)
        scenario = load_scenario(self.param("scenario", ""))
        self.stage = ControllerStage(self.cfg, self.robot, scenario, self.time)
        self.pub = self.create_publisher(ControlWrench, "/control/wrench", qos_for("/control/wrench"))
        # the mode switcher's output of t_{k-E} (E = time.escape_delay_ticks) counts for
        # tick k; the initial mode before t_E. With E > 0 and --realtime it is not waited
        # for (the detection branch runs beside the chain): a tick without it keeps the
        # last one (the mode and its latch only change at events)
        e = self.time.escape_delay_ticks
        self.mode = ModeSwitcher(scenario.controller).state
        self.sync = TickSync(self, self.time.tick_ns, [
            Input("/estimation/attitude", QuaternionStamped), Input("/estimation/velocity", TwistStamped),
            Input("/estimation/target_position", PointStamped), Input("/sensors/joint_states", JointState),
            Input("/sensors/vscmg", VscmgState),
            Input("/control/escape", EscapeDirections, offset=e, wait_in_realtime=e == 0)], self.on_tick)

    def on_tick(self, k, t_ns, m):
        try:
            js = convert.joints_from_msg(m["/sensors/joint_states"], self.robot.n_arm)
            vs = convert.vscmg_from_msg(m["/sensors/vscmg"], self.robot.vscmg.count)
            if "/control/escape" in m:
                self.mode = convert.mode_state_from_msgs(m["/control/escape"], self.robot.n_arm)
        except ValueError as exc:      # still a command this tick: the held or zero one
            out = self.stage.reject(str(exc))
        else:
            vel = m["/estimation/velocity"].twist
            out = self.stage.step(t_ns, convert.quat(m["/estimation/attitude"].quaternion), convert.vec(vel.angular),
                                  convert.vec(vel.linear), convert.vec(m["/estimation/target_position"].point),
                                  js, vs, self.mode)
        if out is not None and out.fault:
            self.fault("controller", out.fault, t_ns)
        self.emit(self.pub, convert.wrench_msg(t_ns, out, self.robot.n_arm))


def main(args=None):
    sys.exit(run(ControllerNode, args))
